"""Recursive Newton-Euler in numpy, with its adjoint (reverse mode), vectorized over samples and over the
joints of one tree depth.

The same physics as the MuJoCo model of :mod:`optimo_rt.solver.dynamics`: a body per joint carrying the
boxes of its bones, three hinges z, y, x at its origin (``R = R_parent Rz Ry Rx``), the root fixed to
the world, gravity as an acceleration of the world. Joints without children have no hinges and no mass.

``torque_vjp`` gives the torques and, for a seed ``g`` (N, nv) on them and optionally a seed on the
joints' world positions, ``g . d torque / d (q, qd, qdd)`` (plus the positions' part) for every hinge at
once: one forward and one reverse sweep, whatever the number of hinges. The cost's gradient needs just
that (``g`` is d cost / d torque), so a gradient costs a few torque evaluations instead of two model
passes per moved hinge. Every step of the reverse sweep is the transpose of one step of the forward
sweep, in reverse order; checked against central differences and against MuJoCo's torques in
tests/test_rnea.py.

Samples are processed in blocks so that the stored intermediates stay within ``BLOCK_BYTES``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.rig import BONE_WIDTH_M, Rig, bones

SeedFunction = Callable[[slice, FloatArray, FloatArray], tuple[FloatArray, FloatArray | None]]

# Hinges of a joint in the order they turn its frame, as Euler channels (0 = x, 1 = y, 2 = z).
HINGE_AXES = (2, 1, 0)
# The two other columns of a frame turned about each axis:
# col_i' = c col_i + s col_j, col_j' = c col_j - s col_i.
_PLANE = {2: (0, 1), 1: (2, 0), 0: (1, 2)}
BLOCK_BYTES = 128 << 20  # a block of samples: its stored intermediates and the sweeps' temporaries
_DOUBLES_PER_JOINT_SAMPLE = 220  # kept and temporary per joint and sample (measured peak: tracemalloc)


@dataclass(frozen=True)
class RigidBodies:
    """Mass, centre of mass and inertia (about the centre, body frame) of each joint's body."""

    mass: FloatArray  # (J,) kg
    com: FloatArray  # (J, 3) m, body frame
    inertia: FloatArray  # (J, 3, 3) kg m^2


def rigid_bodies(rig: Rig, meters_per_unit: float) -> RigidBodies:
    """Each joint's body: the boxes of the bones to its children (as the MuJoCo model's geoms)."""
    offsets = rig.offsets() * meters_per_unit
    joints = len(rig.joints)
    mass, com, inertia = np.zeros(joints), np.zeros((joints, 3)), np.zeros((joints, 3, 3))
    half = BONE_WIDTH_M / 2.0
    parts: dict[int, list[tuple[float, FloatArray, FloatArray]]] = {}
    for b in bones(rig, meters_per_unit):
        d = offsets[b.child] / b.length
        across = b.mass * ((2 * half) ** 2 + b.length**2) / 12.0
        along = b.mass * 2 * (2 * half) ** 2 / 12.0
        box = across * (np.eye(3) - np.outer(d, d)) + along * np.outer(d, d)
        parts.setdefault(b.joint, []).append((b.mass, offsets[b.child] / 2.0, box))
    for i, items in parts.items():
        m = sum(p[0] for p in items)
        c = sum(p[0] * p[1] for p in items) / m
        total = np.zeros((3, 3))
        for part_mass, centre, box in items:
            r = centre - c
            total += box + part_mass * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
        mass[i], com[i], inertia[i] = m, c, total
    return RigidBodies(mass, com, inertia)


# Vectors are stored components first, (..., 3, B), and frames (..., 3, 3, B) (row, column): the
# arithmetic then runs on contiguous rows of samples (2-5x faster than (..., B, 3) in numpy).


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross product over the component axis (-2) of (..., 3, B) arrays."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0, :], a[..., 1, :], a[..., 2, :]
    b0, b1, b2 = b[..., 0, :], b[..., 1, :], b[..., 2, :]
    np.multiply(a1, b2, out=out[..., 0, :])
    out[..., 0, :] -= a2 * b1
    np.multiply(a2, b0, out=out[..., 1, :])
    out[..., 1, :] -= a0 * b2
    np.multiply(a0, b1, out=out[..., 2, :])
    out[..., 2, :] -= a1 * b0
    return out


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """a . b over the component axis, kept as a length-1 axis for broadcasting."""
    return np.einsum("mib,mib->mb", a, b)[:, None, :]


def _mv(frame: FloatArray, v: FloatArray) -> FloatArray:
    return np.einsum("mijb,mjb->mib", frame, v)


