"""How fast the cost's quadrature converges: the torque integral at several node densities against a
much finer reference (16-point Gauss-Legendre on pieces of 1/8 frame), side by side in one run.

Motions: each scene's original, and motions drawn inside the optimizer's bounds (uniformly, and with
every handle at its shortest, the hardest case for the quadrature: the sharpest accelerations).
The tool's density (6 nodes per piece of at most 2 frames, '6@2') stays within 0.03 % on every scene
but the conductor's random motions, whose IK targets leave the arm's reach (a kink in the motion).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from benchmarks.common import parser, report, scenes
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.curves import T_B, T_F
from optimo_rt.model.sampling import scene_quadrature
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.problem import build_problem

DENSITIES = [(4, 1.0), (6, 1.0), (4, 2.0), (6, 2.0), (8, 2.0)]  # (order, piece frames)
REFERENCE = (16, 0.125)


def _integral(problem, x, order: int, piece: float) -> tuple[float, int]:  # type: ignore[no-untyped-def]
    quad = scene_quadrature(problem.scene, order=order, piece_frames=piece)
    ev = Evaluator(problem, quadrature=quad)
    return ev.evaluate(x).torque_integral, len(ev.times)


def motions(problem, seed: int = 0) -> dict[str, np.ndarray]:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    uniform = problem.lower + rng.random(problem.n) * (problem.upper - problem.lower)
    shortest = uniform.copy()
    handles = (problem.cols == T_B) | (problem.cols == T_F)
    shortest[handles & (problem.cols == T_F)] = problem.lower[handles & (problem.cols == T_F)]
    shortest[handles & (problem.cols == T_B)] = problem.upper[handles & (problem.cols == T_B)]
    return {"original": problem.x0, "uniform": uniform, "shortest handles": shortest}


def measure(spec: str) -> list[dict[str, object]]:
    problem = build_problem(load_scene(spec))
    rows = []
    for label, x in motions(problem).items():
        ref, ref_nodes = _integral(problem, x, *REFERENCE)
        row: dict[str, object] = {"scene": Path(spec).name, "motion": label, "reference_nodes": ref_nodes}
        for order, piece in DENSITIES:
            value, nodes = _integral(problem, x, order, piece)
            row[f"{order}@{piece:g}"] = abs(value - ref) / ref
            row[f"nodes {order}@{piece:g}"] = nodes
        rows.append(row)
    return rows


def main() -> None:
    args = parser(__doc__ or "").parse_args()
    rows = [r for s in [*scenes(), "builtin:skirt"] for r in measure(s)]
    cols = [("scene", "{}"), ("motion", "{}")]
    for order, piece in DENSITIES:
        cols += [(f"nodes {order}@{piece:g}", "{}"), (f"{order}@{piece:g}", "{:.1e}")]
    report(rows, args.json, cols)


if __name__ == "__main__":
    main()
