from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pytest

from optimo_rt.io.scenes import load_scene
from optimo_rt.model.builtin import BUILTIN
from optimo_rt.model.scene import Kernel, Weights
from optimo_rt.model.terms import TermSpec
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.mujoco_warnings import MujocoWarning
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, optimize_scene
from tests.conftest import paper_world


def _full_differences(ev: Evaluator, x: np.ndarray, indices: np.ndarray) -> np.ndarray:
    p = ev.problem
    out = np.zeros(len(indices))
    for k, i in enumerate(indices):
        h = 1e-5 * p.scale[i]
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        out[k] = (ev.total(xp)[0] - ev.total(xm)[0]) / (2.0 * h)
    return out


@pytest.mark.parametrize("name", sorted(BUILTIN))
def test_gradient_matches_full_finite_differences(name: str) -> None:
    scene = load_scene(f"builtin:{name}")
    terms = [TermSpec("jerk", 0.2), TermSpec("pose", 0.3, frame=scene.min_frame + 5)]
    fk = next((r for r in scene.channel_refs() if scene.channel(r).animated and r.kind == "joint"), None)
    if fk is not None:  # the conductor animates its IK target only
        channel = f"{scene.rig.joints[fk.owner].name}.rot_{'xyz'[fk.axis]}"
        terms.append(TermSpec("range", 2.0, channel=channel, lo=-0.2, hi=0.2))
    scene = replace(scene, settings=replace(scene.settings, terms=tuple(terms)))
    owner = build_problem(scene).owner[0]
    weights = Weights(0.7, {owner: 3.0}, (Kernel(scene.min_frame + 10, 3.0),))
    p = build_problem(scene)
    ev = Evaluator(p, weights)
    rng = np.random.default_rng(7)
    x = p.from_unit(np.clip(rng.normal(size=p.n) * 0.15, p.to_unit(p.lower), p.to_unit(p.upper)))
    total, terms_at_x, grad = ev.gradient(x)
    assert total == pytest.approx(ev.total(x)[0], rel=1e-12)
    free = 3 if scene.settings.root == "free" else 0  # a free root's residual, sliding, ground
    assert len(terms_at_x) == 3 + free + len(terms) + 1  # torque, param, traj, the extra terms, the limits
    indices = rng.choice(p.n, size=min(p.n, 60), replace=False)
    fd = _full_differences(ev, x, indices)
    scale = np.abs(fd).max()
    assert scale > 0
    # with IK the gradient is itself by central differences (of another step): they agree to 1e-3
    rtol = 1e-3 if scene.rig.ik_handles else 1e-4
    np.testing.assert_allclose(grad[indices], fd, atol=2e-6 * scale, rtol=rtol)


def test_the_skirt_has_many_bones_to_tweak() -> None:
    scene = load_scene("builtin:skirt")
    assert build_problem(scene).n >= 300 and len(scene.rig.joints) > 30


@pytest.mark.parametrize("algorithm", ["lbfgs", "slsqp", "mma"])
def test_gradient_algorithms_optimize_within_bounds(algorithm: str) -> None:
    scene = paper_world(load_scene("builtin:fox-tail"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MujocoWarning)
        out, result, session = optimize_scene(
            scene, options=SolverOptions(algorithm=algorithm, max_evaluations=400)
        )
    assert result.terms[0] < 0.8  # torque down from 1
    # MMA's far probes reach gimbal-locked poses (a middle hinge at 90 deg: the mass matrix is singular,
    # its factorization warned): the evaluations factor it no more, and no MuJoCo warning is raised
    assert not [str(w.message) for w in caught if issubclass(w.category, MujocoWarning)]
    total = Evaluator(session.problem, scene.settings.weights).evaluate(result.x).total
    assert total == pytest.approx(result.total, rel=1e-9)
    p = session.problem
    assert np.all(result.x >= p.lower - 1e-12) and np.all(result.x <= p.upper + 1e-12)
    for ref in p.refs:
        np.testing.assert_array_equal(out.channel(ref).keys[:, :2], scene.channel(ref).keys[:, :2])


@pytest.mark.parametrize("name", ["builtin:waving", "builtin:skirt"])
def test_closed_form_curve_sensitivities_match_central_differences(name: str) -> None:
    """The gradient's closed-form d(value, slope, curvature)/d(parameter) against central differences
    of re-evaluated segments, at a motion away from the original."""
    from optimo_rt.solver.cost import Evaluator

    p = build_problem(load_scene(name))
    batch = Evaluator(p)._batch
    rng = np.random.default_rng(2)
    x = p.from_unit(np.clip(rng.normal(size=p.n) * 0.3, p.to_unit(p.lower), p.to_unit(p.upper)))
    table = p.tangent_table(x)
    pairs, param = batch._reach(p.rows)
    exact = batch._sensitivity(table, p.rows, p.cols, pairs, param, jerk=False)
    differences = batch._sensitivity(table, p.rows, p.cols, pairs, param, jerk=False, exact=False)
    for field in ("value", "d1", "d2"):
        a, b = getattr(exact, field), getattr(differences, field)
        np.testing.assert_allclose(a, b, atol=1e-6 * np.abs(b).max())


@pytest.mark.parametrize("jerk", [False, True])
def test_sensitivity_in_chunks_joins_to_the_whole_bit_for_bit(jerk: bool) -> None:
    """The Gauss-Newton model reads the curves' sensitivities chunk by chunk (a Stop is heard between
    chunks); joined, they are the unchunked ones exactly, pair for pair."""
    from optimo_rt.model.sampling import CurveBatch, Sensitivity

    problem = build_problem(BUILTIN["skirt"]())
    batch = CurveBatch(problem.keys, problem.key_offset, np.linspace(1.0, 40.0, 333))
    table = problem.tangent_table(problem.x0 * 1.01)
    whole = batch.sensitivity(table, problem.rows, problem.cols, jerk=jerk)
    parts = list(batch.sensitivity_chunks(table, problem.rows, problem.cols, jerk=jerk, chunk=97))
    assert len(parts) > 3
    joined = Sensitivity.joined(parts)
    for name in ("param", "channel", "sample", "value", "d1", "d2", "jerk"):
        a, b = getattr(whole, name), getattr(joined, name)
        assert (a is None) == (b is None) and (a is None or np.array_equal(a, b)), name