def _mtv(frame: FloatArray, v: FloatArray) -> FloatArray:
    return np.einsum("mjib,mjb->mib", frame, v)


def _place(frame: FloatArray, local: FloatArray) -> FloatArray:
    """A constant body-frame vector per joint (m, 3) in the world: (m, 3, B)."""
    return np.einsum("mijb,mj->mib", frame, local)


def _outer(u: FloatArray, v: FloatArray) -> FloatArray:
    return u[:, :, None, :] * v[:, None, :, :]


def _turn(frame: FloatArray, axis: int, c: FloatArray, s: FloatArray) -> FloatArray:
    """``frame @ E_axis(q)`` for frames (m, 3, 3, B) and cos, sin (m, B)."""
    i, j = _PLANE[axis]
    out = frame.copy()
    fi, fj = frame[:, :, i, :], frame[:, :, j, :]
    cc, ss = c[:, None, :], s[:, None, :]
    out[:, :, i, :] = cc * fi + ss * fj
    out[:, :, j, :] = cc * fj - ss * fi
    return out


def _world_inertia(frame: FloatArray, inertia: FloatArray) -> Callable[[FloatArray], FloatArray]:
    """v -> R I R^T v, without forming the world inertia."""
    return lambda v: _mv(frame, np.einsum("mij,mjb->mib", inertia, _mtv(frame, v)))


@dataclass
class _Forward:
    """What the forward sweep keeps of one block for the reverse sweep (joints first; slot J = world)."""

    rot: FloatArray  # (J+1, 3, 3, B) final frame of each joint
    omega: FloatArray  # (J+1, 3, B)
    alpha: FloatArray  # (J+1, 3, B)
    acc: FloatArray  # (J+1, 3, B) linear acceleration of the joint's origin
    pos: FloatArray  # (J+1, 3, B)
    frames: FloatArray  # (J, 3, 3, 3, B) frame before each hinge
    omegas: FloatArray  # (J, 3, 3, B) angular velocity before each hinge
    reach: FloatArray  # (J, 3, B) parent origin -> joint origin, world
    force: FloatArray  # (J+1, 3, B) total force on the subtree
    moment: FloatArray  # (J+1, 3, B) total moment about the joint's origin
    cos: FloatArray  # (J, 3, B)
    sin: FloatArray  # (J, 3, B)
    com: FloatArray  # (J, 3, B) origin -> centre of mass of each body, world
    body_force: FloatArray  # (J, 3, B) m a_com of each body alone


