"""Text that fits where it is drawn: the status bar's message stops before the frame rate (its full
text on hover), and the optimizer panel's lines stay inside the panel's width (wrapped)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from imgui_bundle import imgui

from optimo_rt.app import EditorApp
from optimo_rt.model.builtin import fox_tail
from optimo_rt.model.terms import TermSpec
from optimo_rt.solver.session import SolverOptions
from optimo_rt.ui import optimizer_panel
from optimo_rt.ui.optimizer_panel import gui_optimizer_panel
from optimo_rt.ui.state import EditorState
from tests.ui.driver import Items
from tests.ui.headless import HeadlessImGui, settle_run

PANEL_WIDTH = 300.0  # the docked panel's width in a 1600 px window (0.24 of what the hierarchy leaves)
DRAWN = ("text", "text_wrapped", "text_colored", "text_disabled", "checkbox", "button", "small_button",
         "begin_combo", "slider_float", "slider_int", "drag_float", "progress_bar", "bullet_text")  # fmt: skip


def test_a_long_status_message_stops_before_the_frame_rate_and_shows_in_full_on_hover(
    items: Items, gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    st = EditorState(fox_tail(), worker="thread")
    app = EditorApp(st)
    message = "optimization failed: " + "a very long error from deep inside the solver, " * 6
    st.message = message
    tips: list[str] = []
    drawn = items.texts
    real = imgui.set_item_tooltip

    def record(text: str) -> None:
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):  # set_item_tooltip's own condition
            tips.append(text)
        real(text)

    monkeypatch.setattr(imgui, "set_item_tooltip", record)

    def draw() -> None:
        imgui.set_next_window_pos(imgui.ImVec2(0, 650))
        imgui.set_next_window_size(imgui.ImVec2(700, 40))
        imgui.begin("status", None, imgui.WindowFlags_.no_decoration)
        app.show_status()
        imgui.end()

    for _ in range(2):
        gui.frame(draw)
    line = next(t for t in drawn if t.startswith(st.document.scene.name))
    fps = next(t for t in drawn if t.endswith(" fps"))
    message_box, fps_box = items.text_boxes[line], items.text_boxes[fps]
    assert message_box[2] < fps_box[0] < 700  # the message ends before the frame rate begins
    assert line.endswith("...") and len(line) < len(message)
    tips.clear()
    gui.frame(draw)
    assert tips == []  # no tooltip until hovered
    x0, y0, x1, y1 = message_box
    imgui.get_io().add_mouse_pos_event((x0 + x1) / 2, (y0 + y1) / 2)
    for _ in range(60):  # a second of frames: past the tooltip's hover delay
        gui.frame(draw)
    assert any(message in t for t in tips)  # hovering shows the whole line
    st.message = "saved"  # a short line is drawn whole, with no tooltip
    tips.clear()
    gui.frame(draw)
    assert not tips and any(t.endswith("saved") for t in drawn)


def test_hello_imgui_s_own_fps_readout_is_kept_off_so_it_never_prints_over_the_status_line(
    items: Items, gui: HeadlessImGui
) -> None:
    """View > FPS > "FPS in status bar" turns hello_imgui's readout on; it is drawn after the app's
    status callback wherever the line ends, so the status bar turns it off again and takes the click as
    a toggle of its own frame rate at the line's right end."""
    from imgui_bundle import hello_imgui

    st = EditorState(fox_tail(), worker="thread")
    app = EditorApp(st)
    app.runner = hello_imgui.RunnerParams()
    app.runner.imgui_window_params.show_status_fps = True  # as the View menu's item sets it

    def draw() -> None:
        imgui.begin("status", None, imgui.WindowFlags_.no_decoration)
        app.show_status()
        imgui.end()

    def fps_shown() -> bool:
        items.clear()
        gui.frame(draw)
        return any(t.endswith(" fps") for t in items.texts)

    assert not fps_shown()  # the line's own was shown: the item hid it
    assert app.runner.imgui_window_params.show_status_fps is False  # hello_imgui then draws none
    assert not fps_shown()  # it stays hidden
    app.runner.imgui_window_params.show_status_fps = True  # the item again
    assert fps_shown() and app.runner.imgui_window_params.show_status_fps is False


def _panel_frame(st: EditorState, width: float) -> Callable[[], None]:
    """One frame's drawing: the optimizer panel in a child window ``width`` pixels wide."""

    def draw() -> None:
        imgui.begin_child("panel", imgui.ImVec2(width, 680))
        gui_optimizer_panel(st)
        imgui.end_child()

    return draw


