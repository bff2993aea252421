"""What one BOBYQA evaluation costs apart from the cost function: nlopt's own algebra per evaluation
(its model of 2n+1 interpolation points), on an objective that costs next to nothing, against one
evaluation of a scene's cost with the same number of parameters, in one process.

Rows per scene: parameters, milliseconds per evaluation of nlopt's BOBYQA on a convex quadratic with
that many variables (the same bounds and initial steps, 800 evaluations), milliseconds per evaluation
of the scene's cost, and their ratio. BOBYQA's share grows as n^2; on the OptiMo stick figure (54
parameters) it is about a third of a run's time, so a run of thousands of evaluations spends seconds in
nlopt alone, whatever the cost function costs.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from benchmarks.common import interleaved, parser, report, scenes
from optimo_rt.io.scenes import load_scene
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.nlopt_c import Tolerances, minimize
from optimo_rt.solver.problem import build_problem

EVALUATIONS = 800


def bobyqa_ms(n: int) -> float:
    """ms per evaluation of BOBYQA itself, on sum((u - 0.3)^2 weighted) inside [-1, 1]^n."""
    weight = np.linspace(1.0, 10.0, n)
    count = [0]

    def f(u: np.ndarray, grad: np.ndarray | None) -> float:
        count[0] += 1
        return float(np.dot(weight, (u - 0.3) ** 2)) + 1.0

    box = np.ones(n)
    t0 = time.perf_counter()
    minimize(
        "bobyqa",
        f,
        np.zeros(n),
        -box,
        box,
        np.full(n, 0.3),
        Tolerances(ftol_rel=0.0, xtol_abs=0.0, max_evaluations=EVALUATIONS),
    )
    return 1e3 * (time.perf_counter() - t0) / max(count[0], 1)


def measure(spec: str) -> dict[str, object]:
    problem = build_problem(load_scene(spec))
    ev = Evaluator(problem)
    x = problem.x0
    t = interleaved({"cost": lambda: ev.total(x)}, rounds=5, per_round=20)
    nlopt_ms = float(np.median([bobyqa_ms(problem.n) for _ in range(3)]))
    cost_ms = 1e3 * t["cost"]
    return {
        "scene": Path(spec).name if not spec.startswith("builtin:") else spec,
        "parameters": problem.n,
        "bobyqa_ms": nlopt_ms,
        "cost_ms": cost_ms,
        "bobyqa_share": nlopt_ms / (nlopt_ms + cost_ms),
    }


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--scenes", nargs="*", default=None)
    args = p.parse_args()
    rows = [measure(s) for s in (args.scenes or scenes())]
    report(
        rows,
        args.json,
        [
            ("scene", "{}"),
            ("parameters", "{}"),
            ("bobyqa_ms", "{:.3f}"),
            ("cost_ms", "{:.3f}"),
            ("bobyqa_share", "{:.0%}"),
        ],
    )


if __name__ == "__main__":
    main()
