"""Levenberg-Marquardt on sparse normal equations (issue 20), every figure a ratio against a baseline
measured in the same run.

- ``switch``: one iteration (the Gauss-Newton model and one damped step) with H dense and with H
  sparse, on scenes of growing size: where dense / sparse crosses 1 is
  ``least_squares.SPARSE_AFTER_PARAMETERS``.
- ``model``: one sparse iteration with the Gauss-Newton model as built (closed-form Jacobians,
  residual rows grouped by the channels they see) against MuJoCo's differences and every row in one
  product (the model before issue 20's second round), side by side.
- ``growth``: one sparse iteration on the first 10 %, 25 %, 50 % and 100 % of the CMU clip 131_01 (its
  keys reduced at 0.5 degrees, the same keys cut): the time's growth against the clip's (target: the
  full clip / its 10 % at most 15x, where the clip is 10x), with the parameters a run of nodes sees
  (its products grow with their square: the clip's first 10 % has fewer keys a frame than the rest).
- ``agreement``: whole runs with the session's defaults, H dense against H sparse, on the skirt and on
  the Fox with every joint's keys reduced: the costs they reach (within 0.1 %) and their times.
- ``clips``: the CMU clips 131_01 and 131_03 (keys reduced at 0.5 degrees) to a converged, checked
  result with the defaults (capped at ``--max-seconds``), against L-BFGS's time for 10 evaluations in
  the same run; evaluations, seconds, the result check and the true torque reduction (Pinocchio's
  reference, tests/reference.py, when installed).
- ``crossover``: Levenberg-Marquardt against L-BFGS, each to its own end, on the first 2 %, 5 % and
  10 % of 131_01: the cost each reaches and its time (where the default should stop choosing LM).

    python -m benchmarks.sparse_lm [--json] [--parts PART ...] [--max-seconds 900]
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from numpy.typing import NDArray

from benchmarks.common import ROOT, STICK_FIGURE, interleaved, parser, report
from benchmarks.convergence import true_reduction
from benchmarks.gradient_paths import FOX
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.key_reduction import reduce_keys
from optimo_rt.model.scene import Scene
from optimo_rt.solver import dynamics, gauss_newton
from optimo_rt.solver import session as session_module
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.gauss_newton import scaled
from optimo_rt.solver.least_squares import INITIAL_DAMPING, damped_step
from optimo_rt.solver.problem import Problem, build_problem
from optimo_rt.solver.session import SessionResult, SolverOptions, ThreadSession

CMU = ROOT.parent / "shared" / "data" / "bvh" / "cmu_via_bvh11"
REDUCE_DEGREES = 0.5
FRACTIONS = (0.1, 0.25, 0.5, 1.0)
PARTS = ("switch", "model", "growth", "agreement", "clips", "crossover")
CROSSOVER_FRACTIONS = (0.02, 0.05, 0.1)
FORMATS = {
    "dense_ms": "{:.0f}", "sparse_ms": "{:.0f}", "dense_over_sparse": "{:.2f}", "frames": "{:.0f}",
    "iteration_s": "{:.2f}", "clip_ratio": "{:.1f}", "time_ratio": "{:.1f}", "dense_cost": "{:.6g}",
    "sparse_cost": "{:.6g}", "cost_difference": "{:.1e}", "dense_s": "{:.1f}", "sparse_s": "{:.1f}",
    "lm_s": "{:.0f}", "lm_cost": "{:.4g}", "check_relative_error": "{:.1e}", "true_reduction": "{:.1%}",
    "lbfgs_10_s": "{:.0f}", "lbfgs_cost": "{:.4g}", "lbfgs_s": "{:.0f}", "lbfgs_10_cost": "{:.4g}",
    "lm_over_lbfgs_10": "{:.1f}", "differences_ms": "{:.0f}", "closed_form_ms": "{:.0f}",
    "differences_over_closed_form": "{:.2f}", "run_parameters": "{:.0f}",
}  # fmt: skip


def cut(scene: Scene, fraction: float) -> Scene:
    """The first ``fraction`` of the clip: the keys up to its end kept as they are, the rest dropped."""
    end = scene.min_frame + fraction * (scene.max_frame - scene.min_frame)
    rig = scene.rig
    for i, joint in enumerate(rig.joints):
        c0, c1, c2 = (c.with_keys(c.keys[c.keys[:, 0] <= end]) if c.animated else c for c in joint.channels)
        rig = rig.with_joint_channels(i, (c0, c1, c2))
    return replace(scene, rig=rig, max_frame=end)


def reduced(path: Path) -> Scene:
    return reduce_keys(load_scene(str(path)), REDUCE_DEGREES)


def iteration(ev: Evaluator, problem: Problem, sparse: bool) -> None:
    """What one Levenberg-Marquardt iteration costs past its trial point: the model, then one step."""
    x = problem.x0
    _, _, g, h = ev.gauss_newton(x, sparse=sparse)
    u = problem.to_unit(x)
    lower, upper = problem.to_unit(problem.lower), problem.to_unit(problem.upper)
    damped_step(u, g * problem.scale, scaled(h, problem.scale), lower, upper, INITIAL_DAMPING)


def switch_rows() -> list[dict[str, object]]:
    named: list[tuple[str, Scene]] = [("waving", load_scene("builtin:waving"))]
    if STICK_FIGURE.exists():
        named.append(("stick figure", load_scene(str(STICK_FIGURE))))
    named.append(("skirt", load_scene("builtin:skirt")))
    if FOX.exists():
        named.append(("Fox, keys reduced", reduced(FOX)))
    if (CMU / "131_01.bvh").exists():
        clip = reduced(CMU / "131_01.bvh")
        named += [(f"131_01 first {f:.0%}", cut(clip, f)) for f in (0.02, 0.05, 0.1)]
    rows = []
    for name, scene in named:
        problem = build_problem(scene)
        ev = Evaluator(problem)
        t = interleaved(
            {
                "dense": partial(iteration, ev, problem, False),
                "sparse": partial(iteration, ev, problem, True),
            },
            rounds=3,
            per_round=1,
        )
        rows.append({
            "scene": name,
            "parameters": problem.n,
            "dense_ms": 1e3 * t["dense"],
            "sparse_ms": 1e3 * t["sparse"],
            "dense_over_sparse": t["dense"] / t["sparse"],
        })  # fmt: skip
    return rows


def _every_row(coupled: NDArray[np.bool_], hinge: NDArray[np.intp]) -> gauss_newton.ResidualRows:
    on = np.flatnonzero(hinge >= 0)
    return gauss_newton.ResidualRows((np.arange(len(coupled)),), (on,), (hinge[on],))


@contextlib.contextmanager
def by_differences() -> Iterator[None]:
    """The Gauss-Newton model from MuJoCo's differences, every residual row in one product."""
    saved = dynamics.CLOSED_FORM_AFTER_HINGES, gauss_newton.ResidualRows.of
    dynamics.CLOSED_FORM_AFTER_HINGES = 1 << 30
    gauss_newton.ResidualRows.of = staticmethod(_every_row)  # type: ignore[method-assign]
    try:
        yield
    finally:
        dynamics.CLOSED_FORM_AFTER_HINGES = saved[0]
        gauss_newton.ResidualRows.of = staticmethod(saved[1])  # type: ignore[method-assign]


