"""A free root's terms of the cost, from the rows of :mod:`optimo_rt.solver.free_physics`.

With ``root: free`` the torque and trajectory terms read MuJoCo's free model (the keyed translations
move the bodies, the contacts relieve the joints), and three terms join them, each a weighted sum of
squares at the quadrature's nodes normalized by the original motion's value (as the torque is, so a
weight of 1 means "as much as the original motion has"):

- ``residual`` = sum_s dt_s w_r(t_s) |r_s|^2 / R0: the root wrench the contacts cannot explain, in
  units of the weight (force) and the weight times the character's height (moment); w_r: 1 less the
  residual's own kernels (``Settings.physics.residual_kernels``: an allowed cheat);
- ``sliding`` = sum_s dt_s sum_k |v_k,ground|^2 / S0 over the contact points active at s (in units of
  the height per second);
- ``ground`` = sum_s dt_s sum_k min(0, height_k - ground)^2 / G0 over every contact point.

A normalizer whose original value is below a floor (a residual of 1 % of the weight, a sliding of 1 %
of the height per second, a depth of 1 % of the height, each held over the whole motion) takes the floor.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.sampling import scene_quadrature
from optimo_rt.model.scene import PhysicsWeights, Scene
from optimo_rt.solver.free_physics import FreePhysics, PhysicsRows
from optimo_rt.solver.problem import Problem, build_problem

FREE_TERMS = ("residual", "sliding", "ground")
# A free root's derivatives difference MuJoCo's passes node by node: 3 per moved degree of freedom and
# node, 0.05-0.16 ms each on this project's machine (the Fox walk's Gauss-Newton model: 92,000 passes in
# 5 s). Above this many an evaluation takes tens of seconds (a run: minutes); the reverse sweep that
# would not grow with the degrees of freedom is not written for a free root yet.
MAX_DERIVATIVE_PASSES = 250_000
FLOOR = 0.01  # the least normalizer of the free terms, in their units, held over the motion
TRAJ_UNIT = 0.1  # as the fixed root's trajectory term: a tenth of the character's size counts 1


class FreeRootCost:
    """Weights and values of the rows for one evaluator's nodes."""

    def __init__(self, physics: FreePhysics, dt: FloatArray, times: FloatArray, raw0: PhysicsRows) -> None:
        self.physics = physics
        self.dt = dt
        self.times = times
        duration = float(dt.sum()) or 1.0
        g = physics.groups
        rows = raw0.rows
        self.offset = np.zeros(physics.width)
        self.positions0 = rows[:, g["traj"]].copy()

        def integral(name: str) -> float:
            part = rows[:, g[name]]
            return float(np.dot(dt, np.einsum("sr,sr->s", part, part)))

        c0 = integral("torque")
        self.c0 = c0 if c0 > 1e-300 else 1.0
        floor = duration * FLOOR * FLOOR
        self.norms = {name: max(integral(name), floor) for name in FREE_TERMS}
        joints = len(physics.scene.rig.joints)
        self.traj_norm = duration * joints * (TRAJ_UNIT * physics.height) ** 2

    def deviations(self, raw: PhysicsRows) -> FloatArray:
        """(N, R) the rows less their reference (the trajectory's: the original positions)."""
        out = raw.rows.copy()
        out[:, self.physics.groups["traj"]] -= self.positions0
        return out

    def weights(
        self, time_weight: FloatArray, torque_weight: float, traj_weight: float, physics: PhysicsWeights
    ) -> FloatArray:
        """(N, R) each row's weight in the cost (its square's factor, the node's dt included)."""
        g, dt = self.physics.groups, self.dt
        w = np.zeros((len(dt), self.physics.width))
        w[:, g["torque"]] = (torque_weight * dt * time_weight / self.c0)[:, None]
        residual = physics.residual * physics.residual_time_weight(self.times)
        w[:, g["residual"]] = (residual * dt / self.norms["residual"])[:, None]
        w[:, g["sliding"]] = (physics.sliding * dt / self.norms["sliding"])[:, None]
        w[:, g["ground"]] = (physics.ground * dt / self.norms["ground"])[:, None]
        w[:, g["traj"]] = (traj_weight * dt / self.traj_norm)[:, None]
        return w

    def values(self, deviations: FloatArray, weights: FloatArray) -> dict[str, tuple[float, FloatArray]]:
        """Each group's value and its density per node (per second: sum(dt * density) is the value)."""
        out = {}
        for name, rows in self.physics.groups.items():
            per_node = np.einsum("sr,sr->s", weights[:, rows], deviations[:, rows] ** 2)
            out[name] = (float(per_node.sum()), per_node / np.where(self.dt > 0, self.dt, 1.0))
        return out


def derivative_passes(problem: Problem) -> tuple[int, int, int]:
    """(passes, nodes, degrees of freedom) of one evaluation of a free root's derivatives."""
    scene = problem.scene
    rig = scene.rig
    moved = {
        (r.kind, r.owner, r.axis)
        for r in problem.refs
        if r.kind == "translation" or (r.kind == "joint" and rig.children(r.owner))
    }
    nodes = len(scene_quadrature(scene).times)
    return nodes * (3 * len(moved) + 1), nodes, len(moved)


def free_root_cost_line(problem: Problem) -> str:
    """What a run of ``problem``'s free root would cost where that is too much ("" when it is not, or
    the root is fixed)."""
    if problem.scene.settings.root != "free":
        return ""
    passes, nodes, dofs = derivative_passes(problem)
    if passes <= MAX_DERIVATIVE_PASSES:
        return ""
    return (
        f"a free root's derivatives here take {passes:,} MuJoCo passes an evaluation ({nodes:,} nodes x "
        f"{dofs} moving degrees of freedom x 3), tens of seconds each"
    )


def free_root_refusal(problem: Problem) -> str:
    """Why a run of ``problem``'s free root, asked for as such, would take too long ("" when it would
    not), with the ways out, in the animator's words."""
    line = free_root_cost_line(problem)
    return line and (
        f"{line}; reduce the keys (convert --reduce-keys 0.5), optimize a cut of the clip (--joints, or "
        "fewer frames), or use --root fixed"
    )


def run_problem(scene: Scene) -> tuple[Problem, str]:
    """The problem a run of ``scene`` optimizes, and a note ("" where none is due): the scene's own, or,
    where its free root's physics would take too long an evaluation, the same motion with the root held
    (the paper's model: joint torques, no residual, contacts or sliding) and the line saying so. The
    scene keeps its setting: the run's tangents are applied onto it."""
    problem = build_problem(scene)
    line = free_root_cost_line(problem)
    if not line:
        return problem, ""
    held = build_problem(replace(scene, settings=replace(scene.settings, root="fixed")))
    return held, (
        f"root free, held for this run: {line}; the run optimizes the joint torques with the root held, "
        "as in the paper (reduce the keys or optimize a cut of the clip for the free root's physics)"
    )
