"""Seconds from pressing Optimize to the first frame whose curves show an iterate other than the start.

The editor runs headless (imgui with no window, tests/ui/headless.py): the optimizer panel and the
curve editor are drawn every frame at the pace of a 60 Hz display, the panel's Optimize button is
clicked with the simulated mouse, and each frame records which iterate the curve editor drew. The
figure is the time from the frame that took the click to the end of the first frame that drew an
iterate whose tangents differ from the start's (the character is posed from the same scene).

Baseline, in the same process: one cost evaluation of that scene (``Evaluator.total`` at the start,
median of several), so each figure also reads as a number of evaluations. Cases: builtin:waving, the
OptiMo stick figure and the glTF Fox (its default selection: one joint; and every joint, L-BFGS only;
its LINEAR keys import with broken tangents, which the optimizer holds: they are unified first, as an
animator does from the curve editor's menu, so that every key's tangents are parameters),
BOBYQA and L-BFGS, each with the solver in a child process (the editor's default) and on a thread.
Needs ../shared/data for the stick figure and the Fox (skipped without it).
"""

from __future__ import annotations

import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import ROOT, STICK_FIGURE, evaluation_seconds, parser, report
from optimo_rt.solver.vocabulary import WORKERS, Worker

FOX = ROOT.parent / "shared" / "data" / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
FRAME_SECONDS = 1.0 / 60.0


def editor_frames(gui: Any, st: Any, view: Any) -> tuple[Any, Any]:
    """The optimizer panel beside the curve editor, headless: ``draw`` one frame's widgets and
    ``frame`` one editor frame at 60 Hz (end of frame, poll the run, draw, sleep the rest)."""
    from imgui_bundle import imgui

    from optimo_rt.ui.curve_editor import gui_curve_editor
    from optimo_rt.ui.optimizer_panel import gui_optimizer_panel

    def draw() -> None:
        imgui.begin_child("##panel", imgui.ImVec2(320, 0))
        gui_optimizer_panel(st)
        imgui.end_child()
        imgui.same_line()
        imgui.begin_child("##curves", imgui.ImVec2(0, 0))
        gui_curve_editor(st, view)
        imgui.end_child()

    def frame() -> None:
        t0 = time.perf_counter()
        st.end_frame(imgui.is_any_item_active())
        st.poll()
        gui.frame(draw)
        rest = FRAME_SECONDS - (time.perf_counter() - t0)
        if rest > 0:
            time.sleep(rest)

    return draw, frame


WARMUP_SECONDS = 2.0  # frames drawn before the press: the editor open for a moment, as an animator has it
LIMIT_SECONDS = 120.0  # a run that shows nothing by then is reported as such


def fox_unified() -> Any:
    """The glTF Fox with every key's tangents unified (the curve editor's "unify" preset)."""
    from optimo_rt.io.scenes import load_scene
    from optimo_rt.model.edits import tangent_preset

    fox = load_scene(FOX)
    every = {r: range(len(fox.channel(r).keys)) for r in fox.channel_refs() if fox.channel(r).animated}
    return tangent_preset(fox, every, "unify")


def _scenes() -> list[tuple[str, Any, bool]]:
    """(label, scene, every joint selected)."""
    from optimo_rt.io.scenes import load_scene
    from optimo_rt.model.builtin import waving

    out: list[tuple[str, Any, bool]] = [("builtin:waving", waving(), False)]
    if STICK_FIGURE.exists():
        out.append(("stick figure", load_scene(STICK_FIGURE), False))
    if FOX.exists():
        fox = fox_unified()
        out.append(("Fox (one joint)", fox, False))
        out.append(("Fox (every joint)", fox, True))
    return out


def _evaluation_seconds(scene: Any) -> tuple[float, int]:
    """Median seconds of one cost evaluation of ``scene`` at its start; its parameter count."""
    return evaluation_seconds(scene, repeats=5)


