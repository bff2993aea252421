"""BOBYQA's initial steps from the cost's curvature: the rule by hand, the scenes it leaves alone, and
what it buys on the fox tail by Pinocchio's independent torque integral."""

from __future__ import annotations

import numpy as np
import pytest

from optimo_rt.io.scenes import load_scene
from optimo_rt.solver import session as session_module
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.scaling import curvature_steps, steps_for
from optimo_rt.solver.session import SolverOptions, ThreadSession
from tests.conftest import paper_world


def test_steps_go_inversely_with_the_curvature_around_its_median() -> None:
    # median of the positive curvatures (1, 2, 4) is 2: ratios 2, 1, 1/2; none for the flat one
    steps = steps_for(np.array([1.0, 2.0, 4.0, 0.0]), 0.3, np.full(4, 10.0))
    np.testing.assert_allclose(steps, [0.6, 0.3, 0.15, 10.0])
    # at most the cap, at least 1 % of the step
    steps = steps_for(np.array([1.0, 1.0, 1e5, 1e-3]), 0.3, np.array([1.0, 1.0, 1.0, 0.5]))
    np.testing.assert_allclose(steps, [0.3, 0.3, 0.003, 0.5])


def test_scenes_without_a_gauss_newton_model_keep_the_uniform_step() -> None:
    problem = build_problem(load_scene("builtin:conductor"))  # IK handles
    span = problem.to_unit(problem.upper) - problem.to_unit(problem.lower)
    steps = curvature_steps(Evaluator(problem), problem.x0, 0.3, span)
    np.testing.assert_array_equal(steps, np.minimum(0.3, 0.45 * span))


def test_the_fox_tail_ends_truly_lower_than_with_uniform_steps(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("pinocchio", reason="the reference needs Pinocchio (pin, in the test extra)")
    from tests import reference

    scene = paper_world(load_scene("builtin:fox-tail"))
    problem = build_problem(scene)

    def true_reduction() -> float:
        session = ThreadSession(problem, options=SolverOptions(algorithm="bobyqa"))
        session.start()
        result = session.wait()
        return 1.0 - reference.torque_integral(problem.apply(result.x)) / reference.torque_integral(scene)

    scaled = true_reduction()
    monkeypatch.setattr(
        session_module, "curvature_steps", lambda ev, x, step, span: np.minimum(step, 0.45 * span)
    )
    uniform = true_reduction()
    assert scaled > uniform + 0.02
    assert scaled > 0.5  # measured: 54 % scaled, 48 % uniform
