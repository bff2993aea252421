"""The residual root wrench's cost against the fixed-root torques, on the same nodes of the same motion.

Baseline, in the same process: the joint torques of the cost's own inverse dynamics (``dynamics.run``
on the solver's samples: what one evaluation of the fixed-root torque term spends in MuJoCo). Ours:
``RootWrenchModel.evaluate`` at the same nodes (mj_inverse and mj_rnePostConstraint per chunk of
characters, the translation channels sampled). Scenes: the waving figure with a free root, the Fox
walk and the CMU clip 131_01 (cut to its first 240 frames, keys as imported), when ../shared/data is
there. Interleaved rounds, medians.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import ROOT, interleaved, parser, report

DATA = ROOT.parent / "shared" / "data"
FOX = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
CMU = DATA / "bvh" / "cmu_via_bvh11" / "131_01.bvh"


def cases() -> list[tuple[str, Any]]:
    from optimo_rt.io.scenes import load_scene

    waving = load_scene("builtin:waving")
    out = [("waving (free root)", replace(waving, settings=replace(waving.settings, root="free")))]
    if FOX.exists():
        out.append(("Fox walk", load_scene(str(FOX), "Walk")))
    if CMU.exists():
        cmu = load_scene(str(CMU))
        out.append(("CMU 131_01, frames 1-240", replace(cmu, max_frame=240.0)))
    return out


def measure(label: str, scene: Any) -> dict[str, Any]:
    from optimo_rt.solver.cost import Evaluator
    from optimo_rt.solver.problem import build_problem
    from optimo_rt.solver.root_wrench import RootWrenchModel

    problem = build_problem(scene)
    ev = Evaluator(problem)
    motion = ev.motion(problem.x0)
    dof = ev._dof_of(motion)
    model = RootWrenchModel(scene)

    def torques() -> None:
        ev.dynamics.run(*dof)

    def wrench() -> None:
        model.evaluate(ev.times, motion.angles, motion.velocities, motion.accelerations)

    t = interleaved({"torques": torques, "wrench": wrench}, rounds=5, per_round=3)
    return {
        "scene": label,
        "nodes": len(ev.times),
        "fixed_root_torques_ms": t["torques"] * 1e3,
        "root_wrench_ms": t["wrench"] * 1e3,
        "ratio": t["wrench"] / t["torques"],
    }


def main() -> None:
    args = parser(__doc__ or "").parse_args()
    rows = [measure(label, scene) for label, scene in cases()]
    columns = [("scene", "{}"), ("nodes", "{}"), ("fixed_root_torques_ms", "{:.1f}"),
               ("root_wrench_ms", "{:.1f}"), ("ratio", "{:.2f}")]  # fmt: skip
    report(rows, args.json, columns)


if __name__ == "__main__":
    main()
