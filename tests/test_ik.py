from __future__ import annotations

import numpy as np

from optimo_rt.model.builtin import conductor
from optimo_rt.model.ik import IKChain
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
