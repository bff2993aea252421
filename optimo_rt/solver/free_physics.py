"""A free root's physics as weighted squares at the cost's nodes: torques net of contact, the residual
root wrench, foot sliding, feet below the ground.

With ``root: free`` nothing holds the free body (:func:`optimo_rt.model.rig.free_body`): its translation
and rotation curves, and every translating joint below it, are degrees of freedom of MuJoCo's model
(slides and hinges, :class:`optimo_rt.solver.root_wrench.RootWrenchModel`). Per node:

- the residual root wrench w = [dL_G/dt ; m (c'' - g)] about the free subtree's centre of mass G;
- the contact forces: at the contact points active at that node (their schedule), the cheapest forces
  inside each point's friction pyramid that explain w (:mod:`optimo_rt.solver.contact_forces`), in units
  of the weight m|g| and the moment's of the weight times the character's height h;
- rows, each a residual r whose square the cost sums with the node's quadrature weight:
  ``torque``: every hinge below the free body, the inverse dynamics' torque less the contact forces'
  relief J_c^T f (N m); ``residual``: [(M - M_c) / (m|g| h) ; (F - F_c) / (m|g|)], what the contacts
  cannot explain; ``sliding``: each active contact point's velocity along the ground, per second in
  units of h; ``ground``: how far each contact point is below the ground, in units of h (0 above it);
  ``traj``: the joints' world positions (m), for the trajectory term.

Derivatives: forward differences of MuJoCo's passes by each moved degree of freedom's angle (or
position), rate and acceleration, the contact forces re-solved on the edges free at the solution
(the NNLS solution's own smooth piece). Holding the forces fixed (variable projection) would be exact
for the residual's rows alone, which the forces minimize, not for the torques they relieve: measured,
it missed the gradient by 10-20 % against central differences of the cost. Velocity and acceleration
steps reuse the earlier stages; the rows are linear in accelerations.

Contact points fixed to a leaf joint (which carries no body) ride on its parent's body at the leaf's
offset plus their own, the leaf's own rotation left out (it carries no mass either).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.contacts import up_vector
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.scene import Scene
from optimo_rt.solver.contact_forces import forces_on, pyramid_edges, solve_contact_forces, wrench_columns
from optimo_rt.solver.root_wrench import RootWrenchModel

ROW_GROUPS = ("torque", "residual", "sliding", "ground", "traj")
STEP_POSITION = 1e-7  # rad or m
STEP_VELOCITY = 1e-6  # rad/s or m/s
STEP_ACCELERATION = 1.0  # rad/s^2 or m/s^2: the rows are linear in accelerations


@dataclass(frozen=True)
class ContactPoints:
    """Contact points as arrays: the joint each is fixed to, its offset in that joint's frame (scene
    units), which nodes it is active at, the ground's height along -g (scene units), the friction."""

    joints: NDArray[np.intp]  # (K,)
    offsets: FloatArray  # (K, 3)
    active: NDArray[np.bool_]  # (N, K)
    ground: float = 0.0
    friction: float = 0.8

    @staticmethod
    def none(nodes: int) -> ContactPoints:
        return ContactPoints(np.zeros(0, dtype=np.intp), np.zeros((0, 3)), np.zeros((nodes, 0), dtype=bool))

    @staticmethod
    def scheduled(
        joints: Sequence[int],
        offsets: Sequence[tuple[float, float, float]],
        schedule: Sequence[Sequence[tuple[float, float]]],
        times: FloatArray,
        ground: float = 0.0,
        friction: float = 0.8,
    ) -> ContactPoints:
        """Points active at the nodes ``times`` (frames) inside one of their (start, end) intervals."""
        active = np.zeros((len(times), len(joints)), dtype=bool)
        for k, intervals in enumerate(schedule):
            for start, end in intervals:
                active[:, k] |= (times >= start) & (times <= end)
        return ContactPoints(
            np.asarray(joints, dtype=np.intp).reshape(-1),
            np.asarray(offsets, dtype=np.float64).reshape(-1, 3),
            active,
            float(ground),
            float(friction),
        )


