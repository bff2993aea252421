"""Inverse dynamics with MuJoCo: an MJCF built from the rig, ``mj_inverse`` over all samples.

One MuJoCo body per joint, carrying the boxes of the bones to its children (10 cm x 10 cm, water
density); one hinge per Euler channel, listed z, y, x so that ``R = Rz Ry Rx`` and qpos/qvel/qacc are
the Euler angles and their time derivatives. The root is fixed to the world; no armature, damping,
springs, limits or contacts, so ``qfrc_inverse`` is the pure rigid-body joint torque.

Joints without children carry no bone and so need no torque: they get no hinges (their torque is 0).

To keep Python out of the per-sample loop, the evaluation model holds one copy of the character per
sample (all at the same place, contacts off): one ``mj_inverse`` call computes every sample.

Each instance owns its MjModel/MjData: create one per thread.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.rig import BONE_WIDTH_M, Rig, bones
from optimo_rt.model.scene import Scene
from optimo_rt.solver import mujoco_warnings

mujoco_warnings.install()  # MuJoCo's warnings become Python warnings, not MUJOCO_LOG.TXT in the cwd

# Hinges per body in MJCF order, with the Euler channel (0 = x, 1 = y, 2 = z) each one drives.
_HINGE_ORDER = ((2, "0 0 1"), (1, "0 1 0"), (0, "1 0 0"))
# A body whose own bones have no length still needs a (negligible) mass to move in MuJoCo.
_TINY_MASS = 1e-6
_TINY_INERTIA = 1e-9


@dataclass(frozen=True)
class DofLayout:
    """Where each joint's Euler channels sit in one sample's qpos vector."""

    column: NDArray[np.intp]  # (J, 3): qpos column of (joint, axis), -1 where the joint has no hinge
    nv: int  # hinges per sample
    joint_of_dof: NDArray[np.intp]  # (nv,): the joint each hinge belongs to


def dof_layout(rig: Rig) -> DofLayout:
    column = np.full((len(rig.joints), 3), -1, dtype=np.intp)
    joint_of_dof = []
    k = 0
    for i in range(len(rig.joints)):
        if not rig.children(i):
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


def _character_bodies(rig: Rig, meters_per_unit: float, prefix: str) -> str:
    offsets = rig.offsets() * meters_per_unit
    bone_list = bones(rig, meters_per_unit)
    parts: list[str] = []

    def body(i: int) -> None:
        name = quoteattr(f"{prefix}{i}")
        parts.append(f"<body name={name} pos={quoteattr(_fmt(offsets[i]))}>")
        kids = rig.children(i)
        if kids:
            for axis, vec in _HINGE_ORDER:
                parts.append(f'<joint name={quoteattr(f"{prefix}{i}_{axis}")} type="hinge" axis="{vec}"/>')
            own = [b for b in bone_list if b.joint == i]
            if not own:
                parts.append(
                    f'<inertial pos="0 0 0" mass="{_TINY_MASS}" diaginertia="{_fmt((_TINY_INERTIA,) * 3)}"/>'
                )
            half = BONE_WIDTH_M / 2.0
            for b in own:
                d = offsets[b.child] / b.length
                parts.append(
                    f'<geom type="box" size="{_fmt((half, half, b.length / 2.0))}" '
                    f'pos="{_fmt(offsets[b.child] / 2.0)}" quat="{_fmt(_box_quat(d))}" '
                    f'mass="{b.mass!r}" contype="0" conaffinity="0"/>'
                )
        for k in kids:
            body(k)
        parts.append("</body>")

    for i, j in enumerate(rig.joints):
        if j.parent < 0:
            body(i)
    return "".join(parts)


def rig_to_mjcf(
    rig: Rig, gravity: tuple[float, float, float], meters_per_unit: float = 1.0, copies: int = 1
) -> str:
    """MJCF text for ``copies`` copies of the character (bodies named ``c{copy}_{joint}``)."""
    bodies = "".join(_character_bodies(rig, meters_per_unit, f"c{c}_") for c in range(copies))
    return (
        '<mujoco model="optimo-rt">'
        '<compiler angle="radian" autolimits="true"/>'
        f'<option gravity="{_fmt(gravity)}">'
        '<flag contact="disable" constraint="disable" limit="disable" equality="disable" '
        'frictionloss="disable" spring="disable" damper="disable" actuation="disable"/>'
        "</option>"
        f"<worldbody>{bodies}</worldbody></mujoco>"
    )


class InverseDynamics:
    """Joint torques for N samples of one rig, with a single ``mj_inverse`` call.

    ``run`` takes angles (rad), angular velocities (rad/s) and accelerations (rad/s^2), each of shape
    (N, nv) in :class:`DofLayout` order, and returns torques (N, nv) in N*m. After ``run``,
    ``positions()`` gives each joint's world position (N, J, 3) in metres.
    """

    def __init__(
        self, rig: Rig, samples: int, gravity: tuple[float, float, float], meters_per_unit: float = 1.0
    ) -> None:
        self.rig = rig
        self.samples = samples
        self.layout = dof_layout(rig)
        self.meters_per_unit = meters_per_unit
        self.gravity = tuple(gravity)
        self.model = mujoco.MjModel.from_xml_string(rig_to_mjcf(rig, gravity, meters_per_unit, samples))
        self.data = mujoco.MjData(self.model)
        if self.model.nv != samples * self.layout.nv:
            raise AssertionError("MJCF hinge count does not match the DOF layout")
        joints = len(rig.joints)
        self._body = np.array(
            [[self.model.body(f"c{c}_{i}").id for i in range(joints)] for c in range(samples)], dtype=np.intp
        )

    def compatible(self, scene: Scene) -> bool:
        """Whether this model serves ``scene``: same bones, samples, gravity and units."""
        s = scene.settings
        return (
            self.samples == len(scene.sample_times())
            and self.rig.parents().tolist() == scene.rig.parents().tolist()
            and self.rig.offsets().tobytes() == scene.rig.offsets().tobytes()
            and self.gravity == tuple(s.gravity)
            and self.meters_per_unit == s.meters_per_unit
        )

    def run(self, q: FloatArray, qd: FloatArray, qdd: FloatArray) -> FloatArray:
        d = self.data
        d.qpos[:] = q.reshape(-1)
        d.qvel[:] = qd.reshape(-1)
        d.qacc[:] = qdd.reshape(-1)
        mujoco.mj_inverse(self.model, d)
        return np.array(d.qfrc_inverse).reshape(self.samples, self.layout.nv)

    def run_velocity(self, qd: FloatArray) -> FloatArray:
        """Torques for new velocities at the positions and accelerations of the last ``run`` (its
        position stage is reused: kinematics and the mass matrix stay)."""
        d = self.data
        d.qvel[:] = qd.reshape(-1)
        mujoco.mj_inverseSkip(self.model, d, mujoco.mjtStage.mjSTAGE_POS, 0)
        return np.array(d.qfrc_inverse).reshape(self.samples, self.layout.nv)

    def positions(self) -> FloatArray:
        return np.asarray(self.data.xpos)[self._body]


def single_sample_model(
    rig: Rig, gravity: tuple[float, float, float], meters_per_unit: float = 1.0
) -> mujoco.MjModel:
    """The one-character model (for per-sample loops: the benchmark baseline, derivative checks)."""
    return mujoco.MjModel.from_xml_string(rig_to_mjcf(rig, gravity, meters_per_unit, 1))
