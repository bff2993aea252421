"""The cost: torques from inverse dynamics under the time-varying weight, plus regularization.

For a parameter vector x (see :mod:`optimo_rt.solver.problem`), with the quadrature's nodes t_s and
weights dt_s (seconds; Gauss-Legendre between key times, :func:`optimo_rt.model.sampling.scene_quadrature`):

- ``torque`` = sum_s dt_s w(t_s) sum_j |tau_j(t_s)|^2  /  C0      (paper eq. 5 and 9)
  C0 is the same integral for the original motion with w = 1, so the term is 1 at x0 without kernels.
- ``param``  = mean_i w_i ((x_i - x0_i) / scale_i)^2              (eq. 7, per-dimension weights w_i =
  global + per-joint; scale_i is the parameter's natural scale: the gap for handle lengths, the
  channel's slope angle for theta)
- ``traj``   = w_traj * mean over joints and time of |p_j(x,t) - p_j(x0,t)|^2 / (0.1 L)^2   (eq. 8;
  L is the rig's size, so a deviation of a tenth of the character counts 1)

All three are dimensionless, so a slider value means the same trade-off on every scene.
The total is their sum. Every per-node quantity is kept; :meth:`Evaluation.display` gives them at the
uniform samples the heat band and the torque display read (cell means of the same nodes).

An Evaluator owns MuJoCo state: one per thread.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.ik import chain_solver
from optimo_rt.model.rig import forward_kinematics
from optimo_rt.model.sampling import CurveBatch, Quadrature, Sensitivity, scene_quadrature
from optimo_rt.model.scene import Weights
from optimo_rt.solver.blas import limit_blas_threads
from optimo_rt.solver.dynamics import MUJOCO_MAX_DEPTH, Dynamics, InverseDynamics, inverse_dynamics, rig_depth
from optimo_rt.solver.free_cost import FREE_TERMS, FreeRootCost
from optimo_rt.solver.free_physics import ContactPoints, FreePhysics, PhysicsRows, scene_contacts
from optimo_rt.solver.gauss_newton import (
    Hessian,
    NodeParameters,
    NormalEquations,
    ResidualRows,
    add_diagonal_run,
    add_run,
    group_jacobians,
)
from optimo_rt.solver.problem import Problem
from optimo_rt.solver.terms import LIMITS_LABEL, Motion, TermSet

TERMS = ("torque", "param", "traj")
GAUSS_NEWTON_BLOCK_BYTES = 192 << 20  # the residuals' Jacobians and rows of J of one block of nodes
TRAJ_UNIT = 0.1  # fraction of the rig's size that counts as one unit of trajectory difference
IK_TIME_STEP = 0.1  # frames: central differences of the solved IK angles ...
IK_STEP_FRACTION = 0.25  # ... and at most this fraction of the distance to the nearest key time


@dataclass(frozen=True)
class DisplaySamples:
    """An evaluation at the uniform display samples: each value is its cell's mean over the nodes."""

    times: FloatArray  # (D,) frames
    weight: FloatArray  # (D,) w(t)
    density: FloatArray  # (D,) per-second cost of every timed term
    sample_cost: FloatArray  # (D,) mean of sum_j |tau_j|^2 over the cell, N^2 m^2
    joint_torque_norm: FloatArray  # (D, J) RMS torque magnitude per joint over the cell, N*m

    def relative_joint_torque(self) -> FloatArray:
        """(D, J) torque magnitudes with each joint's own peak = 1: where in time each joint works hardest."""
        norm = self.joint_torque_norm
        peak = norm.max(axis=0)
        return np.asarray(norm / np.where(peak > 0, peak, 1.0))


@dataclass(frozen=True)
class Evaluation:
    """One evaluated motion. Arrays are per quadrature node (N,) or per node and joint (N, J, ...)."""

    x: FloatArray
    total: float
    terms: dict[str, float]
    torque_integral: float  # sum_s dt_s w(t_s) sum_j |tau_j|^2 in N^2 m^2 s
    times: FloatArray  # (N,) frames: the quadrature's nodes
    dt: FloatArray  # (N,) seconds: the quadrature's weights
    weight: FloatArray  # (N,) w(t)
    joint_torque: FloatArray  # (N, J, 3) N*m per Euler channel (x, y, z); 0 where a joint has no hinge
    sample_cost: FloatArray  # (N,) sum_j |tau_j|^2, unweighted, N^2 m^2
    angles: FloatArray  # (N, J, 3) radians, every joint (IK solved)
    positions: FloatArray  # (N, J, 3) world joint positions, metres
    density: FloatArray  # (N,) per-second cost of every timed term; sum(dt * density) is their sum
    quadrature: Quadrature
    physics: PhysicsRows | None = None  # a free root's rows (residual, contact forces, sliding)

    @property
    def joint_torque_norm(self) -> FloatArray:
        return np.linalg.norm(self.joint_torque, axis=2)

    def display(self) -> DisplaySamples:
        """The evaluation at the display samples (the heat band, the viewport's torque tint)."""
        q = self.quadrature
        squared = (self.joint_torque * self.joint_torque).sum(axis=2)
        return DisplaySamples(
            times=q.display_times.copy(),
            weight=q.display(self.weight),
            density=q.display(self.density),
            sample_cost=q.display(self.sample_cost),
            joint_torque_norm=np.sqrt(q.display(squared)),
        )


def term_names(problem: Problem) -> tuple[str, ...]:
    """The names of ``problem``'s cost terms, in the order evaluations give them."""
    extra = tuple(t.label for t in problem.scene.settings.terms)
    free = FREE_TERMS if problem.scene.settings.root == "free" else ()
    return TERMS + free + extra + ((LIMITS_LABEL,) if problem.limits is not None else ())