def scene_contacts(scene: Scene, times: FloatArray) -> ContactPoints:
    """The scene's contact points (``Settings.contacts``) and their schedule at the nodes ``times``
    (frames)."""
    c = scene.settings.contacts
    names = scene.rig.names
    return ContactPoints(
        np.array([names.index(p.joint) for p in c.points], dtype=np.intp),
        np.array([p.offset for p in c.points], dtype=np.float64).reshape(-1, 3),
        c.active(np.asarray(times, dtype=np.float64)) > 0.5,
        c.ground_height,
        c.friction,
    )


@dataclass(frozen=True)
class PhysicsRows:
    """The raw rows of every node (N, R), unweighted, and the contact forces they were read with."""

    rows: FloatArray  # (N, R), groups as ``FreePhysics.groups`` slices them
    forces: FloatArray  # (N, K, 3) N, world axes
    edges: FloatArray  # (N, K * PYRAMID_EDGES) the forces in units of the weight along each edge
    positions: FloatArray  # (N, J, 3) m: the joints' world positions
    fallbacks: int  # nodes whose contact forces took the per-node solver


@dataclass(frozen=True)
class _Geometry:
    """What one chunk's positions fix: the centre of mass, the tree root's (MuJoCo's reference point
    for velocities and forces), joint positions, contact points, their wrench columns (N, 6, K E),
    each dof's world axis and anchor, each point's depth below the ground (in heights, <= 0)."""

    com: FloatArray
    origin: FloatArray
    positions: FloatArray
    points: FloatArray
    columns: FloatArray
    axis: FloatArray
    anchor: FloatArray
    below: FloatArray


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """a x b over the last axis (numpy's cross, without its axis handling)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


@dataclass(frozen=True)
class PhysicsJacobians:
    """Rows and their derivatives by the moved degrees of freedom D: (N, R, D, 3), last axis: by the
    value, the rate and the acceleration."""

    raw: PhysicsRows
    by_state: FloatArray


class FreePhysics:
    """The rows of a free root's physics for one scene and one set of nodes. Owns MuJoCo state: one per
    thread."""

    def __init__(
        self, scene: Scene, times: FloatArray, contacts: ContactPoints, copies: int | None = None
    ) -> None:
        self.scene = scene
        self.model = RootWrenchModel(scene, copies)
        wm = self.model
        rig = scene.rig
        s = scene.settings
        self.times = np.asarray(times, dtype=np.float64)
        self.contacts = contacts
        self.up = up_vector(wm.gravity)
        self.height = rig.size() * s.meters_per_unit
        g = float(np.linalg.norm(s.gravity))
        self.weight = wm.mass * (g if g > 0.0 else 1.0)  # N (without gravity: the mass times 1 m/s^2)
        self.mpu = s.meters_per_unit
        m = wm.model
        nv = wm.nv
        # the torque rows: hinges of the joints below the free body
        parents = rig.parents()
        below = np.zeros(len(rig.joints), dtype=bool)
        for i in range(len(rig.joints)):
            k = parents[i]
            while k >= 0 and not below[i]:
                below[i] = k == wm.body
                k = parents[k]
        joint, axis = np.nonzero((wm.hinge >= 0) & below[:, None])
        self.torque_cols = wm.hinge[joint, axis]
        self.torque_joint, self.torque_axis = joint, axis
        # contact points: the body they ride on (copy 0) and their offset in its frame (m)
        k = len(contacts.joints)
        self._point_body = np.zeros((wm.copies, k), dtype=np.intp)
        self._point_offset = np.zeros((k, 3))
        offsets = rig.offsets() * s.meters_per_unit
        for p, j in enumerate(contacts.joints):
            j = int(j)
            carried = j if rig.children(j) else int(parents[j])
            extra = np.zeros(3) if carried == j else offsets[j]
            self._point_offset[p] = extra + np.asarray(contacts.offsets[p]) * s.meters_per_unit
            self._point_body[:, p] = wm.every[:, carried]
        # which degrees of freedom (copy 0) move each point: those of its body and its ancestors
        self._moves = np.zeros((k, nv), dtype=bool)
        for p in range(k):
            b = int(self._point_body[0, p])
            while b > 0:
                adr, num = int(m.body_dofadr[b]), int(m.body_dofnum[b])
                self._moves[p, adr : adr + num] = True
                b = int(m.body_parentid[b])
        self._slide_dof = m.jnt_type[m.dof_jntid[:nv]] == mujoco.mjtJoint.mjJNT_SLIDE
        self._dof_joint = np.asarray(m.dof_jntid)  # every copy's
        self._dof_body = np.asarray(m.dof_bodyid)
        self._roots = m.body_rootid[wm.bodies]
        self.edges = pyramid_edges(self.up, contacts.friction)
        joints = len(rig.joints)
        self.groups: dict[str, slice] = {}
        sizes = {
            "torque": len(self.torque_cols),
            "residual": 6,
            "sliding": 3 * k,
            "ground": k,
            "traj": 3 * joints,
        }
        at = 0
        for name in ROW_GROUPS:
            self.groups[name] = slice(at, at + sizes[name])
            at += sizes[name]
        self.width = at
        # joint positions: bodies, leaves on their parent's body, a lone body-less root where it is put
        self.bodied = wm.bodied
        self.leaves = wm.leaves
        self._leaf_offsets = offsets[self.leaves]
        bodied = np.zeros(joints, dtype=bool)
        bodied[self.bodied] = True
        self._fixed = np.flatnonzero(~bodied & (parents < 0))
        self._fixed_positions = offsets[self._fixed]

    # -- one chunk ---------------------------------------------------------------------------------
    def _stage(self, stage: int) -> None:
        """MuJoCo's passes from ``stage`` on (0: positions, 1: velocities, 2: accelerations)."""
        m, d = self.model.model, self.model.data
        if stage <= 0:
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
        if stage <= 1:
            mujoco.mj_comVel(m, d)
        mujoco.mj_rnePostConstraint(m, d)

    def _geometry(self, count: int, active: NDArray[np.bool_]) -> _Geometry:
        """What the loaded copies' positions fix (their positions stage), for :meth:`_read`."""
        wm, d = self.model, self.model.data
        nv = wm.nv
        bodies = wm.bodies[:count]
        com = np.asarray(d.subtree_com)[bodies].copy()
        origin = np.asarray(d.subtree_com)[self._roots[:count]].copy()
        xpos = np.asarray(d.xpos)
        xmat = np.asarray(d.xmat).reshape(-1, 3, 3)
        positions = self._positions(count, xpos, xmat)
        k = len(self.contacts.joints)
        if not k:
            empty = np.zeros((count, 0, 3))
            return _Geometry(
                com, origin, positions, empty, np.zeros((count, 6, 0)), empty, empty, np.zeros((count, 0))
            )
        body = self._point_body[:count]
        points = xpos[body] + np.einsum("ckij,kj->cki", xmat[body], self._point_offset)
        usable = np.repeat(active, len(self.edges), axis=1)
        columns = wrench_columns(points, com, self.edges, self.height) * usable[:, None, :]
        jid = self._dof_joint[: count * nv].reshape(count, nv)
        axis, anchor = np.asarray(d.xaxis)[jid], np.asarray(d.xanchor)[jid]  # (count, nv, 3)
        below = np.minimum(points @ self.up - self.contacts.ground * self.mpu, 0.0) / self.height
        return _Geometry(com, origin, positions, points, columns, axis, anchor, below)

    def _sliding(self, count: int, g: _Geometry, active: NDArray[np.bool_]) -> FloatArray:
        """(count, 3K): each active point's velocity along the ground, per second in heights."""
        if not len(self.contacts.joints):
            return np.zeros((count, 0))
        cvel = np.asarray(self.model.data.cvel)[self._point_body[:count]]  # [rot ; lin] at the root's com
        velocity = cvel[:, :, 3:] + _cross(cvel[:, :, :3], g.points - g.origin[:, None, :])
        along = velocity - np.einsum("ckx,x->ck", velocity, self.up)[:, :, None] * self.up
        return np.asarray((along * active[:, :, None]).reshape(count, -1) / self.height)

    def _read(
        self,
        count: int,
        edges: FloatArray | None,
        active: NDArray[np.bool_],
        g: _Geometry,
        sliding: FloatArray,
    ) -> tuple[FloatArray, FloatArray, FloatArray, int]:
        """Rows (count, R), forces (count, K, 3) and edge weights of the loaded copies, whose
        positions gave ``g`` and velocities ``sliding``; ``edges``: keep these free edges, re-solved
        (None: solve the contact problem)."""
        wm, d = self.model, self.model.data
        nv, copies = wm.nv, wm.copies
        cfrc = np.asarray(d.cfrc_int)
        # generalized forces: each dof's motion axis against its body's interaction force
        tau = np.einsum("ij,ij->i", np.asarray(d.cdof), cfrc[self._dof_body]).reshape(copies, nv)[:count]
        wrench = cfrc[wm.bodies[:count]]
        force = wrench[:, 3:]
        moment = wrench[:, :3] + _cross(g.origin - g.com, force)
        target = np.concatenate([moment / (self.weight * self.height), force / self.weight], axis=1)
        rows = np.empty((count, self.width))
        k = len(self.contacts.joints)
        forces = np.zeros((count, k, 3))
        fallbacks = 0
        if k:
            if edges is None:
                usable = np.repeat(active, len(self.edges), axis=1)
                edges, fallbacks = solve_contact_forces(g.columns, target, usable)
            else:  # the same free edges, re-solved: the forces' derivatives on that piece
                edges = forces_on(g.columns, target, edges > 0.0)
            target = target - np.einsum("cre,ce->cr", g.columns, edges)
            forces = self.weight * np.einsum("cke,ex->ckx", edges.reshape(count, k, -1), self.edges)
            # the contact forces' relief J_c^T f on every dof that moves a point: for a hinge
            # axis . sum_k (p_k - anchor) x f_k, for a slide axis . sum_k f_k, over the points it moves
            moves = self._moves.astype(np.float64)  # (K, nv)
            turning = np.einsum("kv,ckx->cvx", moves, _cross(g.points, forces))
            pushing = np.einsum("kv,ckx->cvx", moves, forces)
            turn = np.einsum("cvx,cvx->cv", g.axis, turning - _cross(g.anchor, pushing))
            push = np.einsum("cvx,cvx->cv", g.axis, pushing)
            tau = tau - np.where(self._slide_dof[None, :], push, turn)
        else:
            edges = np.zeros((count, 0))
        rows[:, self.groups["torque"]] = tau[:, self.torque_cols]
        rows[:, self.groups["residual"]] = target
        rows[:, self.groups["sliding"]] = sliding
        rows[:, self.groups["ground"]] = g.below
        rows[:, self.groups["traj"]] = g.positions.reshape(count, -1)
        return rows, forces, edges, fallbacks

    def _positions(self, count: int, xpos: FloatArray, xmat: FloatArray) -> FloatArray:
        wm = self.model
        joints = len(self.scene.rig.joints)
        out = np.empty((count, joints, 3))
        every = wm.every[:count]
        out[:, self.bodied] = xpos[every[:, self.bodied]]
        if len(self.leaves):
            parent = every[:, self.scene.rig.parents()[self.leaves]]
            out[:, self.leaves] = xpos[parent] + np.einsum("clij,lj->cli", xmat[parent], self._leaf_offsets)
        out[:, self._fixed] = self._fixed_positions
        return out

    def _load(self, state: tuple[FloatArray, FloatArray, FloatArray], start: int) -> int:
        wm, d = self.model, self.model.data
        count = min(wm.copies, len(state[0]) - start)
        for target, source in zip((d.qpos, d.qvel, d.qacc), state, strict=True):
            view = target.reshape(wm.copies, wm.nv)
            view[:count] = source[start : start + count]
            view[count:] = 0.0
        return count

    # -- all nodes ---------------------------------------------------------------------------------
    def rows(self, state: tuple[FloatArray, FloatArray, FloatArray]) -> PhysicsRows:
        """The raw rows at the nodes' states (qpos, qvel, qacc: (N, nv), RootWrenchModel's order)."""
        n = len(state[0])
        out = np.empty((n, self.width))
        forces = np.empty((n, len(self.contacts.joints), 3))
        edges = np.empty((n, len(self.contacts.joints) * len(self.edges)))
        positions = np.empty((n, len(self.scene.rig.joints), 3))
        fallbacks = 0
        for start in range(0, n, self.model.copies):
            count = self._load(state, start)
            rows = slice(start, start + count)
            self._stage(0)
            active = self.contacts.active[rows]
            g = self._geometry(count, active)
            out[rows], forces[rows], edges[rows], fb = self._read(
                count, None, active, g, self._sliding(count, g, active)
            )
            positions[rows] = g.positions
            fallbacks += fb
        return PhysicsRows(out, forces, edges, positions, fallbacks)

    def jacobians(
        self,
        state: tuple[FloatArray, FloatArray, FloatArray],
        dofs: NDArray[np.intp],
        rows: slice | None = None,
        checkpoint: Callable[[], None] | None = None,
    ) -> PhysicsJacobians:
        """Rows of the nodes ``rows`` (default: all) and their derivatives by each degree of freedom of
        ``dofs`` (columns of the state), the contact forces re-solved on their free edges."""
        lo = 0 if rows is None else rows.start
        hi = len(state[0]) if rows is None else rows.stop
        part = tuple(a[lo:hi] for a in state)
        n, k = hi - lo, len(dofs)
        out = np.empty((n, self.width))
        by = np.empty((n, self.width, k, 3))
        kc = len(self.contacts.joints)
        forces, edges = np.empty((n, kc, 3)), np.empty((n, kc * len(self.edges)))
        positions = np.empty((n, len(self.scene.rig.joints), 3))
        fallbacks = 0
        wm, d = self.model, self.model.data
        views = [a.reshape(wm.copies, wm.nv) for a in (d.qpos, d.qvel, d.qacc)]
        steps = (STEP_POSITION, STEP_VELOCITY, STEP_ACCELERATION)
        for start, count in self._chunks(n):
            if checkpoint is not None:
                checkpoint()
            self._load((part[0], part[1], part[2]), start)
            at = slice(start, start + count)
            active = self.contacts.active[lo + start : lo + start + count]
            self._stage(0)
            g = self._geometry(count, active)
            sliding = self._sliding(count, g, active)
            base, forces[at], edges[at], fb = self._read(count, None, active, g, sliding)
            positions[at] = g.positions
            fallbacks += fb
            out[at] = base
            held = edges[at]
            for which in (2, 1, 0):  # accelerations first: the later stages stay valid until a rate moves
                view, h = views[which], steps[which]
                for i, dof in enumerate(dofs):
                    keep = view[:, dof].copy()
                    view[:, dof] = keep + h
                    self._stage(which)
                    moved = self._geometry(count, active) if which == 0 else g
                    slid = self._sliding(count, moved, active) if which <= 1 else sliding
                    by[at, :, i, which] = (self._read(count, held, active, moved, slid)[0] - base) / h
                    view[:, dof] = keep
                self._stage(which)
        return PhysicsJacobians(PhysicsRows(out, forces, edges, positions, fallbacks), by)

    def _chunks(self, n: int) -> Iterator[tuple[int, int]]:
        for start in range(0, n, self.model.copies):
            yield start, min(self.model.copies, n - start)
