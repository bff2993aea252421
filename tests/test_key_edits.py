"""Edits of a key selection (model/edits.py), against hand computations."""

from __future__ import annotations

import numpy as np
import pytest

from optimo_rt.model.builtin import waving
from optimo_rt.model.curves import T_B, T_F, THETA
from optimo_rt.model.edits import delete_keys, insert_key, move_keys, scale_keys, tangent_preset
from optimo_rt.model.scene import ChannelRef, Scene

ELBOW = ChannelRef("joint", 5, 2)  # left_elbow.rot_z: keys at 1, 12, 18, 24, 30, 36, 48


def _keys(scene: Scene, ref: ChannelRef = ELBOW) -> np.ndarray:
    return scene.channel(ref).keys


def test_a_selection_moves_together_and_stops_before_an_unselected_neighbour() -> None:
    s = waving()
    moved, held = move_keys(s, {ELBOW: [2, 3]}, 3.0, {ELBOW: 0.1}, min_gap=1.0)
    k = _keys(moved)
    assert not held and k[2, 0] == 21.0 and k[3, 0] == 27.0
    assert k[2, 1] == pytest.approx(1.2) and k[3, 1] == pytest.approx(0.5)
    moved, held = move_keys(s, {ELBOW: [2, 3]}, 10.0, {}, min_gap=1.0)
    k = _keys(moved)
    assert held and k[3, 0] == 29.0 and k[2, 0] == 23.0  # the neighbour at 30 holds the pair one frame off
    assert np.all(np.diff(k[:, 0]) > 0)
    assert np.all(k[:-1, T_F] < np.diff(k[:, 0])) and np.all(-k[1:, T_B] < np.diff(k[:, 0]))


def test_scaling_times_about_a_pivot_keeps_the_shape_of_the_selection() -> None:
    s = waving()
    before = _keys(s)
    scaled, held = scale_keys(s, {ELBOW: [2, 3, 4]}, 24.0, 0.5, {ELBOW: 0.4}, 2.0, min_gap=0.05)
    k = _keys(scaled)
    assert not held
    np.testing.assert_allclose(k[2:5, 0], [21.0, 24.0, 27.0])  # 24 + (t - 24) / 2
    np.testing.assert_allclose(k[2:5, 1], 0.4 + (before[2:5, 1] - 0.4) * 2.0)
    np.testing.assert_allclose(k[2:5, T_F], before[2:5, T_F] * 0.5)
    # a slope scales by value factor over time factor: tan(theta') = tan(theta) * 2 / 0.5
    tilted = s.with_channel(ELBOW, s.channel(ELBOW).with_keys(np.where(np.arange(before.shape[1]) == THETA, 0.1, before)))
    k = _keys(scale_keys(tilted, {ELBOW: [3]}, 24.0, 0.5, {ELBOW: 0.4}, 2.0)[0])
    assert np.tan(k[3, THETA]) == pytest.approx(np.tan(0.1) * 4.0)


def test_scaling_that_would_cross_a_neighbour_is_held_back() -> None:
    s = waving()
    scaled, held = scale_keys(s, {ELBOW: [2, 3]}, 18.0, 3.0, {}, 1.0, min_gap=1.0)
    k = _keys(scaled)
    assert held and np.all(np.diff(k[:, 0]) >= 1.0 - 1e-9) and k[3, 0] > 24.0


def test_insert_outside_the_keys_holds_the_end_value() -> None:
    s = waving()
    spine = ChannelRef("joint", 1, 2)
    out, n = insert_key(s, [spine], 55.0)
    k = _keys(out, spine)
    assert n == 1 and k[-1, 0] == 55.0 and k[-1, 1] == _keys(s, spine)[-1, 1] and k[-1, THETA] == 0.0
    again, n = insert_key(out, [spine], 55.0)
    assert n == 0 and again is out


def test_delete_keeps_one_key_per_curve() -> None:
    s = waving()
    out, n = delete_keys(s, {ELBOW: list(range(7))})
    assert n == 6 and len(_keys(out)) == 1 and _keys(out)[0, 0] == 1.0


def test_the_optimizer_preset_copies_only_keys_that_match() -> None:
    s = waving()
    source_keys = _keys(s).copy()
    source_keys[:, THETA] = 0.2
    source_keys[4, 1] += 0.1  # a key the animator has moved since: its tangent is not taken
    source = s.with_channel(ELBOW, s.channel(ELBOW).with_keys(source_keys))
    out = _keys(tangent_preset(s, {ELBOW: [3, 4, 5]}, "optimizer", source))
    assert out[3, THETA] == 0.2 and out[5, THETA] == 0.2
    assert out[4, THETA] == 0.0 and out[2, THETA] == 0.0
