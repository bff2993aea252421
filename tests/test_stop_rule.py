"""The stop rule on synthetic objectives, through the real session loop (nlopt included)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from optimo_rt.model.builtin import fox_tail
from optimo_rt.model.scene import Weights
from optimo_rt.solver import session as session_module
from optimo_rt.solver.problem import Problem, build_problem
from optimo_rt.solver.session import SolverOptions, ThreadSession, improved_on, stalled

Objective = Callable[[np.ndarray], float]


def _session(objective: Objective, problem: Problem, options: SolverOptions, monkeypatch) -> ThreadSession:  # type: ignore[no-untyped-def]
    class Synthetic:
        term_names = ("torque", "param", "traj")
        dynamics = None

        def __init__(self, *args: object, **kwargs: object) -> None:
            pass

        def set_weights(self, weights: Weights) -> None:
            pass

        def total(self, x: np.ndarray) -> tuple[float, tuple[float, ...]]:
            v = objective(x)
            return v, (v, 0.0, 0.0)

        def gradient(
            self, x: np.ndarray, progress: object = None, checkpoint: object = None
        ) -> tuple[float, tuple[float, ...], np.ndarray]:
            h = 1e-6 * problem.scale
            g = np.array(
                [
                    (objective(x + h[i] * e) - objective(x - h[i] * e)) / (2 * h[i])
                    for i, e in enumerate(np.eye(len(x)))
                ]
            )
            v = objective(x)
            return v, (v, 0.0, 0.0), g

        def gauss_newton(
            self, x: np.ndarray, checkpoint: object = None, sparse: bool = False, progress: object = None
        ) -> tuple[float, tuple[float, ...], np.ndarray, np.ndarray]:
            """The exact Hessian by differences of the gradient (a quadratic's Gauss-Newton matrix)."""
            h = 1e-4 * problem.scale
            hess = np.array(
                [
                    (self.gradient(x + h[i] * e)[2] - self.gradient(x - h[i] * e)[2]) / (2 * h[i])
                    for i, e in enumerate(np.eye(len(x)))
                ]
            )
            v, terms, g = self.gradient(x)
            return v, terms, g, 0.5 * (hess + hess.T)

    monkeypatch.setattr(session_module, "Evaluator", Synthetic)
    s = ThreadSession(problem, Weights(), options)
    s.start()
    return s


@pytest.fixture(scope="module")
def problem() -> Problem:
    return build_problem(fox_tail())


def _quadratic(problem: Problem, scale: float) -> Objective:
    target = problem.from_unit(np.linspace(-0.4, 0.4, problem.n))
    target = np.clip(target, problem.lower, problem.upper)

    def f(x: np.ndarray) -> float:
        u = (x - target) / problem.scale
        return scale * (1.0 + float(np.dot(u, u)))

    return f


@pytest.mark.parametrize("algorithm", ["bobyqa", "lbfgs", "lm"])
def test_a_quadratic_converges_and_improves(problem: Problem, algorithm: str, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    f = _quadratic(problem, 1.0)
    s = _session(f, problem, SolverOptions(algorithm=algorithm, max_evaluations=5000), monkeypatch)
    r = s.wait()
    start = f(problem.x0)
    assert r.improved and r.stopped_reason in ("converged", "ftol_reached", "xtol_reached", "success")
    assert r.total - 1.0 < 1e-3 * (start - 1.0)  # the minimum is 1: almost all the way there
    if algorithm == "bobyqa":
        assert r.evaluations > 2 * problem.n + 1  # never decided during the initial probes
    if algorithm == "lm":
        assert r.evaluations < 30  # Newton's step solves a quadratic at once: the rest is the stop's window


@pytest.mark.parametrize("algorithm", ["bobyqa", "lm"])
def test_a_cost_scaled_by_1e_2_or_1e2_takes_the_same_evaluations(
    problem: Problem, algorithm: str, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    counts = []
    for scale in (1e-2, 1.0, 1e2):
        options = SolverOptions(algorithm=algorithm, max_evaluations=5000)
        s = _session(_quadratic(problem, scale), problem, options, monkeypatch)
        counts.append(s.wait().evaluations)
    assert counts[0] == counts[1] == counts[2]


@pytest.mark.parametrize("algorithm", ["bobyqa", "lbfgs", "lm"])
def test_a_flat_start_is_not_called_converged(problem: Problem, algorithm: str, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    s = _session(
        lambda x: 1.0, problem, SolverOptions(algorithm=algorithm, max_evaluations=2000), monkeypatch
    )
    r = s.wait()
    assert not r.improved
    assert r.stopped_reason not in ("converged", "success", "ftol_reached", "xtol_reached")
    assert not s.status().improved


def test_non_finite_evaluations_never_become_the_best(problem: Problem, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    quad = _quadratic(problem, 1.0)

    def f(x: np.ndarray) -> float:
        return float("nan") if x[0] != problem.x0[0] else quad(x)  # only the first coordinate at x0 is finite

    s = _session(f, problem, SolverOptions(max_evaluations=300), monkeypatch)
    r = s.wait()
    assert np.isfinite(r.total)
    assert r.x[0] == problem.x0[0]


def test_the_rule_by_hand() -> None:
    assert not stalled([10.0] * 7, window=2, probes=5, tolerance=1e-3)  # flat, but inside the probes
    assert stalled([10.0] * 8, window=2, probes=5, tolerance=1e-3)
    best = [10.0] * 5 + [9.0, 8.0, 7.99999, 7.99998]
    assert not stalled(best, window=3, probes=5, tolerance=1e-3)  # 9 -> 7.99998 over the window
    assert stalled([*best, 7.99997], window=3, probes=5, tolerance=1e-3)  # 8 -> 7.99997: stalled
    assert not stalled([1.0, 0.5, 0.25, 0.1], window=2, probes=0, tolerance=1e-3)
    assert improved_on(1.0, 0.99, 1e-3) and not improved_on(1.0, 0.9995, 1e-3)
    assert not improved_on(1.0, float("nan"), 1e-3)
