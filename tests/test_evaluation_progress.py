"""Progress inside one evaluation: a gradient's steps done of all (the physics at each sample, then the
curves' derivatives at each (parameter, sample) pair), a Gauss-Newton model's nodes, as the run's status
reports them while that evaluation runs (a long clip's first gradient takes 20 s)."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest

from optimo_rt.model.builtin import waving
from optimo_rt.solver import cancellation
from optimo_rt.solver.cancellation import StopAwareDynamics
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.dynamics import InverseDynamics
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SessionState, SolverOptions, ThreadSession
from tests.ui.headless import wait_until


class HeldDynamics:
    """A real physics model whose ``held``-th gradient call waits until ``release`` is set (the test
    reads the run's status meanwhile)."""

    def __init__(self, inner: InverseDynamics, held: int) -> None:
        self.inner, self.held, self.calls = inner, held, 0
        self.release, self.waiting = threading.Event(), threading.Event()

    def __getattr__(self, name: str) -> Any:
        if name == "inner":  # a copy under construction has none yet
            raise AttributeError(name)
        return getattr(self.inner, name)

    def gradients(self, *args: Any) -> Any:
        self.calls += 1
        if self.calls == self.held:
            self.waiting.set()
            assert self.release.wait(60)
        return self.inner.gradients(*args)


def _model(scene: Any) -> InverseDynamics:
    s = scene.settings
    return InverseDynamics(scene.rig, s.gravity, s.meters_per_unit)


def test_a_sliced_gradient_reports_the_physics_slice_by_slice_then_the_curves_derivatives() -> None:
    scene = waving()
    problem = build_problem(scene)
    inner = _model(scene)
    aware = StopAwareDynamics(inner, lambda: False, slice_samples=inner.copies)
    ev = Evaluator(problem, dynamics=aware)  # type: ignore[arg-type]
    seen: list[tuple[int, int]] = []
    total, _, grad = ev.gradient(problem.x0, lambda d, t: seen.append((d, t)))
    n, step = len(ev.times), inner.copies
    assert n > 3 * step  # several slices
    steps = 2 * n  # two a sample: its physics, then its curves' derivatives
    assert all(t == steps for _, t in seen)
    done = [d for d, _ in seen]
    # under way; the physics: before each slice its first sample, then all of them (0, step, ..., n)
    physics = [0, *range(0, n, step), n, n]
    assert done[: len(physics)] == physics
    assert done == sorted(done) and done[-1] == steps and len(done) > len(physics)  # then the curves'
    plain_total, _, plain_grad = Evaluator(problem, dynamics=_model(scene)).gradient(problem.x0)
    assert total == pytest.approx(plain_total, rel=1e-12)  # counting changes no number
    np.testing.assert_allclose(grad, plain_grad, rtol=1e-10, atol=1e-14)


def test_a_gauss_newton_model_reports_its_nodes_done_of_all() -> None:
    scene = waving()
    problem = build_problem(scene)
    ev = Evaluator(problem)
    seen: list[tuple[int, int]] = []
    ev.gauss_newton(problem.x0, progress=lambda d, t: seen.append((d, t)))
    n = len(ev.times)
    assert seen[0] == (0, n) and seen[-1] == (n, n)
    done = [d for d, _ in seen]
    assert done == sorted(done) and all(t == n for _, t in seen)


def test_the_run_reports_the_samples_of_the_evaluation_in_flight(monkeypatch: pytest.MonkeyPatch) -> None:
    scene = waving()
    problem = build_problem(scene)
    inner = _model(scene)
    monkeypatch.setattr(cancellation, "SLICE_SAMPLES", inner.copies)  # slices of one chunk
    held = HeldDynamics(inner, held=2)  # the first gradient's second slice waits
    session = ThreadSession(problem, options=SolverOptions(algorithm="lbfgs", max_evaluations=3),
                            dynamics=held)  # type: ignore[arg-type]  # fmt: skip
    steps = 2 * len(Evaluator(problem).times)  # two a sample, counted by another evaluator
    assert session.status().steps_total == 0  # nothing in flight before the start
    session.start()
    try:
        assert held.waiting.wait(60)
        st = session.status()
        assert st.state is SessionState.RUNNING
        assert (st.steps_done, st.steps_total) == (inner.copies, steps)  # one slice done, the second held
        assert st.evaluations == 1  # the start's own (its cost, no gradient); the first gradient runs
    finally:
        held.release.set()
    wait_until(lambda: session.status().state is not SessionState.RUNNING)
    st = session.status()
    assert st.evaluations > 1 and (st.steps_done, st.steps_total) == (0, 0)  # none in flight
    session.close()
