"""The rig: a joint tree with offsets, Euler XYZ rotations, IK handles, bone mass properties.

A joint's rotation is ``R = Rz(rot_z) @ Ry(rot_y) @ Rx(rot_x)`` (Maya's default XYZ order, as in the
original OptiMo), applied after the translation by its ``offset`` from the parent (in the parent's
frame). The root's offset is its world position. Joints are stored parent-before-child.

Pure numpy, no threads or GL.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import Channel, FloatArray

ROTATION_CHANNELS = ("rot_x", "rot_y", "rot_z")
POSITION_CHANNELS = ("pos_x", "pos_y", "pos_z")

# A bone is a box of this cross-section (metres) and density (kg/m^3) along its offset,
# as in the paper and the original system.
BONE_WIDTH_M = 0.1
BONE_DENSITY = 1000.0


@dataclass(frozen=True)
class JointLimit:
    """A rotation channel's range in radians, ``lo <= angle <= hi`` (:mod:`optimo_rt.model.joint_limits`)."""

    lo: float
    hi: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "lo", float(self.lo))
        object.__setattr__(self, "hi", float(self.hi))


Limits3 = tuple["JointLimit | None", "JointLimit | None", "JointLimit | None"]
NO_LIMITS: Limits3 = (None, None, None)


@dataclass(frozen=True)
class Joint:
    """``translation``: the joint's animated position (pos_x, pos_y, pos_z, scene units) in its
    parent's frame (a root's: in the world), replacing its offset when the motion plays or is exported
    and in the residual root wrench (mocap roots travel; a glTF or BVH joint below the root may
    translate too: the Fox's hip under its still root); the torque term's dynamics still keep every
    joint at its ``offset``. None for a joint held at its offset.

    ``limits``: the joint's own limits per rotation channel (rot_x, rot_y, rot_z; None where the joint
    has none of its own and takes the anatomical table's or its keyed extent), or None for none at all."""

    name: str
    parent: int  # index into Rig.joints, -1 for the root
    offset: tuple[float, float, float]
    channels: tuple[Channel, Channel, Channel]  # rot_x, rot_y, rot_z
    translation: tuple[Channel, Channel, Channel] | None = None
    limits: Limits3 | None = None

    def channel(self, name: str) -> Channel:
        return self.channels[ROTATION_CHANNELS.index(name)]


@dataclass(frozen=True)
class IKHandle:
    """Targets the world position of ``end_effector`` with the chain that starts at ``root``."""

    name: str
    root: str
    end_effector: str
    channels: tuple[Channel, Channel, Channel]  # pos_x, pos_y, pos_z (world, scene units)

    def channel(self, name: str) -> Channel:
        return self.channels[POSITION_CHANNELS.index(name)]


@dataclass(frozen=True)
class Rig:
    joints: tuple[Joint, ...]
    ik_handles: tuple[IKHandle, ...] = ()

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(name)

    def children(self, i: int) -> list[int]:
        return [k for k, j in enumerate(self.joints) if j.parent == i]

    def offsets(self) -> FloatArray:
        return np.array([j.offset for j in self.joints], dtype=np.float64).reshape(-1, 3)

    def parents(self) -> NDArray[np.intp]:
        return np.array([j.parent for j in self.joints], dtype=np.intp)

    def chain(self, handle: IKHandle) -> list[int]:
        """Joints whose rotations an IK handle solves: root .. parent of the end effector."""
        root = self.index(handle.root)
        k = self.index(handle.end_effector)
        path: list[int] = []
        k = self.joints[k].parent
        while k != -1:
            path.append(k)
            if k == root:
                return path[::-1]
            k = self.joints[k].parent
        raise ValueError(
            f"IK handle {handle.name!r}: {handle.root!r} is not an ancestor of {handle.end_effector!r}"
        )

    def ik_joints(self) -> set[int]:
        out: set[int] = set()
        for h in self.ik_handles:
            out.update(self.chain(h))
        return out

    def with_joint_channels(self, i: int, channels: tuple[Channel, Channel, Channel]) -> Rig:
        joints = list(self.joints)
        joints[i] = replace(joints[i], channels=channels)
        return Rig(tuple(joints), self.ik_handles)

    def with_handle_channels(self, i: int, channels: tuple[Channel, Channel, Channel]) -> Rig:
        handles = list(self.ik_handles)
        h = handles[i]
        handles[i] = IKHandle(h.name, h.root, h.end_effector, channels)
        return Rig(self.joints, tuple(handles))

    def size(self) -> float:
        """A characteristic length: the diagonal of the rest pose's joint bounding box (scene units)."""
        p = forward_kinematics(self, np.zeros((1, len(self.joints), 3)))[1][0]
        d = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
        return d if d > 0.0 else 1.0


