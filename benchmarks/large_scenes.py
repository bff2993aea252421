"""Large scenes end to end: a 1,000-joint chain and a 200-joint x 10,000-frame scene (issue #12).

Each scene is written as a native scene file, then every step runs in a fresh process: ``info``
(loading), ``optimize --algorithm lbfgs --max-evals 5 -o`` and ``convert`` to every format (native,
OptiMo, .anim, glTF, BVH). Printed per step: exit code, wall time and the process's peak resident
memory, and the error line when the tool refused the step.

    python -m benchmarks.large_scenes [--json] [--frames 10000] [--chain 1000] [--timeout 900]
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from benchmarks.common import ROOT, parser, report
from optimo_rt.io.scenes import save_scene
from optimo_rt.model.curves import Channel, auto_tangents
from optimo_rt.model.rig import Joint, Rig
from optimo_rt.model.scene import Scene

_CHILD = """
import json, resource, sys, time
from optimo_rt.cli import main
t0 = time.perf_counter()
code = main(sys.argv[2:])
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
with open(sys.argv[1], "w") as f:
    json.dump({"code": code, "seconds": time.perf_counter() - t0, "peak_mb": peak}, f)
"""

EXPORTS: tuple[tuple[str, str, list[str]], ...] = (
    ("native", "out.json", []),
    ("optimo", "out_optimo.json", ["--format", "optimo"]),
    ("anim", "out.anim", []),
    ("gltf", "out.glb", []),
    ("bvh", "out.bvh", []),
)


def _keyed(frames: np.ndarray, values: np.ndarray) -> Channel:
    return Channel(0.0, auto_tangents(frames, values, "spline"))


def chain(joints: int, frames: int = 48) -> Scene:
    """A rope hanging from a root: ``joints`` joints in one chain, 2 mm apart, each bending a little."""
    t = np.array([1.0, frames / 2.0, float(frames)])
    rig: list[Joint] = [Joint("root", -1, (0.0, 2.5, 0.0), (Channel(), Channel(), Channel()))]
    for k in range(1, joints):
        bend = _keyed(t, np.array([0.0, 0.02, -0.01]) * np.cos(k / 50.0)) if k < joints - 1 else Channel()
        rig.append(Joint(f"link{k}", k - 1, (0.0, -0.002, 0.0), (Channel(), Channel(), bend)))
    return Scene(Rig(tuple(rig)), 1.0, float(frames), 24.0, name=f"chain-{joints}")


def wide(joints: int = 200, frames: int = 10_000, every: int = 200) -> Scene:
    """A root with 20 limbs of about ``joints / 20`` joints each; every joint with a child bends about z,
    a key every ``every`` frames (51 keys per channel at 10,000 frames)."""
    limbs = 20
    per = (joints - 1) // limbs
    t = np.arange(1.0, frames + 1.0, every)
    if t[-1] < frames:
        t = np.append(t, float(frames))
    rig: list[Joint] = [Joint("root", -1, (0.0, 1.0, 0.0), (Channel(), Channel(), Channel()))]
    for limb in range(limbs):
        angle = 2 * np.pi * limb / limbs
        direction = (0.1 * np.cos(angle), 0.1 * np.sin(angle), 0.02)
        parent = 0
        for k in range(per):
            phase = limb + 0.3 * k
            last = k == per - 1
            bend = Channel() if last else _keyed(t, 0.3 * np.sin(t / 150.0 + phase))
            rig.append(Joint(f"limb{limb}_{k}", parent, direction, (Channel(), Channel(), bend)))
            parent = len(rig) - 1
    while len(rig) < joints:  # the remainder: short leaves on the root
        rig.append(Joint(f"leaf{len(rig)}", 0, (0.0, 0.05, 0.0), (Channel(), Channel(), Channel())))
    return Scene(Rig(tuple(rig)), 1.0, float(frames), 24.0, name=f"wide-{joints}x{frames}")


def _step(argv: list[str], work: Path, timeout: float) -> dict[str, object]:
    report_file = work / "step.json"
    report_file.unlink(missing_ok=True)
    t0 = time.perf_counter()
    try:
        done = subprocess.run(
            [sys.executable, "-c", _CHILD, str(report_file), *argv],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        return {"code": "timeout", "seconds": time.perf_counter() - t0, "peak_mb": float("nan"), "error": ""}
    if not report_file.exists():
        last = (done.stderr.strip().splitlines() or [""])[-1]
        return {
            "code": done.returncode,
            "seconds": time.perf_counter() - t0,
            "peak_mb": float("nan"),
            "error": last[:160],
        }
    row: dict[str, object] = json.loads(report_file.read_text())
    errors = [ln for ln in done.stderr.splitlines() if "error:" in ln]
    row["error"] = errors[0][:160] if errors else ""
    return row


def measure(scene: Scene, timeout: float) -> list[dict[str, object]]:
    rows = []
    with tempfile.TemporaryDirectory(prefix="optimo-large-") as tmp:
        work = Path(tmp)
        src = work / f"{scene.name}.json"
        t0 = time.perf_counter()
        save_scene(scene, src)
        joints = len(scene.rig.joints)
        base = {"scene": scene.name, "joints": joints, "frames": int(scene.max_frame - scene.min_frame + 1)}
        rows.append(
            {
                **base,
                "step": "write scene",
                "code": 0,
                "seconds": time.perf_counter() - t0,
                "peak_mb": float("nan"),
                "error": "",
            }
        )
        steps: list[tuple[str, list[str]]] = [("info (load)", ["info", str(src)])]
        steps.append(
            (
                "optimize lbfgs 5",
                [
                    "optimize",
                    str(src),
                    "--algorithm",
                    "lbfgs",
                    "--max-evals",
                    "5",
                    "-q",
                    "-o",
                    str(work / "optimized.json"),
                ],
            )
        )
        for fmt, name, extra in EXPORTS:
            steps.append((f"convert -> {fmt}", ["convert", str(src), str(work / name), *extra]))
        for label, argv in steps:
            rows.append({**base, "step": label, **_step(argv, work, timeout)})
            print(
                f"  {scene.name}: {label}: {rows[-1]['code']} in {float(rows[-1]['seconds']):.1f} s",  # type: ignore[arg-type]
                file=sys.stderr,
            )
    return rows


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--chain", type=int, default=1000, help="joints of the chain")
    p.add_argument("--joints", type=int, default=200, help="joints of the wide scene")
    p.add_argument("--frames", type=int, default=10_000, help="frames of the wide scene")
    p.add_argument("--timeout", type=float, default=900.0, help="seconds a step may take")
    args = p.parse_args()
    rows = measure(chain(args.chain), args.timeout) + measure(wide(args.joints, args.frames), args.timeout)
    cols = [
        ("scene", "{}"),
        ("step", "{}"),
        ("code", "{}"),
        ("seconds", "{:.1f}"),
        ("peak_mb", "{:.0f}"),
        ("error", "{}"),
    ]
    report(rows, args.json, cols)


if __name__ == "__main__":
    main()
