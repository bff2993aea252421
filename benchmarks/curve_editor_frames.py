"""Editor frame times with the curve editor full: the glTF Fox with every joint's curves shown (45 curves,
a key on every frame) against the small waving scene, in the real editor at 1280x720 under Xvfb on
llvmpipe, each run in its own process, no optimization running.

Rows: builtin:waving (the reference, ratio 1); the Fox with its default selection (one joint); the Fox
with every joint: still, playing (the current time moves every frame: a new pose in the viewport, the
cursor across the curves), and panning the curve view every frame; then the Fox with every joint as
it was drawn before in the named respects only (the rest of today's editor is the same): the docked
area's background blended by ImGui twice (ui/backdrop.py), still and playing; further back, also the 3D
viewport rendered every frame and lines and key markers drawn under later curves that cover them
exactly; and drawn without level of detail (every key, handle and line sample in view). The whole
table runs --repeat times, row after row, and each row's median over the runs is printed, with the
machine's load average before and after and each row's CPU time a frame (the editor process's, every
thread: the work a frame asks, which the load does not stretch as it does the wall clock). The import
notes' prompt is dismissed (it dims the window while open). Needs ../shared/data (the Fox) and a
DISPLAY or Xvfb.

A second table times the curve editor's own frame (imgui with no window, the same four cases
interleaved in this process): the editor's share of a frame, free of the GL and X server's.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import ROOT, parser, report
from benchmarks.ui_frames import _display

FOX = ROOT.parent / "shared" / "data" / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
CMU = ROOT.parent / "shared" / "data" / "bvh" / "cmu_via_bvh11" / "131_01.bvh"
CMU_REDUCTION_DEG = 0.5  # the reading of the clip: optimo-rt convert --reduce-keys 0.5
CHILD = """
import math, sys
from optimo_rt.ui import backdrop, curve_lod, state, viewport_panel
curve_lod.COMPOSITE_BANDS = {composite}
curve_lod.MARKER_APART_PX = curve_lod.MARKER_APART_PX if {composite} else 0.0
if {all_joints}:
    state.MAX_DEFAULT_SELECTION = 10**9  # every animated joint's curves shown