def first_iterate(
    scene: Any, every_joint: bool, algorithm: str, worker: Worker, limit: float = LIMIT_SECONDS
) -> dict[str, Any]:
    """Press Optimize in a headless editor; the seconds until a frame drew an iterate off the start."""
    import numpy as np
    from imgui_bundle import imgui

    from optimo_rt.solver.history import Iterate
    from optimo_rt.ui.curve_editor import CurveEditorView
    from optimo_rt.ui.state import EditorState
    from tests.ui.driver import Items
    from tests.ui.headless import HeadlessImGui

    gui = HeadlessImGui()
    st = EditorState(scene, worker="thread")
    st.worker = worker
    st.options = replace(st.options, algorithm=algorithm, worker_nice=10)  # as the editor sets it
    if every_joint:
        st.view.selected = set(st._animated_owners(scene))
    view = CurveEditorView()
    drawn: list[Iterate | None] = []
    shown = st.runs.shown

    def record() -> Any:
        scene_on_screen, it = shown()
        drawn.append(it)
        return scene_on_screen

    st.shown_scene = record  # type: ignore[method-assign]  # what the curve editor draws, recorded

    _, frame = editor_frames(gui, st, view)

    io = imgui.get_io()
    opened = time.perf_counter()
    with Items() as items:  # where the warm-up frames drew Optimize (not recorded while timed)
        while time.perf_counter() - opened < WARMUP_SECONDS:
            frame()  # the panel placed, the document's heat band drawn, a solver process started
    io.add_mouse_pos_event(*items["Optimize"])
    frame()
    io.add_mouse_button_event(0, True)
    frame()
    io.add_mouse_button_event(0, False)
    pressed = time.perf_counter()
    frame()  # the button fires on release
    run = st.run
    assert run is not None, "Optimize did not start a run"
    seconds = float("nan")
    ready = first = float("nan")
    ended = ""
    while time.perf_counter() - pressed < limit:
        drawn.clear()
        frame()
        now = time.perf_counter() - pressed
        if run.ready and ready != ready:
            ready = now
        h = run.history
        if h is not None and len(h) and first != first:
            first = now
        problem = run.problem
        if problem is not None and any(
            it is not None and not np.array_equal(it.x, problem.x0) for it in drawn
        ):
            seconds = now
            break
        if run.error or run.status().state in ("failed", "finished"):
            ended = run.error or run.status().stopped_reason  # it ended showing nothing else
            break
    st.stop_optimization()
    run.close()
    gui.close()
    return {"visible_s": seconds, "ready_s": ready, "first_evaluation_s": first, "ended": ended}


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--repeats", type=int, default=3, help="presses per case (the median is reported)")
    p.add_argument("--quick", action="store_true", help="builtin:waving and the stick figure only")
    p.add_argument("--only", default="", help="only the scenes whose label contains this")
    p.add_argument("--limit", type=float, default=LIMIT_SECONDS, help="seconds to wait for a first iterate")
    args = p.parse_args()
    rows = []
    for label, scene, every in _scenes():
        if (args.quick and label.startswith("Fox")) or args.only not in label:
            continue
        if every:
            from optimo_rt.ui.state import EditorState

            chosen = EditorState._animated_owners(scene)
            scene_eval = scene
        else:
            from optimo_rt.ui.state import EditorState

            st = EditorState(scene, worker="thread")
            chosen = sorted(st.view.selected)
            all_owners = EditorState._animated_owners(scene)
            selected = () if set(chosen) == set(all_owners) else tuple(chosen)
            scene_eval = replace(scene, settings=replace(scene.settings, selected=selected))
        evaluation, n = _evaluation_seconds(scene_eval)
        algorithms = ("lbfgs",) if every else ("bobyqa", "lbfgs")
        for algorithm in algorithms:
            workers: tuple[Worker, ...] = ("process",) if every else WORKERS
            for worker in workers:
                runs = [
                    first_iterate(scene, every, algorithm, worker, args.limit) for _ in range(args.repeats)
                ]
                visible = statistics.median(r["visible_s"] for r in runs)
                rows.append({
                    "scene": label,
                    "parameters": n,
                    "algorithm": algorithm,
                    "worker": worker,
                    "visible_s": visible,
                    "ready_s": statistics.median(r["ready_s"] for r in runs),
                    "first_evaluation_s": statistics.median(r["first_evaluation_s"] for r in runs),
                    "evaluation_s": evaluation,
                    "visible_in_evaluations": visible / evaluation,
                    "note": " ".join(sorted({f"ended {r['ended']}" for r in runs if r["ended"]})),
                })  # fmt: skip
    if not args.json:
        print(
            "press Optimize -> first frame drawing an iterate off the start (headless editor, 60 Hz frames);"
        )
        print("ready: the run's session set up; first evaluation: the first iterate in the editor's history;")
        print("evaluation: one Evaluator.total of the scene in this process (the ratio's baseline)")
    fmt = [("scene", "{}"), ("parameters", "{}"), ("algorithm", "{}"), ("worker", "{}"),
           ("visible_s", "{:.3f}"), ("ready_s", "{:.3f}"), ("first_evaluation_s", "{:.3f}"),
           ("evaluation_s", "{:.4f}"), ("visible_in_evaluations", "{:.1f}"), ("note", "{}")]  # fmt: skip
    report(rows, args.json, fmt)


if __name__ == "__main__":
    main()
