"""The phenomena a free root's physics must show (issue 19), measured on the checked integral (twice the
cost's nodes), from the motion alone, independently of the cost: the root wrench model's force in the
air (the nodes between the flight's take-off and landing, as :func:`optimo_rt.solver.flight.flights`
finds them from the lowest joint) and a least-squares parabola (numpy's polyfit) through the centre of
mass's height there, whose quadratic coefficient must be -g/2.

The jump's keys are fixed, so its take-off push and its landing cannot all become physical: the
animator allows the cheat there with two residual kernels (the take-off push around frame 13, the
landing around 29.5) and asks the residual to weigh most (``Settings.physics.residual``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from optimo_rt.io.scenes import load_scene
from optimo_rt.model.contacts import point_positions
from optimo_rt.model.scene import Kernel, PhysicsWeights, Scene
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.flight import flights
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.root_wrench import RootWrenchModel
from optimo_rt.solver.session import SolverOptions, ThreadSession


def _flight(scene: Scene) -> tuple[float, float]:
    """The mean residual force in the air (of the weight) and the parabola's coefficient / (-g/2)."""
    problem = build_problem(scene)
    ev = Evaluator(problem, refine=2)
    motion = ev.motion(problem.x0)
    w = RootWrenchModel(scene).evaluate(ev.times, motion.angles, motion.velocities, motion.accelerations)
    size = scene.rig.size() * scene.settings.meters_per_unit
    longest = max(flights(w, scene.seconds_per_frame, size), key=lambda f: f.landing - f.take_off)
    assert 15.0 < longest.take_off < 18.0 and 26.0 < longest.landing < 29.0  # the jump's own flight
    air = (ev.times > longest.take_off) & (ev.times < longest.landing)
    force = float(np.dot(ev.dt[air], np.linalg.norm(w.force[air], axis=1)) / ev.dt[air].sum()) / w.weight
    height = w.com[air] @ w.up
    quadratic = np.polyfit(ev.times[air] * scene.seconds_per_frame, height, 2)[0]
    g = float(np.linalg.norm(scene.settings.gravity))
    return force, float(quadratic / (-g / 2.0))


@pytest.mark.slow
def test_optimizing_the_jump_makes_its_flight_ballistic() -> None:
    scene = load_scene("builtin:jump")
    force0, parabola0 = _flight(scene)
    assert force0 > 0.4 and abs(parabola0 - 1.0) > 0.4  # as keyed, it floats
    cheat = (Kernel(13.0, 1.5), Kernel(29.5, 1.0))  # the take-off push and the landing
    physics = PhysicsWeights(residual=1000.0, residual_kernels=cheat)
    scene = replace(scene, settings=replace(scene.settings, physics=physics))
    problem = build_problem(scene)
    session = ThreadSession(problem, options=SolverOptions(algorithm="lm", max_evaluations=70))
    session.start()
    result = session.wait()
    force, parabola = _flight(problem.apply(result.x))
    assert force < 0.2 * force0  # at least 80 % of the flight's residual gone
    assert parabola == pytest.approx(1.0, abs=0.05)  # the centre of mass falls with the scene's gravity


def _sliding_mm_per_stance(scene: Scene) -> float:
    """Mean path length (mm) along the ground of each contact point over each of its stances, from the
    points' forward kinematics (``model.contacts.point_positions``, not the cost's MuJoCo model),
    sampled at 8 per frame."""
    c = scene.settings.contacts
    up = np.array([0.0, 1.0, 0.0])
    paths = []
    for k, intervals in enumerate(c.intervals):
        for iv in intervals:
            t = np.arange(iv.start, iv.end + 1e-9, 0.125)
            p = point_positions(scene, (c.points[k],), t)[:, 0] * scene.settings.meters_per_unit
            step = np.diff(p, axis=0)
            along = step - np.outer(step @ up, up)
            paths.append(float(np.linalg.norm(along, axis=1).sum()) * 1000.0)
    return float(np.mean(paths))


@pytest.mark.slow
def test_optimizing_the_walk_makes_its_stance_feet_slide_less() -> None:
    scene = load_scene("builtin:walk")
    before = _sliding_mm_per_stance(scene)
    assert before > 10.0  # mm: the walk's planted feet slide as keyed
    problem = build_problem(scene)
    session = ThreadSession(problem, options=SolverOptions(algorithm="lm", max_evaluations=50))
    session.start()
    after = _sliding_mm_per_stance(problem.apply(session.wait().x))
    assert after < 0.5 * before
