"""Seconds from Stop to the run's end, on the glTF Fox with every joint optimized by L-BFGS.

A gradient of the Fox's 11,000 tangents takes seconds; Stop used to wait for the one in flight. The
editor runs headless (tests/ui/headless.py, frames at 60 Hz): Optimize is pressed, Stop is pressed
``--into`` seconds after the run's second gradient began, and the figure is the time until the run
has ended and the editor has taken its best (the panel shows it finished). Rows: the session's
gradients asked between slices of samples (now), and in one slice (as before: a stop waits for the
whole gradient), both with the solver on a thread of this process so they run side by side; and the
editor's default, the solver in a child process. Baseline: one gradient evaluation of the same
problem in this process. The Fox's keys get unified tangents first (its LINEAR keys import broken,
and the optimizer holds broken keys). Needs ../shared/data (the Fox).
"""

from __future__ import annotations

import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import parser, report
from benchmarks.first_iterate import FOX, editor_frames, fox_unified


def _gradient_seconds(scene: Any) -> float:
    from optimo_rt.solver.cost import Evaluator
    from optimo_rt.solver.problem import build_problem

    problem = build_problem(scene)
    ev = Evaluator(problem, scene.settings.weights)
    t0 = time.perf_counter()
    ev.gradient(problem.x0)
    return time.perf_counter() - t0


def stop_latency(scene: Any, worker: str, into: float, sliced: bool) -> float:
    """Press Optimize, then Stop ``into`` s into the second gradient; seconds until the run has ended."""

    from optimo_rt.solver import cancellation
    from optimo_rt.ui.curve_editor import CurveEditorView
    from optimo_rt.ui.state import EditorState
    from tests.ui.headless import HeadlessImGui

    saved = cancellation.SLICE_SAMPLES
    cancellation.SLICE_SAMPLES = saved if sliced else 10**9
    gui = HeadlessImGui()
    st = EditorState(scene)
    st.worker = worker
    st.options = replace(st.options, algorithm="lbfgs", worker_nice=10)
    st.view.selected = set(st._animated_owners(scene))
    view = CurveEditorView()

    _, frame = editor_frames(gui, st, view)

    try:
        frame()
        st.optimize()
        run = st.run
        assert run is not None
        while run.status().evaluations < 1:  # the start's gradient done: the second one begins
            frame()
        began = time.perf_counter()
        while time.perf_counter() - began < into:
            frame()
        pressed = time.perf_counter()
        st.stop_optimization()
        while not (run.status().state == "finished" and run.settled == run.status().evaluations):
            frame()  # until the editor has taken (or refused) the run's best
        seconds = time.perf_counter() - pressed
        run.close()
    finally:
        gui.close()
        cancellation.SLICE_SAMPLES = saved
    return seconds


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--into", type=float, default=0.5, help="seconds into the second gradient")
    args = p.parse_args()
    if not FOX.exists():
        raise SystemExit(f"needs the shared test data {FOX}")
    fox = fox_unified()
    gradient = _gradient_seconds(fox)
    rows = []
    for label, worker, sliced in (
        ("thread, gradient asked between slices (now)", "thread", True),
        ("thread, gradient in one piece (before)", "thread", False),
        ("process (the editor's default), between slices", "process", True),
    ):
        times = [stop_latency(fox, worker, args.into, sliced) for _ in range(args.repeats)]
        median = statistics.median(times)
        rows.append({"run": label, "stop_to_end_s": median, "worst_s": max(times),
                     "gradient_s": gradient, "in_gradients": median / gradient})  # fmt: skip
    if not args.json:
        print(f"Fox, every joint, L-BFGS; Stop {args.into:g} s into the second gradient; headless editor")
    fmt = [("run", "{}"), ("stop_to_end_s", "{:.3f}"), ("worst_s", "{:.3f}"), ("gradient_s", "{:.3f}"),
           ("in_gradients", "{:.2f}")]  # fmt: skip
    report(rows, args.json, fmt)


if __name__ == "__main__":
    main()
