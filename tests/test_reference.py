"""The cost against an independent reference (tests/reference.py: its own curves and quadrature,
Pinocchio's RNEA on the same box bones)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from optimo_rt.io.scenes import load_scene
from optimo_rt.model.scene import Scene
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, optimize_scene
from tests.conftest import paper_world, shared_file

pytest.importorskip("pinocchio", reason="the reference needs Pinocchio (pip install pin, in the test extra)")

from tests import reference


def _scene(spec: str) -> Scene:
    return load_scene(str(shared_file(spec[7:])) if spec.startswith("shared:") else spec)


FK_SCENES = [
    "builtin:waving",
    "builtin:fox-tail",
    "builtin:skirt",
    "shared:optimo-scenes/scene-stick-figure.json",
    "shared:gltf/Fox/glTF-Binary/Fox.glb",  # joint indices not in depth-first order, centimetres
]


@pytest.mark.parametrize("spec", FK_SCENES)
def test_torques_agree_with_pinocchio(spec: str) -> None:
    scene = _scene(spec)
    p = build_problem(scene)
    rng = np.random.default_rng(3)
    # a perturbed motion inside the bounds, and gravity on whatever the scene says
    x = p.from_unit(np.clip(rng.normal(size=p.n) * 0.3, p.to_unit(p.lower), p.to_unit(p.upper)))
    moved = p.apply(x)
    if not any(moved.settings.gravity):
        moved = replace(moved, settings=replace(moved.settings, gravity=(0.0, -9.81, 0.0)))
    moved = replace(moved, settings=replace(moved.settings, root="fixed"))  # the reference's fixed base
    ev = Evaluator(build_problem(moved)).evaluate(build_problem(moved).x0)
    pick = rng.choice(len(ev.times), size=40, replace=False)
    rig = reference.PinocchioRig(moved)
    expected = rig.torques(*reference.motion(moved, ev.times[pick]))
    ours = np.array([[ev.joint_torque[s, i, a] for i, a in rig.order] for s in pick])
    scale = np.abs(expected).max()
    assert scale > 1.0
    np.testing.assert_allclose(ours, expected, atol=1e-7 * scale, rtol=1e-6)


@pytest.mark.parametrize(
    "spec", ["builtin:waving", "builtin:fox-tail", "shared:optimo-scenes/scene-stick-figure.json"]
)
def test_converged_integral_agrees_with_the_reference(spec: str) -> None:
    scene = _scene(spec)
    optimized, _, _ = optimize_scene(scene, options=SolverOptions(max_evaluations=300))
    for motion in (scene, optimized):
        p = build_problem(motion)
        ours = Evaluator(p).evaluate(p.x0).torque_integral
        assert ours == pytest.approx(reference.torque_integral(motion), rel=0.01)


def test_naive_waving_truly_lowers_the_torque_integral_by_more_than_60_percent() -> None:
    scene = paper_world(load_scene("builtin:waving"))
    optimized, result, _ = optimize_scene(scene, options=SolverOptions(max_evaluations=2500))
    assert result.improved
    true_ratio = reference.torque_integral(optimized) / reference.torque_integral(scene)
    assert true_ratio < 0.4
    assert result.checked_cost == pytest.approx(true_ratio, rel=0.01)  # with --reg 0 the cost is the torque
