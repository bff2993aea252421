"""Time and evaluations to convergence for each built-in scene and the OptiMo stick figure.

Runs the default optimization (naive, BOBYQA, default stopping rule) through the session, as the CLI
does, and splits the wall time into cost evaluation and nlopt's own bookkeeping. Side by side, the
same run through the ``nlopt`` Python module (which holds the GIL) gives the ratio of the two paths.
Target: under 1 s for the 78-parameter stick figure on the 2-core machine.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import nlopt
import numpy as np

from benchmarks.common import parser, report, scenes
from optimo_rt.io.scenes import load_scene
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, ThreadSession


def python_module_run(spec: str, evaluations: int, step: float) -> float:
    """The same number of BOBYQA evaluations through nlopt's Python module (the GIL-holding path)."""
    problem = build_problem(load_scene(spec))
    ev = Evaluator(problem)
    opt = nlopt.opt(nlopt.LN_BOBYQA, problem.n)
    lo, hi = problem.to_unit(problem.lower), problem.to_unit(problem.upper)
    opt.set_lower_bounds(lo)
    opt.set_upper_bounds(hi)
    opt.set_initial_step(np.minimum(step, 0.45 * (hi - lo)))
    opt.set_maxeval(evaluations)
    opt.set_min_objective(lambda u, g: ev.total(problem.from_unit(u))[0])
    t0 = time.perf_counter()
    opt.optimize(np.zeros(problem.n))
    return time.perf_counter() - t0


def measure(spec: str) -> dict[str, object]:
    problem = build_problem(load_scene(spec))
    session = ThreadSession(problem, options=SolverOptions())
    spent = [0.0]
    inner = session._evaluator.total

    def timed(x: np.ndarray) -> tuple[float, tuple[float, ...]]:
        t0 = time.perf_counter()
        out = inner(x)
        spent[0] += time.perf_counter() - t0
        return out

    session._evaluator.total = timed  # type: ignore[method-assign]
    session.start()
    result = session.wait()
    module_seconds = python_module_run(spec, result.evaluations, SolverOptions().initial_step)
    return {
        "scene": Path(spec).name if not spec.startswith("builtin:") else spec,
        "parameters": problem.n,
        "evaluations": result.evaluations,
        "seconds": result.seconds,
        "setup_seconds": session.setup_seconds,
        "cost_share": spent[0] / result.seconds,
        "ms_per_evaluation": 1e3 * result.seconds / result.evaluations,
        "torque_after": result.terms[0],
        "stopped": result.stopped_reason,
        "nlopt_module_seconds": module_seconds,
        "ratio_to_module": result.seconds / module_seconds,
    }


def main() -> None:
    args = parser(__doc__ or "").parse_args()
    rows = [measure(s) for s in scenes()]
    report(
        rows,
        args.json,
        [
            ("scene", "{}"),
            ("parameters", "{}"),
            ("evaluations", "{}"),
            ("seconds", "{:.2f}"),
            ("setup_seconds", "{:.2f}"),
            ("cost_share", "{:.0%}"),
            ("ms_per_evaluation", "{:.2f}"),
            ("torque_after", "{:.4f}"),
            ("stopped", "{}"),
            ("ratio_to_module", "{:.2f}"),
        ],
    )


if __name__ == "__main__":
    main()
