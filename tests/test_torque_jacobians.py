"""The torques' closed-form Jacobians (solver/torque_jacobians.py) against central differences of
MuJoCo's torques and positions, against Pinocchio's analytic RNEA derivatives, and the Gauss-Newton
model they feed against the one from MuJoCo's differences (the path they replace)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from optimo_rt.io.scenes import load_scene
from optimo_rt.model.builtin import waving
from optimo_rt.model.scene import Scene
from optimo_rt.solver import dynamics, gauss_newton
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.dynamics import InverseDynamics
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.torque_jacobians import ClosedFormJacobians
from tests.test_rnea import _breadth_first as _branched  # level by level, as the Fox lists joints

GRAVITY = (0.3, -9.81, 0.5)  # off every axis: no term vanishes by symmetry


def _models(scene: Scene) -> tuple[InverseDynamics, ClosedFormJacobians]:
    mujoco_model = InverseDynamics(scene.rig, GRAVITY, 0.7)
    layout = mujoco_model.layout
    return mujoco_model, ClosedFormJacobians(scene.rig, GRAVITY, 0.7, layout.column, layout.nv)


def _state(nv: int, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, nv)), 3.0 * rng.normal(size=(n, nv)), 10.0 * rng.normal(size=(n, nv))


@pytest.mark.parametrize("make", [_branched, waving], ids=["branched", "waving"])
def test_the_jacobians_are_central_differences_of_mujocos_torques(make: object) -> None:
    scene = make()  # type: ignore[operator]
    mj, closed = _models(scene)
    nv = mj.layout.nv
    q, qd, qdd = _state(nv, 5, seed=4)
    dofs = np.arange(0, nv, 2)  # every other hinge moves
    jac = closed.evaluate(q, qd, qdd, dofs, positions=True)
    np.testing.assert_allclose(jac.torque, mj.run(q, qd, qdd), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(jac.positions, mj.positions(), atol=1e-12)
    h = 1e-5
    assert jac.positions_by_position is not None
    for i, d in enumerate(dofs):
        step = np.zeros_like(q)
        step[:, d] = h
        for name, arrays in (
            ("by_position", ((q + step, qd, qdd), (q - step, qd, qdd))),
            ("by_velocity", ((q, qd + step, qdd), (q, qd - step, qdd))),
            ("by_acceleration", ((q, qd, qdd + step), (q, qd, qdd - step))),
        ):
            up, down = mj.run(*arrays[0]), mj.run(*arrays[1])
            expected = (up - down) / (2 * h)
            got = getattr(jac, name)[:, :, i]
            np.testing.assert_allclose(
                got, expected, atol=1e-6 * max(1.0, np.abs(expected).max()), err_msg=name
            )
        mj.run(q + step, qd, qdd)
        up = mj.positions().copy()
        mj.run(q - step, qd, qdd)
        expected = (up - mj.positions()) / (2 * h)
        np.testing.assert_allclose(jac.positions_by_position[..., i], expected, atol=1e-8)


def test_hinges_on_other_branches_leave_a_torque_alone() -> None:
    """``coupled`` is false exactly where MuJoCo's torque does not move with the hinge, and
    ``positions_coupled`` exactly where a joint's position does not."""
    mj, closed = _models(_branched())
    nv = mj.layout.nv
    q, qd, qdd = _state(nv, 3, seed=8)
    dofs = np.arange(nv)
    coupled, positions = closed.coupled(dofs), closed.positions_coupled(dofs)
    assert 0 < coupled.sum() < coupled.size  # some pairs are apart (the limbs)
    assert 0 < positions.sum() < positions.size
    h = 1e-5
    for d in dofs:
        step = np.zeros_like(q)
        step[:, d] = h
        moved = np.abs(mj.run(q + step, qd + step, qdd + step) - mj.run(q - step, qd - step, qdd - step)).max(
            axis=0
        )
        assert np.all(moved[~coupled[:, d]] < 1e-9)
        assert np.all(moved[coupled[:, d]] > 0.0)
        mj.run(q + step, qd, qdd)
        up = mj.positions().copy()
        mj.run(q - step, qd, qdd)
        shifted = np.abs(up - mj.positions()).max(axis=(0, 2))  # (J,)
        assert np.all(shifted[~positions[:, d]] < 1e-12)
        assert np.all(shifted[positions[:, d]] > 0.0)


