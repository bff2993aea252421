"""The solver's share of the CPU in the real editor: for each worker niceness (the editor's solver
worker runs nicer than its UI), the run's seconds and the UI's frame times while it solves, side by
side in one invocation (rounds interleaved), against the same optimization headless (no window).

Runs the editor under Xvfb (started here when there is no DISPLAY; llvmpipe renders the UI), a
scripted session per run: choose the algorithm, optimize, wait until it has finished. Default scene:
the OptiMo stick figure with Levenberg-Marquardt (the fastest solver, so the UI's share shows most).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import ROOT, STICK_FIGURE, parser, report
from benchmarks.ui_frames import _display


def gui_run(display: str, scene: str, algorithm: str, nice: int, worker: str, idle: int) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "report.json"
        env = dict(os.environ, DISPLAY=display, PYTHONPATH=str(ROOT), HOME=tmp)
        wait = f"frames:{idle};" if idle else ""  # idle frames first: a window whose start has settled
        session = f"algorithm:{algorithm};{wait}optimize;finished;frames:10"
        cmd = [sys.executable, "-m", "tests.gui.scripted", scene, "--size", "1600x1000", "--frames", "20000",
               "--session", session, "--report", str(out), "--worker", worker,
               "--worker-nice", str(nice)]  # fmt: skip
        subprocess.run(cmd, env=env, check=True, capture_output=True)
        result: dict[str, float] = json.loads(out.read_text())
        return result


def headless_run(scene: str, algorithm: str) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        summary = Path(tmp) / "summary.json"
        cmd = [sys.executable, "-m", "optimo_rt", "optimize", scene, "--algorithm", algorithm, "-q",
               "--summary-json", str(summary)]  # fmt: skip
        subprocess.run(cmd, env=dict(os.environ, PYTHONPATH=str(ROOT)), check=True, capture_output=True)
        return float(json.loads(summary.read_text())["seconds"])


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--scene", default=str(STICK_FIGURE))
    p.add_argument("--algorithm", default="lm")
    p.add_argument("--nice", default="10,5,0", help="worker niceness values, comma-separated")
    p.add_argument("--worker", choices=("process", "thread"), default="process")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument(
        "--idle-frames", type=int, default=30, help="frames before Optimize (0: as the window opens)"
    )
    args = p.parse_args()
    if args.scene == str(STICK_FIGURE) and not STICK_FIGURE.exists():
        raise SystemExit(f"{STICK_FIGURE}: the OptiMo stick figure is not there (pass --scene)")
    nices = [int(n) for n in args.nice.split(",")]
    display, xvfb = _display()
    samples: dict[str, list[dict[str, float]]] = {str(n): [] for n in nices}
    headless: list[float] = []
    try:
        for _ in range(args.rounds):  # interleaved: the machine's other load hits every setting alike
            headless.append(headless_run(args.scene, args.algorithm))
            for n in nices:
                samples[str(n)].append(
                    gui_run(display, args.scene, args.algorithm, n, args.worker, args.idle_frames)
                )
    finally:
        if xvfb is not None:
            xvfb.terminate()
    base = statistics.median(headless)
    rows = [{"run": "headless (no window)", "run_s": base, "run_ratio": 1.0, "median_ms": None,
             "p95_ms": None, "frames": None, "idle_median_ms": None}]  # fmt: skip
    for n in nices:
        runs = samples[str(n)]
        seconds = statistics.median(r["run_seconds"] for r in runs)
        rows.append({
            "run": f"editor, worker nice {n}",
            "run_s": seconds,
            "run_ratio": seconds / base,
            "median_ms": statistics.median(r["solving_ms_median"] for r in runs),
            "p95_ms": statistics.median(r["solving_ms_p95"] for r in runs),
            "frames": int(statistics.median(r["solving_frames"] for r in runs)),
            "idle_median_ms": statistics.median(r["idle_ms_median"] for r in runs),
        })  # fmt: skip
    if not args.json:
        print(
            f"{Path(args.scene).name}, {args.algorithm}, {args.worker} worker, 1600x1000 llvmpipe (Xvfb), "
            f"{args.idle_frames} idle frames first; medians of {args.rounds} interleaved rounds"
        )
    fmt = [("run", "{}"), ("run_s", "{:.2f}"), ("run_ratio", "{:.2f}"), ("median_ms", "{:.1f}"),
           ("p95_ms", "{:.1f}"), ("frames", "{}"), ("idle_median_ms", "{:.1f}")]  # fmt: skip
    report(rows, args.json, fmt)


if __name__ == "__main__":
    main()
