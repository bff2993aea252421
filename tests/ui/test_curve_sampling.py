"""The curve editor's lines: the drawn polyline lies within a pixel of the curve at the plot's scale
(checked against the channel's own evaluation, 20 times denser), its samples are anchored to frame 0
(a pan moves them with the curve) and a pan keeps the keys the level of detail draws."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from optimo_rt.model.builtin import waving
from optimo_rt.ui import curve_editor
from optimo_rt.ui.curve_editor import CurveEditorView, gui_curve_editor
from optimo_rt.ui.curve_lod import line_samples
from optimo_rt.ui.curve_view import SAMPLE_PX, unit_scale
from optimo_rt.ui.state import EditorState
from tests.ui.headless import HeadlessImGui

Lines = dict[str, tuple[np.ndarray, np.ndarray]]  # type: ignore[type-arg]


def _draw(
    gui: HeadlessImGui, st: EditorState, view: CurveEditorView, monkeypatch: pytest.MonkeyPatch
) -> Lines:
    """One frame of the editor; the lines it handed ImPlot, by label."""
    lines: Lines = {}
    real = curve_editor.implot.plot_line

    def record(label: str, xs: Any, ys: Any, *rest: Any) -> None:
        lines[label] = (np.array(xs, dtype=float), np.array(ys, dtype=float))
        real(label, xs, ys, *rest)

    monkeypatch.setattr(curve_editor.implot, "plot_line", record)
    gui.frame(lambda: gui_curve_editor(st, view))
    monkeypatch.setattr(curve_editor.implot, "plot_line", real)
    return lines


def _editor(gui: HeadlessImGui) -> tuple[EditorState, CurveEditorView]:
    st = EditorState(waving(), worker="thread")
    st.view.selected = set(st._animated_owners(st.document.scene))
    st.heat_band = lambda: None  # type: ignore[method-assign]
    view = CurveEditorView()
    for _ in range(3):
        gui.frame(lambda: gui_curve_editor(st, view))
    return st, view


def test_a_straight_stretch_draws_every_other_sample_and_no_two_in_a_row_are_left_out() -> None:
    # by hand: at grid index 1 the neighbours' chord (0, 2) passes through 1: left out; at 3 the chord
    # (2, 10) passes at 6, 3 px off: kept. Starting at grid index 1, the odd index is the third sample.
    py = np.array([0.0, 1.0, 2.0, 3.0, 10.0])
    assert line_samples(py, 0).tolist() == [0, 2, 3, 4]
    assert line_samples(py, 1).tolist() == [0, 1, 3, 4]
    flat = np.full(9, 5.0)
    assert line_samples(flat, 0).tolist() == [0, 2, 4, 6, 8]  # half, never two neighbours
    bent = np.array([0.0, 0.6, 0.0])  # 0.6 px off its chord: more than STRAIGHT_PX
    assert line_samples(bent, 0).tolist() == [0, 1, 2]


@pytest.mark.parametrize("window", [None, (20.0, 26.0)])
def test_each_drawn_line_is_within_a_pixel_of_its_curve(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch, window: tuple[float, float] | None
) -> None:
    st, view = _editor(gui)
    if window is not None:  # zoomed in on a few frames: the curvature between keys shows
        st.view.curves.frame(window, None)
        gui.frame(lambda: gui_curve_editor(st, view))
    lines = _draw(gui, st, view, monkeypatch)
    rect = view.rect
    assert rect is not None
    scene = st.document.scene
    ppf, ppv = rect.w / (rect.t1 - rect.t0), rect.h / (rect.v1 - rect.v0)
    refs = st.shown_channels()
    checked = 0
    for ref in refs:
        label = f"##{ref.label(scene.rig)}"
        if label not in lines:
            continue  # under a later line that covers it (tests/ui/test_covered_curves.py)
        xs, ys = lines[label]
        # the line spans the plot (to a frame past the scene's ends); its samples at most SAMPLE_PX
        # apart, twice that where one was left out on a straight stretch
        assert xs[0] <= max(rect.t0, scene.min_frame - 1) and xs[-1] >= min(rect.t1, scene.max_frame + 1)
        assert np.diff(xs).max() * ppf <= 2 * SAMPLE_PX + 1e-9
        dense = np.linspace(xs[0], xs[-1], 20 * len(xs))
        truth = scene.channel(ref).evaluate(dense)[0] * unit_scale(ref, st.view.curves.degrees)
        # vertical distance on screen: at least the distance from the curve to the polyline
        error = np.abs(np.interp(dense, xs, ys) - truth) * ppv
        inside = (dense >= rect.t0) & (dense <= rect.t1)
        assert error[inside].max() <= 1.0, label
        checked += 1
    assert checked >= 3


def test_a_pan_moves_the_samples_and_the_drawn_keys_with_the_curve(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    st, view = _editor(gui)
    cv = st.view.curves
    before = _draw(gui, st, view, monkeypatch)
    rect = view.rect
    assert rect is not None and cv.t_range is not None
    keys_before = {c.label: (c.drawn.copy(), c.kx.copy()) for c in view.curves}
    shift = 3.3 * (rect.t1 - rect.t0) / rect.w  # 3.3 pixels of frames, not a whole sample step
    cv.t_range = (cv.t_range[0] + shift, cv.t_range[1] + shift)
    after = _draw(gui, st, view, monkeypatch)
    ppf = rect.w / (rect.t1 - rect.t0)
    for label, (xs, ys) in after.items():
        x0, y0 = before[label]
        step = float(np.diff(xs).min())
        assert np.allclose(xs / step, np.round(xs / step))  # on the grid anchored to frame 0
        common, a, b = np.intersect1d(x0, xs, return_indices=True)
        assert len(common) >= len(xs) - 3  # the same samples, bar those at the edges
        assert np.array_equal(y0[a], ys[b])
    for c in view.curves:
        drawn, kx = keys_before[c.label]
        assert np.allclose(c.kx, kx - shift * ppf)  # every key moved by the pan's pixels
        kept = np.intersect1d(drawn, c.drawn)
        assert len(kept) >= len(drawn) - 2  # the same keys drawn, bar one at each edge


def test_what_covers_what_is_found_again_only_when_the_view_or_a_curve_changes(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    st, view = _editor(gui)
    calls: list[int] = []
    real = curve_editor.covered_lines

    def counted(paths: Any, weights: Any) -> Any:
        calls.append(len(paths))
        return real(paths, weights)

    monkeypatch.setattr(curve_editor, "covered_lines", counted)

    def frame() -> None:
        gui.frame(lambda: gui_curve_editor(st, view))

    for _ in range(3):
        frame()
    assert calls == []  # nothing changed since the editor's first frames
    st.view.time += 5.0  # playing: the cursor moves, the curves stay
    frame()
    assert calls == []
    cv = st.view.curves
    assert cv.t_range is not None
    cv.t_range = (cv.t_range[0] + 0.7, cv.t_range[1] + 0.7)  # a pan
    frame()
    frame()
    assert len(calls) == 1
    cv.degrees = not cv.degrees  # the display unit: every value scaled
    frame()
    assert len(calls) == 2
    scene = st.document.scene
    ref = st.shown_channels()[0]
    keys = scene.channel(ref).keys.copy()
    keys[1, 1] += 0.3  # an edit of one curve: new keys, new samples
    st.document.push(scene.with_channel(ref, scene.channel(ref).with_keys(keys)), "edit")
    frame()
    assert len(calls) == 3
    frame()
    assert len(calls) == 3
