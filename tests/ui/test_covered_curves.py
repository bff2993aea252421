"""Curves drawn under a later curve that covers them exactly are not drawn: the same pixels on screen,
less for llvmpipe to rasterize (the Fox: 45 curves, 15 distinct lines)."""

from __future__ import annotations

import itertools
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
    hidden = covered_markers([a, b], apart_px=0.0)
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


def test_markers_too_near_a_shown_marker_of_a_later_curve_are_not_drawn() -> None:
    a = (np.array([10.0, 20.0, 30.0]), np.array([5.0, 5.0, 5.0]))
    b = (np.array([11.5, 20.0, 52.0]), np.array([6.0, 8.0, 5.0]))  # 1.8 px, 3 px and far from a's
    c = (np.array([53.0]), np.array([5.0]))  # 1 px from b's third
    hidden = covered_markers([a, b, c], apart_px=2.5)
    assert [h.tolist() for h in hidden] == [[True, False, False], [False, False, True], [False]]
    # one curve's own markers never hide each other, however near
    assert covered_markers([(np.array([0.0, 1.0]), np.array([0.0, 0.0]))], apart_px=2.5)[0].tolist() == [False, False]


def test_crowded_markers_against_a_brute_force_reading() -> None:
    """Every marker not drawn lies within the distance of a drawn marker of a later curve, and no drawn
    one does (pairwise distances, curve by curve from the last)."""
    rng = np.random.default_rng(5)
    points = [(rng.uniform(0, 300, 40), rng.uniform(0, 100, 40)) for _ in range(12)]
    hidden = covered_markers(points, apart_px=2.5)
    shown: list[np.ndarray] = []  # the drawn markers of the curves after this one, as (x, y) rows
    for (px, py), h in reversed(list(zip(points, hidden, strict=True))):
        later = np.concatenate(shown) if shown else np.zeros((0, 2))
        for x, y, is_hidden in zip(px, py, h, strict=True):
            near = bool(len(later)) and bool(np.any(np.hypot(later[:, 0] - x, later[:, 1] - y) <= 2.5))
            assert near == is_hidden
        shown.append(np.column_stack([px[~h], py[~h]]))


def test_limit_bands_filled_as_one_composite_give_the_pixels_of_their_layers() -> None:
    """The spans drawn once over a background equal the bands blended one after the other over it
    (each pixel row: "over" by hand), whatever the background."""
    from optimo_rt.ui.curve_lod import composite_bands

    rng = np.random.default_rng(3)
    bands = []
    for _ in range(20):
        y0 = float(rng.uniform(0, 90))
        bands.append((y0, y0 + float(rng.uniform(1, 60)), (*rng.uniform(0, 1, 3), float(rng.uniform(0.02, 0.5)))))
    spans = composite_bands(bands)
    assert len(spans) <= 2 * len(bands) - 1 and all(a[1] <= b[0] for a, b in itertools.pairwise(spans))
    rows = np.arange(0.5, 160.0, 1.0)  # pixel centres
    for background in (np.array([0.2, 0.21, 0.24]), np.array([1.0, 0.0, 0.5])):
        layered = np.tile(background, (len(rows), 1))
        for y0, y1, (r, g, b, a) in bands:
            inside = (rows >= y0) & (rows < y1)
            layered[inside] = a * np.array([r, g, b]) + (1 - a) * layered[inside]
        once = np.tile(background, (len(rows), 1))
        for y0, y1, (r, g, b, a) in spans:
            inside = (rows >= y0) & (rows < y1)
            once[inside] = a * np.array([r, g, b]) + (1 - a) * once[inside]
        np.testing.assert_allclose(once, layered, atol=1e-12)
