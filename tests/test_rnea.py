"""The reverse sweep of the recursive Newton-Euler (solver/rnea.py) against Pinocchio's analytic RNEA
derivatives and against differences of MuJoCo's torques and positions."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from optimo_rt.model.builtin import fox_tail, waving
from optimo_rt.model.curves import Channel
from optimo_rt.model.rig import Joint, Rig
from optimo_rt.model.scene import Scene
from optimo_rt.solver.dynamics import DeepInverseDynamics, InverseDynamics, dof_layout
from optimo_rt.solver.rnea import RecursiveNewtonEuler

G = 9.81


def _random_state(nv: int, n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, nv)), 3.0 * rng.normal(size=(n, nv)), 10.0 * rng.normal(size=(n, nv))


def _joint(name: str, parent: int, offset: tuple[float, float, float]) -> Joint:
    return Joint(name, parent, offset, (Channel(), Channel(), Channel()))


def _branched() -> Scene:
    """A figure with three limbs on one root and a two-joint arm on one of them (siblings of unequal
    depth test the level-by-level sums)."""
    joints = [
        _joint("root", -1, (0.0, 0.0, 0.0)),
        _joint("a", 0, (0.3, 0.1, 0.0)),
        _joint("a_end", 1, (0.0, -0.4, 0.1)),
        _joint("b", 0, (-0.2, 0.3, 0.1)),
        _joint("b2", 3, (0.1, 0.2, -0.3)),
        _joint("b_end", 4, (0.0, 0.25, 0.0)),
        _joint("c", 0, (0.0, -0.5, 0.2)),
        _joint("c_end", 6, (0.2, 0.0, 0.0)),
    ]
    return replace(waving(), rig=Rig(tuple(joints)))


def _breadth_first() -> Scene:
    """The branched figure with its joints listed level by level, not depth first (as glTF files such
    as the Fox list them): MuJoCo numbers its hinges depth first."""
    joints = [
        _joint("root", -1, (0.0, 0.0, 0.0)),
        _joint("a", 0, (0.3, 0.1, 0.0)),
        _joint("b", 0, (-0.2, 0.3, 0.1)),
        _joint("c", 0, (0.0, -0.5, 0.2)),
        _joint("a_end", 1, (0.0, -0.4, 0.1)),
        _joint("b2", 2, (0.1, 0.2, -0.3)),
        _joint("c_end", 3, (0.2, 0.0, 0.0)),
        _joint("b_end", 5, (0.0, 0.25, 0.0)),
    ]
    return replace(waving(), rig=Rig(tuple(joints)))


def test_mujoco_torques_are_pinocchios_when_joints_are_not_listed_depth_first() -> None:
    pytest.importorskip("pinocchio", reason="the reference needs Pinocchio (pin, in the test extra)")
    import pinocchio as pin

    from tests.reference import PinocchioRig

    scene = _breadth_first()
    model = InverseDynamics(scene.rig, (0.0, -G, 0.0))
    ref = PinocchioRig(replace(scene, settings=replace(scene.settings, gravity=(0.0, -G, 0.0))))
    cols = np.array([model.layout.column[i, a] for i, a in ref.order])
    q, qd, qdd = _random_state(model.layout.nv, 4, seed=11)
    tau = model.run(q, qd, qdd)
    for s in range(len(q)):
        expected = pin.rnea(ref.model, ref.data, q[s, cols], qd[s, cols], qdd[s, cols])
        np.testing.assert_allclose(tau[s, cols], expected, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize(
    "make",
    [waving, fox_tail, _branched, _breadth_first],
    ids=["waving", "fox-tail", "branched", "breadth-first"],
)
def test_the_reverse_sweep_is_pinocchios_derivative(make: object) -> None:
    pytest.importorskip("pinocchio", reason="the reference needs Pinocchio (pin, in the test extra)")
    import pinocchio as pin

    from tests.reference import PinocchioRig

    scene = make()  # type: ignore[operator]
    scene = replace(scene, settings=replace(scene.settings, gravity=(0.0, -G, 0.0)))
    rig = scene.rig
    layout = dof_layout(rig)
    rnea = RecursiveNewtonEuler(
        rig, scene.settings.gravity, scene.settings.meters_per_unit, layout.column, layout.nv
    )
    ref = PinocchioRig(scene)
    cols = np.array([layout.column[i, a] for i, a in ref.order])  # Pinocchio's q order -> our columns
    assert sorted(cols.tolist()) == list(range(layout.nv))
    q, qd, qdd = _random_state(layout.nv, 7, seed=3)
    g = np.random.default_rng(5).normal(size=(7, layout.nv))
    tau, _, q_bar, qd_bar, qdd_bar = rnea.torque_vjp(q, qd, qdd, lambda rows, t, p: (g[rows], None))
    for s in range(len(q)):
        pin.computeRNEADerivatives(ref.model, ref.data, q[s, cols], qd[s, cols], qdd[s, cols])
        mass = np.triu(ref.data.M) + np.triu(ref.data.M, 1).T
        expected_tau = pin.rnea(ref.model, ref.data, q[s, cols], qd[s, cols], qdd[s, cols])
        gs = g[s, cols]
        scale = np.abs(expected_tau).max()
        np.testing.assert_allclose(tau[s, cols], expected_tau, atol=1e-9 * scale)
        np.testing.assert_allclose(
            q_bar[s, cols], gs @ ref.data.dtau_dq, atol=1e-8 * np.abs(gs @ ref.data.dtau_dq).max()
        )
        np.testing.assert_allclose(
            qd_bar[s, cols], gs @ ref.data.dtau_dv, atol=1e-8 * np.abs(gs @ ref.data.dtau_dv).max()
        )
        np.testing.assert_allclose(qdd_bar[s, cols], gs @ mass, atol=1e-9 * np.abs(gs @ mass).max())


def test_the_position_seed_matches_differences_of_mujocos_positions() -> None:
    scene = _branched()
    rig = scene.rig
    mujoco_model = InverseDynamics(rig, (0.0, -G, 0.0))
    layout = mujoco_model.layout
    rnea = RecursiveNewtonEuler(rig, (0.0, -G, 0.0), 1.0, layout.column, layout.nv)
    q, qd, qdd = _random_state(layout.nv, 5, seed=8)
    seed = np.random.default_rng(9).normal(size=(5, len(rig.joints), 3))
    zero = np.zeros((5, layout.nv))
    _, pos, q_bar, _, _ = rnea.torque_vjp(q, qd, qdd, lambda rows, t, p: (zero[rows], seed[rows]))
    mujoco_model.run(q, qd, qdd)
    np.testing.assert_allclose(pos, mujoco_model.positions(), atol=1e-12)
    h = 1e-6
    for c in range(layout.nv):
        up, down = q.copy(), q.copy()
        up[:, c] += h
        down[:, c] -= h
        mujoco_model.run(up, qd, qdd)
        p_up = mujoco_model.positions().copy()
        mujoco_model.run(down, qd, qdd)
        expected = np.einsum("sjk,sjk->s", seed, p_up - mujoco_model.positions()) / (2 * h)
        np.testing.assert_allclose(q_bar[:, c], expected, atol=1e-7)


def test_a_chain_deeper_than_mujoco_takes_has_a_gradient() -> None:
    """1,100 joints: the reverse sweep's directional derivative against central differences of the
    torques (which test_dynamics checks against a hand computation and MuJoCo)."""
    n, bone = 1100, 0.01
    joints = [_joint("j0", -1, (0.0, 0.0, 0.0))]
    joints += [_joint(f"j{k}", k - 1, (bone, 0.0, 0.0)) for k in range(1, n)]
    rig = Rig(joints)
    dyn = DeepInverseDynamics(rig, (0.0, -G, 0.0))
    nv = dyn.layout.nv
    rng = np.random.default_rng(1)
    q, qd, qdd = 0.05 * rng.normal(size=(2, nv)), 0.2 * rng.normal(size=(2, nv)), rng.normal(size=(2, nv))
    g = rng.normal(size=(2, nv))
    direction = rng.normal(size=(2, nv))
    d = dyn.gradients(q, qd, qdd, lambda rows, t, p: (g[rows], None), np.arange(nv))
    h = 1e-6
    for k, (state, bar) in enumerate(((q, d.by_position), (qd, d.by_velocity), (qdd, d.mass_times_g))):
        args_up, args_down = [q, qd, qdd], [q, qd, qdd]
        args_up[k], args_down[k] = state + h * direction, state - h * direction
        fd = np.einsum("sd,sd->s", g, dyn.run(*args_up) - dyn.run(*args_down)) / (2 * h)
        np.testing.assert_allclose(np.einsum("sd,sd->s", bar, direction), fd, rtol=1e-6)
