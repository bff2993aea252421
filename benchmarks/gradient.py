"""BOBYQA against the gradient path, side by side: time to reach BOBYQA's final cost.

For ``builtin:skirt`` (325 parameters) and the OptiMo stick figure (54; when ../shared/data is there).
Each algorithm runs through the session as the CLI does; every evaluation's time and best-so-far cost
is recorded, and ``speedup`` is BOBYQA's time to its final cost over the gradient method's time to
the same cost. Target: at least 10x on the skirt.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from benchmarks.common import STICK_FIGURE, parser, report
from optimo_rt.io.scenes import load_scene
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, ThreadSession


def trace(spec: str, algorithm: str) -> tuple[np.ndarray, np.ndarray, str]:
    problem = build_problem(load_scene(spec))
    session = ThreadSession(problem, options=SolverOptions(algorithm=algorithm))
    stamps: list[float] = []
    inner = session.history.append

    def stamped(it: object) -> None:
        stamps.append(time.perf_counter())
        inner(it)  # type: ignore[arg-type]

    session.history.append = stamped  # type: ignore[method-assign]
    t0 = time.perf_counter()
    session.start()
    result = session.wait()
    idx, totals = session.history.totals(best_only=False)
    best = np.minimum.accumulate(totals[np.argsort(idx)])
    return np.array(stamps[: len(best)]) - t0, best, result.stopped_reason


def main() -> None:
    args = parser(__doc__ or "").parse_args()
    specs = ["builtin:skirt"] + ([str(STICK_FIGURE)] if STICK_FIGURE.exists() else [])
    rows = []
    for spec in specs:
        tb, bb, why_b = trace(spec, "bobyqa")
        target = bb[-1]
        t_bobyqa = tb[int(np.argmax(bb <= target))]
        for algorithm in ("lbfgs", "mma", "slsqp"):
            tg, bg, why_g = trace(spec, algorithm)
            reached = bg <= target * (1.0 + 1e-9)
            t_grad = tg[int(np.argmax(reached))] if reached.any() else float("nan")
            rows.append({
                "scene": Path(spec).name if not spec.startswith("builtin:") else spec,
                "parameters": build_problem(load_scene(spec)).n,
                "algorithm": algorithm,
                "bobyqa_final": float(target),
                "bobyqa_s": float(t_bobyqa),
                "bobyqa_evals": len(bb),
                "gradient_s_to_that": float(t_grad),
                "gradient_final": float(bg[-1]),
                "gradient_evals": len(bg),
                "speedup": float(t_bobyqa / t_grad) if reached.any() else float("nan"),
                "stopped": f"{why_b} / {why_g}",
            })  # fmt: skip
    fmt = [(k, "{:.4g}" if isinstance(rows[0][k], float) else "{}") for k in rows[0]]
    report(rows, args.json, fmt)


if __name__ == "__main__":
    main()
