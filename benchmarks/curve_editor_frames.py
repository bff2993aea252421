"""Editor frame times with the curve editor full: the glTF Fox with every joint's curves shown (45 curves,
a key on every frame) against the small waving scene, in the real editor at 1280x720 under Xvfb on
llvmpipe, each run in its own process, no optimization running.

Rows: builtin:waving (the reference, ratio 1), the Fox with its default selection (one joint), the Fox
with every joint, the same as the editor drew it before (the 3D viewport rendered every frame even
when nothing it shows changed, and lines and key markers drawn under later curves that cover them
exactly), and the Fox with every joint drawn without level of detail (every key and handle in view).
The import notes' prompt is dismissed (it dims the window while open). Needs ../shared/data (the
Fox) and a DISPLAY or Xvfb.

A second table times the curve editor's own frame (imgui with no window, the same four cases
interleaved in this process): the editor's share of a frame, free of the GL and X server's.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import ROOT, parser, report
from benchmarks.ui_frames import _display

FOX = ROOT.parent / "shared" / "data" / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
CHILD = """
import sys
from optimo_rt.ui import curve_lod, state, viewport_panel
if {all_joints}:
    state.MAX_DEFAULT_SELECTION = 10**9  # every animated joint's curves shown
curve_lod.LEVEL_OF_DETAIL = {lod}
viewport_panel.RENDER_EVERY_FRAME = {every_frame}
curve_lod.SKIP_COVERED = not {every_frame}
from optimo_rt import app
show = app.EditorApp.show_gui
def dismissed(self):  # the import notes read and dismissed, as the animator does: the editor's frame
    self.state.notes.clear()
    show(self)
app.EditorApp.show_gui = dismissed
from optimo_rt.cli import main
sys.exit(main(sys.argv[1:]))
"""


def run(
    display: str, scene: str, frames: int, all_joints: bool, lod: bool, every_frame: bool = False
) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "report.json"
        env = dict(os.environ, DISPLAY=display, PYTHONPATH=str(ROOT), HOME=tmp)
        code = CHILD.format(all_joints=all_joints, lod=lod, every_frame=every_frame)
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
        st = EditorState(scene)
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


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--frames", type=int, default=200)
    p.add_argument("--headless-only", action="store_true", help="only the curve editor's own frame")
    args = p.parse_args()
    if not FOX.exists():
        raise SystemExit(f"needs the shared test data {FOX}")
    drawn = headless(args.frames)
    if args.headless_only:
        report(drawn, args.json, [("run", "{}"), ("draw_ms", "{:.2f}"), ("ratio", "{:.2f}")])
        return
    display, xvfb = _display()
    cases = [
        ("builtin:waving (reference)", "builtin:waving", False, True, False),
        ("Fox, one joint", str(FOX), False, True, False),
        ("Fox, every joint", str(FOX), True, True, False),
        (
            "Fox, every joint, as before (viewport every frame, covered curves drawn)",
            str(FOX),
            True,
            True,
            True,
        ),
        ("Fox, every joint, no level of detail", str(FOX), True, False, False),
    ]
    rows = []
    try:
        reference = None
        for name, scene, all_joints, lod, every_frame in cases:
            r = run(display, scene, args.frames, all_joints, lod, every_frame)
            median, p99 = r["idle_ms_median"], r["idle_ms_p99"]
            reference = reference or median
            rows.append({
                "run": name,
                "frames": r["idle_frames"],
                "median_ms": median,
                "p99_ms": p99,
                "fps": 1e3 / median,
                "median_ratio": median / reference,
            })  # fmt: skip
    finally:
        if xvfb is not None:
            xvfb.terminate()
    if args.json:
        print(json.dumps({"window": rows, "curve_editor_headless": drawn}, indent=2))
        return
    print("editor frames, 1280x720, llvmpipe under Xvfb; ratio against builtin:waving in this run")
    fmt = [("run", "{}"), ("frames", "{}"), ("median_ms", "{:.1f}"), ("p99_ms", "{:.1f}"), ("fps", "{:.1f}"),
           ("median_ratio", "{:.2f}")]  # fmt: skip
    report(rows, False, fmt)
    print("\nthe curve editor's own frame, no window (imgui + implot on the CPU), interleaved")
    report(drawn, False, [("run", "{}"), ("draw_ms", "{:.2f}"), ("ratio", "{:.2f}")])


if __name__ == "__main__":
    main()
