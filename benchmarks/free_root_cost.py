"""One evaluation of the full free-root cost (residual wrench, contacts, sliding, ground) against the
fixed-root cost of the same scene, in the same process.

Baseline: ``Evaluator.total`` of the scene with ``root: fixed`` (the paper's torque term on the joints'
hinges). Ours: ``Evaluator.total`` with ``root: free`` and the feet's contact points, their schedule
detected from the motion (as ``optimize`` gives a free root without contacts): the free model with
its translations, the contact forces of every node in one batched solve, all the rows. Also the
gradient (L-BFGS's) and the Gauss-Newton model (Levenberg-Marquardt's) of both, and the contact
solve's share. Scenes: the stick figure's jump (builtin:jump), the Fox walk (keys reduced to 0.5 deg)
and a cut of CMU 131_01 (frames 1-240, keys reduced to 0.5 deg), when ../shared/data is there.
Interleaved rounds, medians.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import ROOT, interleaved, parser, report

DATA = ROOT.parent / "shared" / "data"
FOX = DATA / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
CMU = DATA / "bvh" / "cmu_via_bvh11" / "131_01.bvh"


def _reduced(scene: Any) -> Any:
    from optimo_rt.model.key_reduction import reduce_keys

    return reduce_keys(scene, 0.5)


def cases() -> list[tuple[str, Any]]:
    from optimo_rt.io.scenes import load_scene

    out = [("jump (stick figure)", load_scene("builtin:jump"))]
    if FOX.exists():
        out.append(("Fox walk", _reduced(load_scene(str(FOX), "Walk"))))
    if CMU.exists():
        out.append(("CMU 131_01, frames 1-240", _reduced(replace(load_scene(str(CMU)), max_frame=240.0))))
    return out


def _with_contacts(scene: Any) -> Any:
    from optimo_rt.model.contacts import Contacts, default_contact_points, detect_schedule

    free = replace(scene, settings=replace(scene.settings, root="free"))
    if free.settings.contacts.points:
        return free
    points = default_contact_points(free)
    contacts = Contacts(points, detect_schedule(free, points))
    return replace(free, settings=replace(free.settings, contacts=contacts))


def measure(label: str, scene: Any, full: bool) -> dict[str, Any]:
    from optimo_rt.solver.cost import Evaluator
    from optimo_rt.solver.problem import build_problem

    fixed = replace(scene, settings=replace(scene.settings, root="fixed"))
    free = _with_contacts(scene)
    pf, pr = build_problem(fixed), build_problem(free)
    ef, er = Evaluator(pf), Evaluator(pr)
    assert er.free is not None
    state = er._free_state(pr.x0)
    solve = er.free.physics
    jobs = {
        "fixed": lambda: ef.total(pf.x0),
        "free": lambda: er.total(pr.x0),
        "contact_rows": lambda: solve.rows(state),
    }
    t = interleaved(jobs, rounds=5, per_round=3)
    row = {
        "scene": label,
        "nodes": len(er.times),
        "points": len(free.settings.contacts.points),
        "fixed_ms": t["fixed"] * 1e3,
        "free_ms": t["free"] * 1e3,
        "ratio": t["free"] / t["fixed"],
    }
    if full:
        g = interleaved({"fixed": lambda: ef.gradient(pf.x0), "free": lambda: er.gradient(pr.x0)}, 2, 1)
        row["gradient_ratio"] = g["free"] / g["fixed"]
        row["free_gradient_s"] = g["free"]
        if not ef.problem.scene.rig.ik_handles:
            gn_jobs: dict[str, Callable[[], object]] = {
                "fixed": lambda: ef.gauss_newton(pf.x0, sparse=True),
                "free": lambda: er.gauss_newton(pr.x0, sparse=True),
            }
            gn = interleaved(gn_jobs, 2, 1)
            row["gauss_newton_ratio"] = gn["free"] / gn["fixed"]
            row["free_gauss_newton_s"] = gn["free"]
    return row


def main() -> None:
    p = parser(__doc__ or "")
    p.add_argument("--cost-only", action="store_true", help="only the cost's evaluation (no gradients)")
    args = p.parse_args()
    rows = [measure(label, scene, not args.cost_only) for label, scene in cases()]
    columns = [("scene", "{}"), ("nodes", "{}"), ("points", "{}"), ("fixed_ms", "{:.1f}"),
               ("free_ms", "{:.1f}"), ("ratio", "{:.2f}")]  # fmt: skip
    if not args.cost_only:
        columns += [("gradient_ratio", "{:.2f}"), ("gauss_newton_ratio", "{:.2f}")]
    report(rows, args.json, columns)


if __name__ == "__main__":
    main()