def model_rows() -> list[dict[str, object]]:
    named: list[tuple[str, Scene]] = [("skirt", load_scene("builtin:skirt"))]
    if FOX.exists():
        named.append(("Fox, keys reduced", reduced(FOX)))
    if (CMU / "131_01.bvh").exists():
        clip = reduced(CMU / "131_01.bvh")
        named += [(f"131_01 first {f:.0%}", cut(clip, f)) for f in (0.02, 0.1)]
    rows = []
    for name, scene in named:
        problem = build_problem(scene)
        new, old = Evaluator(problem), Evaluator(problem)
        iteration(new, problem, True)
        with by_differences():
            iteration(old, problem, True)

        def before(ev: Evaluator = old, p: Problem = problem) -> None:
            with by_differences():
                iteration(ev, p, True)

        t = interleaved({"old": before, "new": partial(iteration, new, problem, True)}, rounds=3, per_round=1)
        rows.append({
            "scene": name,
            "parameters": problem.n,
            "differences_ms": 1e3 * t["old"],
            "closed_form_ms": 1e3 * t["new"],
            "differences_over_closed_form": t["old"] / t["new"],
        })  # fmt: skip
    return rows


def growth_rows() -> list[dict[str, object]]:
    clip = reduced(CMU / "131_01.bvh")
    rows: list[dict[str, object]] = []
    for fraction in FRACTIONS:
        problem = build_problem(cut(clip, fraction))
        ev = Evaluator(problem)
        iteration(ev, problem, True)  # the node layout, once per problem
        t = interleaved({"iteration": partial(iteration, ev, problem, True)}, rounds=1, per_round=1)
        layout = ev._node_parameters
        assert layout is not None
        run_parameters = [(layout.columns[a] < problem.n).sum() for a in layout.runs[:-1]]
        rows.append({
            "clip": f"131_01 first {fraction:.0%}",
            "frames": problem.scene.max_frame - problem.scene.min_frame,
            "parameters": problem.n,
            "nodes": len(ev.times),
            "run_parameters": float(np.mean(run_parameters)),  # a run's J^T J grows with their square
            "iteration_s": t["iteration"],
        })  # fmt: skip
    base = rows[0]
    for r in rows:
        r["clip_ratio"] = float(r["frames"]) / float(base["frames"])  # type: ignore[arg-type]
        r["time_ratio"] = float(r["iteration_s"]) / float(base["iteration_s"])  # type: ignore[arg-type]
    return rows


@contextlib.contextmanager
def sparse_after(parameters: int) -> Iterator[None]:
    """The session's dense-or-sparse switch moved for a run."""
    saved = session_module.SPARSE_AFTER_PARAMETERS
    session_module.SPARSE_AFTER_PARAMETERS = parameters
    try:
        yield
    finally:
        session_module.SPARSE_AFTER_PARAMETERS = saved