def test_the_jacobians_are_pinocchios_analytic_derivatives() -> None:
    pytest.importorskip("pinocchio", reason="the reference needs Pinocchio (pin, in the test extra)")
    from tests.reference import PinocchioRig

    scene = _branched()
    scene = replace(scene, settings=replace(scene.settings, gravity=GRAVITY, meters_per_unit=0.7))
    mj, closed = _models(scene)
    ref = PinocchioRig(scene)
    pin = ref.pin
    cols = np.array([mj.layout.column[i, a] for i, a in ref.order])
    q, qd, qdd = _state(mj.layout.nv, 3, seed=5)
    jac = closed.evaluate(q, qd, qdd, np.arange(mj.layout.nv))
    for s in range(len(q)):
        by_q, by_qd, mass = pin.computeRNEADerivatives(
            ref.model, ref.data, q[s, cols], qd[s, cols], qdd[s, cols]
        )
        mass = np.triu(mass) + np.triu(mass, 1).T  # Pinocchio fills the upper triangle
        for got, expected in ((jac.by_position, by_q), (jac.by_velocity, by_qd), (jac.by_acceleration, mass)):
            np.testing.assert_allclose(
                got[s][np.ix_(cols, cols)], expected, atol=1e-9 * np.abs(expected).max()
            )


def _every_row(coupled: np.ndarray, hinge: np.ndarray) -> gauss_newton.ResidualRows:
    """One group: every row sees every channel with a hinge (the product before grouping)."""
    on = np.flatnonzero(hinge >= 0)
    return gauss_newton.ResidualRows((np.arange(len(coupled)),), (on,), (hinge[on],))


@pytest.mark.parametrize("sparse", [False, True], ids=["dense", "sparse"])
def test_the_gauss_newton_model_equals_the_one_from_mujocos_differences(
    sparse: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The skirt (25 moved hinges: the closed form) against the same model with MuJoCo's differences
    and every torque row in one product (the old path)."""
    problem = build_problem(load_scene("builtin:skirt"))
    ev = Evaluator(problem)
    rng = np.random.default_rng(2)
    x = np.clip(problem.x0 + 0.05 * problem.scale * rng.normal(size=problem.n), problem.lower, problem.upper)
    total, _, grad, hess = ev.gauss_newton(x, sparse=sparse)
    assert len(ev._gradient_layout()[0]) > dynamics.CLOSED_FORM_AFTER_HINGES
    monkeypatch.setattr(dynamics, "CLOSED_FORM_AFTER_HINGES", 10**6)
    monkeypatch.setattr(gauss_newton.ResidualRows, "of", staticmethod(_every_row))
    total_fd, _, grad_fd, hess_fd = Evaluator(problem).gauss_newton(x, sparse=sparse)
    if sparse:
        hess, hess_fd = hess.toarray(), hess_fd.toarray()
    assert total == pytest.approx(total_fd, rel=1e-12)
    np.testing.assert_allclose(grad, grad_fd, rtol=1e-5, atol=1e-6 * np.abs(grad).max())
    np.testing.assert_allclose(hess, hess_fd, rtol=1e-5, atol=1e-6 * np.abs(hess).max())


def test_grouped_torque_rows_give_the_full_products_normal_equations(monkeypatch: pytest.MonkeyPatch) -> None:
    """Rows grouped by the channels they see (``ResidualRows.of``) against every row in one product, with
    the same Jacobians: equal to rounding."""
    problem = build_problem(load_scene("builtin:skirt"))
    x = problem.x0
    _, _, grad, hess = Evaluator(problem).gauss_newton(x, sparse=True)
    monkeypatch.setattr(gauss_newton.ResidualRows, "of", staticmethod(_every_row))
    _, _, grad_all, hess_all = Evaluator(problem).gauss_newton(x, sparse=True)
    scale = np.abs(hess_all).max()
    assert np.abs((hess - hess_all).toarray()).max() <= 1e-12 * scale
    np.testing.assert_allclose(grad, grad_all, rtol=1e-12, atol=1e-15 * np.abs(grad).max())
