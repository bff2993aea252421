"""Editor frame times with the curve editor full: the glTF Fox with every joint's curves shown (45 curves,
a key on every frame) against the small waving scene, in the real editor at 1280x720 under Xvfb on
llvmpipe, each run in its own process, no optimization running.

Rows: builtin:waving (the reference, ratio 1), the Fox with its default selection (one joint), the Fox
with every joint, and the Fox with every joint drawn without level of detail (every key and handle
in view, as the editor drew them before). Needs ../shared/data (the Fox) and a DISPLAY or Xvfb.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import ROOT, parser, report
from benchmarks.ui_frames import _display

FOX = ROOT.parent / "shared" / "data" / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
CHILD = """
import sys
from optimo_rt.ui import curve_lod, state
if {all_joints}:
    state.MAX_DEFAULT_SELECTION = 10**9  # every animated joint's curves shown
curve_lod.LEVEL_OF_DETAIL = {lod}
from optimo_rt.cli import main
sys.exit(main(sys.argv[1:]))
"""


def run(display: str, scene: str, frames: int, all_joints: bool, lod: bool) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "report.json"
        env = dict(os.environ, DISPLAY=display, PYTHONPATH=str(ROOT), HOME=tmp)
        code = CHILD.format(all_joints=all_joints, lod=lod)
        cmd = [sys.executable, "-c", code, "gui", scene, "--frames", str(frames), "--report", str(out)]
        subprocess.run(cmd, env=env, check=True, capture_output=True)
        result: dict[str, float] = json.loads(out.read_text())
        return result


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--frames", type=int, default=200)
    args = p.parse_args()
    if not FOX.exists():
        raise SystemExit(f"needs the shared test data {FOX}")
    display, xvfb = _display()
    cases = [
        ("builtin:waving (reference)", "builtin:waving", False, True),
        ("Fox, one joint", str(FOX), False, True),
        ("Fox, every joint", str(FOX), True, True),
        ("Fox, every joint, no level of detail", str(FOX), True, False),
    ]
    rows = []
    try:
        reference = None
        for name, scene, all_joints, lod in cases:
            r = run(display, scene, args.frames, all_joints, lod)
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
    if not args.json:
        print("editor frames, 1280x720, llvmpipe under Xvfb; ratio against builtin:waving in this run")
    fmt = [("run", "{}"), ("frames", "{}"), ("median_ms", "{:.1f}"), ("p99_ms", "{:.1f}"), ("fps", "{:.1f}"),
           ("median_ratio", "{:.2f}")]  # fmt: skip
    report(rows, args.json, fmt)


if __name__ == "__main__":
    main()