def run(problem: Problem, options: SolverOptions, max_seconds: float) -> tuple[SessionResult, float]:
    """A session to its end (stopped after ``max_seconds``), and its seconds."""
    t0 = time.perf_counter()
    session = ThreadSession(problem, options=options)
    session.start()
    if not session.finished(max_seconds):
        session.stop()
    result = session.wait()
    session.close()
    return result, time.perf_counter() - t0


def agreement_rows(max_seconds: float) -> list[dict[str, object]]:
    named = [("skirt", load_scene("builtin:skirt"))]
    if FOX.exists():
        named.append(("Fox, keys reduced", reduced(FOX)))
    rows = []
    for name, scene in named:
        problem = build_problem(scene)
        lm = SolverOptions(algorithm="lm")
        with sparse_after(1 << 30):
            dense, dense_s = run(problem, lm, max_seconds)
        with sparse_after(-1):
            sparse, sparse_s = run(problem, lm, max_seconds)
        rows.append({
            "scene": name,
            "parameters": problem.n,
            "dense_cost": dense.total,
            "sparse_cost": sparse.total,
            "cost_difference": abs(sparse.total - dense.total) / max(abs(dense.total), 1e-300),
            "dense_evaluations": dense.evaluations,
            "sparse_evaluations": sparse.evaluations,
            "dense_s": dense_s,
            "sparse_s": sparse_s,
            "dense_over_sparse": dense_s / sparse_s,
        })  # fmt: skip
    return rows


def clip_rows(max_seconds: float) -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    for name in ("131_01.bvh", "131_03.bvh"):
        scene = reduced(CMU / name)
        problem = build_problem(scene)
        lbfgs, lbfgs_s = run(problem, SolverOptions(algorithm="lbfgs", max_evaluations=10), max_seconds)
        lm, lm_s = run(problem, SolverOptions(algorithm="lm"), max_seconds)
        rows.append({
            "clip": name,
            "parameters": problem.n,
            "lm_evaluations": lm.evaluations,
            "lm_s": lm_s,
            "lm_stopped": lm.stopped_reason,
            "lm_cost": lm.total,
            "check_relative_error": lm.check_relative_error,
            "true_reduction": true_reduction(scene, problem.apply(lm.x)),
            "lbfgs_10_s": lbfgs_s,
            "lbfgs_10_cost": lbfgs.total,
            "lm_over_lbfgs_10": lm_s / lbfgs_s,
        })  # fmt: skip
    return rows


def crossover_rows(max_seconds: float) -> list[dict[str, object]]:
    """Levenberg-Marquardt against L-BFGS, each to its own end (capped), on growing cuts of 131_01:
    where the default algorithm should stop choosing Levenberg-Marquardt."""
    clip = reduced(CMU / "131_01.bvh")
    rows: list[dict[str, object]] = []
    for fraction in CROSSOVER_FRACTIONS:
        problem = build_problem(cut(clip, fraction))
        lm, lm_s = run(problem, SolverOptions(algorithm="lm"), max_seconds)
        lbfgs, lbfgs_s = run(problem, SolverOptions(algorithm="lbfgs"), max_seconds)
        rows.append({
            "clip": f"131_01 first {fraction:.0%}",
            "parameters": problem.n,
            "lm_cost": lm.total,
            "lm_evaluations": lm.evaluations,
            "lm_s": lm_s,
            "lm_stopped": lm.stopped_reason,
            "lbfgs_cost": lbfgs.total,
            "lbfgs_evaluations": lbfgs.evaluations,
            "lbfgs_s": lbfgs_s,
            "lbfgs_stopped": lbfgs.stopped_reason,
        })  # fmt: skip
    return rows


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--parts", nargs="*", default=list(PARTS), choices=PARTS)
    p.add_argument("--max-seconds", type=float, default=900.0, help="a run is stopped after this long")
    args = p.parse_args()
    has_clips = (CMU / "131_01.bvh").exists() and (CMU / "131_03.bvh").exists()
    if not has_clips and {"growth", "clips", "crossover"} & set(args.parts):
        print(f"no CMU clips in {CMU}: growth, clips and crossover skipped", file=sys.stderr)
    makers = {
        "switch": switch_rows,
        "model": model_rows,
        "growth": growth_rows,
        "agreement": lambda: agreement_rows(args.max_seconds),
        "clips": lambda: clip_rows(args.max_seconds),
        "crossover": lambda: crossover_rows(args.max_seconds),
    }
    for part in args.parts:
        if part in ("growth", "clips", "crossover") and not has_clips:
            continue
        rows = makers[part]()
        if not args.json:
            print(f"\n{part}")
        report(rows, args.json, [(k, FORMATS.get(k, "{}")) for k in rows[0]] if rows else [])
        sys.stdout.flush()


if __name__ == "__main__":
    main()
