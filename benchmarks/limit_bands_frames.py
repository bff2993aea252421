"""What the joint limits' bands and the plausibility highlights cost the curve editor's frame: the curve
editor drawn with no window (imgui headless), each scene with the bands, the legend's limits tooltips and
the red outlines on, against the same editor with them switched off (the baseline, ratio 1), interleaved
in this process. Scenes: builtin:waving after a naive run (reg 0, limits off: three curves outlined), and
the glTF Fox with every joint's curves shown (45 curves with a band each; needs ../shared/data).

Also the one-off costs the editor pays off the frame: resolving the limits and the plausibility report
of each scene (made once per shown motion, on a thread while a run is followed).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import ROOT, interleaved, parser, report

FOX = ROOT.parent / "shared" / "data" / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"


def _best_ms(fn: Callable[[], object], n: int = 3) -> float:
    best = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--frames", type=int, default=100)
    args = p.parse_args()

    from optimo_rt.io.scenes import load_scene
    from optimo_rt.model.builtin import waving
    from optimo_rt.model.joint_limits import ResolvedLimits, resolve_limits
    from optimo_rt.model.plausibility import plausibility
    from optimo_rt.model.scene import Scene, Weights
    from optimo_rt.ui import curve_editor
    from optimo_rt.ui.curve_editor import CurveEditorView, gui_curve_editor
    from optimo_rt.ui.state import EditorState
    from tests.ui.headless import HeadlessImGui, settle_run

    gui = HeadlessImGui()
    w = waving()
    naive = replace(
        w, settings=replace(w.settings, weights=Weights(0.0), joint_limits=False, keep_keyed_extent=False)
    )
    st = EditorState(naive)
    st.optimize()
    settle_run(st)
    states = {"builtin:waving, after a naive run": st}
    if FOX.exists():
        fox = EditorState(load_scene(FOX))
        scene = fox.document.scene
        fox.view.selected = {
            r.owner_name(scene.rig) for r in scene.channel_refs() if scene.channel(r).animated
        }
        states["Fox, every joint"] = fox
    hooks = ("draw_limit_bands", "shown_bands", "findings_by_channel", "outline_flagged", "legend_tooltip")
    real = {h: getattr(curve_editor, h) for h in hooks}
    none: dict[str, Callable[..., object]] = {
        "draw_limit_bands": lambda *a, **k: [],
        "shown_bands": lambda *a, **k: {},
        "findings_by_channel": lambda *a, **k: {},
        "outline_flagged": lambda *a, **k: None,
        "legend_tooltip": lambda *a, **k: None,
    }

    def switched(on: bool) -> None:
        for h in hooks:
            setattr(curve_editor, h, real[h] if on else none[h])

    fns: dict[str, Callable[[], object]] = {}
    for name, s in states.items():
        s.heat_band = lambda: None  # type: ignore[method-assign]  # the editor's drawing only
        view = CurveEditorView()
        for drawn in (False, True):

            def frame(s: EditorState = s, view: CurveEditorView = view, drawn: bool = drawn) -> None:
                switched(drawn)
                gui.frame(lambda: gui_curve_editor(s, view))

            frame()
            fns[f"{name}|{drawn}"] = frame
    times = interleaved(fns, rounds=5, per_round=max(args.frames // 5, 1))
    switched(True)
    gui.close()
    rows: list[dict[str, Any]] = []
    for name, s in states.items():
        without, with_ = times[f"{name}|False"], times[f"{name}|True"]
        scene = s.document.scene
        start = s.run.base if s.run is not None else scene
        limits = resolve_limits(start.rig, scene.min_frame, scene.max_frame)

        def resolve(start: Scene = start, scene: Scene = scene) -> object:
            return resolve_limits(start.rig, scene.min_frame, scene.max_frame)

        def judge(start: Scene = start, scene: Scene = scene, limits: ResolvedLimits = limits) -> object:
            return plausibility(scene, start, limits)

        rows.append(
            {
                "scene": name,
                "frame_ms_without": 1e3 * without,
                "frame_ms_with": 1e3 * with_,
                "ratio": with_ / without,
                "limits_ms": _best_ms(resolve),
                "report_ms": _best_ms(judge),
            }
        )
    report(
        rows,
        args.json,
        [
            ("scene", "{}"),
            ("frame_ms_without", "{:.2f}"),
            ("frame_ms_with", "{:.2f}"),
            ("ratio", "{:.2f}"),
            ("limits_ms", "{:.1f}"),
            ("report_ms", "{:.1f}"),
        ],
    )


if __name__ == "__main__":
    main()
