"""Levenberg-Marquardt on the Gauss-Newton model: the model against differences of the torques and
positions, the run against Pinocchio's independent torque integral, and its refusals."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp

from optimo_rt.cli import main
from optimo_rt.errors import InputError
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.scene import Scene, Weights
from optimo_rt.model.terms import TermSpec
from optimo_rt.solver import cost, gauss_newton
from optimo_rt.solver.cost import TRAJ_UNIT, Evaluator
from optimo_rt.solver.gauss_newton import Hessian
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, ThreadSession, check_problem_size


def _curvature(v: np.ndarray, hess: Hessian) -> float:
    """v . H v of a dense or a sparse H."""
    return float(v @ (hess @ v))


@pytest.mark.parametrize(
    ("block_bytes", "sparse"),
    [(None, False), (1, False), (None, True), (1, True)],
    ids=["one block", "a node a block", "sparse", "sparse, a node a block"],
)
def test_the_gauss_newton_matrix_is_the_squared_differences_of_the_residuals(
    block_bytes: int | None, sparse: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """v . H v = 2 sum_s w_s |d tau_s(v)|^2 + the trajectory's and the regularization's share, with the
    changes of the torques and positions along v taken by central differences of full evaluations.
    Also with the nodes taken one at a time (the nodes of one piece then fall into different blocks),
    and assembled into a sparse matrix (a few runs a window: the windows' seams are crossed)."""
    if block_bytes is not None:
        monkeypatch.setattr(cost, "GAUSS_NEWTON_BLOCK_BYTES", block_bytes)
    if sparse:
        monkeypatch.setattr(gauss_newton, "WINDOW_GROWTH", 1.5)
    scene = load_scene("builtin:waving")
    problem = build_problem(scene)
    ev = Evaluator(problem, Weights(regularization=0.5))
    rng = np.random.default_rng(3)
    x = np.clip(problem.x0 + 0.05 * problem.scale * rng.normal(size=problem.n), problem.lower, problem.upper)
    total, _, grad, hess = ev.gauss_newton(x, sparse=sparse)
    assert sp.issparse(hess) == sparse
    assert total == pytest.approx(ev.total(x)[0], rel=1e-12)
    np.testing.assert_allclose(grad, ev.gradient(x)[2], rtol=1e-9, atol=1e-12 * np.abs(grad).max())
    for _ in range(3):
        v = 1e-4 * problem.scale * rng.normal(size=problem.n)
        up, down = ev.evaluate(x + v), ev.evaluate(x - v)
        d_tau = (up.joint_torque - down.joint_torque) / 2.0
        d_pos = (up.positions - down.positions) / 2.0
        w = ev.torque_weight * ev.dt * ev.time_weight / ev._c0_norm
        size = scene.rig.size() * scene.settings.meters_per_unit
        w_traj = 0.5 * ev.dt / (ev.duration * len(scene.rig.joints) * (TRAJ_UNIT * size) ** 2)
        expected = (
            2.0 * np.einsum("s,sjk->", w, d_tau * d_tau)
            + 2.0 * np.einsum("s,sjk->", w_traj, d_pos * d_pos)
            + 2.0 * np.sum(ev.param_weight * (v / problem.scale) ** 2) / problem.n
        )
        assert _curvature(v, hess) == pytest.approx(expected, rel=1e-4)


def test_levenberg_marquardt_truly_lowers_the_waving_torque() -> None:
    """Checked against Pinocchio's torque integral (tests/reference.py), not the tool's own cost."""
    pytest.importorskip("pinocchio", reason="the reference needs Pinocchio (pin, in the test extra)")
    from tests.reference import torque_integral

    scene = load_scene("builtin:waving")
    problem = build_problem(scene)
    session = ThreadSession(problem, options=SolverOptions(algorithm="lm"))
    session.start()
    result = session.wait()
    assert result.stopped_reason == "converged" and result.improved
    assert result.check_relative_error is not None and result.check_relative_error < 0.02
    after = problem.apply(result.x)
    assert 1.0 - torque_integral(after) / torque_integral(scene) > 0.6
    for ref in problem.refs:  # keys never move
        np.testing.assert_array_equal(after.channel(ref).keys[:, :2], scene.channel(ref).keys[:, :2])
    assert np.all(result.x >= problem.lower) and np.all(result.x <= problem.upper)


def test_ik_scenes_are_refused_with_the_remedy() -> None:
    problem = build_problem(load_scene("builtin:conductor"))
    with pytest.raises(InputError) as err:
        check_problem_size(problem, SolverOptions(algorithm="lm"))
    assert "IK handles" in str(err.value) and "--algorithm lbfgs" in str(err.value)


def _with_terms(scene: Scene) -> Scene:
    """A jerk term, a pose held at frame 5 and a range the motion leaves, on its first animated joint."""
    ref = next(r for r in scene.channel_refs() if scene.channel(r).animated and r.kind == "joint")
    channel = f"{scene.rig.joints[ref.owner].name}.rot_{'xyz'[ref.axis]}"
    q = scene.channel(ref).keys[:, 1]
    middle, half = float(q.mean()), 0.25 * float(np.ptp(q))
    terms = (
        TermSpec("jerk", 0.5),
        TermSpec("range", 2.0, channel=channel, lo=middle - half, hi=middle + half),
        TermSpec("pose", 0.3, frame=scene.min_frame + 5),
    )
    return replace(scene, settings=replace(scene.settings, terms=terms))


@pytest.mark.parametrize("sparse", [False, True], ids=["dense", "sparse"])
def test_the_extra_terms_curvature_is_the_squared_differences_of_their_deviations(sparse: bool) -> None:
    """Range, pose and jerk terms are weighted squares of deviations (the terms' definitions:
    ``optimo_rt.model.terms``): v . H v gains 2 sum w (d e(v))^2 for each, d e by central differences
    of the sampled angles and jerks; the range counts only at nodes outside it."""
    scene = _with_terms(load_scene("builtin:waving"))
    problem = build_problem(scene)
    with_terms = Evaluator(problem, Weights(regularization=0.5))
    plain = Evaluator(build_problem(replace(scene, settings=replace(scene.settings, terms=()))), Weights(0.5))
    rng = np.random.default_rng(5)
    x = np.clip(problem.x0 + 0.05 * problem.scale * rng.normal(size=problem.n), problem.lower, problem.upper)
    total, _, grad, hess = with_terms.gauss_newton(x, sparse=sparse)
    assert total == pytest.approx(with_terms.total(x)[0], rel=1e-12)
    np.testing.assert_allclose(grad, with_terms.gradient(x)[2], rtol=1e-8, atol=1e-10 * np.abs(grad).max())
    jerk_spec, range_spec, pose_spec = scene.settings.terms
    dt, duration, unit = with_terms.dt, float(with_terms.dt.sum()), 0.1  # ANGLE_UNIT: 0.1 rad counts 1
    jerk0 = float(np.dot(dt, (with_terms.motion(problem.x0).jerk ** 2).sum(axis=0)))  # type: ignore[operator]
    joint, _, axis = range_spec.channel.partition(".")
    j, a = scene.rig.index(joint), "xyz".index(axis[-1])
    q = with_terms.motion(x).angles[:, j, a]
    outside = (q > range_spec.hi) | (q < range_spec.lo)
    assert 0 < outside.sum() < len(q)  # the range is left at some nodes only
    joints = len(scene.rig.joints)
    for _ in range(3):
        v = 1e-4 * problem.scale * rng.normal(size=problem.n)
        up, down = with_terms.motion(x + v), with_terms.motion(x - v)
        d_angles = (up.angles - down.angles) / 2.0
        d_jerk = (up.jerk - down.jerk) / 2.0  # type: ignore[operator]
        expected = float(v @ plain.gauss_newton(x)[3] @ v)
        expected += (
            2.0 * range_spec.weight * np.sum((dt * outside) * d_angles[:, j, a] ** 2) / (unit**2 * duration)
        )
        expected += (
            2.0
            * pose_spec.weight
            * np.sum(dt * (d_angles**2).sum(axis=(1, 2)))
            / (unit**2 * 3 * joints * duration)
        )
        expected += 2.0 * jerk_spec.weight * np.sum(dt * (d_jerk**2).sum(axis=0)) / jerk0
        assert _curvature(v, hess) == pytest.approx(expected, rel=1e-4)


def test_it_takes_scenes_with_extra_terms_and_lowers_their_cost() -> None:
    """On waving with a jerk, a range and a pose term the run converges below where it starts, at no more
    than L-BFGS's cost on the same scene (what the gradient method reaches, for comparison)."""
    problem = build_problem(_with_terms(load_scene("builtin:waving")))
    check_problem_size(problem, SolverOptions(algorithm="lm"))  # not refused
    results = {}
    for algorithm in ("lm", "lbfgs"):
        session = ThreadSession(problem, options=SolverOptions(algorithm=algorithm))
        session.start()
        results[algorithm] = session.wait()
    lm = results["lm"]
    assert lm.stopped_reason == "converged" and lm.improved
    assert lm.total <= results["lbfgs"].total * (1.0 + 1e-3)


def test_plugin_terms_are_refused_with_the_remedy() -> None:
    scene = load_scene("builtin:waving")
    scene = replace(scene, settings=replace(scene.settings, terms=(TermSpec("plugin", 1.0, name="bent"),)))
    with pytest.raises(InputError) as err:
        check_problem_size(build_problem(scene), SolverOptions(algorithm="lm"))
    assert "plugin cost term" in str(err.value) and "--algorithm lbfgs" in str(err.value)


def test_the_cli_offers_it(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["optimize", "builtin:fox-tail", "-q", "--algorithm", "lm", "--max-evals", "30"]) == 0
    assert main(["optimize", "builtin:conductor", "-q", "--algorithm", "lm"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "IK handles" in err[0]


def test_it_ends_when_its_model_has_less_than_the_tolerance_left_to_give() -> None:
    """Rosenbrock's residuals plus a constant one: the minimum is 0.25 at (1, 1), by hand. With the
    tolerance the run ends "converged" within it of the minimum; without, only by nlopt's ftol."""
    from optimo_rt.solver.least_squares import minimize_lm

    def residuals(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = np.array([10.0 * (u[1] - u[0] ** 2), 1.0 - u[0], 0.5])
        return r, np.array([[-20.0 * u[0], 10.0], [-1.0, 0.0], [0.0, 0.0]])

    def run(gain_tol: float) -> tuple[str, float, int]:
        seen: list[float] = []

        def total(u: np.ndarray) -> float:
            r, _ = residuals(u)
            seen.append(float(r @ r))
            return seen[-1]

        def model(u: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
            r, j = residuals(u)
            return float(r @ r), 2.0 * j.T @ r, 2.0 * j.T @ j

        box = np.full(2, 5.0)
        reason, raised = minimize_lm(total, model, np.array([-1.2, 1.0]), -box, box, 1e-12, gain_tol=gain_tol)
        assert raised is None
        return reason, min(seen), len(seen)

    reason, best, evaluations = run(1e-3)
    assert reason == "converged" and best < 0.25 * (1.0 + 1e-3)
    reason_off, best_off, evaluations_off = run(0.0)
    assert reason_off != "converged" and best_off <= best and evaluations_off > evaluations


def test_the_sparse_solve_takes_the_dense_solves_steps() -> None:
    """Chained Rosenbrock residuals (a banded H) in a box that holds some variables at their bounds: the
    run with H sparse (SuperLU) tries the same points as with H dense (LAPACK), to rounding."""
    from optimo_rt.solver.least_squares import minimize_lm

    n = 8

    def residuals(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = np.concatenate([10.0 * (u[1:] - u[:-1] ** 2), 1.0 - u[:-1]])
        j = np.zeros((2 * (n - 1), n))
        for i in range(n - 1):
            j[i, i], j[i, i + 1] = -20.0 * u[i], 10.0
            j[n - 1 + i, i] = -1.0
        return r, j

    def run(as_matrix: type) -> tuple[str, list[np.ndarray]]:
        tried: list[np.ndarray] = []

        def total(u: np.ndarray) -> float:
            tried.append(u.copy())
            r, _ = residuals(u)
            return float(r @ r)

        def model(u: np.ndarray) -> tuple[float, np.ndarray, Hessian]:
            r, j = residuals(u)
            return float(r @ r), 2.0 * j.T @ r, as_matrix(2.0 * j.T @ j)

        lower, upper = np.full(n, -2.0), np.full(n, 0.8)  # the minimum (1, ..., 1) lies outside
        reason, raised = minimize_lm(total, model, np.full(n, -1.0), lower, upper, 1e-12)
        assert raised is None
        return reason, tried

    dense_reason, dense = run(np.asarray)
    sparse_reason, sparse = run(sp.csc_matrix)
    assert sparse_reason == dense_reason and len(sparse) == len(dense) > 5
    np.testing.assert_allclose(np.array(sparse), np.array(dense), rtol=1e-9, atol=1e-12)
    assert np.any(np.isclose(dense[-1], 0.8))  # some variables ended at their bound


def test_the_sparse_model_carries_every_least_squares_row_the_dense_one_does() -> None:
    """With a jerk, a range and a pose term and joint limits the motion leaves (each joint's limits cut
    to the middle half of its keyed extent), the sparse matrix equals the dense one (a second assembly:
    entry by entry into an n x n array) and the limits change it (their rows are there)."""
    scene = _with_terms(load_scene("builtin:waving"))
    problem = build_problem(scene)
    assert problem.limits is not None
    angles = Evaluator(problem).motion(problem.x0).angles
    low, high = np.percentile(angles, 25, axis=0), np.percentile(angles, 75, axis=0)
    tight = replace(problem, limits=replace(problem.limits, lo=low, hi=high))
    x = problem.x0
    dense = Evaluator(tight).gauss_newton(x)
    sparse = Evaluator(tight).gauss_newton(x, sparse=True)
    np.testing.assert_allclose(sparse[2], dense[2], rtol=1e-12, atol=1e-14 * np.abs(dense[2]).max())
    h = dense[3]
    np.testing.assert_allclose(sparse[3].toarray(), h, rtol=1e-12, atol=1e-14 * np.abs(h).max())
    loose = Evaluator(problem).gauss_newton(x)[3]
    assert np.abs(h - loose).max() > 1e-3 * np.abs(h).max()
