"""The joint torques' derivatives by every hinge's angle, velocity and acceleration in closed form,
vectorized over samples: what the Gauss-Newton model needs, without differences of MuJoCo's model.

The same physics as :mod:`optimo_rt.solver.dynamics` and :mod:`optimo_rt.solver.rnea` (a body per joint
with children carrying its bones' boxes, hinges z, y, x at its origin, the root fixed to the world,
gravity as the world's acceleration), written in spatial algebra with every quantity in world
coordinates about the world origin: a hinge's axis is the twist S = (e, o x e) (e its world direction,
o the joint's origin), a body's velocity v and acceleration a are twists, its inertia a 6 x 6 matrix.
A hinge g's torque is tau_g = S_g . F_x(g), F_x the total wrench of the bodies past hinge g (its joint's
subtree: a joint's body comes after its three hinges).

Turning hinge h by dq rotates everything past it about S_h, so the derivatives need only composite
(subtree) sums of three kinds per joint: the inertia I^C, the wrench F and B^C = sum_b (I_b (v_b x) +
X(I_b v_b) - (v_b x*) I_b), where X(h) w = -w x* h (the velocity terms' linearization). With
w_h = S_h x v_h- and Y_h = -S_h x a_h- + w_h x v_h- (v_h-, a_h-: the motion of what hinge h turns
against), for hinges on one root-to-leaf path:

- h at or before g (x = g's subtree):  d tau_g / dq_h = S_g . (I^C Y_h + B^C w_h),
  d tau_g / dqd_h = -S_g . (B^C S_h + 2 I^C w_h),  d tau_g / dqdd_h = S_g . I^C S_h;
- h after g (x = h's subtree): the same with S_h x* F_x added to the angle's (g's axis stays put, the
  wrench turns).

Hinges on different branches do not interact (zero). Checked against differences of MuJoCo's torques,
against Pinocchio's analytic derivatives and against the finite-difference path it replaces, in
tests/test_torque_jacobians.py. A joint's world position moves with h as e_h x (p - o_h) when the joint
lies past h's joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.rig import Rig
from optimo_rt.solver.rnea import HINGE_AXES, rigid_bodies

_PLANE = {2: (0, 1), 1: (2, 0), 0: (1, 2)}  # columns a turn about each axis mixes (as rnea.py)


@dataclass(frozen=True)
class TorqueJacobians:
    """Torques, positions and their derivatives by the moved hinges D (``InverseDynamics.jacobians``)."""

    torque: FloatArray  # (N, nv)
    positions: FloatArray  # (N, J, 3) metres
    by_position: FloatArray  # (N, nv, D): d torque / d q_d
    by_velocity: FloatArray  # (N, nv, D): d torque / d qd_d
    by_acceleration: FloatArray  # (N, nv, D): d torque / d qdd_d (columns of the mass matrix)
    positions_by_position: FloatArray | None  # (N, J, 3, D): d positions / d q_d, when asked for


def _cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross product over the last axis (3)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _skew(a: FloatArray) -> FloatArray:
    """(..., 3) -> (..., 3, 3), [a]x b = a x b."""
    out = np.zeros((*a.shape, 3))
    out[..., 0, 1], out[..., 0, 2] = -a[..., 2], a[..., 1]
    out[..., 1, 0], out[..., 1, 2] = a[..., 2], -a[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -a[..., 1], a[..., 0]
    return out


def motion_cross(m: FloatArray, n: FloatArray) -> FloatArray:
    """Twist m x twist n, over the last axis (6: angular, then linear)."""
    w, v = m[..., :3], m[..., 3:]
    return np.concatenate([_cross3(w, n[..., :3]), _cross3(w, n[..., 3:]) + _cross3(v, n[..., :3])], axis=-1)


def force_cross(m: FloatArray, f: FloatArray) -> FloatArray:
    """Twist m x* wrench f (moment, then force)."""
    w, v = m[..., :3], m[..., 3:]
    return np.concatenate([_cross3(w, f[..., :3]) + _cross3(v, f[..., 3:]), _cross3(w, f[..., 3:])], axis=-1)


def _motion_cross_matrix(m: FloatArray) -> FloatArray:
    """(..., 6) -> (..., 6, 6): (m x)."""
    out = np.zeros((*m.shape, 6))
    w, v = _skew(m[..., :3]), _skew(m[..., 3:])
    out[..., :3, :3] = w
    out[..., 3:, 3:] = w
    out[..., 3:, :3] = v
    return out


def _wrench_linearization(h: FloatArray) -> FloatArray:
    """(..., 6) -> (..., 6, 6): X(h), X(h) w = -w x* h."""
    out = np.zeros((*h.shape, 6))
    n, f = _skew(h[..., :3]), _skew(h[..., 3:])
    out[..., :3, :3] = n
    out[..., :3, 3:] = f
    out[..., 3:, :3] = f
    return out


class ClosedFormJacobians:
    """The closed-form derivatives for one rig, in the hinge layout of
    :func:`optimo_rt.solver.dynamics.dof_layout` (``column[joint, axis]``, -1: no hinge)."""

    def __init__(
        self, rig: Rig, gravity: tuple[float, ...], meters_per_unit: float, column: NDArray[np.intp], nv: int
    ) -> None:
        parents = rig.parents()
        joints = len(rig.joints)
        self.nv = nv
        self.parents = parents
        self.offsets = rig.offsets() * meters_per_unit
        self.gravity = np.asarray(gravity, dtype=np.float64)
        b = rigid_bodies(rig, meters_per_unit)
        self.mass, self.com, self.inertia = b.mass, b.com, b.inertia
        # every parent before its children
        order: list[int] = []
        children: list[list[int]] = [[] for _ in range(joints)]
        stack = [i for i in reversed(range(joints)) if parents[i] < 0]
        for i, p in enumerate(parents):
            if p >= 0:
                children[p].append(i)
        while stack:
            i = stack.pop()
            order.append(i)
            stack.extend(reversed(children[i]))
        self.order = order
        depth = np.zeros(joints, dtype=np.intp)
        for i in order:
            depth[i] = depth[parents[i]] + 1 if parents[i] >= 0 else 0
        # the joints level by level (a level's parents all lie on earlier ones); slot J is the world
        self.levels = [np.flatnonzero(depth == d) for d in range(int(depth.max()) + 1)] if joints else []
        self.level_parent = [np.where(parents[lv] >= 0, parents[lv], joints) for lv in self.levels]
        bodied = np.array([bool(c) for c in children], dtype=bool)
        self.level_bodies = [lv[bodied[lv]] for lv in self.levels]
        # each level's hinges, z y x: their columns (nv: none, a zero column of the padded state)
        self.level_columns = [
            np.where(column[lv, axis] >= 0, column[lv, axis], nv) for lv in self.levels for axis in HINGE_AXES
        ]
        self.column = column
        # hinge -> (its joint, its place among the joint's hinges 0..2)
        joint_of = np.full(nv, -1, dtype=np.intp)
        place = np.full(nv, -1, dtype=np.intp)
        for i in range(joints):
            for k, axis in enumerate(HINGE_AXES):
                c = int(column[i, axis])
                if c >= 0:
                    joint_of[c], place[c] = i, k
        self.joint_of, self.place = joint_of, place
        # ancestor[i, j]: joint j is i or lies on the path from the root to i
        ancestor = np.zeros((joints, joints), dtype=bool)
        for i in order:
            ancestor[i, i] = True
            if parents[i] >= 0:
                ancestor[i] |= ancestor[parents[i]]
        self.ancestor = ancestor
        self.subtree = np.zeros((joints + 1, joints + 1))  # (i, b): b lies past i; row J (the world) empty
        self.subtree[:joints, :joints] = ancestor.T

    def _masks(self, dofs: NDArray[np.intp]) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(nv, D) 0/1: hinge h = dofs[d] at or before row g's hinge; after it; and (J, D): joint past
        h's joint (its position moves with h)."""
        jg, kg = self.joint_of[:, None], self.place[:, None]
        jh, kh = self.joint_of[dofs][None, :], self.place[dofs][None, :]
        same = jg == jh
        h_above = self.ancestor[jg, jh] & ~same  # h's joint a proper ancestor of g's
        g_above = self.ancestor[jh, jg] & ~same
        before = h_above | (same & (kh <= kg))
        after = g_above | (same & (kh > kg))
        joints = len(self.parents)
        past = self.ancestor[np.arange(joints)[:, None], jh] & (np.arange(joints)[:, None] != jh)
        return before.astype(np.float64), after.astype(np.float64), past.astype(np.float64)

    def coupled(self, dofs: NDArray[np.intp]) -> NDArray[np.bool_]:
        """(nv, D): whether hinge dofs[d] moves row g's torque (both on one root-to-leaf path)."""
        before, after, _ = self._masks(dofs)
        return np.asarray((before + after) > 0)

    def positions_coupled(self, dofs: NDArray[np.intp]) -> NDArray[np.bool_]:
        """(J, D): whether hinge dofs[d] moves joint j's position (j lies past the hinge's joint)."""
        return np.asarray(self._masks(dofs)[2] > 0)

    def evaluate(
        self, q: FloatArray, qd: FloatArray, qdd: FloatArray, dofs: NDArray[np.intp], positions: bool = False
    ) -> TorqueJacobians:
        """Torques, positions and their derivatives by the hinges ``dofs`` at (q, qd, qdd), each (N, nv)."""
        n, nv, joints = len(q), self.nv, len(self.parents)
        world = joints
        pad = np.zeros((n, 1))
        q, qd, qdd = (np.concatenate([x, pad], axis=1) for x in (q, qd, qdd))  # column nv: no hinge
        axis_twist = np.zeros((n, nv + 1, 6))  # S of every hinge
        v_before = np.zeros((n, nv + 1, 6))  # v_h-, a_h-
        a_before = np.zeros((n, nv + 1, 6))
        origin = np.zeros((n, joints + 1, 3))
        frame = np.zeros((n, joints + 1, 3, 3))
        frame[:, world] = np.eye(3)
        velocity = np.zeros((n, joints + 1, 6))
        accel = np.zeros((n, joints + 1, 6))
        accel[:, world, 3:] = -self.gravity
        comp_inertia = np.zeros((n, joints + 1, 6, 6))
        comp_b = np.zeros((n, joints + 1, 6, 6))
        wrench = np.zeros((n, joints + 1, 6))
        for level, (idx, par) in enumerate(zip(self.levels, self.level_parent, strict=True)):
            rot = frame[:, par]  # (n, L, 3, 3), a copy
            o = origin[:, par] + np.einsum("nlij,lj->nli", rot, self.offsets[idx])
            origin[:, idx] = o
            v, a = velocity[:, par], accel[:, par]
            for k, axis in enumerate(HINGE_AXES):
                c = self.level_columns[3 * level + k]
                e = rot[:, :, :, axis]
                s = np.concatenate([e, _cross3(o, e)], axis=-1)
                axis_twist[:, c], v_before[:, c], a_before[:, c] = s, v, a
                a = a + s * qdd[:, c, None] + motion_cross(v, s) * qd[:, c, None]
                v = v + s * qd[:, c, None]
                cs, sn = np.cos(q[:, c])[:, :, None], np.sin(q[:, c])[:, :, None]
                ci, cj = _PLANE[axis]
                fi, fj = rot[:, :, :, ci].copy(), rot[:, :, :, cj]
                rot[:, :, :, ci] = cs * fi + sn * fj
                rot[:, :, :, cj] = cs * fj - sn * fi
            frame[:, idx], velocity[:, idx], accel[:, idx] = rot, v, a
            own = self.level_bodies[level]
            if not len(own):
                continue
            # the bodies' spatial inertias about the world origin
            rot, v, a = frame[:, own], velocity[:, own], accel[:, own]
            m = self.mass[own][None, :, None, None]
            c_world = origin[:, own] + np.einsum("nlij,lj->nli", rot, self.com[own])
            inertia_c = rot @ self.inertia[own] @ np.swapaxes(rot, 2, 3)
            cx = _skew(c_world)
            body = np.zeros((n, len(own), 6, 6))
            body[:, :, :3, :3] = inertia_c - m * cx @ cx
            body[:, :, :3, 3:] = m * cx
            body[:, :, 3:, :3] = -m * cx
            body[:, :, 3:, 3:] = m * np.eye(3)
            momentum = np.einsum("nlij,nlj->nli", body, v)
            comp_inertia[:, own] = body
            wrench[:, own] = np.einsum("nlij,nlj->nli", body, a) + force_cross(v, momentum)
            # B = I (v x) - (v x*) I + X(I v) = M + M^T + X(I v), M = I (v x): I is symmetric
            turn = body @ _motion_cross_matrix(v)
            comp_b[:, own] = turn + np.swapaxes(turn, 2, 3) + _wrench_linearization(momentum)
        # subtree sums: composite[i] = sum of the bodies b past joint i (i on b's root path)
        subtree = self.subtree
        comp_inertia = (subtree @ comp_inertia.reshape(n, joints + 1, 36)).reshape(n, joints + 1, 6, 6)
        comp_b = (subtree @ comp_b.reshape(n, joints + 1, 36)).reshape(n, joints + 1, 6, 6)
        wrench = subtree @ wrench
        axis_twist, v_before, a_before = axis_twist[:, :nv], v_before[:, :nv], a_before[:, :nv]
        jg = self.joint_of
        torque = (axis_twist * wrench[:, jg]).sum(axis=2)
        # rows: P_g = I^C_x(g) S_g, Q_g = B^C_x(g)^T S_g
        rows_p = np.einsum("nhij,nhj->nhi", comp_inertia[:, jg], axis_twist)
        rows_q = np.einsum("nhji,nhj->nhi", comp_b[:, jg], axis_twist)
        # columns: the moved hinges
        s_h, v_h, a_h = axis_twist[:, dofs], v_before[:, dofs], a_before[:, dofs]
        w_h = motion_cross(s_h, v_h)
        y_h = -motion_cross(s_h, a_h) + motion_cross(w_h, v_h)
        jh = jg[dofs]
        inertia_h, b_h, wrench_h = comp_inertia[:, jh], comp_b[:, jh], wrench[:, jh]
        z_q = force_cross(s_h, wrench_h) + np.einsum("ndij,ndj->ndi", inertia_h, y_h)
        z_q += np.einsum("ndij,ndj->ndi", b_h, w_h)
        z_qd = -np.einsum("ndij,ndj->ndi", b_h, s_h) - 2.0 * np.einsum("ndij,ndj->ndi", inertia_h, w_h)
        z_qdd = np.einsum("ndij,ndj->ndi", inertia_h, s_h)
        before, after, past = self._masks(dofs)
        pq = np.concatenate([rows_p, rows_q], axis=2)  # (N, nv, 12)

        def joined(at_or_before: FloatArray, past_row: FloatArray) -> FloatArray:
            """(N, nv, D): the first where h is at or before g, the second where after (in place)."""
            at_or_before *= before
            past_row *= after
            at_or_before += past_row
            return at_or_before

        t_y, t_qd = np.concatenate([y_h, w_h], axis=2), np.concatenate([-2.0 * w_h, -s_h], axis=2)
        by_q = joined(pq @ t_y.transpose(0, 2, 1), axis_twist @ z_q.transpose(0, 2, 1))
        by_qd = joined(pq @ t_qd.transpose(0, 2, 1), axis_twist @ z_qd.transpose(0, 2, 1))
        by_qdd = joined(rows_p @ s_h.transpose(0, 2, 1), axis_twist @ z_qdd.transpose(0, 2, 1))
        pos = origin[:, :joints]  # a joint's origin is its world position
        pos_by_q = None
        if positions:  # a point p past hinge h moves as e_h x p + o_h x e_h (S_h's linear part)
            moved = -_skew(pos).reshape(n, 3 * joints, 3) @ s_h[:, :, :3].transpose(0, 2, 1)
            moved = moved.reshape(n, joints, 3, len(dofs))
            moved += s_h[:, None, :, 3:].transpose(0, 1, 3, 2)
            moved *= past[None, :, None, :]
            pos_by_q = moved
        return TorqueJacobians(torque, pos, by_q, by_qd, by_qdd, pos_by_q)
