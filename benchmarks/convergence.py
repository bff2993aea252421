"""From Optimize to a checked, converged result: every built-in scene and the OptiMo stick figure,
each algorithm, the naive optimization (--reg 0) under the scene's own physics.

Per run: evaluations, seconds (the run and its check at twice the quadrature's nodes; the setup,
model compilation included, apart), the reported cost, the checked cost and their relative
difference, and the true reduction of the torque integral by an independent evaluator
(tests/reference.py: its own curves and Gauss-Legendre, Pinocchio's RNEA; FK scenes, when Pinocchio is
installed). Targets: the stick figure under 1 s with the fastest algorithm, under 3 s with BOBYQA.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import parser, report, scenes
from optimo_rt.errors import InputError
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.scene import Scene
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, ThreadSession, check_problem_size

ALGORITHMS = ("bobyqa", "lm", "lbfgs", "mma", "slsqp")


def _reference() -> object | None:
    try:
        import pinocchio  # noqa: F401

        from tests import reference
    except ImportError:
        return None
    return reference


def true_reduction(before: Scene, after: Scene) -> float | None:
    ref = _reference()
    if ref is None or before.rig.ik_handles:
        return None
    return 1.0 - ref.torque_integral(after) / ref.torque_integral(before)  # type: ignore[attr-defined]


def measure(spec: str, algorithm: str) -> dict[str, object] | None:
    """One run, or None where the tool refuses the algorithm for the scene (lm with IK handles)."""
    scene = load_scene(spec)
    problem = build_problem(scene)
    try:
        check_problem_size(problem, SolverOptions(algorithm=algorithm))
    except InputError as e:
        print(f"{spec} {algorithm}: refused: {e}", file=sys.stderr)
        return None
    t0 = time.perf_counter()
    session = ThreadSession(problem, options=SolverOptions(algorithm=algorithm))
    setup = time.perf_counter() - t0
    session.start()
    result = session.wait()
    wall = time.perf_counter() - t0 - setup
    reduction = true_reduction(scene, problem.apply(result.x))
    return {
        "scene": Path(spec).name if not spec.startswith("builtin:") else spec,
        "algorithm": algorithm,
        "parameters": problem.n,
        "evaluations": result.evaluations,
        "seconds": wall,
        "setup_seconds": setup,
        "reported_cost": result.total,
        "checked_cost": result.checked_cost,
        "check_relative_error": result.check_relative_error,
        "true_reduction": reduction,
        "stopped": result.stopped_reason,
    }


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--algorithms", nargs="*", default=list(ALGORITHMS))
    p.add_argument("--scenes", nargs="*", default=None)
    args = p.parse_args()
    specs = args.scenes or [*scenes(), "builtin:skirt"]
    rows = [r for s in specs for a in args.algorithms if (r := measure(s, a)) is not None]
    pct = "{:.1%}"
    report(
        rows,
        args.json,
        [
            ("scene", "{}"),
            ("algorithm", "{}"),
            ("parameters", "{}"),
            ("evaluations", "{}"),
            ("seconds", "{:.2f}"),
            ("setup_seconds", "{:.2f}"),
            ("reported_cost", "{:.4f}"),
            ("checked_cost", "{:.4f}"),
            ("check_relative_error", "{:.1e}"),
            ("true_reduction", pct),
            ("stopped", "{}"),
        ],
    )


if __name__ == "__main__":
    main()