class RecursiveNewtonEuler:
    """Joint torques (N, nv) in the hinge layout of :func:`optimo_rt.solver.dynamics.dof_layout`."""

    def __init__(
        self,
        rig: Rig,
        gravity: tuple[float, ...],
        meters_per_unit: float,
        column: NDArray[np.intp],
        nv: int,
    ) -> None:
        self.nv = nv
        joints = len(rig.joints)
        self.joints = joints
        # Joints are renumbered level by level (breadth first, children grouped by parent), so that the
        # joints of one depth are one contiguous slice and their parents are sorted.
        parents = rig.parents()
        order = _breadth_first(parents)
        self.order = np.array(order, dtype=np.intp)  # new -> rig joint
        new_of = np.empty(joints, dtype=np.intp)
        new_of[self.order] = np.arange(joints)
        old_parent = parents[self.order]
        self.parent = np.where(old_parent >= 0, new_of[np.maximum(old_parent, 0)], joints).astype(np.intp)
        depth = np.zeros(joints, dtype=np.intp)
        for k in range(joints):
            depth[k] = depth[self.parent[k]] + 1 if self.parent[k] < joints else 0
        bounds = np.searchsorted(depth, np.arange(int(depth.max()) + 2)) if joints else np.zeros(1, np.intp)
        self.levels = [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        # per level: its distinct parents and where each one's children start (for sums over children)
        self._groups = []
        for lv in self.levels:
            par = self.parent[lv]
            starts = np.flatnonzero(np.r_[True, par[1:] != par[:-1]])
            self._groups.append((par[starts], starts))
        self.offsets = (rig.offsets() * meters_per_unit)[self.order]
        b = rigid_bodies(rig, meters_per_unit)
        self.bodies = RigidBodies(b.mass[self.order], b.com[self.order], b.inertia[self.order])
        self.gravity = np.asarray(gravity, dtype=np.float64)
        # hinge k of joint i (k in HINGE_AXES order) -> its column, -1 where the joint has none
        self.hinge_col = np.stack([column[self.order, a] for a in HINGE_AXES], axis=1).reshape(joints, 3)
        self._has = self.hinge_col >= 0
        per_sample = max(1, (joints + 1) * _DOUBLES_PER_JOINT_SAMPLE * 8)
        self.block = max(16, BLOCK_BYTES // per_sample)
        self._positions = np.zeros((0, joints, 3))

    # -- layout -------------------------------------------------------------------------------------
    def _per_hinge(self, a: FloatArray) -> FloatArray:
        """(B, nv) -> (J, 3, B): each joint's hinges, zeros where it has none."""
        out = np.zeros((self.joints, 3, len(a)))
        out[self._has] = a[:, self.hinge_col[self._has]].T
        return out

    def _per_column(self, h: FloatArray) -> FloatArray:
        """(J, 3, B) -> (B, nv)."""
        out = np.zeros((h.shape[2], self.nv))
        out[:, self.hinge_col[self._has]] = h[self._has].T
        return out

    # -- sweeps -------------------------------------------------------------------------------------
    def _forward(self, q: FloatArray, qd: FloatArray, qdd: FloatArray) -> _Forward:
        n, joints, world = len(q), self.joints, self.joints
        qh, vh, ah = self._per_hinge(q), self._per_hinge(qd), self._per_hinge(qdd)
        cos, sin = np.cos(qh), np.sin(qh)
        rot = np.empty((joints + 1, 3, 3, n))
        rot[world] = np.eye(3)[:, :, None]
        omega, alpha = np.zeros((joints + 1, 3, n)), np.zeros((joints + 1, 3, n))
        acc, pos = np.zeros((joints + 1, 3, n)), np.zeros((joints + 1, 3, n))
        acc[world] = -self.gravity[:, None]
        frames = np.empty((joints, 3, 3, 3, n))
        omegas = np.empty((joints, 3, 3, n))
        reach = np.empty((joints, 3, n))
        com, body_force = np.empty((joints, 3, n)), np.empty((joints, 3, n))
        force, moment = np.zeros((joints + 1, 3, n)), np.zeros((joints + 1, 3, n))
        b = self.bodies
        for idx in self.levels:
            p = self.parent[idx]
            frame, w, a = rot[p], omega[p], alpha[p]
            r = _place(frame, self.offsets[idx])
            reach[idx] = r
            pos[idx] = pos[p] + r
            acc[idx] = acc[p] + cross(a, r) + cross(w, cross(w, r))
            for k, axis in enumerate(HINGE_AXES):
                frames[idx, k] = frame
                omegas[idx, k] = w
                ax = frame[:, :, axis, :]
                v = vh[idx, k][:, None, :]
                a = a + ax * ah[idx, k][:, None, :] + cross(w, ax) * v
                w = w + ax * v
                frame = _turn(frame, axis, cos[idx, k], sin[idx, k])
            rot[idx], omega[idx], alpha[idx] = frame, w, a
            rc = _place(frame, b.com[idx])
            com[idx] = rc
            a_com = acc[idx] + cross(a, rc) + cross(w, cross(w, rc))
            world_inertia = _world_inertia(frame, b.inertia[idx])
            f = b.mass[idx][:, None, None] * a_com
            body_force[idx] = f
            force[idx] = f
            moment[idx] = world_inertia(a) + cross(w, world_inertia(w)) + cross(rc, f)
        for level in range(len(self.levels) - 1, -1, -1):
            idx = self.levels[level]
            _add_to_parents(force, self._groups[level], force[idx])
            _add_to_parents(moment, self._groups[level], moment[idx] + cross(reach[idx], force[idx]))
        return _Forward(
            rot, omega, alpha, acc, pos, frames, omegas, reach, force, moment, cos, sin, com, body_force
        )

    def _axes(self, fw: _Forward) -> FloatArray:
        """World axis of every hinge (J, 3, 3, B): hinge k turns about column HINGE_AXES[k] of the frame
        before it."""
        return np.stack([fw.frames[:, k, :, a, :] for k, a in enumerate(HINGE_AXES)], axis=1)

    def _torques(self, fw: _Forward) -> FloatArray:
        return self._per_column(np.einsum("jkib,jib->jkb", self._axes(fw), fw.moment[: self.joints]))

    def _reverse(
        self,
        fw: _Forward,
        qd: FloatArray,
        qdd: FloatArray,
        g: FloatArray,
        position_seed: FloatArray | None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Adjoints of q, qd, qdd (each (B, nv)) for the seed g (B, nv) on the torques and the seed
        (B, J, 3) on the joints' world positions."""
        joints, n = self.joints, g.shape[0]
        gh = self._per_hinge(g)
        vh, ah = self._per_hinge(qd), self._per_hinge(qdd)
        b = self.bodies
        axes = self._axes(fw)
        # torque readout tau = axis . moment
        moment_bar = np.zeros((joints + 1, 3, n))
        force_bar = np.zeros((joints + 1, 3, n))
        moment_bar[:joints] = np.einsum("jkb,jkib->jib", gh, axes)
        axis_bar = gh[:, :, None, :] * fw.moment[:joints, None]
        reach_bar = np.zeros((joints, 3, n))
        # subtree totals: F_p += F_i, M_p += M_i + r_i x F_i (reversed: parents first)
        for idx in self.levels[1:]:
            p = self.parent[idx]
            mp = moment_bar[p]
            moment_bar[idx] += mp
            force_bar[idx] += force_bar[p] + cross(mp, fw.reach[idx])
            reach_bar[idx] += cross(fw.force[idx], mp)
        rot_bar = np.zeros((joints + 1, 3, 3, n))
        omega_bar, alpha_bar = np.zeros((joints + 1, 3, n)), np.zeros((joints + 1, 3, n))
        acc_bar, pos_bar = np.zeros((joints + 1, 3, n)), np.zeros((joints + 1, 3, n))
        if position_seed is not None:
            pos_bar[:joints] = np.transpose(position_seed[:, self.order], (1, 2, 0))
        q_bar, qd_bar, qdd_bar = np.zeros((joints, 3, n)), np.zeros((joints, 3, n)), np.zeros((joints, 3, n))
        for level in range(len(self.levels) - 1, -1, -1):
            idx = self.levels[level]
            p = self.parent[idx]
            frame, w, a, r = fw.rot[idx], fw.omega[idx], fw.alpha[idx], fw.reach[idx]
            mass = b.mass[idx][:, None, None]
            inertia = b.inertia[idx]
            world_inertia = _world_inertia(frame, inertia)
            # the body: moment = I a + w x (I w) + rc x f, f = m a_com
            rc, f = fw.com[idx], fw.body_force[idx]
            mu = moment_bar[idx]
            f_bar = force_bar[idx] + cross(mu, rc)
            rc_bar = cross(f, mu)
            iw = world_inertia(w)
            a_bar = alpha_bar[idx] + world_inertia(mu)
            mu_w = cross(mu, w)
            w_bar = omega_bar[idx] + cross(iw, mu) + world_inertia(mu_w)
            a_com_bar = mass * f_bar
            acc_bar_i = acc_bar[idx] + a_com_bar
            a_bar = a_bar + cross(rc, a_com_bar)
            rc_bar = rc_bar + cross(a_com_bar, a)
            w_bar = w_bar + _centripetal_bar_w(w, rc, a_com_bar)
            rc_bar = rc_bar + _centripetal_bar_r(w, a_com_bar)
            # the world inertia's adjoint mu a^T + (mu x w) w^T, through R I R^T: for each rank-one
            # u v^T, R_bar += u (I R^T v)^T + v (I R^T u)^T
            frame_bar = rot_bar[idx] + _outer(rc_bar, b.com[idx][:, :, None])
            for u, v in ((mu, a), (mu_w, w)):
                frame_bar += _outer(u, np.einsum("mij,mjb->mib", inertia, _mtv(frame, v)))
                frame_bar += _outer(v, np.einsum("mij,mjb->mib", inertia, _mtv(frame, u)))
            # the hinges, last first
            for k in (2, 1, 0):
                axis = HINGE_AXES[k]
                before = fw.frames[idx, k]
                c, s = fw.cos[idx, k][:, None, :], fw.sin[idx, k][:, None, :]
                i, j = _PLANE[axis]
                after_i = c * before[:, :, i, :] + s * before[:, :, j, :]
                after_j = c * before[:, :, j, :] - s * before[:, :, i, :]
                bi, bj = frame_bar[:, :, i, :], frame_bar[:, :, j, :]
                q_bar[idx, k] = np.einsum("mib,mib->mb", bi, after_j) - np.einsum("mib,mib->mb", bj, after_i)
                turned = frame_bar.copy()
                turned[:, :, i, :] = c * bi - s * bj
                turned[:, :, j, :] = s * bi + c * bj
                ax, wk = axes[idx, k], fw.omegas[idx, k]
                v, acc_k = vh[idx, k][:, None, :], ah[idx, k][:, None, :]
                ax_bar = axis_bar[idx, k] + w_bar * v + a_bar * acc_k + v * cross(a_bar, wk)
                qd_bar[idx, k] = np.einsum("mib,mib->mb", w_bar, ax) + np.einsum(
                    "mib,mib->mb", cross(wk, ax), a_bar
                )
                qdd_bar[idx, k] = np.einsum("mib,mib->mb", a_bar, ax)
                w_bar = w_bar + v * cross(ax, a_bar)
                turned[:, :, axis, :] += ax_bar
                frame_bar = turned
            # the joint's origin: r = R_p o, pos = pos_p + r, acc = acc_p + a_p x r + w_p x (w_p x r)
            wp, ap = fw.omega[p], fw.alpha[p]
            r_bar = reach_bar[idx] + pos_bar[idx] + cross(acc_bar_i, ap) + _centripetal_bar_r(wp, acc_bar_i)
            group = self._groups[level]
            _add_to_parents(acc_bar, group, acc_bar_i)
            _add_to_parents(pos_bar, group, pos_bar[idx])
            _add_to_parents(alpha_bar, group, a_bar + cross(r, acc_bar_i))
            _add_to_parents(omega_bar, group, w_bar + _centripetal_bar_w(wp, r, acc_bar_i))
            _add_to_parents(rot_bar, group, frame_bar + _outer(r_bar, self.offsets[idx][:, :, None]))
        return self._per_column(q_bar), self._per_column(qd_bar), self._per_column(qdd_bar)

    # -- interface ----------------------------------------------------------------------------------
    def _blocks(self, n: int) -> range:
        return range(0, n, self.block)

    def torques(self, q: FloatArray, qd: FloatArray, qdd: FloatArray) -> FloatArray:
        """Torques (N, nv); ``positions()`` then gives the joints' world positions (N, J, 3)."""
        n = len(q)
        tau = np.empty((n, self.nv))
        pos = np.empty((n, self.joints, 3))
        for s in self._blocks(n):
            rows = slice(s, s + self.block)
            fw = self._forward(q[rows], qd[rows], qdd[rows])
            tau[rows] = self._torques(fw)
            pos[rows][:, self.order] = np.transpose(fw.pos[: self.joints], (2, 0, 1))
        self._positions = pos
        return tau

    def positions(self) -> FloatArray:
        return self._positions

    def torque_vjp(
        self,
        q: FloatArray,
        qd: FloatArray,
        qdd: FloatArray,
        seeds: SeedFunction,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Torques (N, nv), positions (N, J, 3) and the derivatives of the seeded sum by q, qd and qdd
        (each (N, nv)). The seeds come from each block's own torques and positions (the cost's are):
        ``seeds(rows, tau, positions) -> (seed on the torques (B, nv), seed on the positions or None)``."""
        n = len(q)
        tau = np.empty((n, self.nv))
        pos = np.empty((n, self.joints, 3))
        q_bar, qd_bar, qdd_bar = np.empty((n, self.nv)), np.empty((n, self.nv)), np.empty((n, self.nv))
        for s in self._blocks(n):
            rows = slice(s, min(s + self.block, n))
            fw = self._forward(q[rows], qd[rows], qdd[rows])
            tau[rows] = self._torques(fw)
            pos[rows][:, self.order] = np.transpose(fw.pos[: self.joints], (2, 0, 1))
            g, ps = seeds(rows, tau[rows], pos[rows])
            q_bar[rows], qd_bar[rows], qdd_bar[rows] = self._reverse(fw, qd[rows], qdd[rows], g, ps)
        self._positions = pos
        return tau, pos, q_bar, qd_bar, qdd_bar


def _centripetal_bar_w(w: FloatArray, r: FloatArray, out_bar: FloatArray) -> FloatArray:
    """d/dw of out_bar . (w x (w x r)) = out_bar . (w (w.r) - r |w|^2)."""
    return out_bar * _dot(w, r) + r * _dot(w, out_bar) - 2.0 * w * _dot(r, out_bar)


def _centripetal_bar_r(w: FloatArray, out_bar: FloatArray) -> FloatArray:
    """d/dr of out_bar . (w x (w x r))."""
    return w * _dot(w, out_bar) - out_bar * _dot(w, w)


def _breadth_first(parents: NDArray[np.intp]) -> list[int]:
    """Joints level by level; within a level, children grouped by parent in the parents' order."""
    children: list[list[int]] = [[] for _ in parents]
    level: list[int] = []
    for i, p in enumerate(parents):
        (children[p] if p >= 0 else level).append(i)
    out: list[int] = []
    while level:
        out.extend(level)
        level = [c for i in level for c in children[i]]
    return out


def _add_to_parents(
    total: FloatArray, group: tuple[NDArray[np.intp], NDArray[np.intp]], values: FloatArray
) -> None:
    """total[parent] += the sum of ``values`` over each parent's children (one level, grouped by parent)."""
    parents, starts = group
    total[parents] += np.add.reduceat(values, starts, axis=0)
