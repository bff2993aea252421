"""The cost's gradient by its two inverse-dynamics paths, side by side in one process: differences of
MuJoCo passes (1 + 2 per moved hinge, the mass matrix for accelerations) against the reverse sweep of
solver/rnea.py (one forward and one reverse pass for every hinge at once). Also the Gauss-Newton model
(``Evaluator.gauss_newton``: the Jacobian by hinges, each run of nodes' normal equations on the
parameters of the keys around it) summed into a dense matrix and into a sparse one, and one plain
evaluation, as the unit.

Printed per scene: parameters, moved hinges, nodes, milliseconds of each, the ratio differences /
reverse, and the largest relative difference of the two gradients. ``ADJOINT_AFTER_HINGES`` (the
evaluator's switch) is set where the ratio crosses 1.

    python -m benchmarks.gradient_paths [--json] [--scenes SPEC ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from benchmarks.common import interleaved, parser, report, scenes
from optimo_rt.io.scenes import load_scene
from optimo_rt.solver import dynamics
from optimo_rt.solver.cost import Evaluator, gauss_newton_refusal
from optimo_rt.solver.problem import build_problem

FOX = Path(__file__).resolve().parents[2] / "shared" / "data" / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"


def measure(spec: str) -> dict[str, object]:
    problem = build_problem(load_scene(spec))
    ev = Evaluator(problem)
    rng = np.random.default_rng(0)
    u = np.clip(
        0.3 * rng.normal(size=problem.n), problem.to_unit(problem.lower), problem.to_unit(problem.upper)
    )
    x = problem.from_unit(u)
    switch = dynamics.ADJOINT_AFTER_HINGES

    def by_differences() -> object:
        dynamics.ADJOINT_AFTER_HINGES = 1 << 30
        try:
            return ev.gradient(x)[2]
        finally:
            dynamics.ADJOINT_AFTER_HINGES = switch

    def by_reverse() -> object:
        dynamics.ADJOINT_AFTER_HINGES = -1
        try:
            return ev.gradient(x)[2]
        finally:
            dynamics.ADJOINT_AFTER_HINGES = switch

    fns = {"total": lambda: ev.total(x), "differences": by_differences, "reverse": by_reverse}
    if not gauss_newton_refusal(problem) and problem.n <= 400:
        fns["gauss_newton"] = lambda: ev.gauss_newton(x)
        fns["gauss_newton_sparse"] = lambda: ev.gauss_newton(x, sparse=True)
    heavy = len(ev.times) * problem.n > 2_000_000
    t = interleaved(fns, rounds=1 if heavy else 3, per_round=1 if heavy else 3)
    g_d, g_r = np.asarray(by_differences()), np.asarray(by_reverse())
    return {
        "scene": Path(spec).name if not spec.startswith("builtin:") else spec,
        "parameters": problem.n,
        "moved_hinges": len(ev._gradient_layout()[0]),
        "nodes": len(ev.times),
        "total_ms": 1e3 * t["total"],
        "differences_ms": 1e3 * t["differences"],
        "reverse_ms": 1e3 * t["reverse"],
        "ratio": t["differences"] / t["reverse"],
        "gauss_newton_ms": 1e3 * t["gauss_newton"] if "gauss_newton" in t else None,
        "gauss_newton_sparse_ms": 1e3 * t["gauss_newton_sparse"] if "gauss_newton" in t else None,
        "gradient_difference": float(np.abs(g_d - g_r).max() / max(np.abs(g_d).max(), 1e-300)),
    }


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--scenes", nargs="*", default=None)
    args = p.parse_args()
    specs = args.scenes or [*scenes(), "builtin:skirt", *([str(FOX)] if FOX.exists() else [])]
    # IK scenes differentiate the whole cost either way (their solved angles have no derivatives here)
    rows = [measure(s) for s in specs if not load_scene(s).rig.ik_handles]
    report(
        rows,
        args.json,
        [
            ("scene", "{}"),
            ("parameters", "{}"),
            ("moved_hinges", "{}"),
            ("nodes", "{}"),
            ("total_ms", "{:.1f}"),
            ("differences_ms", "{:.1f}"),
            ("reverse_ms", "{:.1f}"),
            ("ratio", "{:.2f}"),
            ("gauss_newton_ms", "{:.1f}"),
            ("gauss_newton_sparse_ms", "{:.1f}"),
            ("gradient_difference", "{:.1e}"),
        ],
    )


if __name__ == "__main__":
    main()
