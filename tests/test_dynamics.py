from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
import pytest

from optimo_rt.model.builtin import waving
from optimo_rt.model.curves import Channel, auto_tangents
from optimo_rt.model.rig import Joint, Rig, forward_kinematics
from optimo_rt.model.scene import Scene
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.dynamics import InverseDynamics, dof_layout, single_sample_model
from optimo_rt.solver.problem import build_problem

G = 9.81


def _arm(angle_z: float = 0.0) -> Rig:
    z = (Channel(), Channel(), Channel(angle_z))
    return Rig(
        (
            Joint("shoulder", -1, (0.0, 0.0, 0.0), z),
            Joint("elbow", 0, (1.0, 0.0, 0.0), (Channel(), Channel(), Channel())),
            Joint("hand", 1, (0.5, 0.0, 0.0), (Channel(), Channel(), Channel())),
        )
    )


def test_static_torques_match_a_hand_computation() -> None:
    rig = _arm()
    dyn = InverseDynamics(rig, (0.0, -G, 0.0))
    lay = dyn.layout
    for angle in (0.0, 0.4, -1.0):
        q = np.zeros((1, lay.nv))
        q[0, lay.column[0, 2]] = angle  # shoulder rot_z
        tau = dyn.run(q, np.zeros_like(q), np.zeros_like(q))
        m1, m2 = 0.1 * 0.1 * 1.0 * 1000.0, 0.1 * 0.1 * 0.5 * 1000.0
        # gravity moment about the shoulder's z axis: upper arm centre at 0.5, forearm centre at 1.25
        expected = G * np.cos(angle) * (m1 * 0.5 + m2 * 1.25)
        np.testing.assert_allclose(tau[0, lay.column[0, 2]], expected, rtol=1e-9)
        np.testing.assert_allclose(tau[0, lay.column[1, 2]], G * np.cos(angle) * m2 * 0.25, rtol=1e-9)
        # no moment about the bone's own axis or the vertical
        np.testing.assert_allclose(tau[0, lay.column[0, 0]], 0.0, atol=1e-9)
        np.testing.assert_allclose(tau[0, lay.column[0, 1]], 0.0, atol=1e-9)


def test_hinge_order_reproduces_euler_xyz_kinematics() -> None:
    rig = waving().rig
    dyn = InverseDynamics(rig, (0.0, -G, 0.0))
    rng = np.random.default_rng(1)
    angles = rng.normal(size=(5, len(rig.joints), 3))
    lay = dyn.layout
    angles[:, lay.column[:, 0] < 0] = 0.0  # joints without hinges (leaves) have no rotation here
    q = np.zeros((5, lay.nv))
    for i in range(len(rig.joints)):
        for a in range(3):
            if lay.column[i, a] >= 0:
                q[:, lay.column[i, a]] = angles[:, i, a]
    dyn.run(q, np.zeros_like(q), np.zeros_like(q))
    _, pos = forward_kinematics(rig, angles)
    np.testing.assert_allclose(dyn.positions(), pos, atol=1e-12)


def test_batched_model_matches_a_per_sample_loop() -> None:
    rig = waving().rig
    n = 7
    dyn = InverseDynamics(rig, (0.0, -G, 0.0))
    rng = np.random.default_rng(2)
    q, qd, qdd = (rng.normal(size=(n, dyn.layout.nv)) for _ in range(3))
    batched = dyn.run(q, qd, qdd)
    m = single_sample_model(rig, (0.0, -G, 0.0))
    d = mujoco.MjData(m)
    for s in range(n):
        d.qpos[:], d.qvel[:], d.qacc[:] = q[s], qd[s], qdd[s]
        mujoco.mj_inverse(m, d)
        np.testing.assert_allclose(batched[s], d.qfrc_inverse, rtol=1e-10, atol=1e-9)


