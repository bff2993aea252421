"""The heat band's colour scale: the original motion's deciles evenly spaced in colour, fixed per
document, the ramp never steeper than a limit per doubling of the cost: a motion whose load varies
shows where it is high, a near-uniform one reads near-uniform (no stripes from tiny changes)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from optimo_rt.io.scenes import load_scene
from optimo_rt.model.builtin import waving
from optimo_rt.ui.heat_band import (
    KNOT_LEVELS,
    MAX_LEVEL_PER_DOUBLING,
    HeatBandCache,
    heat_levels,
    scale_knots,
)
from optimo_rt.ui.state import EditorState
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


def test_the_fox_reads_near_uniform_and_reduce_keys_makes_no_stripes() -> None:
    """The Fox's walk loads its joints evenly (every display sample within about 1.5 % of the others):
    its band reads near-uniform (it spread those 1.5 % over colours 0.1 to 1.0), and Edit > Reduce keys,
    which changes the torque by a fraction of a per cent, changes no sample's colour by more than the
    ramp's limit for that sample's own change (it turned the band stripy)."""
    fox = load_scene(shared_file("gltf/Fox/glTF-Binary/Fox.glb"))
    # hanging from its hips (a fixed root): a free one without contacts carries no weight in its legs
    fox = replace(fox, settings=replace(fox.settings, root="fixed"))
    st = EditorState(fox, worker="thread")
    band = st.heat_band()
    assert band is not None and band.scale == pytest.approx(band.cost.max())
    cost, levels = band.cost, band.levels()
    assert cost.max() < 1.02 * cost.min()  # the walk's torque is near-uniform
    # the colour spread, bounded by hand from the two extreme costs
    assert levels.max() - levels.min() <= MAX_LEVEL_PER_DOUBLING * np.log2(cost.max() / cost.min()) + 1e-9
    assert abs(float(np.median(levels)) - 0.55) < 0.01  # around the median's colour
    # the legend names the motion's own minimum, median and peak (not the spread scale's knots)
    np.testing.assert_allclose(band.original, [cost.min(), np.median(cost), cost.max()], rtol=1e-12)
    assert band.knots[1] < 0.9 * cost.min()  # the scale's 10 % knot lies below the minimum
    report = st.reduce_keys(0.5)
    assert report.keys_after < report.keys_before
    reduced = st.heat_band()
    assert reduced is not None and np.array_equal(reduced.knots, band.knots)  # the document's own scale
    ratio = np.abs(np.log2(reduced.cost / cost))
    step = np.abs(reduced.levels() - levels)
    assert np.all(step <= MAX_LEVEL_PER_DOUBLING * ratio + 1e-9)
    # the pure-decile scale (computed here) flipped colours over the same change: the stripes
    old = _deciles_only(cost)
    old_step = np.abs(heat_levels(reduced.cost, old) - heat_levels(cost, old))
    assert np.median(old_step) > 5 * np.median(step) and old_step.max() > 0.3


def _lipschitz_pairs(knots: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random pairs of costs inside the scale's range (where the ramp is not clipped)."""
    a = np.exp(rng.uniform(np.log(knots[0]), np.log(knots[-1]), 2000))
    b = a * np.exp(rng.normal(0.0, 0.3, 2000))
    b = np.clip(b, knots[0], knots[-1])
    return a, b


@pytest.mark.parametrize("spread", [0.001, 0.01, 0.1, 0.5, 1.0])
def test_no_colour_step_is_steeper_than_the_ramps_limit(spread: float) -> None:
    """Whatever the original's spread (log-normal, sigma from 0.1 % to a factor e; within the scale's
    four decades below the peak, where nothing is clipped): two costs a ratio
    r apart are at most MAX_LEVEL_PER_DOUBLING * log2(r) apart in colour."""
    rng = np.random.default_rng(7)
    original = 1e4 * np.exp(rng.normal(0.0, spread, 3000))
    knots = scale_knots(original)
    a, b = _lipschitz_pairs(knots, rng)
    gap = np.abs(heat_levels(a, knots) - heat_levels(b, knots))
    assert np.all(gap <= MAX_LEVEL_PER_DOUBLING * np.abs(np.log2(a / b)) + 1e-9)
    assert heat_levels(np.array([np.median(original)]), knots)[0] == pytest.approx(0.55)


def test_a_near_uniform_load_reads_near_uniform_and_small_changes_stay_small() -> None:
    """A synthetic Fox: 90 % of the samples within +-0.5 % of 1e4, a tenth at a peak of 4.6e4."""
    t = np.linspace(0.0, 1.0, 1000)
    bulk = 1e4 * (1.0 + 0.005 * np.sin(40.0 * t))
    original = np.where(t > 0.9, 4.6e4, bulk)
    knots = scale_knots(original)
    levels = heat_levels(original, knots)
    flat = levels[t <= 0.9]
    bound = MAX_LEVEL_PER_DOUBLING * np.log2(1.005 / 0.995)  # by hand: the bulk's extreme ratio
    assert flat.max() - flat.min() <= bound + 1e-9 and bound < 0.01
    assert levels.max() == pytest.approx(1.0)  # the peak is white
    old = np.interp(np.log(original), np.log(_deciles_only(original)), KNOT_LEVELS)
    assert old[t <= 0.9].max() - old[t <= 0.9].min() > 0.4  # the pure-decile map: stripes
    # a 0.3 % change everywhere (what Reduce keys does to the torque): at most this much colour
    changed = original * (1.0 + 0.003 * np.cos(97.0 * t))
    step = np.abs(heat_levels(changed, knots) - levels)
    assert np.all(step <= MAX_LEVEL_PER_DOUBLING * np.abs(np.log2(changed / original)) + 1e-9)
    assert step.max() < 0.002


def _deciles_only(original: np.ndarray) -> np.ndarray:
    """The scale before the ramp's limit, computed here: a tenth of the minimum, then the deciles."""
    deciles = np.percentile(original, np.linspace(0.0, 100.0, 11))
    knots = np.concatenate([[deciles[0] / 10.0], deciles])
    return np.maximum.accumulate(knots) * (1.0 + 1e-9 * np.arange(len(knots)))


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
