"""How soon a run shows itself and how soon Stop ends it: the start evaluated once, the editor's
physics model handed to the run, a spare solver process, the first probe on screen while the start
is still the best, and a gradient given up between slices of samples when the run is stopped."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from optimo_rt.model.builtin import waving
from optimo_rt.model.scene import Scene
from optimo_rt.solver import cancellation, process, session
from optimo_rt.solver.cancellation import EvaluationCancelled, StopAwareDynamics
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.dynamics import inverse_dynamics
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, ThreadSession
from optimo_rt.ui.curve_editor import CurveEditorView, gui_curve_editor
from optimo_rt.ui.state import EditorState
from tests.conftest import paper_world
from tests.ui.headless import HeadlessImGui, settle_run, wait_until


def test_a_session_evaluates_the_start_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """check_start's evaluation of the start is the run's first iterate and the conclusion's reference:
    the session's evaluator costs x0 once (it was three times: the check, the record, the verdict)."""
    scene = waving()
    problem = build_problem(scene)
    at_start: list[int] = []
    total = Evaluator.total

    def counting(self: Evaluator, x: Any) -> Any:
        if np.array_equal(x, problem.x0):
            at_start.append(id(self))
        return total(self, x)

    monkeypatch.setattr(Evaluator, "total", counting)
    s = ThreadSession(problem, scene.settings.weights, SolverOptions(max_evaluations=5))
    s.start()
    result = s.wait()
    s.close()
    assert result.evaluations == 6  # the start and five probes
    assert at_start.count(id(s._evaluator)) == 1
    first = s.history.get(0)
    assert first.total == pytest.approx(1.0) and np.array_equal(first.x, problem.x0)