def test_torques_match_a_finite_difference_reference_trajectory() -> None:
    """The analytic curve derivatives, the time unit and the batched model against plain MuJoCo on
    angles sampled finely and differentiated numerically."""
    keys_z = auto_tangents([1, 9, 17, 25], [0.0, 1.2, -0.4, 0.3], "spline")
    keys_y = auto_tangents([1, 13, 25], [0.0, 0.5, 0.0], "flat")
    z = Channel()
    rig = Rig(
        (
            Joint(
                "shoulder", -1, (0.0, 1.0, 0.0), (Channel(0.2), Channel(0.0, keys_y), Channel(0.0, keys_z))
            ),
            Joint("elbow", 0, (0.6, 0.0, 0.0), (z, z, Channel(0.0, keys_z[:, :] * [1, -0.5, 1, 1, 1]))),
            Joint("hand", 1, (0.4, 0.0, 0.0), (z, z, z)),
        )
    )
    scene = Scene(rig, 1.0, 25.0, 30.0)
    ev = Evaluator(build_problem(scene))
    result = ev.evaluate(build_problem(scene).x0)
    spf = 1.0 / 30.0
    h = 1e-3  # frames
    m = single_sample_model(rig, scene.settings.gravity)
    d = mujoco.MjData(m)
    lay = dof_layout(rig)
    inner = (result.times > 1.5) & (result.times < 24.5)
    inner &= np.min(np.abs(result.times[:, None] - np.array([1, 9, 13, 17, 25])[None, :]), axis=1) > 0.1
    checked = 0
    for s in np.nonzero(inner)[0]:
        t = result.times[s]
        ang = {
            dt: np.array([[c.evaluate(t + dt)[0][0] for c in j.channels] for j in rig.joints])
            for dt in (-h, 0, h)
        }
        q = np.zeros(lay.nv)
        qd = np.zeros(lay.nv)
        qdd = np.zeros(lay.nv)
        for i in range(len(rig.joints)):
            for a in range(3):
                col = lay.column[i, a]
                if col >= 0:
                    q[col] = ang[0][i, a]
                    qd[col] = (ang[h][i, a] - ang[-h][i, a]) / (2 * h) / spf
                    qdd[col] = (ang[h][i, a] - 2 * ang[0][i, a] + ang[-h][i, a]) / (h * h) / spf**2
        d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(m, d)
        ours = np.array(
            [result.joint_torque[s, i, a] for i, a in zip(*np.nonzero(lay.column >= 0), strict=True)]
        )
        ref = np.array(
            [d.qfrc_inverse[lay.column[i, a]] for i, a in zip(*np.nonzero(lay.column >= 0), strict=True)]
        )
        np.testing.assert_allclose(ours, ref, rtol=2e-4, atol=1e-3)
        checked += 1
    assert checked > 10


def _chain(n: int, bone: float = 0.1) -> Rig:
    still = (Channel(), Channel(), Channel())
    return Rig(tuple(Joint(f"j{i}", i - 1, (0.0 if i == 0 else bone, 0.0, 0.0), still) for i in range(n)))


