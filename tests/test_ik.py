from __future__ import annotations

import numpy as np

from optimo_rt.model.builtin import conductor
from optimo_rt.model.ik import IKChain, TwoBoneIK
from optimo_rt.model.rig import forward_kinematics


def _setup() -> tuple[IKChain, np.ndarray, np.ndarray, np.ndarray]:
    scene = conductor()
    rig = scene.rig
    chain = IKChain(rig, rig.ik_handles[0])
    rot, pos = forward_kinematics(rig, np.zeros((1, len(rig.joints), 3)))
    return chain, rot[:, chain.parent], pos[:, chain.parent], pos[0, chain.joints[0]]


def test_reachable_targets_are_reached() -> None:
    chain, prot, ppos, shoulder = _setup()
    rng = np.random.default_rng(0)
    m = 50
    d = rng.normal(size=(m, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    targets = shoulder + d * rng.uniform(0.15, 0.55, size=(m, 1))  # arm length 0.6
    q = chain.solve(targets, np.repeat(prot, m, 0), np.repeat(ppos, m, 0), np.zeros((m, 2, 3)))
    eff, *_ = chain.effector_and_jacobian(q, np.repeat(prot, m, 0), np.repeat(ppos, m, 0))
    # the pull towards q_ref costs at most a few millimetres (0.5% of the arm) even for a folded arm
    assert np.abs(eff - targets).max() < 3e-3


def test_full_extension_is_robust() -> None:
    chain, prot, ppos, shoulder = _setup()
    # beyond reach (1.5x the arm), exactly at reach, and a hair inside: finite angles, arm points at target
    direction = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    targets = shoulder + np.outer([0.9, 0.6, 0.5999], direction)
    m = len(targets)
    q = chain.solve(targets, np.repeat(prot, m, 0), np.repeat(ppos, m, 0), np.zeros((m, 2, 3)))
    assert np.all(np.isfinite(q))
    eff, *_ = chain.effector_and_jacobian(q, np.repeat(prot, m, 0), np.repeat(ppos, m, 0))
    pointing = (eff - shoulder) / np.linalg.norm(eff - shoulder, axis=1, keepdims=True)
    assert np.all(pointing @ direction > 0.999)


def test_answer_does_not_depend_on_the_warm_start() -> None:
    chain, prot, ppos, shoulder = _setup()
    targets = shoulder + np.array([[0.2, -0.3, 0.3]])
    cold = chain.solve(targets, prot, ppos, np.zeros((1, 2, 3)))
    warm = chain.solve(targets, prot, ppos, np.zeros((1, 2, 3)), q_start=cold + 0.05)
    np.testing.assert_allclose(warm, cold, atol=1e-6)
    assert chain.iterations < 20


def _two_bone() -> tuple[TwoBoneIK, np.ndarray, np.ndarray, np.ndarray]:
    rig = conductor().rig
    solver = TwoBoneIK(rig, rig.ik_handles[0])
    rot, pos = forward_kinematics(rig, np.zeros((1, len(rig.joints), 3)))
    return solver, rot[:, solver.parent], pos[:, solver.parent], pos[0, solver.joints[0]]


def _effector(solver: TwoBoneIK, q: np.ndarray) -> np.ndarray:
    rig = conductor().rig
    angles = np.zeros((len(q), len(rig.joints), 3))
    angles[:, solver.joints] = q
    return forward_kinematics(rig, angles)[1][:, solver.effector]


def test_two_bone_ik_is_exact_and_keeps_the_preferred_swivel() -> None:
    solver, prot, ppos, shoulder = _two_bone()
    rng = np.random.default_rng(4)
    m = 300
    d = rng.normal(size=(m, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    targets = shoulder + d * rng.uniform(0.02, 0.6, size=(m, 1))
    q_ref = np.zeros((m, 2, 3))
    q_ref[:, 1, 1] = -0.6
    q = solver.solve(targets, np.repeat(prot, m, 0), np.repeat(ppos, m, 0), q_ref)
    np.testing.assert_allclose(_effector(solver, q), targets, atol=1e-12)
    # a target on the preferred pose's own effector leaves the pose as it is
    own = _effector(solver, q_ref[:1])
    np.testing.assert_allclose(solver.solve(own, prot, ppos, q_ref[:1]), q_ref[:1], atol=1e-9)


def test_two_bone_ik_out_of_reach_points_straight_and_moves_continuously() -> None:
    solver, prot, ppos, shoulder = _two_bone()
    # sweep the target through full extension and beyond: angles stay continuous, the arm straightens
    reach = np.linspace(0.4, 0.9, 201)
    direction = np.array([0.2, -0.4, 0.9]) / np.linalg.norm([0.2, -0.4, 0.9])
    targets = shoulder + reach[:, None] * direction
    m = len(targets)
    q_ref = np.zeros((m, 2, 3))
    q_ref[:, 1, 1] = -0.6
    q = solver.solve(targets, np.repeat(prot, m, 0), np.repeat(ppos, m, 0), q_ref)
    assert np.all(np.isfinite(q))
    assert np.abs(np.diff(q, axis=0)).max() < 0.2  # no flips
    eff = _effector(solver, q)
    far = reach > 0.6
    np.testing.assert_allclose(np.linalg.norm(eff[far] - shoulder, axis=1), 0.6, atol=1e-9)
    pointing = (eff - shoulder) / np.linalg.norm(eff - shoulder, axis=1, keepdims=True)
    assert np.all(pointing @ direction > 1 - 1e-9)
