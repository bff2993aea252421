"""A long scene: setup time and peak memory against its length, side by side in one run.

The waving motion repeated for 1,000 to 10,000 frames (keys every few frames, as an animator's long
shot). For each length: the evaluator's setup time (quadrature, curve tables, the chunked MuJoCo
model), and the peak resident memory of ``optimo-rt optimize SCENE --algorithm lbfgs --max-evals 5``
in a fresh process (the result check included). Targets: 10,000 frames within 2 GB, setup time
proportional to the length (seconds per 1,000 frames about constant).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from benchmarks.common import ROOT, parser, report
from optimo_rt.io.scenes import save_scene
from optimo_rt.model.builtin import waving
from optimo_rt.model.curves import Channel
from optimo_rt.model.scene import Scene
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.problem import build_problem

LENGTHS = (1000, 2500, 5000, 10000)

_CHILD = """
import json, resource, sys, time
from optimo_rt.cli import main
t0 = time.perf_counter()
code = main(["optimize", sys.argv[1], "--algorithm", "lbfgs", "--max-evals", "5", "-q",
             "--summary-json", sys.argv[2]])
print(json.dumps({"code": code, "seconds": time.perf_counter() - t0,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def long_scene(frames: int) -> Scene:
    """builtin:waving's keys repeated until ``frames`` frames (each period starts where the last ended)."""
    base = waving()
    span = base.max_frame - base.min_frame
    periods = int(np.ceil(frames / span))
    rig = base.rig
    for ref in base.channel_refs():
        c = base.channel(ref)
        if not c.animated:
            continue
        rows = [c.keys[:-1] + np.array([k * span, 0, 0, 0, 0]) for k in range(periods)]
        rows.append(c.keys[-1:] + np.array([periods * span, 0, 0, 0, 0]))
        rig = replace(base, rig=rig).with_channel(ref, Channel(c.value, np.concatenate(rows))).rig
    return replace(base, rig=rig, max_frame=base.min_frame + frames, name=f"waving-{frames}")


def measure(frames: int, folder: Path) -> dict[str, object]:
    scene = long_scene(frames)
    problem = build_problem(scene)
    t0 = time.perf_counter()
    ev = Evaluator(problem)
    setup = time.perf_counter() - t0
    path = folder / f"long-{frames}.json"
    save_scene(scene, path)
    summary = folder / f"long-{frames}-summary.json"
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(path), str(summary)], capture_output=True, text=True, cwd=ROOT
    )
    if out.returncode != 0:
        raise SystemExit(f"optimize failed on {frames} frames: {out.stderr.strip()}")
    child = json.loads(out.stdout.strip().splitlines()[-1])
    s = json.loads(summary.read_text())
    return {
        "frames": frames,
        "parameters": problem.n,
        "nodes": len(ev.times),
        "setup_s": setup,
        "setup_s_per_1000_frames": setup / frames * 1000,
        "optimize_s": child["seconds"],
        "peak_mb": child["peak_mb"],
        "check_relative_error": s["check_relative_error"],
    }


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--frames", type=int, nargs="*", default=list(LENGTHS))
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [measure(f, Path(tmp)) for f in args.frames]
    report(
        rows,
        args.json,
        [
            ("frames", "{}"),
            ("parameters", "{}"),
            ("nodes", "{}"),
            ("setup_s", "{:.2f}"),
            ("setup_s_per_1000_frames", "{:.3f}"),
            ("optimize_s", "{:.1f}"),
            ("peak_mb", "{:.0f}"),
            ("check_relative_error", "{:.1e}"),
        ],
    )


if __name__ == "__main__":
    main()
