"""Seconds from a stop signal to the end of ``optimize`` (issue 23), against one evaluation.

Per case (a scene of CMU 131_01, an algorithm, a signal): ``optimize`` runs in a child process; the
signal is sent ``--into`` seconds after its first progress line (the run is under way: its set-up is
over), or ``--into`` seconds after its start with ``--during-setup``; ``exit_s`` is the signal to the
process's exit, its outputs written. The summary says whether the best was kept (``cost_after <=
cost_before``, ``stopped``) and the output is read back. Baseline in the same process: one
evaluation of the same problem (a gradient for L-BFGS and LM, a cost for BOBYQA), median of three;
``ratio`` = exit_s / baseline. ``--before DIR``: each case also runs the code in DIR (a checkout of an
earlier commit, e.g. ``git worktree add /tmp/before HEAD~1``), alternating with this tree's in the
same run (``code``: before / after; ``vs_before``: after's exit_s / before's). Needs ../shared/data
(the scenes are the clip's cut and whole, keys reduced within 0.5 deg, 2 deg for BOBYQA's 100 frames,
written to a temporary folder).

    python -m benchmarks.signal_latency [--json] [--into S] [--during-setup] [--cases cut-lm ...]
        [--signals SIGTERM ...] [--before DIR]
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import ROOT, evaluation_seconds, parser, report

CMU = ROOT.parent / "shared" / "data" / "bvh" / "cmu_via_bvh11" / "131_01.bvh"
CASES = {  # name: (frames of the clip, --reduce-keys degrees, algorithm)
    "cut100-bobyqa": (100, 2.0, "bobyqa"),
    "cut250-lm": (250, 0.5, "lm"),
    "cut250-lbfgs": (250, 0.5, "lbfgs"),
    "full-lm": (None, 0.5, "lm"),
    "full-lbfgs": (None, 0.5, "lbfgs"),
}
GIVE_UP = 600.0  # seconds: a run that shows no progress by then is reported as such


def _scene(folder: Path, frames: int | None, degrees: float) -> Path:
    """The clip's first ``frames`` frames (all: None), keys reduced within ``degrees``."""
    lines = CMU.read_text().splitlines()
    if frames is not None:
        at = lines.index("MOTION")
        lines = [*lines[:at + 1], f"Frames: {frames}", lines[at + 2], *lines[at + 3:at + 3 + frames]]
    bvh = folder / f"cut{frames}.bvh"
    bvh.write_text("\n".join(lines) + "\n")
    out = folder / f"cut{frames}_{degrees:g}.json"
    command = [
        sys.executable,
        "-m",
        "optimo_rt",
        "convert",
        str(bvh),
        str(out),
        "--reduce-keys",
        str(degrees),
    ]
    subprocess.run(command, check=True, capture_output=True)
    return out


def _baseline(scene: Path, algorithm: str) -> float:
    from optimo_rt.io.scenes import load_scene

    return evaluation_seconds(load_scene(scene), gradient=algorithm != "bobyqa")[0]


def signal_latency(
    scene: Path, algorithm: str, name: str, into: float, during_setup: bool, code: Path = ROOT
) -> dict[str, Any]:
    """One run of the ``optimize`` in the tree ``code`` (its ``optimo_rt`` first on the path)."""
    from optimo_rt.io.scenes import load_scene

    out, summary = scene.with_name("out.json"), scene.with_name("summary.json")
    for f in (out, summary):
        f.unlink(missing_ok=True)
    command = [sys.executable, "-m", "optimo_rt", "optimize", str(scene), "--algorithm", algorithm,
               "-o", str(out), "--summary-json", str(summary)]  # fmt: skip
    t0 = time.monotonic()
    env = dict(os.environ, PYTHONPATH=str(code))
    # run from the tree too: ``-m`` puts the working directory first on the path
    proc = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env, cwd=code
    )
    assert proc.stderr is not None
    if not during_setup:  # the first progress line: the run is under way
        os.set_blocking(proc.stderr.fileno(), True)
        while proc.poll() is None and time.monotonic() - t0 < GIVE_UP:
            if proc.stderr.readline().startswith("evaluations"):
                break
    time.sleep(into)
    sent = time.monotonic()
    proc.send_signal(getattr(signal, name))
    proc.communicate()
    exit_s = time.monotonic() - sent
    row: dict[str, Any] = {
        "signal": name,
        "sent_after_s": round(sent - t0, 2),
        "exit_s": exit_s,
        "rc": proc.returncode,
    }
    if summary.exists():
        s = json.loads(summary.read_text())
        row.update(
            stopped=s["stopped_reason"],
            evaluations=s["evaluations"],
            kept_best=s["cost_after"] <= s["cost_before"],
            check_skipped=s.get("check_skipped"),
            judged=s.get("plausibility") is not None,
        )
        load_scene(out)  # a valid scene, every check of the reader passed
    return row


def main(argv: list[str] | None = None) -> int:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--into", type=float, default=3.0, help="seconds into the run (or the process)")
    p.add_argument("--during-setup", action="store_true", help="count --into from the process's start")
    p.add_argument("--cases", nargs="+", choices=sorted(CASES), default=sorted(CASES))
    p.add_argument("--signals", nargs="+", default=["SIGTERM", "SIGINT"])
    p.add_argument("--before", type=Path, help="a checkout of earlier code, run beside this tree's")
    args = p.parse_args(argv)
    if not CMU.exists():
        print(f"needs {CMU} (../shared/data)", file=sys.stderr)
        return 1
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for case in args.cases:
            frames, degrees, algorithm = CASES[case]
            scene = _scene(Path(tmp), frames, degrees)
            base = _baseline(scene, algorithm)
            trees = [("before", args.before.resolve()), ("after", ROOT)] if args.before else [("after", ROOT)]
            for name in args.signals:
                exits: dict[str, float] = {}
                for label, code in trees:
                    row = {
                        "case": case,
                        "code": label,
                        "baseline_s": base,
                        **signal_latency(scene, algorithm, name, args.into, args.during_setup, code),
                    }
                    row["ratio"] = row["exit_s"] / base
                    exits[label] = row["exit_s"]
                    if label == "after" and "before" in exits:
                        row["vs_before"] = row["exit_s"] / exits["before"]
                    row["load"] = os.getloadavg()[0]
                    rows.append(row)
    columns = [("case", "{}"), ("code", "{}"), ("signal", "{}"), ("sent_after_s", "{:.1f}"),
               ("exit_s", "{:.2f}"), ("baseline_s", "{:.2f}"), ("ratio", "{:.2f}"), ("vs_before", "{:.2f}"),
               ("evaluations", "{}"), ("kept_best", "{}"), ("check_skipped", "{}"), ("judged", "{}"),
               ("load", "{:.1f}")]  # fmt: skip
    for row in rows:  # n/a where a run wrote no summary, or has no earlier run to compare with
        for key, _ in columns:
            row.setdefault(key, None)
    report(rows, args.json, columns)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
