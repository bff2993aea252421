"""Poses of a scene at arbitrary times: every joint's Euler angles (IK solved) and world transforms.

For display, rendering and export; the optimizer's hot path lives in :mod:`optimo_rt.solver.cost`.
"""

from __future__ import annotations

import numpy as np

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.ik import chain_solver
from optimo_rt.model.rig import forward_kinematics
from optimo_rt.model.scene import Scene


def pose_angles(scene: Scene, times: FloatArray) -> FloatArray:
    """Euler angles (T, J, 3) of every joint at frames ``times`` (T,), IK chains solved."""
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    rig = scene.rig
    angles = np.zeros((len(t), len(rig.joints), 3))
    for i, j in enumerate(rig.joints):
        for axis in range(3):
            angles[:, i, axis] = j.channels[axis].evaluate(t)[0]
    for h in rig.ik_handles:
        solver = chain_solver(rig, h)
        target = np.stack([c.evaluate(t)[0] for c in h.channels], axis=-1)
        if solver.parent >= 0:
            ancestors = []
            k = solver.parent
            while k >= 0:
                ancestors.append(k)
                k = rig.joints[k].parent
            rot, pos = forward_kinematics(rig, angles, sorted(ancestors))
            prot, ppos = rot[:, solver.parent], pos[:, solver.parent]
        else:
            prot, ppos = np.broadcast_to(np.eye(3), (len(t), 3, 3)), np.zeros((len(t), 3))
        angles[:, solver.joints] = solver.solve(target, prot, ppos, angles[:, solver.joints].copy())
    return angles


def world_matrices(scene: Scene, angles: FloatArray) -> FloatArray:
    """4x4 world transforms (T, J, 4, 4) of every joint for angles (T, J, 3), in scene units."""
    rot, pos = forward_kinematics(scene.rig, angles)
    m = np.zeros((*rot.shape[:2], 4, 4))
    m[..., :3, :3] = rot
    m[..., :3, 3] = pos
    m[..., 3, 3] = 1.0
    return m