def _rightmost(
    gui: HeadlessImGui, st: EditorState, monkeypatch: pytest.MonkeyPatch
) -> list[tuple[float, str]]:
    """Each item the panel drew in one frame: its right edge (screen x) and what it was."""
    items: list[tuple[float, str]] = []
    with monkeypatch.context() as m:
        for name in DRAWN:
            real = getattr(imgui, name)

            def record(*args: Any, real: Any = real, name: str = name, **kwargs: Any) -> Any:
                out = real(*args, **kwargs)
                items.append((imgui.get_item_rect_max().x, f"{name}: {args[0] if args else ''}"))
                return out

            m.setattr(optimizer_panel.imgui, name, record)

        draw = _panel_frame(st, PANEL_WIDTH)
        gui.frame(draw)
    return items


def test_the_optimizer_panel_keeps_its_text_inside_the_panel(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    st = EditorState(fox_tail(), worker="thread")
    st.add_kernel(20.0)
    st.set_terms(
        (TermSpec("jerk", 1.0), TermSpec("range", 10.0, channel="tail_01.rot_y", lo=-0.123, hi=0.456))
    )
    st.runs.failure = "InputError: " + "a reason that goes on and on " * 4
    checks = [_rightmost(gui, st, monkeypatch)]  # no run yet, a failure shown
    st.options = SolverOptions(max_evaluations=60)
    st.optimize()
    settle_run(st)  # a run that ended (its note, checked cost, terms)
    for _ in range(2):
        checks.append(_rightmost(gui, st, monkeypatch))
    st.options = SolverOptions(max_evaluations=3)
    st.optimize()
    settle_run(st)  # a run too short to improve: the panel's longest note
    checks.append(_rightmost(gui, st, monkeypatch))
    right = 8.0 + PANEL_WIDTH  # the test window's padding, then the panel
    for items in checks:
        assert items
        over = [(x, what) for x, what in items if x > right + 0.5]
        assert over == [], over
    st.close_run()


@pytest.mark.parametrize(("width", "font_scale"), [(PANEL_WIDTH, 1.0), (PANEL_WIDTH, 1.3), (230.0, 1.0)])
def test_kernel_rows_fit_the_panel_with_their_remove_button_and_whole_values(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch, width: float, font_scale: float
) -> None:
    """Each kernel's row (remove, centre, sigma) inside the docked width, at the default font and at
    hello_imgui's larger one (scale 1.3), and in a panel docked narrower; each field wide enough for
    what it shows."""
    st = EditorState(fox_tail(), worker="thread")
    st.add_kernel(123.5, 12.25)
    st.add_kernel(7.0)
    imgui.get_style().font_scale_main = font_scale
    rows: list[tuple[float, float, str]] = []
    with monkeypatch.context() as m:
        for name in ("drag_float", "small_button"):
            real = getattr(imgui, name)

            def record(*args: Any, real: Any = real, **kwargs: Any) -> Any:
                out = real(*args, **kwargs)
                label = str(args[0])
                if label.startswith("x##k") or "centre" in label or "sigma" in label:
                    lo, hi = imgui.get_item_rect_min().x, imgui.get_item_rect_max().x
                    rows.append((lo, hi, str(args[0])))
                return out

            m.setattr(optimizer_panel.imgui, name, record)

        draw = _panel_frame(st, width)
        gui.frame(draw)
        gui.frame(draw)
        rows.clear()
        gui.frame(draw)
        shown = [t for c in st.weights.kernels for t in (f"centre {c.center:.1f}", f"sigma {c.sigma:.2f}")]
        needed = {label: imgui.calc_text_size(label).x for label in shown}
    imgui.get_style().font_scale_main = 1.0
    assert len(rows) == 6  # per kernel: remove, centre, sigma
    removes = [r for r in rows if r[2].startswith("x##")]
    assert len(removes) == 2
    right = 8.0 + width
    for lo, hi, what in rows:
        assert 8.0 <= lo < hi <= right + 0.5, (what, lo, hi, right)
    fields = [r for r in rows if not r[2].startswith("x##")]
    for (lo, hi, _), label in zip(fields, shown, strict=True):
        assert hi - lo >= needed[label], (label, hi - lo, needed[label])  # the value is not cut