def euler_xyz(angles: FloatArray) -> FloatArray:
    """Rotation matrices ``Rz @ Ry @ Rx`` for angles (..., 3) = (rot_x, rot_y, rot_z); result (..., 3, 3)."""
    cx, cy, cz = np.cos(angles[..., 0]), np.cos(angles[..., 1]), np.cos(angles[..., 2])
    sx, sy, sz = np.sin(angles[..., 0]), np.sin(angles[..., 1]), np.sin(angles[..., 2])
    r = np.empty((*angles.shape[:-1], 3, 3))
    r[..., 0, 0] = cz * cy
    r[..., 0, 1] = cz * sy * sx - sz * cx
    r[..., 0, 2] = cz * sy * cx + sz * sx
    r[..., 1, 0] = sz * cy
    r[..., 1, 1] = sz * sy * sx + cz * cx
    r[..., 1, 2] = sz * sy * cx - cz * sx
    r[..., 2, 0] = -sy
    r[..., 2, 1] = cy * sx
    r[..., 2, 2] = cy * cx
    return r


def forward_kinematics(
    rig: Rig, angles: FloatArray, only: Sequence[int] | None = None, offsets: FloatArray | None = None
) -> tuple[FloatArray, FloatArray]:
    """World rotations (N, J, 3, 3) and positions (N, J, 3) for joint angles (N, J, 3).

    ``only`` (joint indices, parent-before-child, closed under parents) limits the work to those joints;
    other entries are left undefined. ``offsets``: each joint's position in its parent's frame per
    sample (N, J, 3), where translation channels move joints (:func:`optimo_rt.model.pose.joint_offsets`);
    None: the rest offsets.
    """
    n, count = angles.shape[0], len(rig.joints)
    rot = np.empty((n, count, 3, 3))
    pos = np.empty((n, count, 3))
    order = list(range(count)) if only is None else list(only)
    local = euler_xyz(angles[:, order])
    rest = rig.offsets()
    for k, i in enumerate(order):
        p = rig.joints[i].parent
        place = rest[i] if offsets is None else offsets[:, i]
        if p < 0:
            rot[:, i] = local[:, k]
            pos[:, i] = place
        else:
            rot[:, i] = rot[:, p] @ local[:, k]
            lever = rot[:, p] @ place if offsets is None else np.einsum("nab,nb->na", rot[:, p], place)
            pos[:, i] = pos[:, p] + lever
    return rot, pos


def moves(joint: Joint) -> bool:
    """Whether a joint's own channels animate it (a rotation or a translation curve with keys)."""
    return any(c.animated for c in joint.channels + (joint.translation or ()))


def free_body(rig: Rig) -> int:
    """The body a free root frees: the first joint from the root down that moves. Still joints above
    it, each with this one child (the Fox's ``_rootJoint`` and ``b_Root_00`` above its hip), stay where
    they are, part of the world; a still root with several children is the free body itself."""
    roots = [i for i, j in enumerate(rig.joints) if j.parent < 0]
    i = roots[0]
    while not moves(rig.joints[i]):
        kids = rig.children(i)
        if len(kids) != 1 or not rig.children(kids[0]):
            break
        i = kids[0]
    return i


@dataclass(frozen=True)
class Bone:
    """A box from joint ``joint`` to its child ``child``, fixed in the joint's frame."""

    joint: int
    child: int
    length: float  # metres
    mass: float  # kg


def bones(rig: Rig, meters_per_unit: float = 1.0) -> list[Bone]:
    """One bone per joint with a parent: a 10 cm x 10 cm box of water density along the child's offset."""
    out = []
    offsets = rig.offsets() * meters_per_unit
    for k, j in enumerate(rig.joints):
        if j.parent < 0:
            continue
        length = float(np.linalg.norm(offsets[k]))
        if length <= 0.0:
            continue
        out.append(Bone(j.parent, k, length, BONE_DENSITY * BONE_WIDTH_M * BONE_WIDTH_M * length))
    return out
