"""A free root's physics in figures an animator reads: residual, contact support, sliding, torque.

From one evaluation (:meth:`optimo_rt.solver.cost.Evaluator.evaluate`) of a free-root scene:

- ``residual_force`` / ``residual_moment``: the residual root wrench the contacts cannot explain, its
  force in units of the weight and its moment in units of the weight times the character's height,
  averaged over the motion (quadrature weights), and the same over the nodes with no active contact
  (``flight_residual_force``: in flight it should be 0);
- ``support``: the contact forces' share of the weight where any contact is active (1: they carry it);
- ``sliding_mm_per_stance``: how far each contact point slides along the ground while its contact
  holds, summed over each stance (a run of nodes with the point active), mean and largest, mm;
- ``torque_rms``: the joints' torques (all together, as a vector's norm) RMS over the motion, N m.
"""

from __future__ import annotations

import numpy as np

from optimo_rt.solver.cost import Evaluation, Evaluator


def stance_runs(active: np.ndarray) -> list[tuple[int, int, int]]:
    """(point, first node, node past the last) of every run of a point's active nodes (N, K)."""
    out: list[tuple[int, int, int]] = []
    for k in range(active.shape[1]):
        on = np.concatenate([[False], active[:, k], [False]]).astype(np.int8)
        edges = np.flatnonzero(np.diff(on))
        out += [(k, int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]
    return out


def physics_figures(evaluator: Evaluator, evaluation: Evaluation) -> dict[str, float | int]:
    """The figures above for ``evaluation`` (by ``evaluator``, whose root is free)."""
    free = evaluator.free
    raw = evaluation.physics
    if free is None or raw is None:
        raise ValueError("physics figures need a free root")
    phys = free.physics
    dt = evaluation.dt
    duration = float(dt.sum()) or 1.0
    residual = raw.rows[:, phys.groups["residual"]]
    force = np.linalg.norm(residual[:, 3:], axis=1)
    moment = np.linalg.norm(residual[:, :3], axis=1)
    active = phys.contacts.active
    touching = active.any(axis=1) if active.shape[1] else np.zeros(len(dt), dtype=bool)
    flight = ~touching
    flight_time = float(dt[flight].sum()) if active.shape[1] else 0.0  # no points: no flight either
    out: dict[str, float | int] = {
        "residual_force": float(np.dot(dt, force)) / duration,
        "residual_moment": float(np.dot(dt, moment)) / duration,
        "flight_residual_force": float(np.dot(dt[flight], force[flight])) / (flight_time or 1.0),
        "flight_seconds": flight_time,
        "torque_rms": float(np.sqrt(evaluation.torque_integral / duration)),
        "contact_fallbacks": raw.fallbacks,
    }
    held = float(dt[touching].sum())
    if held:
        vertical = raw.forces.sum(axis=1) @ phys.up / phys.weight
        out["support"] = float(np.dot(dt[touching], vertical[touching])) / held
    sliding = raw.rows[:, phys.groups["sliding"]].reshape(len(dt), -1, 3)
    speed = np.linalg.norm(sliding, axis=2) * phys.height  # m/s along the ground
    stances = [float(np.dot(dt[a:b], speed[a:b, k])) * 1000.0 for k, a, b in stance_runs(active)]
    if stances:
        out["stances"] = len(stances)
        out["sliding_mm_per_stance"] = float(np.mean(stances))
        out["sliding_mm_max"] = float(np.max(stances))
    return out


def figure_lines(figures: dict[str, float | int]) -> list[str]:
    """``info --cost``'s lines on the figures."""
    f = figures
    lines = [
        f"residual (what the contacts cannot explain): force {f['residual_force']:.3g} of the weight, "
        f"moment {f['residual_moment']:.3g} of the weight x height on average"
    ]
    if f["flight_seconds"]:
        lines.append(
            f"  where no contact is scheduled ({f['flight_seconds']:.3g} s): force "
            f"{f['flight_residual_force']:.3g} of the weight (in a ballistic flight 0)"
        )
    if "support" in f:
        lines.append(f"contact support: the contacts carry {f['support']:.3g} of the weight where they touch")
    if "stances" in f:
        lines.append(
            f"sliding: {f['sliding_mm_per_stance']:.3g} mm per stance on average, "
            f"{f['sliding_mm_max']:.3g} mm at most ({f['stances']} stances)"
        )
    lines.append(f"torque: {f['torque_rms']:.3g} N m (the joints' torques together, RMS over the motion)")
    return lines
