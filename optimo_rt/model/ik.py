"""Inverse kinematics for IK handles: the chain's Euler angles that put the end effector on its target.

Solved for all samples at once (batched damped least squares / Levenberg-Marquardt) on
``|p_ee(q) - target|^2 + lam * |q - q_ref|^2``. The small pull towards the chain's own channel values
``q_ref`` makes a redundant chain's answer unique and keeps it well-posed at full extension, where an
unreachable target leaves the arm pointing at it instead of flailing. Warm starts (the previous
answer per sample) make repeated solves cheap; convergence is tight, so the answer does not depend
on the start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.rig import IKHandle, Rig, euler_xyz

_MAX_ITERATIONS = 100


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross product over the last axis, broadcasting (``np.cross`` costs more in its bookkeeping)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


_STEP_TOL = 1e-9  # radians: below this, steps are lost in rounding
_REG_FRACTION = 0.003  # lam = (fraction * chain length)^2 per rad^2


class IKChain:
    def __init__(self, rig: Rig, handle: IKHandle) -> None:
        self.handle = handle
        self.joints = rig.chain(handle)
        self.effector = rig.index(handle.end_effector)
        offsets = rig.offsets()
        self.parent = rig.joints[self.joints[0]].parent
        self.offsets = offsets[self.joints]  # (c, 3): each chain joint's offset from its parent
        self.effector_offset = offsets[self.effector]
        length = float(np.linalg.norm(self.offsets[1:], axis=1).sum() + np.linalg.norm(self.effector_offset))
        self.lam = (_REG_FRACTION * max(length, 1e-6)) ** 2
        self.iterations = 0  # of the last solve, for benchmarks and tests
        # Hinge order from the chain root outwards: joint by joint, and z, y, x inside a joint (R = Rz Ry Rx).
        rank = np.array([3 * k + (2 - axis) for k in range(len(self.joints)) for axis in range(3)])
        self._proximal = rank[:, None] <= rank[None, :]

    def effector_and_jacobian(
        self, q: FloatArray, parent_rot: FloatArray, parent_pos: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """End-effector positions (M, 3), Jacobians (M, 3, 3c), hinge axes and levers (M, 3c, 3).

        Axes and levers are in q's layout (joint by joint, channels x, y, z); a lever runs from the
        hinge's joint to the end effector.
        """
        m, c = q.shape[0], q.shape[1]
        rot = parent_rot
        pos = parent_pos
        joint_pos = np.empty((m, c, 3))
        axes = np.empty((m, c, 3, 3))  # world axis of each hinge, indexed by channel x, y, z
        for k in range(c):
            pos = pos + np.einsum("mij,j->mi", rot, self.offsets[k])
            joint_pos[:, k] = pos
            ang = q[:, k]
            rz = euler_xyz(np.stack([np.zeros(m), np.zeros(m), ang[:, 2]], axis=-1))
            ry = euler_xyz(np.stack([np.zeros(m), ang[:, 1], np.zeros(m)], axis=-1))
            axes[:, k, 2] = rot[:, :, 2]
            r_z = rot @ rz
            axes[:, k, 1] = r_z[:, :, 1]
            axes[:, k, 0] = (r_z @ ry)[:, :, 0]
            rot = rot @ euler_xyz(ang)
        effector = pos + np.einsum("mij,j->mi", rot, self.effector_offset)
        lever = np.broadcast_to(effector[:, None, None, :] - joint_pos[:, :, None, :], (m, c, 3, 3))
        axes_f = axes.reshape(m, 3 * c, 3)
        lever_f = lever.reshape(m, 3 * c, 3)
        jac = cross(axes_f, lever_f).transpose(0, 2, 1)
        return effector, jac, axes_f, lever_f

    def residual_curvature(self, r: FloatArray, axes: FloatArray, lever: FloatArray) -> FloatArray:
        """sum_i r_i d2p_i/dq_a dq_b (M, D, D): the second-order part of the Newton Hessian.

        For hinge a proximal to (or equal to) b: d2p/dq_a dq_b = (a_a x a_b) x l_b + a_b x (a_a x l_b).
        """
        aa = axes[:, :, None, :]
        ab = axes[:, None, :, :]
        lb = lever[:, None, :, :]
        second = cross(cross(aa, ab), lb) + cross(ab, cross(aa, lb))
        s = np.einsum("mk,mabk->mab", r, second)
        return np.where(self._proximal, s, s.transpose(0, 2, 1))

    def solve(
        self,
        target: FloatArray,
        parent_rot: FloatArray,
        parent_pos: FloatArray,
        q_ref: FloatArray,
        q_start: FloatArray | None = None,
    ) -> FloatArray:
        """Chain angles (M, c, 3) reaching ``target`` (M, 3); ``q_ref`` (M, c, 3) is the preferred pose."""
        m, c = q_ref.shape[0], q_ref.shape[1]
        q = (q_ref if q_start is None else q_start).reshape(m, 3 * c).copy()
        ref = q_ref.reshape(m, 3 * c)
        mu = np.full(m, 1e-3)
        eye = np.eye(3 * c)

        def objective(qf: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
            eff, jac, axes, lever = self.effector_and_jacobian(qf.reshape(m, c, 3), parent_rot, parent_pos)
            r = eff - target
            f = np.einsum("mi,mi->m", r, r) + self.lam * np.einsum("mi,mi->m", qf - ref, qf - ref)
            # Newton Hessian (halved): J^T J + sum_i r_i d2p_i + lam I
            gauss = np.einsum("mij,mik->mjk", jac, jac) + self.lam * eye
            hess = gauss + self.residual_curvature(r, axes, lever)
            grad = np.einsum("mij,mi->mj", jac, r) + self.lam * (qf - ref)
            return f, grad, hess, gauss

        f, g, hess, gauss = objective(q)
        it = 0
        for it in range(1, _MAX_ITERATIONS + 1):  # noqa: B007
            # Newton where its Hessian is positive definite (near the answer: quadratic convergence),
            # Gauss-Newton elsewhere (always descends); both damped by mu.
            h = hess + mu[:, None, None] * eye
            try:
                np.linalg.cholesky(h)
            except np.linalg.LinAlgError:
                definite = np.linalg.eigvalsh(hess)[:, 0] > 0.5 * self.lam
                h = np.where(definite[:, None, None], hess, gauss) + mu[:, None, None] * eye
            step = -np.linalg.solve(h, g[..., None])[..., 0]
            q_new = q + step
            f_new, g_new, hess_new, gauss_new = objective(q_new)
            better = f_new <= f
            q = np.where(better[:, None], q_new, q)
            f = np.where(better, f_new, f)
            g = np.where(better[:, None], g_new, g)
            hess = np.where(better[:, None, None], hess_new, hess)
            gauss = np.where(better[:, None, None], gauss_new, gauss)
            mu = np.where(better, np.maximum(mu * 0.1, 1e-12), mu * 10.0)
            if np.abs(step).max() < _STEP_TOL or (better & (np.abs(step).max(axis=1) < _STEP_TOL)).all():
                break
        self.iterations = it
        return q.reshape(m, c, 3)


def _axis_angle_matrix(axis: FloatArray, angle: FloatArray) -> FloatArray:
    """Rotation matrices (M, 3, 3) about unit axes (M, 3)."""
    m = axis.shape[0]
    k = np.zeros((m, 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = axis[:, 2], -axis[:, 1], axis[:, 0]
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def _unit(v: FloatArray, fallback: FloatArray) -> tuple[FloatArray, FloatArray]:
    norm = np.linalg.norm(v, axis=-1)
    ok = norm > 1e-12
    out = np.where(ok[:, None], v / np.where(ok, norm, 1.0)[:, None], fallback)
    return out, norm


# cos(rot_y) below which rot_x and rot_z are read as turning about one axis (gimbal lock): the general
# formula's error grows as 1e-16 / cos, the lock's as cos; both stay below 1e-8 rad at this bound
_LOCK = 1e-8


def _wrap(a: FloatArray) -> FloatArray:
    """Angles mapped into [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class _EulerSolutions:
    """The Euler XYZ readings of rotations (M, 3, 3): two solutions where rot_y is off +-90 deg; at the
    lock (``lock``), one line of them, ``rot_x - sign * rot_z = phase`` with ``sin(rot_y) = sign``."""

    first: FloatArray
    second: FloatArray
    lock: NDArray[np.bool_]
    sign: FloatArray
    phase: FloatArray

    @classmethod
    def of(cls, r: FloatArray) -> _EulerSolutions:
        cy = np.hypot(r[:, 2, 1], r[:, 2, 2])
        rx = np.arctan2(r[:, 2, 1], r[:, 2, 2])
        ry = np.arctan2(-r[:, 2, 0], cy)
        rz = np.arctan2(r[:, 1, 0], r[:, 0, 0])
        # Rz Ry(90) Rx: r01 = sin(x - z), r11 = cos(x - z); Rz Ry(-90) Rx: r01 = -sin(x + z), r11 = cos(x + z)
        sign = np.where(r[:, 2, 0] <= 0.0, 1.0, -1.0)
        phase = np.arctan2(sign * r[:, 0, 1], r[:, 1, 1])
        first = np.stack([rx, ry, rz], axis=-1)
        second = np.stack([rx + np.pi, np.pi - ry, rz + np.pi], axis=-1)
        return cls(first, second, cy < _LOCK, sign, phase)

    def locked(self, rows: NDArray[np.intp], near: FloatArray) -> FloatArray:
        """The solutions (R, 3) on the lock's line nearest ``near`` (R, 3) for locked ``rows``."""
        sign, phase = self.sign[rows], self.phase[rows]
        d = _wrap(phase - (near[:, 0] - sign * near[:, 2]))
        out = np.empty((len(rows), 3))
        out[:, 0] = near[:, 0] + d / 2.0
        out[:, 1] = near[:, 1] + _wrap(self.first[rows, 1] - near[:, 1])
        out[:, 2] = near[:, 2] - sign * d / 2.0
        return out


def euler_xyz_from_matrix(r: FloatArray, near: FloatArray) -> FloatArray:
    """Euler angles (M, 3) with ``Rz Ry Rx = r``: of the two solutions (and their 2 pi turns), the one
    nearest ``near``, so that curves of solved angles stay continuous. At rot_y = +-90 deg (where only
    rot_x -+ rot_z is defined) the nearest point of that line."""
    near = np.broadcast_to(np.asarray(near, dtype=np.float64), (len(r), 3))
    sol = _EulerSolutions.of(r)
    first = near + _wrap(sol.first - near)
    second = near + _wrap(sol.second - near)
    closer = np.sum((first - near) ** 2, axis=1) <= np.sum((second - near) ** 2, axis=1)
    out = np.where(closer[:, None], first, second)
    rows = np.flatnonzero(sol.lock)
    if len(rows):
        out[rows] = sol.locked(rows, near[rows])
    return out


def euler_xyz_track(r: FloatArray, start: FloatArray) -> FloatArray:
    """Euler angles (F, 3) of rotations (F, 3, 3) in sequence, each solution the nearest to the one
    before (the first: nearest ``start``): :func:`euler_xyz_from_matrix` along a track, both solutions
    computed at once and only the choice made frame by frame."""
    sol = _EulerSolutions.of(r)
    first, second, lock = sol.first.tolist(), sol.second.tolist(), sol.lock.tolist()
    out = np.empty((len(r), 3))
    near = [float(x) for x in start]
    two_pi = 2.0 * np.pi
    for f in range(len(r)):  # plain floats: a Python loop over numpy scalars is ten times slower
        if lock[f]:
            near = sol.locked(np.array([f]), np.array([near]))[0].tolist()
            out[f] = near
            continue
        a = [n + (c - n + np.pi) % two_pi - np.pi for c, n in zip(first[f], near, strict=True)]
        b = [n + (c - n + np.pi) % two_pi - np.pi for c, n in zip(second[f], near, strict=True)]
        da = sum((x - n) ** 2 for x, n in zip(a, near, strict=True))
        db = sum((x - n) ** 2 for x, n in zip(b, near, strict=True))
        near = a if da <= db else b
        out[f] = near
    return out


class TwoBoneIK:
    """Closed-form IK for a chain of two joints (shoulder and elbow, hip and knee).

    From the chain's preferred pose ``q_ref`` (its own channel values): the elbow bends about the
    axis normal to its two bones until the effector's distance matches the target's (law of cosines,
    straight when out of reach), then the shoulder swings by the smallest rotation that points the
    limb at the target. Exact when reachable, deterministic, no iterations; the swivel stays the
    animator's.
    """

    def __init__(self, rig: Rig, handle: IKHandle) -> None:
        self.handle = handle
        self.joints = rig.chain(handle)
        if len(self.joints) != 2:
            raise ValueError("TwoBoneIK needs a chain of exactly two joints")
        self.effector = rig.index(handle.end_effector)
        offsets = rig.offsets()
        self.parent = rig.joints[self.joints[0]].parent
        self.root_offset = offsets[self.joints[0]]
        self.upper = offsets[self.joints[1]]  # elbow in the shoulder's frame
        self.lower = offsets[self.effector]  # effector in the elbow's frame
        self.iterations = 0
        self._ref: tuple[FloatArray, tuple[FloatArray, ...]] | None = None

    def _prepared(self, q_ref: FloatArray) -> tuple[FloatArray, ...]:
        """What depends on the preferred pose only, kept while q_ref stays the same array."""
        if self._ref is not None and self._ref[0] is q_ref:
            return self._ref[1]
        m = q_ref.shape[0]
        up = np.broadcast_to(self.upper, (m, 3))
        r_elbow = euler_xyz(q_ref[:, 1])
        lower = r_elbow @ self.lower  # in the shoulder's frame
        fallback = np.broadcast_to(_perpendicular(self.upper), (m, 3))
        normal, _ = _unit(cross(up, lower), fallback)
        a, b = float(np.linalg.norm(self.upper)), float(np.linalg.norm(self.lower))
        cos_ref = np.einsum("mi,mi->m", up, lower) / max(a * b, 1e-300)
        phi_ref = np.arccos(np.clip(cos_ref, -1.0, 1.0))
        out = (up, r_elbow, normal, phi_ref, euler_xyz(q_ref[:, 0]))
        self._ref = (q_ref, out)
        return out

    def solve(
        self,
        target: FloatArray,
        parent_rot: FloatArray,
        parent_pos: FloatArray,
        q_ref: FloatArray,
        q_start: FloatArray | None = None,
    ) -> FloatArray:
        m = target.shape[0]
        up, r_elbow, normal, phi_ref, r_shoulder = self._prepared(q_ref)
        a, b = float(np.linalg.norm(self.upper)), float(np.linalg.norm(self.lower))
        shoulder = parent_pos + np.einsum("mij,j->mi", parent_rot, self.root_offset)
        to_target = np.einsum("mji,mj->mi", parent_rot, target - shoulder)  # in the parent's frame
        direction, dist = _unit(to_target, np.broadcast_to(self.upper / max(a, 1e-12), (m, 3)))
        cos_req = (dist * dist - a * a - b * b) / max(2.0 * a * b, 1e-300)
        phi_req = np.arccos(np.clip(cos_req, -1.0, 1.0))
        bend = _axis_angle_matrix(normal, phi_req - phi_ref)
        r_elbow_new = bend @ r_elbow
        limb = np.einsum("mij,mj->mi", r_shoulder, up + np.einsum("mij,j->mi", r_elbow_new, self.lower))
        limb_dir, _ = _unit(limb, direction)
        raw_axis = cross(limb_dir, direction)
        sin_swing = np.linalg.norm(raw_axis, axis=1)
        degenerate = sin_swing <= 1e-12  # limb along (or against) the target: any perpendicular axis
        if degenerate.any():
            raw_axis[degenerate] = _perpendicular_rows(limb_dir[degenerate])
        axis = raw_axis / np.where(degenerate, 1.0, sin_swing)[:, None]
        swing = np.arctan2(sin_swing, np.einsum("mi,mi->m", limb_dir, direction))
        r_shoulder_new = _axis_angle_matrix(axis, swing) @ r_shoulder
        # both joints' Euler angles in one pass
        both = euler_xyz_from_matrix(
            np.concatenate([r_shoulder_new, r_elbow_new]), np.concatenate([q_ref[:, 0], q_ref[:, 1]])
        )
        return np.stack([both[:m], both[m:]], axis=1)


def _perpendicular(v: FloatArray) -> FloatArray:
    helper = np.array([0.0, 0.0, 1.0]) if abs(v[2]) < 0.9 * np.linalg.norm(v) else np.array([1.0, 0.0, 0.0])
    p = np.cross(v, helper)
    return p / max(float(np.linalg.norm(p)), 1e-300)


def _perpendicular_rows(v: FloatArray) -> FloatArray:
    helper = np.where((np.abs(v[:, 2]) < 0.9)[:, None], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    p = cross(v, helper)
    return p / np.maximum(np.linalg.norm(p, axis=1), 1e-300)[:, None]


ChainSolver = IKChain | TwoBoneIK


def chain_solver(rig: Rig, handle: IKHandle) -> ChainSolver:
    """Closed form for two-joint chains, damped Newton for any other length."""
    if len(rig.chain(handle)) == 2:
        return TwoBoneIK(rig, handle)
    return IKChain(rig, handle)