def test_the_run_reuses_the_editors_physics_model(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The heat band's MuJoCo model is copied to the run (milliseconds) instead of compiled again."""
    st = EditorState(waving(), worker="thread")
    gui.frame(lambda: gui_curve_editor(st, CurveEditorView()))  # the band: the model exists now
    compiled: list[object] = []
    build = session.inverse_dynamics

    def counting(*args: Any) -> Any:
        compiled.append(args)
        return build(*args)

    monkeypatch.setattr(session, "inverse_dynamics", counting)
    st.options = SolverOptions(max_evaluations=20)
    st.optimize()
    settle_run(st)
    assert compiled == []
    run = st.run
    assert run is not None and isinstance(run.session, ThreadSession)
    model = run.session._evaluator.dynamics  # BOBYQA's: MuJoCo's model itself (no gradients to give up)
    assert not isinstance(model, StopAwareDynamics) and st.heat._dynamics is not None
    assert model is not st.heat._dynamics  # the run's own copy: MuJoCo data is one thread's
    assert model.model.nbody == st.heat._dynamics.model.nbody  # type: ignore[union-attr]
    assert run.status().evaluations == 21 and run.status().improved


def test_a_process_run_takes_the_spare_solver_process() -> None:
    scene = waving()
    problem = build_problem(scene)
    process.prestart()
    spare = process._spare
    assert spare is not None
    s = process.ProcessSession(problem, scene.settings.weights, SolverOptions(max_evaluations=10))
    try:
        assert s._proc is spare.proc and process._spare is None
        s.start()
        result = s.wait(120)
        assert result.evaluations == 11 and len(s.history) == 11
    finally:
        s.close()
    process.prestart()
    assert process._spare is not None and process._spare.proc is not spare.proc
    process.discard_spare()
    assert process._spare is None


def test_the_first_probe_is_on_screen_while_the_start_is_still_the_best(gui: HeadlessImGui) -> None:
    """From a converged motion BOBYQA's first probes cost more than the start: the curves show the
    probes meanwhile (they showed the start until a better one came, if ever)."""
    st = EditorState(paper_world(waving()), worker="thread")  # the setting this was measured in
    st.options = SolverOptions(algorithm="bobyqa", max_evaluations=3000)  # BOBYQA's own optimum (not Auto's LM)
    st.optimize()
    settle_run(st)  # converged: the document is the optimized motion
    assert st.document.undo_label() == "optimize"
    view = CurveEditorView()
    gui.frame(lambda: gui_curve_editor(st, view))
    st.optimize()  # again, from the converged motion
    run = st.run
    assert run is not None
    wait_until(lambda: run.history is not None and len(run.history) >= 1)
    gui.frame(lambda: gui_curve_editor(st, view))  # the start on screen, cached
    wait_until(lambda: run.history is not None and len(run.history) >= 4)
    drawn: list[Any] = []
    shown = st.runs.shown

    def record() -> Scene:
        scene, it = shown()
        drawn.append(it)
        return scene

    st.shown_scene = record  # type: ignore[method-assign]
    gui.frame(lambda: gui_curve_editor(st, view))
    st.stop_optimization()
    assert run.problem is not None
    best = run.best()
    it = drawn[-1]
    if best is not None and not np.array_equal(best.x, run.problem.x0):
        pytest.skip("a probe improved on the converged start: nothing to tell apart")
    assert it is not None and it.index >= 1 and not it.is_best
    assert not np.array_equal(it.x, run.problem.x0)  # the curve editor drew a probe, not the start
    settle_run(st)


def _slices_seen(monkeypatch: pytest.MonkeyPatch, stop_after: int | None) -> tuple[list[int], Any]:
    """An L-BFGS session on waving whose inner gradients count their slices (and stop the run after
    ``stop_after`` of them)."""
    monkeypatch.setattr(cancellation, "SLICE_SAMPLES", 26)  # waving: one chunk of characters a slice
    scene = waving()
    problem = build_problem(scene)
    s = ThreadSession(problem, scene.settings.weights, SolverOptions(algorithm="lbfgs", max_evaluations=3))
    model = s._evaluator.dynamics
    assert isinstance(model, StopAwareDynamics)
    inner = model.inner
    seen: list[int] = []
    gradients = inner.gradients

    def counting(q: Any, *args: Any) -> Any:
        seen.append(len(q))
        if stop_after is not None and len(seen) == stop_after:
            s.stop()
        return gradients(q, *args)

    monkeypatch.setattr(inner, "gradients", counting)
    s.start()
    result = s.wait()
    s.close()
    return seen, result


def test_stop_gives_up_a_gradient_between_slices(monkeypatch: pytest.MonkeyPatch) -> None:
    seen, result = _slices_seen(monkeypatch, stop_after=2)
    samples = len(Evaluator(build_problem(waving())).times)
    assert samples > 3 * 26  # several slices to a gradient
    assert seen == [26, 26]  # the third slice never ran: the gradient was given up
    assert result.stopped_reason == "stopped"
    assert result.evaluations == 1 and result.best_index == 0  # the start, kept as the best


def test_slices_give_the_gradient_of_one_piece() -> None:
    """Every sample's numbers depend on its own row only: sliced is the unsliced call, exactly."""
    scene = waving()
    problem = build_problem(scene)
    ev = Evaluator(problem, scene.settings.weights)
    whole = ev.gradient(problem.x0 + 0.01)
    sliced = Evaluator(problem, scene.settings.weights, dynamics=StopAwareDynamics(
        inverse_dynamics(scene.rig, scene.settings.gravity), lambda: False, slice_samples=26
    ))  # type: ignore[arg-type]  # fmt: skip
    parts = sliced.gradient(problem.x0 + 0.01)
    assert parts[0] == whole[0] and parts[1] == whole[1]
    np.testing.assert_array_equal(parts[2], whole[2])

    def seeds(rows: slice, tau: np.ndarray, pos: np.ndarray) -> tuple[np.ndarray, None]:
        return np.ones_like(tau), None

    with pytest.raises(EvaluationCancelled):
        StopAwareDynamics(ev.dynamics, lambda: True).gradients(
            *ev._dof_motion(problem.x0), seeds, np.arange(2)
        )


def test_a_stopped_gradient_run_keeps_its_best(monkeypatch: pytest.MonkeyPatch) -> None:
    """Stopped in its second gradient, L-BFGS keeps what it had (no slice of the third ran)."""
    samples = len(Evaluator(build_problem(waving())).times)
    per_gradient = -(-samples // 26)
    seen, result = _slices_seen(monkeypatch, stop_after=per_gradient + 1)
    assert len(seen) == per_gradient + 1
    assert result.stopped_reason == "stopped" and result.evaluations == 2  # the start, and x0's gradient


def test_a_run_may_start_from_a_scene_with_weights_changed(monkeypatch: pytest.MonkeyPatch) -> None:
    """The start's evaluation is reused only under the weights it was made with."""
    scene = waving()
    problem = build_problem(scene)
    s = ThreadSession(problem, scene.settings.weights, SolverOptions(max_evaluations=3))
    heavier = replace(scene.settings.weights, regularization=scene.settings.weights.regularization + 1.0)
    s.set_weights(heavier)  # before the run starts: the start is costed again, with these
    s.start()
    s.wait()
    s.close()
    assert s.history.get(0).total == pytest.approx(Evaluator(problem, heavier).total(problem.x0)[0])


def test_a_followed_runs_heat_band_is_evaluated_off_the_ui_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    import threading

    st = EditorState(waving(), worker="thread")
    assert st.heat_band() is not None  # the document's band (and the scale): evaluated here, at once
    threads: list[str] = []
    evaluate = Evaluator.evaluate

    def recording(self: Evaluator, x: Any) -> Any:
        threads.append(threading.current_thread().name)
        return evaluate(self, x)

    monkeypatch.setattr(Evaluator, "evaluate", recording)
    st.options = SolverOptions(max_evaluations=100_000)
    st.optimize()
    run = st.run
    assert run is not None
    wait_until(lambda: run.history is not None and len(run.history) >= 20)
    first = st.runs.shown()[1]
    assert first is not None
    band = st.heat_band()  # the band on screen stays until the iterate's is ready...
    wait_until(lambda: st.heat_band() is not band)  # ...which the cache's thread made
    st.stop_optimization()
    during = list(threads)
    settle_run(st)
    assert during and set(during) == {"optimo-heat"}  # no band of the followed run evaluated here


def test_the_elapsed_time_counts_from_the_start_of_the_run() -> None:
    """Asked between start() and its thread's first step, the elapsed time was the machine's uptime."""
    scene = waving()
    problem = build_problem(scene)
    s = ThreadSession(problem, scene.settings.weights, SolverOptions(max_evaluations=50))
    import time

    before = time.perf_counter()
    s.start()
    elapsed = s.status().elapsed
    assert 0.0 <= elapsed <= time.perf_counter() - before
    s.wait()
    s.close()
