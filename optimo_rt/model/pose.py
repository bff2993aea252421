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


def root_positions(scene: Scene, times: FloatArray) -> FloatArray:
    """Offsets (T, J, 3) at frames ``times``: a root's translation channels where it has them."""
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    out = np.broadcast_to(scene.rig.offsets(), (len(t), len(scene.rig.joints), 3)).copy()
    for i, j in enumerate(scene.rig.joints):
        if j.translation is not None:
            for axis in range(3):
                out[:, i, axis] = j.translation[axis].evaluate(t)[0]
    return out


def world_matrices(scene: Scene, angles: FloatArray, times: FloatArray | None = None) -> FloatArray:
    """4x4 world transforms (T, J, 4, 4) of every joint for angles (T, J, 3), in scene units; with the
    frames ``times`` (T,), roots with translation channels travel as those say."""
    rot, pos = forward_kinematics(scene.rig, angles)
    if times is not None:
        moved = root_positions(scene, times) - scene.rig.offsets()
        pos = pos.copy()
        for i, j in enumerate(scene.rig.joints):
            if j.translation is not None:
                below = _subtree(scene, i)
                pos[:, below] += moved[:, i][:, None, :]
    m = np.zeros((*rot.shape[:2], 4, 4))
    m[..., :3, :3] = rot
    m[..., :3, 3] = pos
    m[..., 3, 3] = 1.0
    return m


def _subtree(scene: Scene, root: int) -> list[int]:
    out = [root]
    for k in range(root + 1, len(scene.rig.joints)):
        if scene.rig.joints[k].parent in out:
            out.append(k)
    return out
