"""Seconds from Stop to the run's best in the editor's document, and to its result check's figure.

The editor runs headless (tests/ui/headless.py, the optimizer panel and the curve editor drawn at
60 Hz): Optimize is pressed, Stop is pressed ``--into`` seconds after the run's first iterate arrived
(on the Fox: after its second gradient began), and each press gives three figures:

- ``landed_s``: Stop until the editor's document holds the run's best (one undo step) and the panel
  says the run finished (stopped) with its cost: the editor now;
- ``check_s``: Stop until the result check's figure (the best at twice the quadrature's nodes) is in:
  before, the result landed only then (the session ran the check before it reported the end), so
  this column is also the old editor's landing;
- ``longest_frame_s``: the longest frame from Stop to the check's figure (the UI thread waits on
  nothing: the landed result's heat band comes from the band's thread).

Cases: the glTF Fox with every joint, L-BFGS (its keys' tangents unified first: its LINEAR keys import
broken, which the optimizer holds), and the OptiMo stick figure with Levenberg-Marquardt and BOBYQA,
each with the solver in a child process (the editor's default); the Fox also on a thread. Baseline in
the same process: one gradient of the problem (the Fox) or one cost evaluation (the stick figure).
Needs ../shared/data.
"""

from __future__ import annotations

import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import STICK_FIGURE, evaluation_seconds, parser, report
from benchmarks.first_iterate import FOX, editor_frames, fox_unified
from optimo_rt.solver.vocabulary import Worker

LIMIT_SECONDS = 120.0  # a stop that lands nothing by then is reported as such


def _baseline_seconds(scene: Any, every_joint: bool, gradient: bool) -> float:
    """One gradient (or cost evaluation) of the problem the editor optimizes, median of three."""
    from optimo_rt.ui.state import EditorState

    if not every_joint:
        chosen = EditorState(scene, worker="thread").view.selected
        everyone = set(EditorState._animated_owners(scene))
        selected = () if chosen == everyone else tuple(sorted(chosen))
        scene = replace(scene, settings=replace(scene.settings, selected=selected))
    return evaluation_seconds(scene, gradient)[0]


def stop_latency(
    scene: Any, every_joint: bool, algorithm: str, worker: Worker, into: float
) -> dict[str, Any]:
    """Press Optimize, then Stop ``into`` s after the first iterate (the Fox: into its second gradient)."""
    from optimo_rt.ui.curve_editor import CurveEditorView
    from optimo_rt.ui.run_lifecycle import RunPhase
    from optimo_rt.ui.state import EditorState
    from tests.ui.headless import HeadlessImGui

    gui = HeadlessImGui()
    st = EditorState(scene, worker="thread")
    st.worker = worker
    st.options = replace(st.options, algorithm=algorithm, worker_nice=10)  # as the editor sets it
    if every_joint:
        st.view.selected = set(st._animated_owners(scene))
    view = CurveEditorView()
    _, frame = editor_frames(gui, st, view)
    out: dict[str, Any] = {"landed_s": float("nan"), "check_s": float("nan"), "longest_frame_s": 0.0}
    try:
        for _ in range(30):
            frame()  # the document's heat band drawn, a solver process started
        st.optimize()
        run = st.run
        assert run is not None
        while run.status().evaluations < 1 and run.status().state == "running":
            frame()
        began = time.perf_counter()
        while time.perf_counter() - began < into and run.status().state == "running":
            frame()
        if run.status().state != "running":
            out["note"] = f"ended ({run.status().stopped_reason}) before Stop"
            return out
        pressed = time.perf_counter()
        st.stop_optimization()
        while time.perf_counter() - pressed < LIMIT_SECONDS:
            t0 = time.perf_counter()
            frame()
            now = time.perf_counter()
            out["longest_frame_s"] = max(out["longest_frame_s"], now - t0)
            status = run.status()
            landed = st.runs.phase is RunPhase.SETTLED
            if landed and out["landed_s"] != out["landed_s"]:
                out["landed_s"] = now - pressed
            if status.checked_cost is not None and out["check_s"] != out["check_s"]:
                out["check_s"] = now - pressed
            if landed and status.checked_cost is not None:
                break
        out["note"] = run.status().stopped_reason
        run.close()
    finally:
        gui.close()
    return out


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--into", type=float, default=0.5, help="seconds after the first iterate (the Fox)")
    p.add_argument("--into-small", type=float, default=0.05, help="seconds after the first iterate (stick)")
    args = p.parse_args()
    if not FOX.exists() or not STICK_FIGURE.exists():
        raise SystemExit(f"needs the shared test data {FOX} and {STICK_FIGURE}")
    from optimo_rt.io.scenes import load_scene

    fox = fox_unified()
    stick = load_scene(STICK_FIGURE)
    fox_gradient = _baseline_seconds(fox, True, gradient=True)
    stick_evaluation = _baseline_seconds(stick, False, gradient=False)
    cases: list[tuple[str, Any, bool, str, Worker, float, float, str]] = [
        ("Fox, every joint", fox, True, "lbfgs", "process", args.into, fox_gradient, "gradient"),
        ("Fox, every joint", fox, True, "lbfgs", "thread", args.into, fox_gradient, "gradient"),
        ("stick figure", stick, False, "lm", "process", args.into_small, stick_evaluation, "evaluation"),
        ("stick figure", stick, False, "bobyqa", "process", args.into_small, stick_evaluation, "evaluation"),
    ]
    rows = []
    for label, scene, every, algorithm, worker, into, baseline, unit in cases:
        presses = [stop_latency(scene, every, algorithm, worker, into) for _ in range(args.repeats)]
        landed = statistics.median(r["landed_s"] for r in presses)
        rows.append({
            "scene": label, "algorithm": algorithm, "worker": worker,
            "landed_s": landed, "check_s": statistics.median(r["check_s"] for r in presses),
            "worst_landed_s": max(r["landed_s"] for r in presses),
            "longest_frame_s": max(r["longest_frame_s"] for r in presses),
            "baseline_s": baseline, "baseline": unit, "landed_in_baselines": landed / baseline,
            "note": " ".join(sorted({str(r.get("note", "")) for r in presses})),
        })  # fmt: skip
    if not args.json:
        print("Stop -> the best in the document (landed, now) and -> the check's figure (check: where the")
        print("result landed before); headless editor at 60 Hz; baseline: one gradient / evaluation")
    fmt = [("scene", "{}"), ("algorithm", "{}"), ("worker", "{}"), ("landed_s", "{:.3f}"),
           ("check_s", "{:.3f}"), ("worst_landed_s", "{:.3f}"), ("longest_frame_s", "{:.3f}"),
           ("baseline_s", "{:.4f}"), ("baseline", "{}"), ("landed_in_baselines", "{:.2f}"),
           ("note", "{}")]  # fmt: skip
    report(rows, args.json, fmt)


if __name__ == "__main__":
    main()