def gauss_newton_refusal(problem: Problem) -> str:
    """Why the cost of ``problem`` has no Gauss-Newton model ("" when it has one)."""
    scene = problem.scene
    if scene.rig.ik_handles:
        return "the scene has IK handles (their solved angles have no derivatives here)"
    if any(t.kind == "plugin" for t in scene.settings.terms):
        return "a plugin cost term has no least-squares form"
    if rig_depth(scene.rig) > MUJOCO_MAX_DEPTH:
        return f"the rig is deeper than MuJoCo takes ({MUJOCO_MAX_DEPTH} joints)"
    return ""


class Evaluator:
    """Evaluates x for one problem. Not thread-safe: each worker thread builds its own."""

    def __init__(
        self,
        problem: Problem,
        weights: Weights | None = None,
        dynamics: Dynamics | None = None,
        refine: int = 1,
        quadrature: Quadrature | None = None,
        contacts: ContactPoints | None = None,
        checkpoint: Callable[[], None] | None = None,
    ) -> None:
        """``dynamics``: a model built for the same rig (see ``InverseDynamics.compatible``); ``refine``
        multiplies the quadrature's nodes (the result check uses 2); ``quadrature``: other nodes;
        ``contacts``: a free root's contact points at these nodes (None: the scene's);
        ``checkpoint``: called between the steps of this construction (each channel's samples, the
        start's motion, its terms' calibration); it may raise to give the construction up."""
        between = checkpoint if checkpoint is not None else _go_on
        limit_blas_threads()
        self.problem = problem
        scene = problem.scene
        rig = scene.rig
        self.quadrature = quadrature if quadrature is not None else scene_quadrature(scene, refine)
        self.times = self.quadrature.times
        n = len(self.times)
        self.spf = scene.seconds_per_frame
        self.dt = self.quadrature.weights * self.spf
        self.duration = float(self.dt.sum())
        self.chains = [chain_solver(rig, h) for h in rig.ik_handles]
        # With IK, every channel is also sampled just before and after each node, never across a key.
        breaks = self.quadrature.breaks
        after = np.clip(np.searchsorted(breaks, self.times), 1, len(breaks) - 1)
        nearest = np.minimum(self.times - breaks[after - 1], breaks[after] - self.times)
        self._ik_step = np.minimum(IK_TIME_STEP, IK_STEP_FRACTION * nearest)
        h = self._ik_step
        grid = np.concatenate([self.times, self.times - h, self.times + h]) if self.chains else self.times
        self._grid = grid
        joints = len(rig.joints)
        self._angles = np.zeros((len(grid), joints, 3))
        self._d1 = np.zeros_like(self._angles)
        self._d2 = np.zeros_like(self._angles)
        self._targets = np.zeros((len(grid), len(rig.ik_handles), 3))
        for ref in scene.channel_refs():
            between()
            v, a, b = scene.channel(ref).evaluate(grid)
            if ref.kind == "joint":
                self._angles[:, ref.owner, ref.axis] = v
                self._d1[:, ref.owner, ref.axis] = a
                self._d2[:, ref.owner, ref.axis] = b
            else:
                self._targets[:, ref.owner, ref.axis] = v
        # q_ref of IK chains: their joints' own channels
        for chain in self.chains:
            for i in chain.joints:
                for axis in range(3):
                    self._angles[:, i, axis] = rig.joints[i].channels[axis].evaluate(grid)[0]
        self._ik_ref = [self._angles[:, c.joints].copy() for c in self.chains]
        self._ik_warm: list[FloatArray | None] = [None for _ in self.chains]
        ancestors: set[int] = set()
        for c in self.chains:
            k = c.parent
            while k >= 0:
                ancestors.add(k)
                k = rig.joints[k].parent
        self._ancestors = sorted(ancestors)
        # joints whose angles change with x: optimized FK channels and every IK-solved joint
        moving = {r.owner for r in problem.refs if r.kind == "joint"} | rig.ik_joints()
        self._ancestor_frames = (
            forward_kinematics(rig, self._angles, self._ancestors)
            if self._ancestors and not (moving & ancestors)
            else None
        )
        self._batch = CurveBatch(problem.keys, problem.key_offset, grid)
        kinds = np.array([r.kind for r in problem.refs], dtype=object)
        self._fk_rows = np.nonzero(kinds == "joint")[0]
        self._fk_owner = np.array([problem.refs[r].owner for r in self._fk_rows], dtype=np.intp)
        self._fk_axis = np.array([problem.refs[r].axis for r in self._fk_rows], dtype=np.intp)
        self._tr_rows = np.nonzero(kinds == "translation")[0]  # a free root's translation channels
        self._tr_owner = np.array([problem.refs[r].owner for r in self._tr_rows], dtype=np.intp)
        self._tr_axis = np.array([problem.refs[r].axis for r in self._tr_rows], dtype=np.intp)
        self._ik_rows = np.nonzero(kinds == "ik")[0]
        self._ik_owner = np.array([problem.refs[r].owner for r in self._ik_rows], dtype=np.intp)
        self._ik_axis = np.array([problem.refs[r].axis for r in self._ik_rows], dtype=np.intp)
        if dynamics is None or not dynamics.compatible(scene):
            dynamics = inverse_dynamics(rig, scene.settings.gravity, scene.settings.meters_per_unit)
        self.dynamics: Dynamics = dynamics
        layout = self.dynamics.layout
        self.layout = layout
        self._dof_joint = layout.joint_of_dof
        axis_of = np.full(layout.nv, -1, dtype=np.intp)
        for i in range(joints):
            for axis in range(3):
                if layout.column[i, axis] >= 0:
                    axis_of[layout.column[i, axis]] = axis
        self._dof_axis = axis_of
        # Without IK, the hot path works in the DOF layout (SI units) straight from the curves.
        spf = self.spf
        self._base_dof = (
            self._angles[:n][:, layout.joint_of_dof, axis_of],
            self._d1[:n][:, layout.joint_of_dof, axis_of] / spf,
            self._d2[:n][:, layout.joint_of_dof, axis_of] / (spf * spf),
        )
        dof_rows, dof_cols = [], []
        for row, (i, axis) in enumerate(zip(self._fk_owner, self._fk_axis, strict=True)):
            if layout.column[i, axis] >= 0:
                dof_rows.append(self._fk_rows[row])
                dof_cols.append(layout.column[i, axis])
        self._dof_rows = np.array(dof_rows, dtype=np.intp)
        self._dof_cols = np.array(dof_cols, dtype=np.intp)
        self._size_m = rig.size() * scene.settings.meters_per_unit
        # the trajectory term's normalizer: duration x joints x (a tenth of the character's size)^2
        self._traj_norm = self.duration * len(rig.joints) * (TRAJ_UNIT * self._size_m) ** 2
        self._grad_layout: tuple[NDArray[np.intp], NDArray[np.intp]] | None = None
        self._node_parameters: NodeParameters | None = None  # the Gauss-Newton model's node structure
        self._rows: tuple[bool, ResidualRows] | None = None  # and its residuals' row groups
        # joint (-1 for IK targets) and Euler axis of each parametrized channel
        self._ref_joint = np.array(
            [r.owner if r.kind == "joint" else -1 for r in problem.refs], dtype=np.intp
        )
        self._ref_axis = np.array([r.axis for r in problem.refs], dtype=np.intp)
        self.torque_weight = scene.settings.torque_weight
        terms, limits = scene.settings.terms, problem.limits
        self.extras = (
            TermSet(problem, terms, self.times, self.dt, limits) if terms or limits is not None else None
        )
        self.set_weights(weights or scene.settings.weights)
        # Reference quantities of the original motion.
        between()
        motion0 = self._dof_motion(problem.x0)
        between()
        torque0 = self.dynamics.run(*motion0)
        self._pos0 = self.dynamics.positions().copy()
        self._c0 = float(np.einsum("s,sd->", self.dt, torque0 * torque0))
        self._c0_norm = self._c0 if self._c0 > 1e-300 else 1.0
        if self.extras is not None:
            between()
            self.extras.calibrate(self.motion(problem.x0))
        self.free: FreeRootCost | None = None
        if scene.settings.root == "free":
            between()
            if contacts is None:
                contacts = scene_contacts(scene, self.times)
            physics = FreePhysics(scene, self.times, contacts)
            self._free_model = physics.model
            self._free_base = physics.model.translations(self.times)
            self.free = FreeRootCost(physics, self.dt, self.times, physics.rows(self._free_state(problem.x0)))
            self._free_moved()

    # -- weights ---------------------------------------------------------------------------------
    def set_weights(self, weights: Weights) -> None:
        self.weights = weights
        self.time_weight = weights.time_weight(self.times)
        joint_reg = weights.joint_regularization
        self.param_weight = np.array(
            [weights.regularization + joint_reg.get(o, 0.0) for o in self.problem.owner], dtype=np.float64
        )
        self.traj_weight = weights.regularization

    # -- motion ----------------------------------------------------------------------------------
    def _motion(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Angles, d/dt and d2/dt2 per frame for every joint on the sample grid (G, J, 3)."""
        table = self.problem.tangent_table(x)
        v, d1, d2 = self._batch.evaluate(table)
        ang = self._angles.copy()
        if len(self._fk_rows):
            ang[:, self._fk_owner, self._fk_axis] = v[self._fk_rows].T
        if not self.chains:
            vel = self._d1.copy()
            acc = self._d2.copy()
            if len(self._fk_rows):
                vel[:, self._fk_owner, self._fk_axis] = d1[self._fk_rows].T
                acc[:, self._fk_owner, self._fk_axis] = d2[self._fk_rows].T
            return ang, vel, acc
        targets = self._targets.copy()
        if len(self._ik_rows):
            targets[:, self._ik_owner, self._ik_axis] = v[self._ik_rows].T
        n = len(self.times)
        vel = self._d1[:n].copy()
        acc = self._d2[:n].copy()
        if len(self._fk_rows):
            vel[:, self._fk_owner, self._fk_axis] = d1[self._fk_rows, :n].T
            acc[:, self._fk_owner, self._fk_axis] = d2[self._fk_rows, :n].T
        rig = self.problem.scene.rig
        if self._ancestors and self._ancestor_frames is not None:
            rot, pos = self._ancestor_frames  # the chains' ancestors do not move with x
        elif self._ancestors:
            rot, pos = forward_kinematics(rig, ang, self._ancestors)
        for k, chain in enumerate(self.chains):
            m = len(self._grid)
            if chain.parent >= 0:
                prot, ppos = rot[:, chain.parent], pos[:, chain.parent]
            else:
                prot, ppos = np.broadcast_to(np.eye(3), (m, 3, 3)), np.zeros((m, 3))
            q = chain.solve(targets[:, k], prot, ppos, self._ik_ref[k], self._ik_warm[k])
            self._ik_warm[k] = q
            ang[:, chain.joints] = q
            q0, qm, qp = q[:n], q[n : 2 * n], q[2 * n :]
            h = self._ik_step[:, None, None]
            vel[:, chain.joints] = (qp - qm) / (2.0 * h)
            acc[:, chain.joints] = (qp - 2.0 * q0 + qm) / (h * h)
        return ang[:n], vel, acc

    def _dof_of(self, motion: Motion) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The hinges' angles, velocities and accelerations (N, nv) of a sampled motion (SI units)."""
        j, a = self._dof_joint, self._dof_axis
        return motion.angles[:, j, a], motion.velocities[:, j, a], motion.accelerations[:, j, a]

    def _dof_motion(self, x: FloatArray, keep: bool = False) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Hinge angles (rad), velocities (rad/s) and accelerations (rad/s^2), each (N, nv); ``keep``:
        the curves keep their solved segments for a gradient's sensitivities."""
        if self.chains:
            ang, vel, acc = self._motion(x)
            n = len(self.times)
            j, a = self._dof_joint, self._dof_axis
            return ang[:n][:, j, a], vel[:, j, a] / self.spf, acc[:, j, a] / (self.spf * self.spf)
        v, d1, d2 = self._batch.evaluate(self.problem.tangent_table(x), keep)
        q, qd, qdd = (b.copy() for b in self._base_dof)
        rows, cols = self._dof_rows, self._dof_cols
        if len(rows):
            q[:, cols] = v[rows].T
            qd[:, cols] = d1[rows].T / self.spf
            qdd[:, cols] = d2[rows].T / (self.spf * self.spf)
        return q, qd, qdd

    def _simulate(self, x: FloatArray, motion: Motion | None = None) -> tuple[FloatArray, FloatArray | None]:
        """Torques (N, nv) and, when the trajectory term needs them, joint positions (N, J, 3) in metres.

        ``motion``: the sampled motion when the caller has it already (the extra terms need it too).
        """
        tau = self.dynamics.run(*(self._dof_motion(x) if motion is None else self._dof_of(motion)))
        return tau, (self.dynamics.positions() if self.traj_weight > 0.0 else None)

    # -- a free root ------------------------------------------------------------------------------
    def _free_state(
        self, x: FloatArray, motion: Motion | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The free model's qpos, qvel, qacc (N, nv) at x: the sampled rotations and the translations,
        the parametrized ones from x (SI units)."""
        motion = motion if motion is not None else self.motion(x)
        p, v, a = (b.copy() for b in self._free_base)
        if len(self._tr_rows):
            n, mpu, spf = len(self.times), self.problem.scene.settings.meters_per_unit, self.spf
            value, d1, d2 = self._batch.evaluate(self.problem.tangent_table(x))
            rows, owner, axis = self._tr_rows, self._tr_owner, self._tr_axis
            p[:, owner, axis] = value[rows, :n].T * mpu
            v[:, owner, axis] = d1[rows, :n].T * mpu / spf
            a[:, owner, axis] = d2[rows, :n].T * mpu / (spf * spf)
        return self._free_model.state(
            self.times, motion.angles, motion.velocities, motion.accelerations, (p, v, a)
        )

    def _free_moved(self) -> None:
        """The free model's columns the parameters move, each channel's place among them (-1: none)
        and its unit (1 for angles, metres per scene unit for translations)."""
        model = self._free_model
        cols = np.full(len(self.problem.refs), -1, dtype=np.intp)
        unit = np.ones(len(self.problem.refs))
        mpu = self.problem.scene.settings.meters_per_unit
        for c, ref in enumerate(self.problem.refs):
            if ref.kind == "joint":
                cols[c] = model.hinge[ref.owner, ref.axis]
            elif ref.kind == "translation":
                cols[c] = model.slide[ref.owner, ref.axis]
                unit[c] = mpu
        dofs = np.unique(cols[cols >= 0])
        place = np.array([int(np.searchsorted(dofs, d)) if d >= 0 else -1 for d in cols], dtype=np.intp)
        self._free_dofs, self._free_place, self._free_unit = dofs, place, unit

    def _free_terms(
        self, x: FloatArray, raw: PhysicsRows, motion: Motion
    ) -> tuple[list[float], float, list[FloatArray], FloatArray, FloatArray]:
        """As :meth:`_terms` for a free root; also the rows' deviations and weights (N, R)."""
        free = self.free
        assert free is not None
        dev = free.deviations(raw)
        w = free.weights(
            self.time_weight, self.torque_weight, self.traj_weight, self.problem.scene.settings.physics
        )
        groups = free.values(dev, w)
        torque = free.physics.groups["torque"]
        per_sample = np.einsum("sd,sd->s", raw.rows[:, torque], raw.rows[:, torque])
        integral = float(np.dot(self.dt * self.time_weight, per_sample))
        u = (x - self.problem.x0) / self.problem.scale
        param = float(np.dot(self.param_weight, u * u)) / max(len(u), 1)
        values = [groups["torque"][0], param, groups["traj"][0]] + [groups[t][0] for t in FREE_TERMS]
        densities = [groups[t][1] for t in ("torque", "traj", *FREE_TERMS)]
        if self.extras is not None:
            extra = self.extras.densities(motion)
            values += self.extras.values(extra)
            densities += extra
        return values, integral, densities, dev, w

    def _free_block(self) -> int:
        """Nodes per block of the free model's derivatives (their memory bounded)."""
        free = self.free
        assert free is not None
        per_node = 8 * free.physics.width * (3 * len(self._free_dofs) + 2)
        return max(1, GAUSS_NEWTON_BLOCK_BYTES // max(1, per_node))

    # -- cost ------------------------------------------------------------------------------------
    @property
    def term_names(self) -> tuple[str, ...]:
        """Names of the terms, in the order ``total`` returns them."""
        return term_names(self.problem)

    def motion(self, x: FloatArray) -> Motion:
        """The sampled motion (SI units) the extra terms read."""
        ang, vel, acc = self._motion(x)
        n = len(self.times)
        jerk = None
        if self.extras is not None and self.extras.needs_jerk:
            jerk = self._batch.jerk(self.problem.tangent_table(x))[:, :n] / self.spf**3
        return Motion(ang[:n], vel[:n] / self.spf, acc[:n] / self.spf**2, jerk)

    def _terms(
        self, x: FloatArray, tau: FloatArray, positions: FloatArray | None, motion: Motion | None = None
    ) -> tuple[list[float], float, list[FloatArray]]:
        """Term values, the torque integral, and the per-sample densities of the timed terms."""
        per_sample = np.einsum("sd,sd->s", tau, tau)
        torque_density = self.torque_weight * self.time_weight * per_sample / self._c0_norm
        integral = float(np.dot(self.dt * self.time_weight, per_sample))
        torque = self.torque_weight * integral / self._c0_norm
        u = (x - self.problem.x0) / self.problem.scale
        param = float(np.dot(self.param_weight, u * u)) / max(len(u), 1)
        traj = 0.0
        traj_density = np.zeros_like(per_sample)
        if self.traj_weight > 0.0 and positions is not None:
            diff = positions - self._pos0
            sq = np.einsum("sjk,sjk->s", diff, diff)
            traj_density = self.traj_weight * sq / self._traj_norm
            traj = float(np.dot(self.dt, traj_density))
        values = [torque, param, traj]
        densities = [torque_density, traj_density]
        if self.extras is not None:
            extra = self.extras.densities(motion if motion is not None else self.motion(x))
            values += self.extras.values(extra)
            densities += extra
        return values, integral, densities

    def total(self, x: FloatArray) -> tuple[float, tuple[float, ...]]:
        """Total cost and its terms (named by ``term_names``): the hot path of the optimizer."""
        if self.free is not None:
            m = self.motion(x)
            raw = self.free.physics.rows(self._free_state(x, m))
            free_values = self._free_terms(x, raw, m)[0]
            return float(sum(free_values)), tuple(free_values)
        motion = self.motion(x) if self.extras is not None else None
        tau, positions = self._simulate(x, motion)
        values = self._terms(x, tau, positions, motion)[0]
        return float(sum(values)), tuple(values)

    def evaluate(self, x: FloatArray) -> Evaluation:
        """Everything about x: terms, per-sample torques and costs, angles, positions."""
        x = np.array(x, dtype=np.float64)
        motion = self.motion(x)  # once: the torques, the terms and the angles all read it
        if self.free is not None:
            return self._free_evaluation(x, motion)
        tau, _ = self._simulate(x, motion)
        positions = self.dynamics.positions()
        values, integral, densities = self._terms(x, tau, positions, motion)
        where = (self._dof_joint, self._dof_axis)
        return self._evaluation(x, values, integral, densities, tau, where, motion, positions)

    def _free_evaluation(self, x: FloatArray, motion: Motion) -> Evaluation:
        free = self.free
        assert free is not None
        raw = free.physics.rows(self._free_state(x, motion))
        values, integral, densities, _, _ = self._free_terms(x, raw, motion)
        phys = free.physics
        tau = raw.rows[:, phys.groups["torque"]]
        where = (phys.torque_joint, phys.torque_axis)
        return self._evaluation(x, values, integral, densities, tau, where, motion, raw.positions, raw)

    def _evaluation(
        self,
        x: FloatArray,
        values: list[float],
        integral: float,
        densities: list[FloatArray],
        tau: FloatArray,
        where: tuple[NDArray[np.intp], NDArray[np.intp]],
        motion: Motion,
        positions: FloatArray,
        physics: PhysicsRows | None = None,
    ) -> Evaluation:
        """The evaluation of ``x`` from its terms and its torques ``tau`` (per node, hinge at ``where``:
        joint and axis), fixed or free root alike."""
        n, joints = len(self.times), len(self.problem.scene.rig.joints)
        joint_torque = np.zeros((n, joints, 3))
        joint_torque[:, where[0], where[1]] = tau
        return Evaluation(
            x=x,
            total=float(sum(values)),
            terms=dict(zip(self.term_names, values, strict=True)),
            torque_integral=integral,
            times=self.times.copy(),
            dt=self.dt.copy(),
            weight=self.time_weight.copy(),
            joint_torque=joint_torque,
            sample_cost=np.einsum("sd,sd->s", tau, tau),
            angles=motion.angles.copy(),
            positions=positions.copy(),
            density=np.sum(densities, axis=0),
            quadrature=self.quadrature,
            physics=physics,
        )

    def _free_gradient(
        self,
        x: FloatArray,
        progress: Callable[[int, int], None] | None = None,
        between: Callable[[], None] | None = None,
    ) -> tuple[float, tuple[float, ...], FloatArray]:
        """The gradient for a free root: the rows' derivatives by the moved degrees of freedom (the
        contact forces re-solved on their active set), block by block, seeded with 2 W r, then the
        curves' sensitivities. ``progress``: as :meth:`gradient`'s (the curves' half told at its end)."""
        free = self.free
        assert free is not None
        p = self.problem
        motion = self.motion(x)
        state = self._free_state(x, motion)
        n, dofs = len(self.times), self._free_dofs
        u = np.zeros((n, len(dofs), 3))
        parts: list[PhysicsRows] = []
        block = self._free_block()
        w_all = free.weights(self.time_weight, self.torque_weight, self.traj_weight, p.scene.settings.physics)
        for start in range(0, n, block):
            if progress is not None:
                progress(start, 2 * n)
            rows = slice(start, min(start + block, n))
            jac = free.physics.jacobians(state, dofs, rows, between)
            parts.append(jac.raw)
            dev = jac.raw.rows.copy()
            dev[:, free.physics.groups["traj"]] -= free.positions0[rows]
            u[rows] = 2.0 * np.einsum("sr,srkw->skw", w_all[rows] * dev, jac.by_state)
        raw = _joined(parts)
        values, _, _, _, _ = self._free_terms(x, raw, motion)
        spf = self.spf
        grad = np.zeros(p.n)
        squares = None
        if self.extras is not None:
            squares = self.extras.least_squares(motion, self._ref_joint, self._ref_axis)
        needs_jerk = self.extras is not None and self.extras.needs_jerk
        place, unit = self._free_place, self._free_unit
        for sens in self._batch.sensitivity_chunks(p.tangent_table(x), p.rows, p.cols, jerk=needs_jerk):
            s, kd = sens.sample, place[sens.channel]
            ok = kd >= 0
            contrib = np.zeros(len(s))
            kk, ss = kd[ok], s[ok]
            contrib[ok] = unit[sens.channel[ok]] * (
                u[ss, kk, 0] * sens.value[ok]
                + u[ss, kk, 1] * sens.d1[ok] / spf
                + u[ss, kk, 2] * sens.d2[ok] / spf**2
            )
            if self.extras is not None and squares is not None:
                contrib += self.extras.gradient(squares, sens)
            grad += np.bincount(sens.param, weights=contrib, minlength=p.n)
        z = (x - p.x0) / p.scale
        grad += 2.0 * self.param_weight * z / p.scale / max(p.n, 1)
        if progress is not None:
            progress(2 * n, 2 * n)
        return float(sum(values)), tuple(values), grad

    # -- gradient --------------------------------------------------------------------------------
    def _gradient_layout(self) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Hinges the parameters move, and each parametrized channel's place among them (-1: none)."""
        if self._grad_layout is None:
            cols = np.full(len(self.problem.refs), -1, dtype=np.intp)
            for c, ref in enumerate(self.problem.refs):
                if ref.kind == "joint":
                    cols[c] = self.layout.column[ref.owner, ref.axis]
            dofs = np.unique(cols[cols >= 0])
            place = np.array([int(np.searchsorted(dofs, d)) if d >= 0 else -1 for d in cols], dtype=np.intp)
            self._grad_layout = (dofs, place)
        return self._grad_layout

    def gradient(
        self,
        x: FloatArray,
        progress: Callable[[int, int], None] | None = None,
        checkpoint: Callable[[], None] | None = None,
    ) -> tuple[float, tuple[float, ...], FloatArray]:
        """Total, terms and the gradient d total / d x. ``checkpoint``: called between chunks of the
        curves' sensitivities (and between parameters of a gradient by differences); it may raise to
        give the evaluation up (a Stop), as in :meth:`gauss_newton`.

        Inverse dynamics: the seeded derivatives of ``InverseDynamics.gradients`` (a reverse sweep, or
        differences of one moved hinge at a time with the mass matrix for accelerations). Curves:
        each parameter re-evaluates only the samples of the two segments beside its key. Scenes with
        IK handles or plugin terms fall back to central differences of the whole cost.

        ``progress(done, total)``: told the steps done of all as they are done, two steps a sample:
        its physics (slice by slice, where the dynamics slices: :class:`StopAwareDynamics`), then its
        curves' derivatives (counted as their share of the (parameter, sample) pairs done, chunk by
        chunk). On the reduced CMU clip the two take about 8 s and 10 s of a 22 s gradient.
        """
        plugin = self.extras is not None and any(s.kind == "plugin" for s in self.extras.specs)
        between = checkpoint if checkpoint is not None else _go_on
        if self.chains or plugin:
            return self._gradient_by_differences(x, between)
        if self.free is not None:
            return self._free_gradient(x, progress, between)
        p = self.problem
        steps = 2 * len(self.times)
        if progress is not None:
            progress(0, steps)  # under way (sampling the motion comes first)
        # the extra terms read the sampled motion: sampled once, the hinges' motion taken from it
        motion = self.motion(x) if self.extras is not None else None
        q, qd, qdd = self._dof_motion(x, keep=True) if motion is None else self._dof_of(motion)
        dyn = self.dynamics
        dofs, place = self._gradient_layout()
        traj = self.traj_weight > 0.0
        # the seeds: g = d total / d torque and d total / d positions, from each chunk's own torques
        gw = 2.0 * self.torque_weight * (self.dt * self.time_weight)[:, None] / self._c0_norm
        pw = 2.0 * self.traj_weight * self.dt[:, None, None] / self._traj_norm if traj else None

        def seeds(rows: slice, tau: FloatArray, pos: FloatArray) -> tuple[FloatArray, FloatArray | None]:
            return gw[rows] * tau, None if pw is None else pw[rows] * (pos - self._pos0[rows])

        if progress is not None and hasattr(dyn, "progress"):  # the slicing dynamics tells each slice
            dyn.progress = lambda done, _: progress(done, steps)
        d = dyn.gradients(q, qd, qdd, seeds, dofs)
        between()
        nodes, pairs, pairs_done = len(q), max(self._batch.pair_count(p.rows), 1), 0
        if progress is not None:
            progress(nodes, steps)
        values, _, _ = self._terms(x, d.torque, d.positions if traj else None, motion)
        ua, uv, uq = d.mass_times_g, d.by_velocity, d.by_position
        needs_jerk = self.extras is not None and self.extras.needs_jerk
        spf = self.spf
        grad = np.zeros(p.n)
        squares = None
        if self.extras is not None and motion is not None:
            squares = self.extras.least_squares(motion, self._ref_joint, self._ref_axis)
            between()
        for sens in self._batch.sensitivity_chunks(p.tangent_table(x), p.rows, p.cols, jerk=needs_jerk):
            between()
            s, kd = sens.sample, place[sens.channel]
            ok = kd >= 0
            contrib = np.zeros(len(s))
            kk, ss = kd[ok], s[ok]
            contrib[ok] = (
                uq[ss, kk] * sens.value[ok]
                + uv[ss, kk] * sens.d1[ok] / spf
                + (ua[ss, kk] * sens.d2[ok] / (spf * spf))
            )
            if self.extras is not None and squares is not None:
                contrib += self.extras.gradient(squares, sens)
            grad += np.bincount(sens.param, weights=contrib, minlength=p.n)
            pairs_done += len(s)
            if progress is not None:
                progress(nodes + min(nodes * pairs_done // pairs, nodes), steps)
        u = (x - p.x0) / p.scale
        grad += 2.0 * self.param_weight * u / p.scale / max(p.n, 1)
        return float(sum(values)), tuple(values), grad

    def gauss_newton(
        self,
        x: FloatArray,
        checkpoint: Callable[[], None] | None = None,
        sparse: bool = False,
        progress: Callable[[int, int], None] | None = None,
    ) -> tuple[float, tuple[float, ...], FloatArray, Hessian]:
        """Total, terms, gradient and the Gauss-Newton matrix H ~ d2 total / dx2 (n, n): a dense array,
        or a sparse (CSC) one with ``sparse``.

        The torque and trajectory terms are weighted sums of squares of residuals r(x) (torques,
        position differences at the nodes), so H = 2 J^T W J with J = dr/dx, exact for the
        regularization; the extra terms add their least-squares rows (``TermSet.least_squares``: one
        deviation per node and channel); plugin terms have no such model (``gauss_newton_refusal``).
        J comes from the torques' derivatives by each moved hinge (``InverseDynamics.jacobians``)
        times the curves' sensitivities, block of nodes by block (:mod:`optimo_rt.solver.gauss_newton`).
        ``checkpoint``: called between chunks and blocks; it may raise to give the evaluation up (a Stop).
        ``progress(done, total)``: told the nodes done of all, before the first block and after each.
        """
        why = gauss_newton_refusal(self.problem)
        if self.free is not None and not why:
            return self._free_gauss_newton(x, checkpoint, sparse, progress)
        if why or not isinstance(self.dynamics, InverseDynamics):
            raise ValueError(f"no Gauss-Newton model: {why or 'not a MuJoCo model'}")
        p = self.problem
        # the extra terms read the sampled motion: sampled once, the hinges' motion taken from it
        motion = self.motion(x) if self.extras is not None else None
        q, qd, qdd = self._dof_motion(x, keep=True) if motion is None else self._dof_of(motion)
        dofs, place = self._gradient_layout()
        traj = self.traj_weight > 0.0
        needs_jerk = self.extras is not None and self.extras.needs_jerk
        between = checkpoint if checkpoint is not None else _go_on
        parts = []
        for part in self._batch.sensitivity_chunks(p.tangent_table(x), p.rows, p.cols, jerk=needs_jerk):
            between()
            parts.append(part)
        sens = Sensitivity.joined(parts)
        between()
        nodes, k, channels, joints = len(self.times), len(dofs), len(p.refs), len(p.scene.rig.joints)
        layout = self._node_parameters
        if layout is None or not layout.fits(sens):
            layout = self._node_parameters = NodeParameters.of(sens, nodes, channels, p.n)
            between()
        groups = self._residual_rows(dofs, place, traj)
        w_torque = self.torque_weight * self.dt * self.time_weight / self._c0_norm
        w_traj = self.traj_weight * self.dt / self._traj_norm
        squares = None
        if self.extras is not None and motion is not None:
            squares = self.extras.least_squares(motion, self._ref_joint, self._ref_axis)
        out = NormalEquations(p.n, sparse)
        torque, positions = np.empty((nodes, self.layout.nv)), np.empty((nodes, joints, 3))
        # a node's share of a block: its Jacobians (twice: as computed, as residual rows), its rows of
        # J (at most every row by every channel's slots) and its curves' sensitivities
        residual_rows = self.layout.nv + (3 * joints if traj else 0)
        per_node = 8 * (6 * residual_rows * (k + 1) + (residual_rows + 4) * channels * layout.width)
        block = max(1, GAUSS_NEWTON_BLOCK_BYTES // max(1, per_node))
        for start in range(0, nodes, block):
            between()
            if progress is not None:
                progress(start, nodes)
            stop = min(start + block, nodes)
            rows = slice(start, stop)
            jac = self.dynamics.jacobians(
                q[rows], qd[rows], qdd[rows], dofs, positions=traj, checkpoint=checkpoint
            )
            torque[rows], positions[rows] = jac.torque, jac.positions
            size = stop - start
            # the residuals' rows: torques, then (with the trajectory term) the positions' coordinates
            by_state = np.zeros((size, self.layout.nv + (3 * joints if traj else 0), k, 3))
            for i, by in enumerate((jac.by_position, jac.by_velocity, jac.by_acceleration)):
                by_state[:, : self.layout.nv, :, i] = by
            root_w = np.sqrt(w_torque[rows])
            weights = [np.broadcast_to(root_w[:, None], jac.torque.shape)]  # each row's, each node's
            residual = [jac.torque * root_w[:, None]]
            if traj and jac.positions_by_position is not None:
                root_p = np.sqrt(w_traj[rows])
                by_state[:, self.layout.nv :, :, 0] = jac.positions_by_position.reshape(size, 3 * joints, k)
                weights.append(np.broadcast_to(root_p[:, None], (size, 3 * joints)))
                residual.append((jac.positions - self._pos0[rows]).reshape(size, -1) * root_p[:, None])
            row_weights, residuals = np.concatenate(weights, axis=1), np.concatenate(residual, axis=1)
            curves = layout.curves(sens, start, stop, self.spf)
            jerks = layout.curves(sens, start, stop, self.spf, jerk=True) if needs_jerk else None
            group_rows = group_jacobians(groups, by_state, row_weights, curves)
            for lo, hi in layout.runs_in(start, stop):
                m = slice(lo - start, hi - start)
                cols = layout.columns[lo]
                add_run(out, cols, [rows_of[m] for rows_of in group_rows], residuals[m], groups)
                if squares is not None:  # the extra terms: one deviation per node and channel
                    w_value, we_value, w_jerk, we_jerk = (t[lo:hi] for t in squares)
                    add_diagonal_run(out, cols, curves[m, :, 0], w_value, we_value)
                    if jerks is not None:
                        add_diagonal_run(out, cols, jerks[m, :, 0], w_jerk, we_jerk)
        if progress is not None:
            progress(nodes, nodes)
        values, _, _ = self._terms(x, torque, positions if traj else None, motion)
        u = (x - p.x0) / p.scale
        scale = max(p.n, 1)
        out.add_diagonal(2.0 * self.param_weight / (p.scale * p.scale) / scale)
        grad, hess = out.result()
        grad += 2.0 * self.param_weight * u / p.scale / scale
        return float(sum(values)), tuple(values), grad, hess

    def _free_gauss_newton(
        self,
        x: FloatArray,
        checkpoint: Callable[[], None] | None,
        sparse: bool,
        progress: Callable[[int, int], None] | None = None,
    ) -> tuple[float, tuple[float, ...], FloatArray, Hessian]:
        """As :meth:`gauss_newton` for a free root: every row of :mod:`optimo_rt.solver.free_physics`
        (torques, residual wrench, sliding, ground, positions) weighted, its derivatives by each
        channel's value, rate and acceleration, the contact forces held."""
        free = self.free
        assert free is not None
        p = self.problem
        motion = self.motion(x)
        state = self._free_state(x, motion)
        dofs, place = self._free_dofs, self._free_place
        needs_jerk = self.extras is not None and self.extras.needs_jerk
        sens = self._batch.sensitivity(p.tangent_table(x), p.rows, p.cols, jerk=needs_jerk)
        nodes, k, channels = len(self.times), len(dofs), len(p.refs)
        layout = self._node_parameters
        if layout is None or not layout.fits(sens):
            layout = self._node_parameters = NodeParameters.of(sens, nodes, channels, p.n)
        unit = self._free_unit
        squares = None
        if self.extras is not None:
            squares = self.extras.least_squares(motion, self._ref_joint, self._ref_axis)
        weights = free.weights(
            self.time_weight, self.torque_weight, self.traj_weight, p.scene.settings.physics
        )
        root_w = np.sqrt(weights)
        out = NormalEquations(p.n, sparse)
        groups = ResidualRows.of(np.ones((free.physics.width, k), dtype=bool), place)
        parts: list[PhysicsRows] = []
        block = self._free_block()
        for start in range(0, nodes, block):
            if checkpoint is not None:
                checkpoint()
            if progress is not None:
                progress(start, nodes)
            stop = min(start + block, nodes)
            rows = slice(start, stop)
            jac = free.physics.jacobians(state, dofs, rows, checkpoint)
            parts.append(jac.raw)
            dev = jac.raw.rows.copy()
            dev[:, free.physics.groups["traj"]] -= free.positions0[rows]
            residual = dev * root_w[rows]
            curves = layout.curves(sens, start, stop, self.spf)
            jerks = layout.curves(sens, start, stop, self.spf, jerk=True) if needs_jerk else None
            # every row moves with every moved degree of freedom here (one group); translations in m
            scaled = curves * unit[None, :, None, None]
            jacobians = group_jacobians(groups, jac.by_state, root_w[rows], scaled)
            for lo, hi in layout.runs_in(start, stop):
                m = slice(lo - start, hi - start)
                cols = layout.columns[lo]
                add_run(out, cols, [j[m] for j in jacobians], residual[m], groups)
                if squares is not None:
                    w_value, we_value, w_jerk, we_jerk = (t[lo:hi] for t in squares)
                    add_diagonal_run(out, cols, curves[m, :, 0], w_value, we_value)
                    if jerks is not None:
                        add_diagonal_run(out, cols, jerks[m, :, 0], w_jerk, we_jerk)
        values, _, _, _, _ = self._free_terms(x, _joined(parts), motion)
        if progress is not None:
            progress(nodes, nodes)
        z = (x - p.x0) / p.scale
        scale = max(p.n, 1)
        out.add_diagonal(2.0 * self.param_weight / (p.scale * p.scale) / scale)
        grad, hess = out.result()
        grad += 2.0 * self.param_weight * z / p.scale / scale
        return float(sum(values)), tuple(values), grad, hess

    def _residual_rows(self, dofs: NDArray[np.intp], place: NDArray[np.intp], traj: bool) -> ResidualRows:
        """The channels each torque (and, with ``traj``, each position coordinate) sees, grouped; kept
        for the problem (its moved hinges do not change)."""
        if self._rows is None or self._rows[0] != traj:
            assert isinstance(self.dynamics, InverseDynamics)
            coupled = [self.dynamics.coupled(dofs)]
            if traj:
                coupled.append(np.repeat(self.dynamics.positions_coupled(dofs), 3, axis=0))
            self._rows = (traj, ResidualRows.of(np.concatenate(coupled), place))
        return self._rows[1]

    def _gradient_by_differences(
        self, x: FloatArray, between: Callable[[], None]
    ) -> tuple[float, tuple[float, ...], FloatArray]:
        total, terms = self.total(x)
        p = self.problem
        grad = np.zeros(p.n)
        for i in range(p.n):
            between()
            h = 1e-6 * p.scale[i]
            xp, xm = x.copy(), x.copy()
            xp[i] += h
            xm[i] -= h
            grad[i] = (self.total(xp)[0] - self.total(xm)[0]) / (2.0 * h)
        self.total(x)
        return total, terms, grad


def _joined(parts: list[PhysicsRows]) -> PhysicsRows:
    """Blocks of nodes' rows as one."""
    if len(parts) == 1:
        return parts[0]
    return PhysicsRows(
        np.concatenate([q.rows for q in parts]),
        np.concatenate([q.forces for q in parts]),
        np.concatenate([q.edges for q in parts]),
        np.concatenate([q.positions for q in parts]),
        sum(q.fallbacks for q in parts),
    )


def _go_on() -> None:
    """The checkpoint of an evaluation nobody may give up."""
