"""Which global regularization keeps every result one an animator could keep?

For each scene (the built-ins, the OptiMo stick figure, the Fox's tail after key reduction, a cut of the
CMU clip 131_01 after key reduction) and each regularization weight: the algorithm the tool picks by
default, with joint limits on (and, with --no-limits, off), to a converged run. Per run: evaluations,
seconds, the checked cost, the true torque reduction by the independent evaluator (tests/reference.py:
its own curves and quadrature, Pinocchio's RNEA) and the plausibility report's counts (limit
violations, keyed-extent excursions, spins, whips). The default weight is the smallest at which every
scene has no limit violation and no spin.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import ROOT, parser, report, scenes
from benchmarks.convergence import true_reduction
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.key_reduction import reduce_keys
from optimo_rt.model.plausibility import judge
from optimo_rt.model.scene import Scene, Weights
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, ThreadSession, default_algorithm

SHARED = ROOT.parent / "shared" / "data"
FOX = SHARED / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
CMU = SHARED / "bvh" / "cmu_via_bvh11" / "131_01.bvh"
FOX_TAIL = ("b_Tail01_012", "b_Tail02_013", "b_Tail03_014")
CMU_CUT_FRAMES = 24.0  # frames of the clip's start: a dense model fits (until the sparse one lands)


def named_scenes() -> dict[str, Scene]:
    out = {Path(s).name if not s.startswith("builtin:") else s: load_scene(s) for s in scenes()}
    out["builtin:skirt"] = load_scene("builtin:skirt")
    if FOX.exists():
        fox = reduce_keys(load_scene(FOX), 0.5)
        out["Fox tail (reduced 0.5)"] = replace(fox, settings=replace(fox.settings, selected=FOX_TAIL))
    if CMU.exists():
        cmu = reduce_keys(load_scene(CMU), 0.5)
        out[f"131_01 first {CMU_CUT_FRAMES:g} frames (reduced 0.5)"] = replace(
            cmu, max_frame=cmu.min_frame + CMU_CUT_FRAMES
        )
    return out


def measure(name: str, scene: Scene, reg: float, limits: bool) -> dict[str, object]:
    scene = replace(scene, settings=replace(scene.settings, joint_limits=limits, keep_keyed_extent=limits))
    scene = scene.with_weights(Weights(reg, scene.settings.weights.joint_regularization))
    problem = build_problem(scene)
    algorithm, _ = default_algorithm(problem)
    t0 = time.perf_counter()
    session = ThreadSession(problem, options=SolverOptions(algorithm=algorithm))
    session.start()
    result = session.wait()
    seconds = time.perf_counter() - t0
    after = problem.apply(result.x)
    report_ = judge(after, scene)  # against every limit, whether the run was held to them or not
    return {
        "scene": name,
        "reg": reg,
        "limits": "on" if limits else "off",
        "algorithm": algorithm,
        "parameters": problem.n,
        "evaluations": result.evaluations,
        "seconds": seconds,
        "checked_cost": result.checked_cost,
        "true_reduction": true_reduction(scene, after),
        "limit": report_.counts["limit"],
        "extent": report_.counts["extent"],
        "spin": report_.counts["spin"],
        "speed": report_.counts["speed"],
        "worst": max((f.text for f in report_.findings), key=len, default=""),
    }


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--regs", nargs="*", type=float, default=[0.0, 0.03, 0.1, 0.3, 1.0])
    p.add_argument("--no-limits", action="store_true", help="also run every case with limits off")
    p.add_argument("--only", nargs="*", help="scene names (substrings) to run")
    args = p.parse_args()
    rows = []
    for name, scene in named_scenes().items():
        if args.only and not any(o in name for o in args.only):
            continue
        for reg in args.regs:
            for limits in (True, False) if args.no_limits else (True,):
                rows.append(measure(name, scene, reg, limits))
                r = rows[-1]  # each row as it comes, on stderr (a long run keeps what it measured)
                print(json.dumps({k: v for k, v in r.items() if k != "worst"}), r["worst"], file=sys.stderr)
    report(
        rows,
        args.json,
        [
            ("scene", "{}"),
            ("reg", "{:g}"),
            ("limits", "{}"),
            ("algorithm", "{}"),
            ("parameters", "{}"),
            ("evaluations", "{}"),
            ("seconds", "{:.2f}"),
            ("checked_cost", "{:.4f}"),
            ("true_reduction", "{:.1%}"),
            ("limit", "{}"),
            ("extent", "{}"),
            ("spin", "{}"),
            ("speed", "{}"),
        ],
    )


if __name__ == "__main__":
    main()
