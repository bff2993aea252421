"""Live physics while keying (issue 20): from letting go of a key drag to the re-optimized tangents
being the document, headless (ui/live_mode.py), on the stick figure and waving; the baseline, in the
same run, is what the animator does without it: Optimize the whole scene after the edit
(Levenberg-Marquardt, the session's defaults and its result check). Target: median under 150 ms.

Each edit raises one key (the middle key of a channel, channel after channel) by 0.1 rad, is let go,
re-optimized, then undone (one undo step takes both back).

    python -m benchmarks.live_edit [--json] [--edits 15]
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import STICK_FIGURE, parser, report
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.curves import V
from optimo_rt.model.scene import Scene
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, ThreadSession
from optimo_rt.ui.state import EditorState


def edited(scene: Scene, k: int) -> Scene:
    """The middle key of the k-th channel with 5 keys or more raised by 0.1 rad."""
    refs = [r for r in scene.channel_refs() if len(scene.channel(r).keys) >= 5]
    ref = refs[k % len(refs)]
    keys = scene.channel(ref).keys.copy()
    keys[len(keys) // 2, V] += 0.1
    return scene.with_channel(ref, scene.channel(ref).with_keys(keys))


def live_seconds(scene: Scene, edits: int) -> list[float]:
    st = EditorState(scene)
    st.live.enabled = True
    out = []
    for k in range(edits + 1):
        st.preview_edit(edited(st.document.scene, k), "move key")
        st.end_frame(any_item_active=False)  # let go
        t0 = time.perf_counter()
        st.poll()  # the frame after: the re-optimization starts
        st.live.wait()
        st.poll()  # and the frame it ended in: its result is the document
        if k:  # the first builds the physics model
            out.append(time.perf_counter() - t0)
        assert st.live.landed == k + 1, st.message
        st.undo()
    return out


def whole_run_seconds(scene: Scene) -> float:
    t0 = time.perf_counter()
    session = ThreadSession(build_problem(edited(scene, 0)), options=SolverOptions(algorithm="lm"))
    session.start()
    session.wait()
    session.close()
    return time.perf_counter() - t0


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--edits", type=int, default=15)
    args = p.parse_args()
    named = [("waving", load_scene("builtin:waving"))]
    if STICK_FIGURE.exists():
        named.append(("stick figure", load_scene(str(STICK_FIGURE))))
    rows: list[dict[str, object]] = []
    for name, scene in named:
        live = sorted(live_seconds(scene, args.edits))
        whole = whole_run_seconds(scene)
        median = statistics.median(live)
        rows.append({
            "scene": name,
            "edits": len(live),
            "live_median_ms": 1e3 * median,
            "live_p95_ms": 1e3 * live[min(len(live) - 1, round(0.95 * (len(live) - 1)))],
            "whole_run_ms": 1e3 * whole,
            "whole_over_live": whole / median,
        })  # fmt: skip
    formats = {"live_median_ms": "{:.0f}", "live_p95_ms": "{:.0f}", "whole_run_ms": "{:.0f}",
               "whole_over_live": "{:.1f}"}  # fmt: skip
    report(rows, args.json, [(k, formats.get(k, "{}")) for k in rows[0]] if rows else [])


if __name__ == "__main__":
    main()