curve_lod.LEVEL_OF_DETAIL = {lod}
viewport_panel.RENDER_EVERY_FRAME = {every_frame}
curve_lod.SKIP_COVERED = not {every_frame}
backdrop.CLEAR_PAINTS = {clear_paints}
from optimo_rt import app
show = app.EditorApp.show_gui
def dismissed(self):  # the import notes read and dismissed, as the animator does: the editor's frame
    self.state.notes.clear()
    view = self.state.view
    if "{interaction}" == "play":
        view.playing = True
    if "{interaction}" == "pan" and view.curves.t_range is not None:  # a middle-drag back and forth
        t0, t1 = view.curves.t_range
        step = 0.004 * (t1 - t0) * (1 if (self.frame // 40) % 2 == 0 else -1)
        view.curves.t_range = (t0 + step, t1 + step)
    show(self)
app.EditorApp.show_gui = dismissed
from tests.gui.scripted import main
sys.exit(main(sys.argv[1:]))
"""


@dataclass(frozen=True)
class Case:
    name: str
    scene: str
    all_joints: bool = False
    lod: bool = True
    every_frame: bool = False  # the viewport rendered every frame, covered curves drawn (as before)
    clear_paints: bool = True  # False: ImGui blends the docked background twice (as before)
    interaction: str = "none"  # "play": the time moves every frame; "pan": the curve view moves
    # False: as before, each limit band filled on its own (layer over layer), markers hidden only under
    # a later curve's on the very same pixel
    composite: bool = True


def run(display: str, case: Case, frames: int) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "report.json"
        env = dict(os.environ, DISPLAY=display, PYTHONPATH=str(ROOT), HOME=tmp)
        code = CHILD.format(all_joints=case.all_joints, lod=case.lod, every_frame=case.every_frame,
                            clear_paints=case.clear_paints, interaction=case.interaction,
                            composite=case.composite)  # fmt: skip
        scene = case.scene
        cmd = [sys.executable, "-c", code, "gui", scene, "--frames", str(frames), "--report", str(out)]
        subprocess.run(cmd, env=env, check=True, capture_output=True)
        result: dict[str, float] = json.loads(out.read_text())
        return result


def headless(frames: int) -> list[dict[str, object]]:
    """The curve editor drawn with no window, the four cases interleaved in this process."""
    from benchmarks.common import interleaved
    from optimo_rt.io.scenes import load_scene
    from optimo_rt.model.builtin import waving
    from optimo_rt.ui import curve_lod
    from optimo_rt.ui.curve_editor import CurveEditorView, gui_curve_editor
    from optimo_rt.ui.state import EditorState
    from tests.ui.headless import HeadlessImGui

    gui = HeadlessImGui()
    fox = load_scene(FOX)
    every = {r.owner_name(fox.rig) for r in fox.channel_refs() if fox.channel(r).animated}
    cases = {
        "builtin:waving (reference)": (waving(), None, True),
        "Fox, one joint": (fox, None, True),
        "Fox, every joint": (fox, every, True),
        "Fox, every joint, no level of detail": (fox, every, False),
    }
    fns: dict[str, Callable[[], object]] = {}
    for name, (scene, joints, lod) in cases.items():
        st = EditorState(scene, worker="thread")
        st.heat_band = lambda: None  # type: ignore[method-assign]  # the editor's drawing only
        if joints is not None:
            st.view.selected = set(joints)
        view = CurveEditorView()

        def frame(st: EditorState = st, view: CurveEditorView = view, lod: bool = lod) -> None:
            curve_lod.LEVEL_OF_DETAIL = lod
            gui.frame(lambda: gui_curve_editor(st, view))

        frame()
        fns[name] = frame
    times = interleaved(fns, rounds=5, per_round=max(frames // 5, 1))
    curve_lod.LEVEL_OF_DETAIL = True
    gui.close()
    ref = times["builtin:waving (reference)"]
    return [{"run": k, "draw_ms": 1e3 * v, "ratio": v / ref} for k, v in times.items()]


def reduced_cmu(folder: Path) -> Path:
    """The CMU clip 131_01 as the issue reads it: ``optimo-rt convert --reduce-keys 0.5`` (6,155 keys)."""
    out = folder / "131_01-reduced.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "optimo_rt", "convert", str(CMU), str(out),
           "--reduce-keys", str(CMU_REDUCTION_DEG)]  # fmt: skip
    subprocess.run(cmd, env=env, check=True, capture_output=True)
    return out


def cmu_cases(scene: str) -> list[Case]:
    """The reduced CMU clip with every joint's curves shown (69 curves), now and as before."""
    every = "CMU 131_01 reduced, every joint"
    return [
        Case("builtin:waving (reference)", "builtin:waving"),
        Case(every, scene, all_joints=True),
        Case(f"{every}, playing", scene, all_joints=True, interaction="play"),
        Case(f"{every}, panning the curves", scene, all_joints=True, interaction="pan"),
        Case(f"{every}, bands layer by layer, markers apart only by pixel (as before)", scene,
             all_joints=True, composite=False),
        Case(f"{every}, as before, playing", scene, all_joints=True, composite=False, interaction="play"),
    ]  # fmt: skip


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--frames", type=int, default=200)
    p.add_argument("--headless-only", action="store_true", help="only the curve editor's own frame")
    p.add_argument("--repeat", type=int, default=3, help="runs of the window table (median of each row)")
    p.add_argument("--clip", choices=("fox", "cmu"), default="fox",
                   help="fox: the Fox's table; cmu: the reduced CMU clip 131_01, every curve")  # fmt: skip
    args = p.parse_args()
    if args.clip == "cmu":
        if not CMU.exists():
            raise SystemExit(f"needs the shared test data {CMU}")
        with tempfile.TemporaryDirectory() as tmp:
            window_table(args, cmu_cases(str(reduced_cmu(Path(tmp)))), None)
        return
    if not FOX.exists():
        raise SystemExit(f"needs the shared test data {FOX}")
    drawn = headless(args.frames)
    if args.headless_only:
        report(drawn, args.json, [("run", "{}"), ("draw_ms", "{:.2f}"), ("ratio", "{:.2f}")])
        return
    fox, every = str(FOX), "Fox, every joint"
    cases = [
        Case("builtin:waving (reference)", "builtin:waving"),
        Case("Fox, one joint", fox),
        Case(every, fox, all_joints=True),
        Case(f"{every}, playing", fox, all_joints=True, interaction="play"),
        Case(f"{every}, panning the curves", fox, all_joints=True, interaction="pan"),
        Case(f"{every}, background blended by ImGui (as before)", fox, all_joints=True, clear_paints=False),
        Case(
            f"{every}, playing, background blended by ImGui (as before)",
            fox,
            all_joints=True,
            clear_paints=False,
            interaction="play",
        ),
        Case(
            f"{every}, as further back (+ viewport every frame, covered curves drawn)",
            fox,
            all_joints=True,
            clear_paints=False,
            every_frame=True,
        ),
        Case(f"{every}, no level of detail", fox, all_joints=True, lod=False),
    ]
    window_table(args, cases, drawn)


def window_table(args: argparse.Namespace, cases: list[Case], drawn: list[dict[str, object]] | None) -> None:
    """Each case's editor run ``--repeat`` times, row after row; each row's medians (ratio: against the
    first row's median frame)."""
    display, xvfb = _display()
    load_before = os.getloadavg()
    medians: dict[str, list[float]] = {c.name: [] for c in cases}
    p95s: dict[str, list[float]] = {c.name: [] for c in cases}
    p99s: dict[str, list[float]] = {c.name: [] for c in cases}
    cpus: dict[str, list[float]] = {c.name: [] for c in cases}
    frames: dict[str, int] = {}
    try:
        for _ in range(max(args.repeat, 1)):
            for case in cases:
                r = run(display, case, args.frames)
                medians[case.name].append(r["idle_ms_median"])
                p95s[case.name].append(r["idle_ms_p95"])
                p99s[case.name].append(r["idle_ms_p99"])
                cpus[case.name].append(r["idle_cpu_ms_median"])
                frames[case.name] = int(r["idle_frames"])
    finally:
        if xvfb is not None:
            xvfb.terminate()
    load_after = os.getloadavg()
    reference = statistics.median(medians[cases[0].name])
    rows = []
    for case in cases:
        median = statistics.median(medians[case.name])
        rows.append({
            "run": case.name,
            "frames": frames[case.name],
            "median_ms": median,
            "p95_ms": statistics.median(p95s[case.name]),
            "p99_ms": statistics.median(p99s[case.name]),
            "fps": 1e3 / median,
            "median_ratio": median / reference,
            "cpu_ms": statistics.median(cpus[case.name]),
            "runs_ms": [round(m, 1) for m in medians[case.name]],
        })  # fmt: skip
    load = {"before": list(load_before), "after": list(load_after), "cores": os.cpu_count()}
    if args.json:
        out = {"window": rows, "load_average": load}
        print(json.dumps(out if drawn is None else {**out, "curve_editor_headless": drawn}, indent=2))
        return
    print(f"editor frames, 1280x720, llvmpipe under Xvfb; median of {args.repeat} runs of each row; ratio "
          "against builtin:waving in this run")  # fmt: skip
    before, after = (" ".join(f"{x:.2f}" for x in la) for la in (load_before, load_after))
    print(f"load average (1, 5, 15 min) before {before}, after {after}, on {os.cpu_count()} cores")
    print("cpu_ms: the editor process's CPU time a frame, every thread (llvmpipe rasterizes on its own)")
    fmt = [("run", "{}"), ("frames", "{}"), ("median_ms", "{:.1f}"), ("p95_ms", "{:.1f}"),
           ("p99_ms", "{:.1f}"), ("fps", "{:.1f}"), ("median_ratio", "{:.2f}"), ("cpu_ms", "{:.1f}"),
           ("runs_ms", "{}")]  # fmt: skip
    report(rows, False, fmt)
    if drawn is not None:
        print("\nthe curve editor's own frame, no window (imgui + implot on the CPU), interleaved")
        report(drawn, False, [("run", "{}"), ("draw_ms", "{:.2f}"), ("ratio", "{:.2f}")])


if __name__ == "__main__":
    main()
