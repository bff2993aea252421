"""Stop in the editor: the run's best lands in the document at once, the result check's figure (the best
at twice the quadrature's nodes) fills in when it has been evaluated, and Levenberg-Marquardt gives up
its model between chunks of MuJoCo's characters. The check is made slow (or wrong) by a test double
that wraps the real check evaluator, so nothing here depends on timing."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest

from optimo_rt.model.builtin import fox_tail, waving
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.dynamics import InverseDynamics
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import CHECK_REFINE, SolverOptions, ThreadSession
from optimo_rt.ui.state import EditorState
from tests.ui.headless import HeadlessImGui, wait_until
from tests.ui.test_run_panel import _panel_lines


class GatedCheck:
    """The session's check evaluator, whose ``total`` waits for ``gate`` and scales the real figure."""

    def __init__(self, inner: Evaluator, gate: threading.Event, factor: float) -> None:
        self.inner, self.gate, self.factor = inner, gate, factor

    def set_weights(self, weights: Any) -> None:
        self.inner.set_weights(weights)

    def total(self, x: np.ndarray) -> tuple[float, tuple[float, ...]]:
        self.gate.wait()
        total, terms = self.inner.total(x)
        return total * self.factor, terms


def _gated(monkeypatch: pytest.MonkeyPatch, factor: float = 1.0) -> threading.Event:
    gate = threading.Event()
    real = ThreadSession._new_check_evaluator
    monkeypatch.setattr(
        ThreadSession, "_new_check_evaluator", lambda self: GatedCheck(real(self), gate, factor)
    )
    return gate


def _stopped_run(st: EditorState) -> Any:
    """Optimize with L-BFGS until the best is well below the start, then press Stop; the run."""
    st.options = SolverOptions(algorithm="lbfgs", max_evaluations=100_000)
    st.optimize()
    run = st.run
    assert run is not None
    wait_until(lambda: run.ready and len(run.history or ()) > 0)
    start = run.iterate(0).total
    wait_until(lambda: (b := run.best()) is not None and b.total < 0.9 * start)
    st.stop_optimization()
    return run


def _independent_check(st: EditorState, run: Any, x: np.ndarray) -> float:
    """The best's cost at CHECK_REFINE x the nodes by an evaluator of this test's own."""
    return Evaluator(run.problem, st.weights, refine=CHECK_REFINE).total(x)[0]


def test_stop_lands_the_best_before_the_check_and_the_check_fills_in_later(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    gate = _gated(monkeypatch)
    st = EditorState(fox_tail(), worker="thread")
    before = st.document.scene
    try:
        run = _stopped_run(st)
        # the frames go on while the check waits: the best lands without it
        wait_until(lambda: (st.poll(), st.document.undo_label() == "optimize")[1])
        status = run.status()
        assert status.state == "finished" and status.stopped_reason == "stopped"
        assert status.checking and status.checked_cost is None
        best = run.best()
        assert best is not None and status.best_index == best.index
        # the document holds the best's tangents: the run's problem applied to its parameters
        expected = run.problem.apply(best.x)
        for ref in expected.channel_refs():
            np.testing.assert_array_equal(st.document.scene.channel(ref).keys, expected.channel(ref).keys)
        lines = _panel_lines(gui, st, monkeypatch)
        assert any(s.startswith("finished (stopped)") for s in lines)
        assert f"adopted iterate {best.index}: cost {best.total:.5g}" in lines
        assert not any(s.startswith("checked cost") for s in lines)
        assert "checking" in st.message
    finally:
        gate.set()
    wait_until(lambda: run.finished())
    st.poll()
    checked = _independent_check(st, run, best.x)
    status = run.status()
    assert status.checked_cost == pytest.approx(checked, rel=1e-9)
    error = abs(checked - best.total) / checked
    lines = _panel_lines(gui, st, monkeypatch)
    assert f"checked cost {checked:.5g} (relative error {error:.2g})" in lines
    assert f"checked {checked:.4g}" in st.message
    assert error < 0.02 and not any("differs by" in s for s in lines)
    # one undo step: the run's result; undo is the motion before the run
    assert st.document.undo_label() == "optimize"
    st.undo()
    assert st.document.scene is before and st.document.undo_label() is None
    st.close_run()


def test_a_check_that_differs_by_more_than_two_percent_warns_when_it_arrives(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    gate = _gated(monkeypatch, factor=1.05)  # the check reads 5 % above the true refined cost
    st = EditorState(fox_tail(), worker="thread")
    try:
        run = _stopped_run(st)
        wait_until(lambda: (st.poll(), st.document.undo_label() == "optimize")[1])
        assert not any("differs by" in s for s in _panel_lines(gui, st, monkeypatch))
    finally:
        gate.set()  # never leave the check waiting (the test process would wait for it at exit)
    wait_until(lambda: run.finished())
    st.poll()
    best = run.best()
    assert best is not None
    checked = 1.05 * _independent_check(st, run, best.x)
    error = abs(checked - best.total) / checked
    assert error > 0.02
    lines = _panel_lines(gui, st, monkeypatch)
    assert f"the check at {CHECK_REFINE}x the nodes differs by {100 * error:.1f} %" in lines
    assert f"differs by {100 * error:.1f} %" in st.message
    st.undo()
    assert st.document.undo_label() is None  # still one step
    st.close_run()


def test_levenberg_marquardt_gives_up_its_model_between_chunks(monkeypatch: pytest.MonkeyPatch) -> None:
    """A Stop that arrives while the Gauss-Newton model is computed ends it before the next chunk of
    characters (the model has several: four characters a chunk)."""
    scene = waving()
    problem = build_problem(scene)
    dynamics = InverseDynamics(scene.rig, scene.settings.gravity, scene.settings.meters_per_unit, copies=4)
    samples = len(Evaluator(problem, scene.settings.weights).times)
    assert samples > 3 * 4  # several chunks to a model
    s = ThreadSession(problem, scene.settings.weights, SolverOptions(algorithm="lm"), dynamics)
    chunks: list[int] = []
    derivatives = InverseDynamics._chunk_derivatives

    def counting(self: InverseDynamics, *args: Any) -> Any:
        for rows, c in derivatives(self, *args):
            chunks.append(rows.start)
            if len(chunks) == 2:
                s.stop()  # the animator presses Stop in the model's second chunk
            yield rows, c

    monkeypatch.setattr(InverseDynamics, "_chunk_derivatives", counting)
    s.start()
    result = s.wait()
    s.close()
    assert chunks == [0, 4]  # the third chunk never ran
    assert result.stopped_reason == "stopped"
    assert result.evaluations == 2  # the start, and Levenberg-Marquardt's own cost of it: no model step
    assert result.best_index == 0
    assert result.checked_cost is not None


def test_the_checks_figure_does_not_overwrite_a_later_status_line(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    gate = _gated(monkeypatch)
    st = EditorState(fox_tail(), worker="thread")
    try:
        run = _stopped_run(st)
        wait_until(lambda: (st.poll(), st.document.undo_label() == "optimize")[1])
        st.message = "saved take.json"  # the animator saved while the check ran
    finally:
        gate.set()
    wait_until(lambda: run.finished())
    st.poll()
    assert st.message == "saved take.json"
    assert any(s.startswith("checked cost") for s in _panel_lines(gui, st, monkeypatch))  # the panel has it
    st.close_run()
