"""Inverse dynamics with MuJoCo: an MJCF built from the rig, Newton-Euler (``mj_rne``) over all samples.

One MuJoCo body per joint, carrying the boxes of the bones to its children (10 cm x 10 cm, water
density); one hinge per Euler channel, listed z, y, x so that ``R = Rz Ry Rx`` and qpos/qvel/qacc are
the Euler angles and their time derivatives. The root is fixed to the world; no armature, damping,
springs, limits or contacts, so ``mj_rne``'s torque is the pure rigid-body joint torque (``mj_inverse``'s
``qfrc_inverse``, without the mass matrix's factorization, which nothing here needs).

Joints without children carry no bone and so need no torque: they get no hinges (their torque is 0)
and no body either (their world position is their parent body's frame applied to their offset), so
still leaf joints cost nothing: the fox tail with 200 leaf bones compiles the model of its 3 joints.

To keep Python out of the per-sample loop, the evaluation model holds a chunk of copies of the
character (all at the same place, contacts off): one ``mj_rne`` call computes a chunk of samples.
The chunk's size is fixed and MuJoCo's arena sized to it, so memory is linear in the samples.

Each instance owns its MjModel/MjData: create one per thread.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np
from numpy.typing import NDArray

from optimo_rt.errors import InputError
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.rig import BONE_WIDTH_M, Bone, Rig, bones
from optimo_rt.model.scene import Scene
from optimo_rt.solver import mujoco_warnings
from optimo_rt.solver.rnea import RecursiveNewtonEuler, SeedFunction
from optimo_rt.solver.torque_jacobians import ClosedFormJacobians, TorqueJacobians

mujoco_warnings.install()  # MuJoCo's warnings become Python warnings, not MUJOCO_LOG.TXT in the cwd

# Hinges per body in MJCF order, with the Euler channel (0 = x, 1 = y, 2 = z) each one drives.
_HINGE_ORDER = ((2, "0 0 1"), (1, "0 1 0"), (0, "1 0 0"))
# Slides of a translating joint (free-root models: :mod:`optimo_rt.solver.root_wrench`), x, y, z.
_SLIDE_ORDER = ((0, "1 0 0"), (1, "0 1 0"), (2, "0 0 1"))
# A body whose own bones have no length still needs a (negligible) mass to move in MuJoCo.
_TINY_MASS = 1e-6
_TINY_INERTIA = 1e-9
MUJOCO_MAX_DEPTH = 480  # bodies nested in MJCF: tinyxml2 stops at 500 elements (compiling grows fast too)
CHUNK_HINGES = 1024  # hinges per chunk of characters in the evaluation model
ARENA_FLOOR_BYTES = 1 << 16
ARENA_BYTES_PER_HINGE = 400
# Above this many moved hinges a gradient takes the reverse sweep (about as costly as 17 passes of
# the MuJoCo model, i.e. differences by 8 hinges: benchmarks/gradient_paths.py).
ADJOINT_AFTER_HINGES = 8
# Above this many moved hinges the Gauss-Newton model takes the closed-form Jacobians (under it MuJoCo's
# differences: a few hinges cost little, and the closed form's Python steps per level dominate;
# waving, 6 hinges: differences 2.5x faster; skirt, 25: the closed form 1.6x; CMU 131_01, 45: 2.2x).
CLOSED_FORM_AFTER_HINGES = 8
JACOBIAN_BLOCK_BYTES = 128 << 20  # a block of samples of the closed-form Jacobians: their temporaries


@dataclass(frozen=True)
class DofLayout:
    """Where each joint's Euler channels sit in one sample's qpos vector."""

    column: NDArray[np.intp]  # (J, 3): qpos column of (joint, axis), -1 where the joint has no hinge
    nv: int  # hinges per sample
    joint_of_dof: NDArray[np.intp]  # (nv,): the joint each hinge belongs to


def dof_layout(rig: Rig) -> DofLayout:
    """Hinge columns in MuJoCo's qpos order: the joint tree depth first, as the MJCF nests the bodies
    (not the joints' index order, which differs for rigs such as the glTF Fox)."""
    column = np.full((len(rig.joints), 3), -1, dtype=np.intp)
    joint_of_dof = []
    has_children = np.zeros(len(rig.joints), dtype=bool)
    parents = rig.parents()
    has_children[parents[parents >= 0]] = True
    k = 0
    for i, _ in _tree_order(rig):
        if not has_children[i]:
            continue
        for axis, _ in _HINGE_ORDER:
            column[i, axis] = k
            joint_of_dof.append(i)
            k += 1
    return DofLayout(column, k, np.array(joint_of_dof, dtype=np.intp))


def _fmt(v: FloatArray | tuple[float, ...]) -> str:
    return " ".join(repr(float(x)) for x in v)


def _box_quat(direction: FloatArray) -> FloatArray:
    """Quaternion (w, x, y, z) turning the box's z axis onto ``direction`` (unit)."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, direction))
    if c < -1.0 + 1e-12:
        return np.array([0.0, 1.0, 0.0, 0.0])
    axis = np.cross(z, direction)
    q = np.array([1.0 + c, axis[0], axis[1], axis[2]])
    return q / np.linalg.norm(q)


def _character_bodies(
    rig: Rig, meters_per_unit: float, prefix: str, slides: frozenset[int] = frozenset()
) -> str:
    """The bodies of one character, nested as the joint tree (built with an explicit stack: a chain of
    thousands of joints nests as deep). Joints of ``slides`` (with children) also translate: three
    slides along their parent's axes (named ``{prefix}{joint}_p{axis}``) before their hinges, so their
    qpos is the displacement from the offset in the parent's frame."""
    offsets = rig.offsets() * meters_per_unit
    own: dict[int, list[Bone]] = {}
    for b in bones(rig, meters_per_unit):
        own.setdefault(b.joint, []).append(b)
    children: list[list[int]] = [[] for _ in rig.joints]
    for i, j in enumerate(rig.joints):
        if j.parent >= 0:
            children[j.parent].append(i)
    parts: list[str] = []
    half = BONE_WIDTH_M / 2.0
    # (joint, opening): an opening entry writes the body and queues its close after its children
    stack: list[tuple[int, bool]] = [
        (i, True) for i, j in reversed(list(enumerate(rig.joints))) if j.parent < 0
    ]
    while stack:
        i, opening = stack.pop()
        if not opening:
            parts.append("</body>")
            continue
        kids = children[i]
        if not kids:
            continue  # a leaf: no hinge, no mass, no body (see InverseDynamics._xpos)
        parts.append(f"<body name={quoteattr(f'{prefix}{i}')} pos={quoteattr(_fmt(offsets[i]))}>")
        if kids:
            if i in slides:
                for axis, vec in _SLIDE_ORDER:
                    name = quoteattr(f"{prefix}{i}_p{axis}")
                    parts.append(f'<joint name={name} type="slide" axis="{vec}"/>')
            for axis, vec in _HINGE_ORDER:
                parts.append(f'<joint name={quoteattr(f"{prefix}{i}_{axis}")} type="hinge" axis="{vec}"/>')
            if i not in own:
                parts.append(
                    f'<inertial pos="0 0 0" mass="{_TINY_MASS}" diaginertia="{_fmt((_TINY_INERTIA,) * 3)}"/>'
                )
            for b in own.get(i, []):
                d = offsets[b.child] / b.length
                parts.append(
                    f'<geom type="box" size="{_fmt((half, half, b.length / 2.0))}" '
                    f'pos="{_fmt(offsets[b.child] / 2.0)}" quat="{_fmt(_box_quat(d))}" '
                    f'mass="{b.mass!r}" contype="0" conaffinity="0"/>'
                )
        stack.append((i, False))
        stack.extend((k, True) for k in reversed(kids))
    return "".join(parts)


def rig_depth(rig: Rig) -> int:
    """Joints on the longest root-to-leaf chain."""
    depth = np.zeros(len(rig.joints), dtype=np.intp)
    for i, _ in _tree_order(rig):
        p = rig.joints[i].parent
        depth[i] = depth[p] + 1 if p >= 0 else 1
    return int(depth.max()) if len(depth) else 0


def _tree_order(rig: Rig) -> list[tuple[int, int]]:
    """(joint, parent) pairs, every parent before its children (an explicit stack)."""
    children: list[list[int]] = [[] for _ in rig.joints]
    roots: list[int] = []
    for i, j in enumerate(rig.joints):
        (children[j.parent] if j.parent >= 0 else roots).append(i)
    out: list[tuple[int, int]] = []
    stack = [(i, -1) for i in reversed(roots)]
    while stack:
        i, parent = stack.pop()
        out.append((i, parent))
        stack.extend((k, i) for k in reversed(children[i]))
    return out


def arena_bytes(hinges: int) -> int:
    """MuJoCo's arena for a model of ``hinges`` hinges: linear in them (its default grows with their
    square: 4.5 GB for 256 copies of the waving figure). mj_inverse, mj_mulM and mj_inverseSkip need
    about 200 bytes per hinge here; this leaves twice that and a floor."""
    return ARENA_FLOOR_BYTES + ARENA_BYTES_PER_HINGE * hinges


def rig_to_mjcf(
    rig: Rig,
    gravity: tuple[float, float, float],
    meters_per_unit: float = 1.0,
    copies: int = 1,
    slides: frozenset[int] = frozenset(),
) -> str:
    """MJCF text for ``copies`` copies of the character (bodies named ``c{copy}_{joint}``); the joints
    of ``slides`` translate as well (see :func:`_character_bodies`)."""
    bodies = "".join(_character_bodies(rig, meters_per_unit, f"c{c}_", slides) for c in range(copies))
    hinges = copies * (dof_layout(rig).nv + 3 * len(slides))
    return (
        '<mujoco model="optimo-rt">'
        '<compiler angle="radian" autolimits="true"/>'
        f'<size memory="{arena_bytes(hinges)}"/>'
        f'<option gravity="{_fmt(gravity)}">'
        '<flag contact="disable" constraint="disable" limit="disable" equality="disable" '
        'frictionloss="disable" spring="disable" damper="disable" actuation="disable"/>'
        "</option>"
        f"<worldbody>{bodies}</worldbody></mujoco>"
    )


def chunk_copies(hinges_per_copy: int) -> int:
    """Characters per chunk: about ``CHUNK_HINGES`` hinges (compiling grows with the square of the
    copies, each evaluation pays Python's per-chunk overhead: see benchmarks/long_scene.py)."""
    return max(1, CHUNK_HINGES // max(hinges_per_copy, 1))


@dataclass(frozen=True)
class TorqueGradients:
    """What the cost's gradient needs from inverse dynamics at one motion (``InverseDynamics.gradients``)."""

    torque: FloatArray  # (N, nv)
    positions: FloatArray  # (N, J, 3) metres
    mass_times_g: FloatArray  # (N, D): g . d torque / d qdd_d, i.e. (M(q) g)_d
    by_velocity: FloatArray  # (N, D): g . d torque / d qd_d for the hinges D asked for
    by_position: FloatArray  # (N, D): g . d torque / d q_d + p . d positions / d q_d (p: the position seed)


class InverseDynamics:
    """Joint torques for any number of samples of one rig.

    ``run`` takes angles (rad), angular velocities (rad/s) and accelerations (rad/s^2), each of shape
    (N, nv) in :class:`DofLayout` order, and returns torques (N, nv) in N*m. After ``run``,
    ``positions()`` gives each joint's world position (N, J, 3) in metres.

    The model holds a fixed chunk of characters (:func:`chunk_copies`); N samples take ceil(N / chunk)
    ``mj_inverse`` calls on it, so memory and compile time do not grow with N, and one instance serves
    any sample count (a result's check at twice the nodes included).
    """

    def __init__(
        self,
        rig: Rig,
        gravity: tuple[float, float, float],
        meters_per_unit: float = 1.0,
        copies: int | None = None,
    ) -> None:
        self.rig = rig
        self.layout = dof_layout(rig)
        self.meters_per_unit = meters_per_unit
        self.gravity = tuple(gravity)
        depth = rig_depth(rig)
        if depth > MUJOCO_MAX_DEPTH:
            raise InputError(
                "rig", f"{depth} joints deep",
                f"MuJoCo's inverse dynamics takes joint chains at most {MUJOCO_MAX_DEPTH} joints deep "
                "(its MJCF reader's nesting limit)",
            )  # fmt: skip
        self.copies = copies if copies is not None else chunk_copies(self.layout.nv)
        xml = rig_to_mjcf(rig, gravity, meters_per_unit, self.copies)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        if self.model.nv != self.copies * self.layout.nv:
            raise AssertionError("MJCF hinge count does not match the DOF layout")
        for i, axis in zip(*np.nonzero(self.layout.column >= 0), strict=True):
            if self.model.joint(f"c0_{i}_{axis}").qposadr[0] != self.layout.column[i, axis]:
                raise AssertionError("MuJoCo's qpos order does not match the DOF layout")
        joints = len(rig.joints)
        parents = rig.parents()
        bodied = np.zeros(joints, dtype=bool)
        bodied[parents[parents >= 0]] = True
        self._bodied = np.flatnonzero(bodied)
        self._leaves = np.flatnonzero(~bodied & (parents >= 0))  # placed on their parent's body
        self._leaf_offsets = rig.offsets()[self._leaves] * meters_per_unit
        self._fixed = np.flatnonzero(~bodied & (parents < 0))  # a lone root joint: where it is put
        self._fixed_positions = rig.offsets()[self._fixed] * meters_per_unit
        self._body = np.zeros((self.copies, joints), dtype=np.intp)  # 0 (the world) for no body
        for c in range(self.copies):
            for i in self._bodied:
                self._body[c, i] = self.model.body(f"c{c}_{i}").id
        self._leaf_parent_body = self._body[:, parents[self._leaves]]
        self._positions = np.zeros((0, joints, 3))
        self._reverse: RecursiveNewtonEuler | None = None
        self._closed_form: ClosedFormJacobians | None = None
        self._rne = np.zeros(self.model.nv)

    def compatible(self, scene: Scene) -> bool:
        """Whether this model serves ``scene``: same bones, gravity and units."""
        return _same_physics(self.rig, self.gravity, self.meters_per_unit, scene)

    def _chunks(self, n: int) -> range:
        return range(0, n, self.copies)

    def _load(self, arrays: tuple[FloatArray, ...], start: int) -> int:
        """Write rows start.. of (q, qd, qdd) into the model's characters; unused ones get zeros."""
        d = self.data
        count = min(self.copies, len(arrays[0]) - start)
        for target, a in zip((d.qpos, d.qvel, d.qacc), arrays, strict=True):
            view = target.reshape(self.copies, self.layout.nv)
            view[:count] = a[start : start + count]
            view[count:] = 0.0
        return count

    def _rigid_torque(self, count: int, positions_changed: bool = True) -> FloatArray:
        """The torques of the loaded state by MuJoCo's recursive Newton-Euler alone (kinematics, com,
        velocities, ``mj_rne`` with accelerations): ``qfrc_inverse`` without the mass matrix and its
        factorization, which the model's disabled passive and constraint forces make equal (about a
        third cheaper than ``mj_inverse``). ``positions_changed``: False reuses the position stage."""
        m, d = self.model, self.data
        if positions_changed:
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 1, self._rne)
        return self._rne.reshape(self.copies, self.layout.nv)[:count].copy()

    def _xpos(self, count: int) -> FloatArray:
        xpos = np.asarray(self.data.xpos)
        out = np.empty((count, len(self.rig.joints), 3))
        out[:, self._bodied] = xpos[self._body[:count, self._bodied]]
        if len(self._leaves):
            parent = self._leaf_parent_body[:count]
            frame = np.asarray(self.data.xmat).reshape(-1, 3, 3)[parent]  # (count, L, 3, 3)
            out[:, self._leaves] = xpos[parent] + np.einsum("clij,lj->cli", frame, self._leaf_offsets)
        out[:, self._fixed] = self._fixed_positions
        return out

    def run(self, q: FloatArray, qd: FloatArray, qdd: FloatArray) -> FloatArray:
        n = len(q)
        tau = np.empty((n, self.layout.nv))
        pos = np.empty((n, len(self.rig.joints), 3))
        for start in self._chunks(n):
            count = self._load((q, qd, qdd), start)
            tau[start : start + count] = self._rigid_torque(count)
            pos[start : start + count] = self._xpos(count)
        self._positions = pos
        return tau

    def positions(self) -> FloatArray:
        """World joint positions (N, J, 3) of the last ``run``."""
        return self._positions

    def gradients(
        self, q: FloatArray, qd: FloatArray, qdd: FloatArray, seeds: SeedFunction, dofs: NDArray[np.intp]
    ) -> TorqueGradients:
        """Torques and positions at (q, qd, qdd) and the derivatives of the seeded sum
        ``g . torque + p . positions``, where ``(g, p) = seeds(rows, torque, positions)`` (p may be None).

        Rigs where more than ``ADJOINT_AFTER_HINGES`` hinges move take the reverse sweep of
        :class:`RecursiveNewtonEuler` (its cost does not grow with the hinges); otherwise each chunk's
        derivatives by the moved hinges (:meth:`_chunk_derivatives`) contracted with its seeds.
        """
        if len(dofs) > ADJOINT_AFTER_HINGES:
            return _adjoint_gradients(self._adjoint(), q, qd, qdd, seeds, dofs)
        n, k = len(q), len(dofs)
        tau, pos = np.empty((n, self.layout.nv)), np.empty((n, len(self.rig.joints), 3))
        ua, uv, uq = np.empty((n, k)), np.empty((n, k)), np.empty((n, k))
        for rows, c in self._chunk_derivatives(q, qd, qdd, dofs, positions=True):
            tau[rows], pos[rows] = c.torque, c.positions
            g, p = seeds(rows, c.torque, c.positions)
            ua[rows] = np.einsum("sdk,sd->sk", c.by_acceleration, g)  # M symmetric: (M g)_d
            uv[rows] = np.einsum("sdk,sd->sk", c.by_velocity, g)
            uq[rows] = np.einsum("sdk,sd->sk", c.by_position, g)
            if p is not None and c.positions_by_position is not None:
                uq[rows] += np.einsum("sjik,sji->sk", c.positions_by_position, p)
        self._positions = pos
        return TorqueGradients(tau, pos, ua, uv, uq)

    def jacobians(
        self,
        q: FloatArray,
        qd: FloatArray,
        qdd: FloatArray,
        dofs: NDArray[np.intp],
        positions: bool = False,
        checkpoint: Callable[[], None] | None = None,
    ) -> TorqueJacobians:
        """Torques and positions at (q, qd, qdd) and their derivatives by each hinge of ``dofs`` (for
        the Gauss-Newton model of the cost): in closed form (:mod:`optimo_rt.solver.torque_jacobians`)
        block of samples by block where more than ``CLOSED_FORM_AFTER_HINGES`` hinges move, else by
        MuJoCo's differences chunk by chunk. ``checkpoint``: called before each block; it may raise to
        give the evaluation up (a Stop)."""
        n, nv, k, joints = len(q), self.layout.nv, len(dofs), len(self.rig.joints)
        blocks = self._jacobian_blocks if k > CLOSED_FORM_AFTER_HINGES else self._chunk_derivatives
        parts = blocks(q, qd, qdd, dofs, positions, checkpoint)
        first = next(parts, None)
        if first is not None and first[0].stop == n:  # one block: its arrays as they are
            self._positions = first[1].positions
            return first[1]
        tau, pos = np.empty((n, nv)), np.empty((n, joints, 3))
        by_q, by_qd, by_qdd = np.empty((n, nv, k)), np.empty((n, nv, k)), np.empty((n, nv, k))
        pos_by_q = np.empty((n, joints, 3, k)) if positions else None
        for rows, c in itertools.chain([first] if first is not None else [], parts):
            tau[rows], pos[rows] = c.torque, c.positions
            by_q[rows], by_qd[rows], by_qdd[rows] = c.by_position, c.by_velocity, c.by_acceleration
            if pos_by_q is not None and c.positions_by_position is not None:
                pos_by_q[rows] = c.positions_by_position
        self._positions = pos
        return TorqueJacobians(tau, pos, by_q, by_qd, by_qdd, pos_by_q)

    def coupled(self, dofs: NDArray[np.intp]) -> NDArray[np.bool_]:
        """(nv, D): whether hinge dofs[d] moves torque row g at all (they lie on one root-to-leaf path)."""
        return self._closed_form_model().coupled(dofs)

    def positions_coupled(self, dofs: NDArray[np.intp]) -> NDArray[np.bool_]:
        """(J, D): whether hinge dofs[d] moves joint j's position (j lies past the hinge's joint)."""
        return self._closed_form_model().positions_coupled(dofs)

    def _closed_form_model(self) -> ClosedFormJacobians:
        if self._closed_form is None:
            layout = self.layout
            self._closed_form = ClosedFormJacobians(
                self.rig, self.gravity, self.meters_per_unit, layout.column, layout.nv
            )
        return self._closed_form

    def _jacobian_blocks(
        self,
        q: FloatArray,
        qd: FloatArray,
        qdd: FloatArray,
        dofs: NDArray[np.intp],
        positions: bool,
        checkpoint: Callable[[], None] | None = None,
    ) -> Iterator[tuple[slice, TorqueJacobians]]:
        """Block by block of samples (their temporaries within ``JACOBIAN_BLOCK_BYTES``): the closed-form
        torques, positions and derivatives by the hinges ``dofs``."""
        model = self._closed_form_model()
        joints, nv = len(self.rig.joints), self.layout.nv
        per_sample = 8 * (100 * joints + 30 * nv + (8 * nv + 3 * joints) * max(len(dofs), 1))
        block = max(1, JACOBIAN_BLOCK_BYTES // per_sample)
        for start in range(0, len(q), block):
            if checkpoint is not None:
                checkpoint()
            rows = slice(start, min(start + block, len(q)))
            yield rows, model.evaluate(q[rows], qd[rows], qdd[rows], dofs, positions)

    def _chunk_derivatives(
        self,
        q: FloatArray,
        qd: FloatArray,
        qdd: FloatArray,
        dofs: NDArray[np.intp],
        positions: bool,
        checkpoint: Callable[[], None] | None = None,
    ) -> Iterator[tuple[slice, TorqueJacobians]]:
        """Chunk by chunk: torques, positions and their derivatives by each hinge of ``dofs``. The mass
        matrix's columns for accelerations (``mj_mulM``); forward differences of one hinge at a time
        for velocities (reusing the position stage; torque is quadratic in them: the step's error is
        step x the Coriolis terms) and for angles. A torque that a hinge cannot move (they lie on
        different branches: :meth:`coupled`) gets an exact 0, not the differences' rounding."""
        nv, k, joints = self.layout.nv, len(dofs), len(self.rig.joints)
        m, d = self.model, self.data
        hv, hq = 1e-6, 1e-7
        res = np.zeros(self.copies * nv)
        unit = np.zeros((self.copies, nv))
        coupled = self.coupled(dofs).astype(np.float64)
        for start in self._chunks(len(q)):
            if checkpoint is not None:
                checkpoint()
            count = self._load((q, qd, qdd), start)
            tau_c, pos_c = self._rigid_torque(count), self._xpos(count)
            # the mass matrix for its columns (mj_mulM), never its factorization: mj_inverse would
            # factor it, and where an Euler triple is gimbal-locked (the middle hinge at +-90 deg, two
            # hinge axes one line) M is singular, which MuJoCo warns of; the torques need no inverse
            mujoco.mj_makeM(m, d)
            by_q, by_qd, by_qdd = np.empty((count, nv, k)), np.empty((count, nv, k)), np.empty((count, nv, k))
            pos_by_q = np.empty((count, joints, 3, k)) if positions else None
            for i, dof in enumerate(dofs):
                unit[:] = 0.0
                unit[:, dof] = 1.0
                mujoco.mj_mulM(m, d, res, unit.reshape(-1))
                by_qdd[:, :, i] = res.reshape(self.copies, nv)[:count]
            qvel = d.qvel.reshape(self.copies, nv)
            for i, dof in enumerate(dofs):
                base = qvel[:, dof].copy()
                qvel[:, dof] = base + hv
                by_qd[:, :, i] = (self._rigid_torque(count, False) - tau_c) / hv
                qvel[:, dof] = base
            qpos = d.qpos.reshape(self.copies, nv)
            for i, dof in enumerate(dofs):
                base = qpos[:, dof].copy()
                qpos[:, dof] = base + hq
                by_q[:, :, i] = (self._rigid_torque(count) - tau_c) / hq
                if pos_by_q is not None:
                    pos_by_q[:, :, :, i] = (self._xpos(count) - pos_c) / hq
                qpos[:, dof] = base
            by_q *= coupled
            by_qd *= coupled
            yield slice(start, start + count), TorqueJacobians(tau_c, pos_c, by_q, by_qd, by_qdd, pos_by_q)

    def _adjoint(self) -> RecursiveNewtonEuler:
        if self._reverse is None:
            self._reverse = RecursiveNewtonEuler(
                self.rig, self.gravity, self.meters_per_unit, self.layout.column, self.layout.nv
            )
        return self._reverse


class DeepInverseDynamics:
    """The same interface as :class:`InverseDynamics` for rigs deeper than MuJoCo takes: the recursive
    Newton-Euler of :mod:`optimo_rt.solver.rnea` (numpy, any depth, the same physics)."""

    def __init__(self, rig: Rig, gravity: tuple[float, float, float], meters_per_unit: float = 1.0) -> None:
        self.rig = rig
        self.layout = dof_layout(rig)
        self.meters_per_unit = meters_per_unit
        self.gravity = tuple(gravity)
        layout = self.layout
        self._rnea = RecursiveNewtonEuler(rig, self.gravity, meters_per_unit, layout.column, layout.nv)

    def compatible(self, scene: Scene) -> bool:
        return _same_physics(self.rig, self.gravity, self.meters_per_unit, scene)

    def run(self, q: FloatArray, qd: FloatArray, qdd: FloatArray) -> FloatArray:
        return self._rnea.torques(q, qd, qdd)

    def positions(self) -> FloatArray:
        return self._rnea.positions()

    def gradients(
        self, q: FloatArray, qd: FloatArray, qdd: FloatArray, seeds: SeedFunction, dofs: NDArray[np.intp]
    ) -> TorqueGradients:
        """As :meth:`InverseDynamics.gradients`, always by the reverse sweep."""
        return _adjoint_gradients(self._rnea, q, qd, qdd, seeds, dofs)


def _adjoint_gradients(
    rnea: RecursiveNewtonEuler,
    q: FloatArray,
    qd: FloatArray,
    qdd: FloatArray,
    seeds: SeedFunction,
    dofs: NDArray[np.intp],
) -> TorqueGradients:
    tau, pos, q_bar, qd_bar, qdd_bar = rnea.torque_vjp(q, qd, qdd, seeds)
    return TorqueGradients(tau, pos, qdd_bar[:, dofs], qd_bar[:, dofs], q_bar[:, dofs])


def _same_physics(rig: Rig, gravity: tuple[float, ...], meters_per_unit: float, scene: Scene) -> bool:
    """Whether a model built for ``rig`` serves ``scene``: same bones, gravity and units."""
    s = scene.settings
    return (
        rig.parents().tolist() == scene.rig.parents().tolist()
        and rig.offsets().tobytes() == scene.rig.offsets().tobytes()
        and gravity == tuple(s.gravity)
        and meters_per_unit == s.meters_per_unit
    )


Dynamics = InverseDynamics | DeepInverseDynamics


def inverse_dynamics(rig: Rig, gravity: tuple[float, float, float], meters_per_unit: float = 1.0) -> Dynamics:
    """MuJoCo's chunked model, or the numpy recursion for a rig deeper than MuJoCo takes."""
    if rig_depth(rig) > MUJOCO_MAX_DEPTH:
        return DeepInverseDynamics(rig, gravity, meters_per_unit)
    return InverseDynamics(rig, gravity, meters_per_unit)


def single_sample_model(
    rig: Rig, gravity: tuple[float, float, float], meters_per_unit: float = 1.0
) -> mujoco.MjModel:
    """The one-character model (for per-sample loops: the benchmark baseline, derivative checks)."""
    return mujoco.MjModel.from_xml_string(rig_to_mjcf(rig, gravity, meters_per_unit, 1))
