"""The residual root wrench: what the world would have to apply to the free body to make it move as keyed.

Per quadrature node, for the motion the solver's samples give (:meth:`Evaluator.motion`): the 6-D wrench
``[torque ; force]`` that the world applies to the free body (:func:`optimo_rt.model.rig.free_body`) and
everything below it, in world axes, the torque about that subtree's centre of mass G:

    torque = dL_G/dt,      force = m (c'' - g)

(L_G: the subtree's angular momentum about G; c: G's position; m: its mass; g: the scene's gravity).
In flight it is zero: the centre of mass is ballistic and the angular momentum conserved. Standing
still it is the weight, upward. With a free root (``Settings.root``) nothing should have to apply it:
what is left is the motion's physical error (the contacts of a later step explain part of it); with a
fixed root it is what the stand holds the character with.

MuJoCo computes it: one body per joint as for the torques (:mod:`optimo_rt.solver.dynamics`), with three
slides (along the parent's axes) on every translating joint below the root and on the free body of a
free root, so the keyed translations are degrees of freedom too; ``mj_inverse``'s recursion (contacts
and every constraint disabled; its mass matrix is not needed), then ``mj_rnePostConstraint``, and
``cfrc_int`` of the free body, which MuJoCo
gives about the tree root's centre of mass, moved here to the free subtree's own. A fixed root stays at
its offset (its translation channels play back but do not move the physics, as in the paper).

Translation channels are keyed, never optimized: they are sampled here from the scene's curves at the
nodes. Each model owns its MjModel/MjData: one per thread.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.contacts import up_vector
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.rig import free_body
from optimo_rt.model.scene import Scene, translating_joints
from optimo_rt.solver.dynamics import chunk_copies, rig_to_mjcf
from optimo_rt.solver.problem import build_problem


@dataclass(frozen=True)
class RootWrench:
    """The residual root wrench at N nodes (frames ``times``), SI units, world axes."""

    times: FloatArray  # (N,) frames
    torque: FloatArray  # (N, 3) N m about the free subtree's centre of mass: dL_G/dt
    force: FloatArray  # (N, 3) N: m (c'' - g)
    com: FloatArray  # (N, 3) m: the free subtree's centre of mass
    lowest: FloatArray  # (N,) m: the height (along -g) of the character's lowest joint
    mass: float  # kg: the free subtree's
    gravity: tuple[float, float, float]  # m/s^2

    @property
    def up(self) -> FloatArray:
        return up_vector(self.gravity)

    @property
    def weight(self) -> float:
        """m |g| in N: the force that holds the character up standing still."""
        return self.mass * float(np.linalg.norm(self.gravity))

    def wrench(self) -> FloatArray:
        """(N, 6): [torque ; force] per node."""
        return np.concatenate([self.torque, self.force], axis=1)




class RootWrenchModel:
    """MuJoCo's model of one scene's character for the residual root wrench, a chunk of copies at once
    (as :class:`optimo_rt.solver.dynamics.InverseDynamics` holds them)."""

    def __init__(self, scene: Scene, copies: int | None = None) -> None:
        rig = scene.rig
        s = scene.settings
        self.scene = scene
        self.body = free_body(rig)
        self.slides = translating_joints(scene)
        self.gravity = (float(s.gravity[0]), float(s.gravity[1]), float(s.gravity[2]))
        probe = mujoco.MjModel.from_xml_string(rig_to_mjcf(rig, s.gravity, s.meters_per_unit, 1, self.slides))
        self.nv = probe.nv
        self.copies = copies if copies is not None else chunk_copies(self.nv)
        xml = rig_to_mjcf(rig, s.gravity, s.meters_per_unit, self.copies, self.slides)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        if self.model.nv != self.copies * self.nv or self.model.nq != self.model.nv:
            raise AssertionError("the root wrench model's degrees of freedom do not repeat per copy")
        # public for the cost's free-root rows (:mod:`optimo_rt.solver.free_physics`):
        # qpos column (in copy 0) of each (joint, axis) hinge and slide; -1 where there is none
        self.hinge = np.full((len(rig.joints), 3), -1, dtype=np.intp)
        self.slide = np.full((len(rig.joints), 3), -1, dtype=np.intp)
        for jid in range(probe.njnt):
            name = probe.joint(jid).name
            joint, axis = name[len("c0_") :].split("_")
            table = self.slide if axis.startswith("p") else self.hinge
            table[int(joint), int(axis[-1])] = probe.jnt_qposadr[jid]
        # joints with children have a body (the dynamics' model gives a leaf none: it sits at its
        # offset in its parent's body frame)
        parents = rig.parents()
        self.bodied = np.unique(parents[parents >= 0])
        self.leaves = np.setdiff1d(np.flatnonzero(parents >= 0), self.bodied)
        self.every = np.zeros((self.copies, len(rig.joints)), dtype=np.intp)  # 0: no body
        for c in range(self.copies):
            for i in self.bodied:
                self.every[c, i] = self.model.body(f"c{c}_{i}").id
        self._leaf_offsets = rig.offsets()[self.leaves] * s.meters_per_unit
        self.bodies = self.every[:, self.body]
        self.mass = float(self.model.body_subtreemass[self.bodies[0]])
        self._offsets = rig.offsets() * s.meters_per_unit

    def _lowest(self, count: int, up: FloatArray) -> FloatArray:
        """The height along ``up`` of each loaded copy's lowest joint (m), leaves included."""
        xpos = np.asarray(self.data.xpos)
        low = (xpos[self.every[:count][:, self.bodied]] @ up).min(axis=1)
        if len(self.leaves):
            parent = self.every[:count][:, self.scene.rig.parents()[self.leaves]]  # (count, L)
            frame = np.asarray(self.data.xmat).reshape(-1, 3, 3)[parent]
            leaf = xpos[parent] + np.einsum("clij,lj->cli", frame, self._leaf_offsets)
            low = np.minimum(low, (leaf @ up).min(axis=1))
        return low

    def translations(self, times: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Positions in the parent's frame (m) and their first two time derivatives (m/s, m/s^2),
        each (N, J, 3), of the joints with slides, from their translation channels (zeros elsewhere)."""
        scene = self.scene
        mpu, spf = scene.settings.meters_per_unit, scene.seconds_per_frame
        shape = (len(times), len(scene.rig.joints), 3)
        p, v, a = np.zeros(shape), np.zeros(shape), np.zeros(shape)
        p[:] = self._offsets
        for i in self.slides:
            channels = scene.rig.joints[i].translation
            for axis, c in enumerate(channels or ()):
                value, d1, d2 = c.evaluate(times)
                p[:, i, axis] = value * mpu
                v[:, i, axis] = d1 * mpu / spf
                a[:, i, axis] = d2 * mpu / spf**2
        return p, v, a

    def state(
        self,
        times: FloatArray,
        angles: FloatArray,
        velocities: FloatArray,
        accelerations: FloatArray,
        translations: tuple[FloatArray, FloatArray, FloatArray] | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """qpos, qvel, qacc (N, nv) of one copy per node, in MuJoCo's order, for the arguments of
        :meth:`evaluate`; ``translations``: the joints' positions in their parent's frame and their
        rates as :meth:`translations` gives them (None: sampled here from the scene's curves)."""
        n = len(times)
        out = [np.zeros((n, self.nv)) for _ in range(3)]
        joint, axis = np.nonzero(self.hinge >= 0)
        cols = self.hinge[joint, axis]
        for target, source in zip(out, (angles, velocities, accelerations), strict=True):
            target[:, cols] = source[:, joint, axis]
        joint, axis = np.nonzero(self.slide >= 0)
        if len(joint):
            cols = self.slide[joint, axis]
            p, v, a = self.translations(times) if translations is None else translations
            p = p - self._offsets  # a slide's qpos is the displacement from the body's offset
            for target, source in zip(out, (p, v, a), strict=True):
                target[:, cols] = source[:, joint, axis]
        return out[0], out[1], out[2]

    def evaluate(
        self, times: FloatArray, angles: FloatArray, velocities: FloatArray, accelerations: FloatArray
    ) -> RootWrench:
        """The wrench at frames ``times`` (N,) for Euler angles (rad), their rates (rad/s) and
        accelerations (rad/s^2), each (N, J, 3) as :class:`optimo_rt.solver.terms.Motion` holds them."""
        t = np.asarray(times, dtype=np.float64)
        q, qd, qdd = self.state(t, angles, velocities, accelerations)
        n, m, d = len(t), self.model, self.data
        wrench, com, origin = np.empty((n, 6)), np.empty((n, 3)), np.empty((n, 3))
        lowest = np.empty(n)
        up = up_vector(self.gravity)
        roots: NDArray[np.intp] = m.body_rootid[self.bodies]
        qpos, qvel, qacc = (a.reshape(self.copies, self.nv) for a in (d.qpos, d.qvel, d.qacc))
        for start in range(0, n, self.copies):
            count = min(self.copies, n - start)
            rows = slice(start, start + count)
            for target, source in ((qpos, q), (qvel, qd), (qacc, qdd)):
                target[:count] = source[rows]
                target[count:] = 0.0
            # the positions, the com-based inertias and velocities, then the accelerations and
            # interaction forces: mj_inverse's recursion without the mass matrix, which nothing
            # here needs (no constraint forces: contacts and constraints are disabled)
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_comVel(m, d)
            mujoco.mj_rnePostConstraint(m, d)
            wrench[rows] = d.cfrc_int[self.bodies[:count]]  # [torque ; force] about the tree root's com
            com[rows] = d.subtree_com[self.bodies[:count]]
            origin[rows] = d.subtree_com[roots[:count]]
            lowest[rows] = self._lowest(count, up)
        force = wrench[:, 3:].copy()
        torque = wrench[:, :3] + np.cross(origin - com, force)  # moved to the free subtree's com
        return RootWrench(t.copy(), torque, force, com, lowest, self.mass, self.gravity)


def scene_root_wrench(scene: Scene, refine: int = 1) -> RootWrench:
    """The keyed motion's residual root wrench at the nodes of the cost's quadrature (the solver's own
    samples of the curves, IK solved)."""
    from optimo_rt.solver.cost import Evaluator  # the cost reads this module's model for a free root

    problem = build_problem(scene)
    evaluator = Evaluator(problem, refine=refine)
    motion = evaluator.motion(problem.x0)
    model = RootWrenchModel(scene)
    return model.evaluate(evaluator.times, motion.angles, motion.velocities, motion.accelerations)
