"""UI frame times (median, p99) while the solver runs, against idle, in the real editor at 1280x720.

Runs the editor under Xvfb (started here when there is no DISPLAY) on llvmpipe, four ways, each in
its own process: idle (no optimization); optimizing with the default worker (a child process); with
the solver on a thread of the editor calling nlopt's C API (which releases the GIL for nlopt's own
work); and through nlopt's Python module on a thread (which holds it throughout). Ratios are against
the idle run of the same invocation.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import ROOT, parser, report


def _display() -> tuple[str, subprocess.Popen[bytes] | None]:
    if os.environ.get("DISPLAY"):
        return os.environ["DISPLAY"], None
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        raise SystemExit("needs a DISPLAY or Xvfb (apt-get install xvfb)")
    n = next(k for k in range(120, 160) if not Path(f"/tmp/.X11-unix/X{k}").exists())
    proc = subprocess.Popen([xvfb, f":{n}", "-screen", "0", "1600x1000x24"], stderr=subprocess.DEVNULL)
    while not Path(f"/tmp/.X11-unix/X{n}").exists():
        time.sleep(0.05)
    return f":{n}", proc


def run(display: str, scene: str, frames: int, *extra: str) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "report.json"
        env = dict(os.environ, DISPLAY=display, PYTHONPATH=str(ROOT), HOME=tmp)
        cmd = [
            sys.executable,
            "-m",
            "tests.gui.scripted",
            scene,
            "--frames",
            str(frames),
            "--report",
            str(out),
            *extra,
        ]
        subprocess.run(cmd, env=env, check=True, capture_output=True)
        result: dict[str, float] = json.loads(out.read_text())
        return result


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--frames", type=int, default=300)
    args = p.parse_args()
    scene = "builtin:waving"
    display, xvfb = _display()
    try:
        idle = run(display, scene, args.frames)
        rows = [
            {
                "run": "idle",
                "frames": idle["idle_frames"],
                "median_ms": idle["idle_ms_median"],
                "p99_ms": idle["idle_ms_p99"],
                "median_ratio": 1.0,
                "p99_ratio": 1.0,
                "evaluations": 0,
            }
        ]
        for name, binding, worker in (
            ("process + nlopt C API (default)", "ctypes", "process"),
            ("thread + nlopt C API", "ctypes", "thread"),
            ("thread + nlopt module", "module", "thread"),
        ):
            r = run(
                display, scene, args.frames, "--optimize", "--solver-binding", binding, "--worker", worker
            )
            rows.append({
                "run": name,
                "frames": r["solving_frames"],
                "median_ms": r["solving_ms_median"],
                "p99_ms": r["solving_ms_p99"],
                "median_ratio": r["solving_ms_median"] / idle["idle_ms_median"],
                "p99_ratio": r["solving_ms_p99"] / idle["idle_ms_p99"],
                "evaluations": r["evaluations"],
            })  # fmt: skip
    finally:
        if xvfb is not None:
            xvfb.terminate()
    if not args.json:
        print(f"{scene}, 1280x720, llvmpipe under Xvfb; frames while the solver runs vs idle")
    fmt = [("run", "{}"), ("frames", "{}"), ("median_ms", "{:.1f}"), ("p99_ms", "{:.1f}"),
           ("median_ratio", "{:.2f}"), ("p99_ratio", "{:.2f}"), ("evaluations", "{}")]  # fmt: skip
    report(rows, args.json, fmt)


if __name__ == "__main__":
    main()