def _assert_holds_a_straight_chain(dyn: Any, n: int, bone: float) -> None:
    """At rest, a straight horizontal chain: joint k holds the bones k..n-2 (10 cm x 10 cm of water,
    ``bone`` long), their centres (j - k + 0.5) bones out (a hand computation)."""
    q = np.zeros((2, dyn.layout.nv))
    tau = dyn.run(q, q, q)
    mass = 1000.0 * 0.1 * 0.1 * bone
    for k in (0, n // 2, n - 2):
        lever = sum((j - k + 0.5) * bone for j in range(k, n - 1))
        np.testing.assert_allclose(tau[:, dyn.layout.column[k, 2]], G * mass * lever, rtol=1e-9)


def test_a_long_chain_builds_without_recursion_and_matches_a_hand_computation() -> None:
    n, bone = 120, 0.1
    rig = _chain(n, bone)
    dyn = InverseDynamics(rig, (0.0, -G, 0.0))
    _assert_holds_a_straight_chain(dyn, n, bone)


def test_a_chain_deeper_than_mujoco_takes_is_evaluated_by_the_recursion() -> None:
    from optimo_rt.errors import InputError
    from optimo_rt.solver.dynamics import DeepInverseDynamics, inverse_dynamics, rig_to_mjcf

    n, bone = 1100, 0.01
    rig = _chain(n, bone)
    text = rig_to_mjcf(rig, (0.0, -G, 0.0))  # built iteratively: no RecursionError
    assert text.count("<body ") == n - 1 and text.count("</body>") == n - 1  # the leaf has no body
    with pytest.raises(InputError) as err:  # MuJoCo's reader stops at 500 levels: a one-line refusal
        InverseDynamics(rig, (0.0, -G, 0.0))
    assert "1100 joints deep" in str(err.value) and "\n" not in str(err.value)
    dyn = inverse_dynamics(rig, (0.0, -G, 0.0))
    assert isinstance(dyn, DeepInverseDynamics)
    _assert_holds_a_straight_chain(dyn, n, bone)


def test_the_recursion_matches_mujoco_on_moving_rigs() -> None:
    from optimo_rt.model.builtin import fox_tail
    from optimo_rt.solver.dynamics import DeepInverseDynamics

    rng = np.random.default_rng(4)
    for rig in (waving().rig, fox_tail().rig):
        a, b = InverseDynamics(rig, (0.0, -G, 0.0)), DeepInverseDynamics(rig, (0.0, -G, 0.0))
        q, qd, qdd = (rng.normal(size=(9, a.layout.nv)) for _ in range(3))
        ta, tb = a.run(q, qd, qdd), b.run(q, qd, qdd)
        np.testing.assert_allclose(tb, ta, atol=1e-9 * np.abs(ta).max())
        np.testing.assert_allclose(b.positions(), a.positions(), atol=1e-12)


def test_memory_does_not_grow_with_the_samples() -> None:
    """One fixed chunk of characters serves any number of samples: same model for 10 and 10,000."""
    rig = waving().rig
    dyn = InverseDynamics(rig, (0.0, -G, 0.0))
    rng = np.random.default_rng(2)
    for n in (10, 10_000):
        q = rng.normal(size=(n, dyn.layout.nv)) * 0.3
        tau = dyn.run(q, q, q)
        assert tau.shape == (n, dyn.layout.nv)
    assert dyn.model.nv == dyn.copies * dyn.layout.nv
    assert dyn.model.narena < 64 * 2**20  # MuJoCo's default arena for this many hinges is ~400 MB


def _with_leaves(rig: Rig, count: int, seed: int = 3) -> Rig:
    """``rig`` with ``count`` still leaf joints hung on its joints (random offsets)."""
    rng = np.random.default_rng(seed)
    still = (Channel(), Channel(), Channel())
    extra = tuple(
        Joint(f"leaf{k}", int(rng.integers(len(rig.joints))), tuple(rng.normal(scale=0.1, size=3)), still)
        for k in range(count)
    )
    return Rig(rig.joints + extra)


@pytest.mark.parametrize("leaves", [0, 200])
def test_still_leaf_joints_cost_nothing_and_keep_their_physics(leaves: int) -> None:
    """The fox tail with 200 still leaf bones (its MuJoCo model crashed in mj_rne, sized by its hinges
    only): the model holds no body per leaf, and its torques and every joint's world position agree with
    the numpy recursive Newton-Euler and the rig's forward kinematics (independent implementations)."""
    from optimo_rt.model.builtin import BUILTIN
    from optimo_rt.solver.dynamics import DeepInverseDynamics

    base = BUILTIN["fox-tail"]().rig
    rig = _with_leaves(base, leaves)
    dyn = InverseDynamics(rig, (0.0, -G, 0.0))
    assert dyn.model.nbody - 1 == dyn.copies * (len(base.joints) - 1 + (leaves > 0))  # +1: tail_tip bears
    ref = DeepInverseDynamics(rig, (0.0, -G, 0.0))
    rng = np.random.default_rng(5)
    q, qd, qdd = (rng.normal(size=(7, dyn.layout.nv)) for _ in range(3))
    np.testing.assert_allclose(dyn.run(q, qd, qdd), ref.run(q, qd, qdd), rtol=1e-7, atol=1e-9)
    angles = np.zeros((7, len(rig.joints), 3))
    for i, a in zip(*np.nonzero(dyn.layout.column >= 0), strict=True):
        angles[:, i, a] = q[:, dyn.layout.column[i, a]]
    _, world = forward_kinematics(rig, angles)
    np.testing.assert_allclose(dyn.positions(), world, atol=1e-9)


def test_a_one_joint_rig_evaluates() -> None:
    """A lone joint (no bone, no hinge): its cost is 0, not a crash in mj_rne."""
    keyed = Channel(keys=auto_tangents([1.0, 24.0, 48.0], [0.0, 1.0, 0.0]))
    rig = Rig((Joint("only", -1, (0.1, 0.2, 0.3), (Channel(), keyed, Channel())),))
    dyn = InverseDynamics(rig, (0.0, -G, 0.0))
    q = np.zeros((3000, 0))
    assert dyn.run(q, q, q).shape == (3000, 0)
    np.testing.assert_allclose(dyn.positions(), np.broadcast_to([0.1, 0.2, 0.3], (3000, 1, 3)))
    scene = Scene(rig, 1.0, 48.0, 24.0)
    assert Evaluator(build_problem(scene)).evaluate(build_problem(scene).x0).torque_integral == 0.0


def test_a_gimbal_locked_pose_has_derivatives_and_no_mujoco_warning() -> None:
    """The middle hinge of an Euler triple at 90 deg lines its outer two axes up: the mass matrix is
    singular there (MuJoCo's factorization of it warns), yet torques and their derivatives are
    well defined. The derivatives' model never factorizes it: no warning, and the numbers of the
    numpy recursion (torque; by accelerations, in which the torque is linear)."""
    import warnings

    from optimo_rt.model.builtin import fox_tail
    from optimo_rt.solver.dynamics import DeepInverseDynamics
    from optimo_rt.solver.mujoco_warnings import MujocoWarning

    rig = fox_tail().rig
    a, b = InverseDynamics(rig, (0.0, -G, 0.0)), DeepInverseDynamics(rig, (0.0, -G, 0.0))
    nv = a.layout.nv
    rng = np.random.default_rng(11)
    q, qd, qdd = (rng.normal(size=(4, nv)) for _ in range(3))
    joint = int(a.layout.joint_of_dof[0])
    q[:, a.layout.column[joint, 1]] = np.pi / 2  # its y hinge: z and x turn about one line
    # the cause, as MuJoCo sees it: its own factorization of this pose's mass matrix warns
    m = single_sample_model(rig, (0.0, -G, 0.0))
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.qacc[:] = q[0], qd[0], qdd[0]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MujocoWarning)
        mujoco.mj_inverse(m, d)
    assert any("singular" in str(w.message) for w in caught)
    dofs = np.arange(nv)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MujocoWarning)
        jac = a.jacobians(q, qd, qdd, dofs)
    tau = b.run(q, qd, qdd)
    np.testing.assert_allclose(jac.torque, tau, atol=1e-9 * np.abs(tau).max())
    for i in dofs:
        step = np.zeros(nv)
        step[i] = 1.0
        column = b.run(q, qd, qdd + step) - tau
        np.testing.assert_allclose(jac.by_acceleration[:, :, i], column, atol=1e-9 * np.abs(tau).max())
