"""Poses of a scene at arbitrary times: every joint's Euler angles (IK solved) and world transforms.

For display, rendering and export; the optimizer's hot path lives in :mod:`optimo_rt.solver.cost`.
"""

from __future__ import annotations

import numpy as np

from optimo_rt.model.curves import KEY_WIDTH, FloatArray, T, V, sample_segments
from optimo_rt.model.ik import chain_solver
from optimo_rt.model.rig import forward_kinematics
from optimo_rt.model.scene import Scene


class JointSampler:
    """Every joint channel of a scene evaluated at once: the same arithmetic as ``Channel.evaluate``
    channel by channel (its segments solved in one :func:`sample_segments` pass), without numpy's
    per-call overhead for each of them (the Fox: 72 channels, ~15 ms a frame to show one pose)."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        channels = [j.channels[axis] for j in scene.rig.joints for axis in range(3)]
        self.constant = np.array([c.value if not c.animated else c.keys[0, V] for c in channels])
        curves = [i for i, c in enumerate(channels) if len(c.keys) >= 2]
        self.curves = np.array(curves, dtype=np.intp)
        keys = [np.asarray(channels[i].keys) for i in curves]
        widths = {k.shape[1] for k in keys}
        self.keys = np.concatenate(keys) if len(widths) == 1 else np.zeros((0, KEY_WIDTH))
        self.ok = len(widths) <= 1  # mixed widths (never from the readers): channel by channel
        counts = np.array([len(k) for k in keys], dtype=np.intp)
        self.first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
        self.last = self.first + counts - 1

    def angles(self, times: FloatArray) -> FloatArray:
        """Euler angles (T, J, 3) of every joint's own channels at frames ``times`` (no IK)."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64))
        joints = len(self.scene.rig.joints)
        if not self.ok:
            out = np.zeros((len(t), joints, 3))
            for i, j in enumerate(self.scene.rig.joints):
                for axis in range(3):
                    out[:, i, axis] = j.channels[axis].evaluate(t)[0]
            return out
        flat = np.broadcast_to(self.constant, (len(t), joints * 3)).copy()
        if len(self.curves):
            key_t = self.keys[:, T]
            t0, t1 = key_t[self.first], key_t[self.last]
            tt = np.broadcast_to(t[:, None], (len(t), len(self.curves)))
            # the segment holding each time within the channel's own keys (as segment_index finds it)
            seg = np.empty(tt.shape, dtype=np.intp)
            for c, (a, b) in enumerate(zip(self.first, self.last, strict=True)):
                seg[:, c] = a + np.clip(np.searchsorted(key_t[a : b + 1], t, side="right") - 1, 0, b - a - 1)
            value = np.where(tt >= t1, self.keys[self.last, V], self.keys[self.first, V])
            inside = (tt > t0) & (tt < t1)
            if inside.any():
                value[inside] = sample_segments(self.keys, seg[inside], tt[inside])[0]
            flat[:, self.curves] = value
        return flat.reshape(len(t), joints, 3)


def pose_angles(scene: Scene, times: FloatArray, sampler: JointSampler | None = None) -> FloatArray:
    """Euler angles (T, J, 3) of every joint at frames ``times`` (T,), IK chains solved (``sampler``:
    the scene's, kept by a caller that asks for many poses of one scene)."""
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    rig = scene.rig
    angles = (sampler if sampler is not None and sampler.scene is scene else JointSampler(scene)).angles(t)
    for h in rig.ik_handles:
        solver = chain_solver(rig, h)
        target = np.stack([c.evaluate(t)[0] for c in h.channels], axis=-1)
        if solver.parent >= 0:
            ancestors = []
            k = solver.parent
            while k >= 0:
                ancestors.append(k)
                k = rig.joints[k].parent
            rot, pos = forward_kinematics(rig, angles, sorted(ancestors), joint_offsets(scene, t))
            prot, ppos = rot[:, solver.parent], pos[:, solver.parent]
        else:
            prot, ppos = np.broadcast_to(np.eye(3), (len(t), 3, 3)), np.zeros((len(t), 3))
        angles[:, solver.joints] = solver.solve(target, prot, ppos, angles[:, solver.joints].copy())
    return angles


def joint_offsets(scene: Scene, times: FloatArray) -> FloatArray:
    """Each joint's position in its parent's frame (T, J, 3) at frames ``times``, scene units: its
    translation channels where it has them (a root's: its world position), else its offset."""
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    out = np.broadcast_to(scene.rig.offsets(), (len(t), len(scene.rig.joints), 3)).copy()
    for i, j in enumerate(scene.rig.joints):
        if j.translation is not None:
            for axis in range(3):
                out[:, i, axis] = j.translation[axis].evaluate(t)[0]
    return out


def world_matrices(scene: Scene, angles: FloatArray, times: FloatArray | None = None) -> FloatArray:
    """4x4 world transforms (T, J, 4, 4) of every joint for angles (T, J, 3), in scene units; with the
    frames ``times`` (T,), joints with translation channels move as those say, in their parent's frame."""
    offsets = None if times is None else joint_offsets(scene, times)
    rot, pos = forward_kinematics(scene.rig, angles, offsets=offsets)
    m = np.zeros((*rot.shape[:2], 4, 4))
    m[..., :3, :3] = rot
    m[..., :3, 3] = pos
    m[..., 3, 3] = 1.0
    return m
