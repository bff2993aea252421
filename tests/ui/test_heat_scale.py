"""The heat band's colour scale: the original motion's deciles evenly spaced in colour, fixed per
document, so an evenly loaded motion (the Fox) still shows where its cost is high."""

from __future__ import annotations

import numpy as np
import pytest

from optimo_rt.io.scenes import load_scene
from optimo_rt.model.builtin import waving
from optimo_rt.ui.heat_band import HeatBandCache, heat_levels, scale_knots
from tests.conftest import shared_file


def test_the_original_motions_deciles_are_evenly_spaced_colours() -> None:
    original = 10.0 ** np.linspace(1.0, 3.0, 1001)  # 10 .. 1000, log-uniform: deciles 10^(1 + 0.2 k)
    knots = scale_knots(original)
    np.testing.assert_allclose(knots, [1.0, *(10.0 ** (1.0 + 0.2 * np.arange(11)))], rtol=1e-6)
    # the minimum 10 %, the median 55 %, the peak 100 %; a tenth of the minimum black, log in between
    cost = np.array([0.5, 1.0, np.sqrt(10.0), 10.0, 100.0, 1000.0, 5000.0])
    np.testing.assert_allclose(heat_levels(cost, knots), [0.0, 0.0, 0.05, 0.1, 0.55, 1.0, 1.0], atol=1e-6)
    # a motion at rest part of the time (equal deciles) still maps, increasing
    rest = scale_knots(np.array([0.0] * 50 + [1.0, 2.0, 4.0]))
    assert np.all(np.diff(rest) > 0) and rest[-1] == pytest.approx(4.0)


def test_an_evenly_loaded_motion_spans_the_colours() -> None:
    fox = load_scene(shared_file("gltf/Fox/glTF-Binary/Fox.glb"))
    cache = HeatBandCache(fox)
    band = cache.band(fox, fox.settings.weights)
    assert band is not None
    cost = band.cost
    assert np.percentile(cost, 5) > 0.5 * cost.max()  # the walk's torque is spread evenly
    assert band.scale == pytest.approx(cost.max())
    assert band.knots[6] == pytest.approx(np.median(cost))
    levels = band.levels()
    lo, hi = np.percentile(levels, [10, 90])
    assert hi - lo > 0.6  # low and high stretches look different
    old = np.percentile(np.sqrt(cost / cost.max()), [10, 90])  # the square-root map it had
    assert old[1] - old[0] < 0.1
    assert levels[np.argmax(cost)] == pytest.approx(1.0) and levels.min() == pytest.approx(0.1)


def test_the_scale_stays_the_documents_after_an_edit() -> None:
    scene = waving()
    cache = HeatBandCache(scene)
    first = cache.band(scene, scene.settings.weights)
    ref = next(r for r in scene.channel_refs() if len(scene.channel(r).keys) >= 3)
    keys = scene.channel(ref).keys.copy()
    keys[1, 1] += 0.4
    edited = scene.with_channel(ref, scene.channel(ref).with_keys(keys))
    second = cache.band(edited, scene.settings.weights)
    assert first is not None and second is not None
    assert second.scale == first.scale and np.array_equal(second.knots, first.knots)
    assert not np.array_equal(second.levels(), first.levels())


def test_the_heat_legend_names_its_three_numbers_compactly() -> None:
    from optimo_rt.ui.curve_editor import heat_scale_label

    label = heat_scale_label(12_700.0, 12_834.0, 59_123.0)
    assert label == "heat min 1.27e4, median 1.28e4, peak 5.91e4"
    assert float(label.split("peak ")[1]) == pytest.approx(59_100.0)  # still a number a reader parses
