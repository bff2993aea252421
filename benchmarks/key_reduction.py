"""Key reduction on dense motion: keys kept, worst error and seconds, per scene and tolerance.

The worst error is measured apart from the fit: each reduced curve is sampled at every original key's
time and compared with that key's value (mocap and baked motion have a key on every frame), over every
rotation channel. Target (issue 11): CMU 131_01 and the Fox's Survey to at most 10 % of their keys with
every frame within 0.5 deg. The seconds are set beside those of reading the file (the same process).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from benchmarks.common import ROOT, parser, report
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.key_reduction import reduce_keys_report

DATA = ROOT.parent / "shared" / "data"
CASES = [("bvh/cmu_via_bvh11/131_01.bvh", None), ("gltf/Fox/glTF-Binary/Fox.glb", "Survey"),
         ("gltf/Fox/glTF-Binary/Fox.glb", "Walk"), ("bvh/cmu_via_bvh11/131_03.bvh", None)]  # fmt: skip


def measure(path: Path, animation: str | None, tolerance: float) -> dict[str, object]:
    t0 = time.perf_counter()
    scene = load_scene(path, animation)
    read_s = time.perf_counter() - t0
    reduced, rep = reduce_keys_report(scene, tolerance)
    worst = 0.0
    before = after = 0
    for a, b in zip(scene.rig.joints, reduced.rig.joints, strict=True):
        for ca, cb in zip(a.channels, b.channels, strict=True):
            before += len(ca.keys)
            after += len(cb.keys)
            if ca.animated:
                worst = max(worst, float(np.max(np.abs(cb.evaluate(ca.keys[:, 0])[0] - ca.keys[:, 1]))))
    return {
        "scene": path.stem + (f" ({animation})" if animation else ""),
        "tolerance_deg": tolerance,
        "rotation_keys_before": before,
        "rotation_keys_after": after,
        "kept_percent": 100.0 * after / before,
        "all_keys_before": rep.keys_before,
        "all_keys_after": rep.keys_after,
        "worst_deg": float(np.degrees(worst)),
        "seconds": rep.seconds,
        "read_seconds": read_s,
        "seconds_per_read": rep.seconds / read_s,
    }


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--tolerance", type=float, action="append", help="degrees (repeatable; default 0.5)")
    args = p.parse_args()
    rows = []
    for rel, anim in CASES:
        if not (DATA / rel).exists():
            print(f"skipping {rel}: ../shared/data is absent", file=sys.stderr)
            continue
        for tol in args.tolerance or [0.5]:
            rows.append(measure(DATA / rel, anim, tol))
    columns = [("scene", "{}"), ("tolerance_deg", "{:g}"), ("rotation_keys_before", "{}"),
               ("rotation_keys_after", "{}"), ("kept_percent", "{:.1f}"), ("worst_deg", "{:.3f}"),
               ("seconds", "{:.2f}"), ("seconds_per_read", "{:.2f}")]  # fmt: skip
    report(rows, args.json, columns)


if __name__ == "__main__":
    main()
