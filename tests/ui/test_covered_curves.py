"""Curves drawn under a later curve that covers them exactly are not drawn: the same pixels on screen,
less for llvmpipe to rasterize (the Fox: 45 curves, 15 distinct lines)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from optimo_rt.ui import curve_editor, curve_lod
from optimo_rt.ui.curve_editor import CurveEditorView, gui_curve_editor
from optimo_rt.ui.curve_lod import covered_lines, covered_markers
from optimo_rt.ui.state import EditorState
from tests.conftest import shared_file
from tests.ui.headless import HeadlessImGui


def test_a_line_is_skipped_only_under_an_as_wide_later_line_on_the_same_pixels() -> None:
    base = np.linspace(10.0, 50.0, 20)
    paths = [base, base + 0.1, base + 3.0, base, base + 0.1]  # the last two cover the first two
    assert covered_lines(paths, [2.0, 2.0, 2.0, 2.0, 2.0]) == [True, True, False, False, False]
    # a narrower line drawn later leaves the wider one's edges visible: both drawn
    assert covered_lines([base, base], [3.0, 2.0]) == [False, False]
    assert covered_lines([base, base + 0.6], [2.0, 2.0]) == [False, False]  # over half a pixel apart


def test_a_marker_is_skipped_only_under_a_later_curves_marker_on_its_pixel() -> None:
    a = (np.array([10.0, 20.0, 30.0]), np.array([5.0, 5.0, 5.0]))
    b = (np.array([10.2, 40.0]), np.array([4.9, 5.0]))
    hidden = covered_markers([a, b])
    assert hidden[0].tolist() == [True, False, False] and hidden[1].tolist() == [False, False]


def test_the_fox_draws_each_visible_line_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every curve the editor skips lies under a later one it draws, pixel for pixel."""
    fox_path = shared_file("gltf/Fox/glTF-Binary/Fox.glb")
    from optimo_rt.io.scenes import load_scene

    fox = load_scene(fox_path)
    st = EditorState(fox, worker="thread")
    st.view.selected = set(st._animated_owners(fox))
    st.heat_band = lambda: None  # type: ignore[method-assign]
    drawn: list[str] = []
    real = curve_editor.implot.plot_line

    def record(label: str, *args: Any) -> None:
        drawn.append(label)
        real(label, *args)

    monkeypatch.setattr(curve_editor.implot, "plot_line", record)
    gui = HeadlessImGui()
    view = CurveEditorView()
    try:
        for _ in range(3):
            drawn.clear()
            gui.frame(lambda: gui_curve_editor(st, view))
        with_skipping = list(drawn)
        monkeypatch.setattr(curve_lod, "SKIP_COVERED", False)
        drawn.clear()
        gui.frame(lambda: gui_curve_editor(st, view))
        every = list(drawn)
    finally:
        gui.close()
    assert len(every) == len(st.shown_channels()) == 45
    assert len(with_skipping) < 0.7 * len(every)  # many of the Fox's lines lie under others
    rect = view.rect
    assert rect is not None
    # an independent check: each skipped curve's samples, on screen, within half a pixel of a drawn
    # curve that comes after it
    refs = st.shown_channels()
    rig = fox.rig
    times = np.linspace(
        max(rect.t0, fox.min_frame - 1), min(rect.t1, fox.max_frame + 1), max(int(rect.w / 3), 32)
    )
    screen = {f"##{r.label(rig)}": rect.to_px(times, fox.channel(r).evaluate(times)[0])[1] for r in refs}
    order = [f"##{r.label(rig)}" for r in refs]
    for k, label in enumerate(order):
        if label in with_skipping:
            continue
        later = [m for m in order[k + 1 :] if m in with_skipping]
        assert any(np.abs(screen[m] - screen[label]).max() <= 0.5 for m in later), label
