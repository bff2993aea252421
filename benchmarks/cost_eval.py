"""One cost evaluation against the bare ``mj_inverse`` loop over the same samples, side by side.

The baseline sets qpos/qvel/qacc and calls mj_inverse once per sample on the one-character model
(the least any per-sample cost evaluation must do). Ours samples the curves analytically, solves IK,
runs inverse dynamics (one call on the all-samples model) and sums the cost terms.
Target: ratio at most 1.3 (IK scenes 2). The samples are the cost quadrature's nodes.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco
import numpy as np

from benchmarks.common import interleaved, parser, report, scenes
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.scene import Weights
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.dynamics import single_sample_model
from optimo_rt.solver.problem import build_problem


def measure(spec: str, rounds: int = 15) -> dict[str, object]:
    scene = load_scene(spec)
    problem = build_problem(scene)
    ev = Evaluator(problem, Weights(1.0))  # all terms on
    rng = np.random.default_rng(0)
    lo, hi = problem.to_unit(problem.lower), problem.to_unit(problem.upper)
    xs = [problem.from_unit(np.clip(rng.normal(size=problem.n) * 0.05, lo, hi)) for _ in range(8)]
    # the same motion for the baseline: angles and derivatives of the samples, in SI units
    q, qd, qdd = [], [], []
    for x in xs:
        ang, vel, acc = ev._motion(x)
        n = len(ev.times)
        j, a = ev._dof_joint, ev._dof_axis
        q.append(ang[:n][:, j, a])
        qd.append(vel[:n][:, j, a] / ev.spf)
        qdd.append(acc[:n][:, j, a] / ev.spf**2)
    model = single_sample_model(scene.rig, scene.settings.gravity, scene.settings.meters_per_unit)
    data = mujoco.MjData(model)
    k = [0]

    def baseline() -> None:
        i = k[0] % len(xs)
        k[0] += 1
        qi, qdi, qddi = q[i], qd[i], qdd[i]
        out = np.empty_like(qi)
        for s in range(len(qi)):
            data.qpos[:] = qi[s]
            data.qvel[:] = qdi[s]
            data.qacc[:] = qddi[s]
            mujoco.mj_inverse(model, data)
            out[s] = data.qfrc_inverse

    m = [0]

    def ours() -> None:
        ev.total(xs[m[0] % len(xs)])
        m[0] += 1

    t = interleaved({"baseline": baseline, "ours": ours}, rounds=rounds, per_round=20)
    return {
        "scene": Path(spec).name if not spec.startswith("builtin:") else spec,
        "parameters": problem.n,
        "samples": len(ev.times),
        "hinges": ev.layout.nv,
        "ik": bool(ev.chains),
        "mj_inverse_loop_us": t["baseline"] * 1e6,
        "cost_evaluation_us": t["ours"] * 1e6,
        "ratio": t["ours"] / t["baseline"],
    }


def main() -> None:
    args = parser(__doc__ or "").parse_args()
    rows = [measure(s) for s in scenes()]
    report(
        rows,
        args.json,
        [
            ("scene", "{}"),
            ("parameters", "{}"),
            ("samples", "{}"),
            ("ik", "{}"),
            ("mj_inverse_loop_us", "{:.0f}"),
            ("cost_evaluation_us", "{:.0f}"),
            ("ratio", "{:.2f}"),
        ],
    )


if __name__ == "__main__":
    main()
