"""Re-optimizing the tangents near moved keys (solver/local_edit.py): which parameters, that the rest
of the motion is held bit for bit, that keys never move, and that the torque truly falls (Pinocchio's
reference integral, tests/reference.py, where installed)."""

from __future__ import annotations

import numpy as np
import pytest

from optimo_rt.model.builtin import waving
from optimo_rt.model.curves import THETA, T, V
from optimo_rt.model.scene import ChannelRef, Scene
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.local_edit import local_problem, moved_keys, reoptimize, restrict
from optimo_rt.solver.problem import build_problem


def _moved(scene: Scene, key: int = 3, by: float = 0.2) -> tuple[Scene, ChannelRef]:
    """``scene`` with key ``key`` of its first channel with 7 keys or more raised by ``by`` radians."""
    ref = next(r for r in scene.channel_refs() if len(scene.channel(r).keys) >= 7)
    keys = scene.channel(ref).keys.copy()
    keys[key, V] += by
    return scene.with_channel(ref, scene.channel(ref).with_keys(keys)), ref


def test_the_moved_keys_are_found_by_their_times_and_values() -> None:
    before = waving()
    after, ref = _moved(before)
    moved = moved_keys(before, after)
    assert list(moved) == [ref] and moved[ref].tolist() == [3]
    tangents_only = before.with_channel(ref, before.channel(ref).with_tangents(
        before.channel(ref).keys[:, THETA : THETA + 3] * 0.5))  # fmt: skip
    assert moved_keys(before, tangents_only) == {}


def test_its_parameters_are_the_tangents_of_the_moved_key_and_two_keys_each_side() -> None:
    after, ref = _moved(waving())
    problem = local_problem(after, {ref: np.array([3])})
    assert problem.refs == (ref,)
    keys = problem.rows - problem.key_offset[0]
    assert sorted(set(keys.tolist())) == [1, 2, 3, 4, 5]
    # the same parameters as the whole scene's problem has for those keys (bounds, scales included)
    whole = build_problem(after)
    c = whole.refs.index(ref)
    on = (whole.rows >= whole.key_offset[c] + 1) & (whole.rows <= whole.key_offset[c] + 5)
    np.testing.assert_array_equal(problem.cols, whole.cols[on])
    for name in ("x0", "lower", "upper", "scale"):
        np.testing.assert_array_equal(getattr(problem, name), getattr(whole, name)[on])


def test_restricting_a_problem_holds_every_other_tangent_bit_for_bit() -> None:
    scene = waving()
    whole = build_problem(scene)
    rng = np.random.default_rng(1)
    keep = rng.random(whole.n) < 0.3
    part = restrict(whole, keep)
    delta = 0.01 * whole.scale[keep]
    x = whole.x0.copy()
    x[keep] += delta
    expected = whole.apply(x)
    got = part.apply(part.x0 + delta)
    for ref in scene.channel_refs():
        np.testing.assert_array_equal(got.channel(ref).keys, expected.channel(ref).keys)


def test_it_lowers_the_cost_and_never_moves_a_key() -> None:
    before = waving()
    after, ref = _moved(before)
    problem = local_problem(after, moved_keys(before, after))
    x, _ = reoptimize(problem, after.settings.weights)
    result = problem.apply(x, after)
    whole = Evaluator(build_problem(after), after.settings.weights)  # the whole scene's cost
    start, end = build_problem(after), build_problem(result)
    assert whole.total(end.x0)[0] < whole.total(start.x0)[0]
    for r in after.channel_refs():
        k_after, k_result = after.channel(r).keys, result.channel(r).keys
        np.testing.assert_array_equal(k_result[:, [T, V]], k_after[:, [T, V]])
        if r != ref:
            np.testing.assert_array_equal(k_result, k_after)  # other channels: held
    far = [0, *range(6, len(after.channel(ref).keys))]
    np.testing.assert_array_equal(result.channel(ref).keys[far], after.channel(ref).keys[far])
    assert np.any(result.channel(ref).keys[1:6] != after.channel(ref).keys[1:6])


def test_the_torque_truly_falls() -> None:
    pytest.importorskip("pinocchio", reason="the reference needs Pinocchio (pin, in the test extra)")
    from tests.reference import torque_integral

    before = waving()
    after, _ = _moved(before)
    problem = local_problem(after, moved_keys(before, after))
    x, _ = reoptimize(problem, after.settings.weights)
    assert torque_integral(problem.apply(x, after)) < torque_integral(after)
