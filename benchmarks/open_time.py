"""Opening a long clip in the editor (issue 20): how long the UI thread is blocked, against the old way.

Per file: ``blocking_s``, the editor's old way here (``EditorState.open`` then the first heat band, all
on the UI thread); ``baseline_s``, the same steps in another checkout (``--baseline``, e.g. today's
main: its heat band evaluated the motion twice) in a child process; ``threaded_s``, the file read and
its band's scale evaluated on a thread (ui/open_progress.py) until the document is ready, and
``ui_thread_ms``, what the UI thread still does then (taking the document, drawing its first band).

    python -m benchmarks.open_time [--json] [--files PATH ...] [--baseline /work/main]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import ROOT, parser, report
from benchmarks.sparse_lm import CMU
from optimo_rt.model.builtin import waving
from optimo_rt.ui.open_progress import SceneOpening
from optimo_rt.ui.state import EditorState

BLOCKING = """
import sys, time
from pathlib import Path
from optimo_rt.model.builtin import waving
from optimo_rt.ui.state import EditorState
st = EditorState(waving())
t0 = time.perf_counter()
st.open(Path(sys.argv[1]))
st.heat_band()
print(time.perf_counter() - t0)
"""


def blocking(path: Path, root: Path) -> float:
    """The old way's seconds on the UI thread, in a child process running the checkout at ``root``."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    out = subprocess.run(
        [sys.executable, "-c", BLOCKING, str(path)], env=env, capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip().splitlines()[-1])


def threaded(path: Path) -> tuple[float, float]:
    """Seconds until the document is ready, and the UI thread's seconds to take it and draw its band."""
    st = EditorState(waving())
    t0 = time.perf_counter()
    opening = SceneOpening(path, st.files.load, st.heat.physics_copy)
    while not opening.done():
        time.sleep(0.01)  # the frames the editor keeps drawing meanwhile
    ready = time.perf_counter() - t0
    t1 = time.perf_counter()
    st.take_opened(opening.take())
    st.heat_band()
    return ready, time.perf_counter() - t1


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--files", nargs="*", type=Path, default=[CMU / "131_01.bvh", CMU / "131_03.bvh"])
    p.add_argument("--baseline", type=Path, default=None, help="another checkout's root, e.g. /work/main")
    args = p.parse_args()
    rows: list[dict[str, object]] = []
    for path in args.files:
        if not path.exists():
            print(f"{path}: not found, skipped", file=sys.stderr)
            continue
        keys = EditorState(waving()).files.load(path)[0].key_count()
        base = blocking(path, args.baseline) if args.baseline is not None else None
        here = blocking(path, ROOT)
        ready, ui = threaded(path)
        rows.append({
            "file": path.name,
            "keys": keys,
            "baseline_s": base,
            "blocking_s": here,
            "threaded_s": ready,
            "ui_thread_ms": 1e3 * ui,
            "baseline_over_threaded": None if base is None else base / ready,
        })  # fmt: skip
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    formats = {"baseline_s": "{:.1f}", "blocking_s": "{:.1f}", "threaded_s": "{:.1f}",
               "ui_thread_ms": "{:.0f}", "baseline_over_threaded": "{:.2f}"}  # fmt: skip
    report(rows, False, [(k, formats.get(k, "{}")) for k in rows[0]] if rows else [])


if __name__ == "__main__":
    main()
