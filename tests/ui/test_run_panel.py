"""The optimizer panel and the run against the document: what the panel says after hand edits, undo
and Stop, and how a run's failure is worded for the editor."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import pytest
from imgui_bundle import imgui

from optimo_rt.errors import InputError
from optimo_rt.model.builtin import fox_tail
from optimo_rt.model.scene import Weights
from optimo_rt.solver import session
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, check_problem_size
from optimo_rt.ui import optimizer_panel
from optimo_rt.ui.optimizer_panel import gui_optimizer_panel
from optimo_rt.ui.run_view import OptimizerRun
from optimo_rt.ui.state import EditorState
from tests.ui.driver import Items
from tests.ui.headless import HeadlessImGui, optimized, settle_run, wait_until


def _panel_lines(gui: HeadlessImGui, st: EditorState, monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The lines the optimizer panel draws (imgui.text, its wrapped, coloured and greyed forms) in one frame."""
    lines: list[str] = []
    with monkeypatch.context() as m:
        for name in ("text", "text_wrapped", "text_colored", "text_disabled"):
            draw = getattr(imgui, name)

            def record(*args: object, draw: object = draw) -> None:
                lines.append(str(args[-1]))
                draw(*args)  # type: ignore[operator]

            m.setattr(optimizer_panel.imgui, name, record)
        gui.frame(lambda: gui_optimizer_panel(st))
    return lines


def _edited(st: EditorState) -> None:
    scene = st.document.scene
    ref = next(r for r in scene.channel_refs() if len(scene.channel(r).keys) >= 3)
    keys = scene.channel(ref).keys.copy()
    keys[1, 1] += 0.25
    st.edit(scene.with_channel(ref, scene.channel(ref).with_keys(keys)), "flat")


def test_the_panel_describes_the_document_after_an_edit_and_undo(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    st = optimized(fox_tail(), 150)
    run = st.run
    assert run is not None and st.document.undo_label() == "optimize"
    best = run.best()
    assert best is not None
    lines = _panel_lines(gui, st, monkeypatch)
    assert f"adopted iterate {best.index}: cost {best.total:.5g}" in lines  # the document is the result
    _edited(st)  # a hand edit after the run
    lines = _panel_lines(gui, st, monkeypatch)
    assert "edited since the run" in lines
    assert not any(s.startswith("adopted iterate") for s in lines)
    assert st.runs.shown_index() is None  # the cost plot marks no iterate as the document
    st.undo()  # back to the run's result: the panel says so again
    assert f"adopted iterate {best.index}: cost {best.total:.5g}" in _panel_lines(gui, st, monkeypatch)
    st.undo()  # back to the motion before the run
    lines = _panel_lines(gui, st, monkeypatch)
    assert "the document is the motion before the run" in lines
    assert not any(s.startswith("adopted iterate") for s in lines)
    st.redo()
    assert f"adopted iterate {best.index}: cost {best.total:.5g}" in _panel_lines(gui, st, monkeypatch)
    st.revert()
    assert "reverted to the motion before the run" in _panel_lines(gui, st, monkeypatch)


def test_a_stopped_run_stays_stopped_when_a_joint_weight_changes() -> None:
    st = EditorState(fox_tail(), worker="thread")
    st.options = SolverOptions(max_evaluations=100_000)
    st.optimize()
    run = st.run
    assert run is not None
    wait_until(lambda: run.ready and run.status().evaluations > 0)
    st.stop_optimization()
    settle_run(st)
    assert run.status().state == "finished"
    evaluations = run.status().evaluations
    joint = sorted(st.view.selected)[0]
    for value in (1.0, 2.0, 4.0):  # the hierarchy's weight slider, dragged
        st.set_weights(Weights(joint_regularization={joint: value}))
        st.end_frame(any_item_active=True)
    st.end_frame(any_item_active=False)
    assert dict(st.weights.joint_regularization) == {joint: 4.0}  # the document took the weight
    assert st.document.undo_label() == "joint weight"
    time.sleep(0.2)  # a restarted run would be evaluating by now
    st.poll()
    assert st.run is run and run.status().state == "finished" and run.status().evaluations == evaluations
    note = st.runs.document_note()
    assert note is not None and note.endswith("; its steering settings changed since")  # not a hand edit
    assert not note.startswith("edited since the run")


def _stopped_mid_run(st: EditorState, kernel: bool) -> OptimizerRun:
    st.options = SolverOptions(max_evaluations=1_000_000)  # runs until stopped
    st.optimize()
    run = st.run
    assert run is not None
    wait_until(lambda: run.ready and len(run.iterate_indices(False)) >= 3)
    if kernel:  # a kernel added mid-run: one undo step of its own, and the run's new generation
        st.add_kernel(st.document.scene.min_frame + 5.0)
        wait_until(lambda: run.status().generation >= 1 and run.status().evaluations > 40)
    st.stop_optimization()
    settle_run(st)
    assert st.document.undo_label() == "optimize"
    return run


def test_stop_then_undo_points_the_slider_at_the_motion_before_the_run(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    st = EditorState(fox_tail(), worker="thread")
    before = st.document.scene
    run = _stopped_mid_run(st, kernel=False)
    st.undo()
    assert st.document.scene is before
    indices = run.iterate_indices(st.runs.all_probes)
    assert len(indices) > 2 and indices[0] == 0
    assert st.runs.shown_index() == 0 and st.runs.slider_position(indices) == 0  # iterate 0: the start
    assert "the document is the motion before the run" in _panel_lines(gui, st, monkeypatch)
    st.close_run()


def test_a_kernel_added_mid_run_then_stop_and_undo_is_the_motion_before_the_run_newly_steered(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    st = EditorState(fox_tail(), worker="thread")
    before = st.document.scene
    run = _stopped_mid_run(st, kernel=True)
    st.undo()  # the run goes; the kernel stays
    assert st.document.scene.rig is before.rig and len(st.weights.kernels) == 1
    lines = _panel_lines(gui, st, monkeypatch)
    assert "the document is the motion before the run; its steering settings changed since" in lines
    assert "edited since the run" not in lines
    indices = run.iterate_indices(st.runs.all_probes)
    assert st.runs.shown_index() == 0 and st.runs.slider_position(indices) == 0
    st.close_run()


def test_a_kernel_added_then_removed_after_a_run_is_no_steering_change(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Steering settings are compared by value: a kernel added and removed again leaves the document's
    settings those of the run's result, so the panel says nothing changed since."""
    st = EditorState(fox_tail(), worker="thread")
    _stopped_mid_run(st, kernel=False)
    landed = _panel_lines(gui, st, monkeypatch)
    st.add_kernel(st.document.scene.min_frame + 5.0)
    assert any(
        line.endswith("; its steering settings changed since") for line in _panel_lines(gui, st, monkeypatch)
    )
    st.remove_kernel(0)
    lines = _panel_lines(gui, st, monkeypatch)
    assert not any("changed since" in line or "edited since the run" in line for line in lines)
    assert lines == landed
    st.close_run()


def test_bobyqa_chosen_for_a_run_too_large_for_it_gives_way_to_auto_with_a_note(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    scene = fox_tail()
    n = build_problem(scene).n
    monkeypatch.setattr(session, "BOBYQA_MAX_PARAMETERS", n - 1)  # the Fox's case, on a small rig
    st = EditorState(scene, worker="thread")
    st.options = SolverOptions(algorithm="bobyqa", max_evaluations=5)
    st.optimize()
    run = st.run
    assert run is not None
    settle_run(st)  # never a failing run: it ran
    assert not run.error and not st.runs.failure and run.status().evaluations > 0
    assert run.options.algorithm == "lm"  # Auto's choice for a sum of squares on a small rig
    assert st.options.algorithm == "auto"  # the box reads Auto again
    lines = _panel_lines(gui, st, monkeypatch)
    note = next(s for s in lines if "too many for BOBYQA" in s)
    assert f"{n} tangent parameters" in note and f"at most {n - 1}" in note and "Auto again" in note
    assert "--algorithm" not in note  # no command-line option in the editor
    with pytest.raises(InputError) as e:  # the command line keeps its own wording
        check_problem_size(build_problem(scene), SolverOptions(algorithm="bobyqa"))
    assert "--algorithm lbfgs" in e.value.message
    st.close_run()


def test_levenberg_marquardt_from_the_panel_lands_one_undo_step(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    from tests.reference import torque_integral

    pytest.importorskip("pinocchio", reason="the reference needs Pinocchio (pin, in the test extra)")
    scene = fox_tail()
    st = EditorState(scene, worker="thread")
    st.options = SolverOptions(algorithm="lm")
    st.optimize()
    settle_run(st)
    assert st.document.undo_label() is not None and st.document.dirty
    after = st.document.scene
    assert torque_integral(after) < 0.9 * torque_integral(scene)  # the independent integral went down
    st.document.undo()
    assert st.document.undo_label() is None  # one step: the run


def test_levenberg_marquardt_on_an_ik_scene_gives_way_to_auto_in_the_editors_words(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    from optimo_rt.model.builtin import conductor

    st = EditorState(conductor(), worker="thread")
    st.options = SolverOptions(algorithm="lm", max_evaluations=5)
    st.optimize()
    run = st.run
    assert run is not None
    settle_run(st)
    assert not run.error and run.options.algorithm == "bobyqa"  # IK: no least squares; BOBYQA takes it
    assert st.options.algorithm == "auto" and "IK handles" in st.message
    lines = _panel_lines(gui, st, monkeypatch)
    note = next(s for s in lines if "IK handles" in s)
    assert "Auto again" in note and "--algorithm" not in note


def test_the_algorithm_chosen_for_one_document_falls_back_to_auto_on_opening_one_it_cannot_run(
    gui: HeadlessImGui, tmp_path: Path
) -> None:
    from optimo_rt.app import EditorApp
    from optimo_rt.io.scenes import save_scene
    from optimo_rt.model.builtin import conductor

    st = EditorState(fox_tail(), worker="thread")
    st.options = SolverOptions(algorithm="lm")
    app = EditorApp(st)
    save_scene(conductor(), tmp_path / "conductor.json")
    app.open_path(tmp_path / "conductor.json")
    assert app.opening is not None and app.opening.wait(60)
    app.poll_opening()
    assert st.document.path == tmp_path / "conductor.json"
    assert st.options.algorithm == "auto"  # before any run: the box reads Auto, the status bar why
    assert "opened conductor.json" in st.message and "IK handles" in st.message and "Auto again" in st.message
    save_scene(fox_tail(), tmp_path / "fox.json")
    st.options = SolverOptions(algorithm="bobyqa")  # a choice the next document can run stays
    app.open_path(tmp_path / "fox.json")
    assert app.opening is not None and app.opening.wait(60)
    app.poll_opening()
    assert st.options.algorithm == "bobyqa" and st.message == "opened fox.json"


def test_optimize_then_adopt_is_one_undo_step_and_the_panel_knows_it(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch, items: Items
) -> None:
    """Maya's and Blender's habit: adopting another iterate of the run adjusts the run's own step (as
    Blender's "adjust last operation"), so one Undo is the motion before Optimize; the panel never
    calls the run's own result or adoption an edit."""
    st = EditorState(fox_tail(), worker="thread")
    before = st.document.scene
    st.options = SolverOptions(max_evaluations=200)

    def draw() -> None:
        gui_optimizer_panel(st)

    gui.frame(draw)
    gui.click(draw, items["Optimize"])
    settle_run(st)
    run = st.run
    assert run is not None and st.document.undo_label() == "optimize"
    gui.frame(draw)
    x, y = items["##scrub"]
    gui.drag(draw, (x, y), (x - 400.0, y))  # the scrub slider to its first iterates
    index = st.runs.scrubbed_index()
    best = run.best()
    assert index is not None and best is not None and index != best.index
    it = run.iterate(index)
    gui.click(draw, items["Adopt"])
    assert st.document.undo_label() == f"adopt iterate {index}"
    lines = _panel_lines(gui, st, monkeypatch)
    assert f"adopted iterate {index}: cost {it.total:.5g}" in lines
    st.undo()  # one step back: before Optimize
    assert st.document.scene is before and st.document.undo_label() is None
    assert st.message == f"undo: adopt iterate {index}"  # the status bar names what went
    assert st.runs.shown_index() == 0  # the slider and the cost plot point at the start: the document
    lines = _panel_lines(gui, st, monkeypatch)
    assert "the document is the motion before the run" in lines
    assert "edited since the run" not in lines
    st.redo()  # the adopted iterate again, and the panel says so
    assert f"adopted iterate {index}: cost {it.total:.5g}" in _panel_lines(gui, st, monkeypatch)
    st.close_run()


@pytest.mark.parametrize("worker", ["thread", "process"])
def test_a_kernel_added_mid_run_starts_a_new_generation_and_the_numbers_stay_of_one_objective(
    worker: str,
) -> None:
    from itertools import pairwise

    from optimo_rt.model.builtin import waving
    from optimo_rt.solver.cost import Evaluator

    st = EditorState(waving(), worker="thread")
    st.worker = worker
    st.options = SolverOptions(max_evaluations=100_000)
    st.optimize()
    run = st.run
    assert run is not None
    wait_until(lambda: run.ready and run.status().evaluations > 20)
    seen: list[tuple[int, float]] = []

    def sample() -> int:
        st.poll()
        status = run.status()
        seen.append((status.generation, status.best_total))
        return status.generation

    for _ in range(5):
        sample()
        time.sleep(0.005)
    before = seen[-1][0]
    st.add_kernel(20.0)  # "+ kernel at the current frame", kernels steering live (the default)
    assert st.document.undo_label() == "add kernel"
    wait_until(lambda: sample() > before)
    for _ in range(20):
        sample()
        time.sleep(0.005)
    st.stop_optimization()
    settle_run(st)
    # within a generation the best shown only falls: a new objective's numbers come with a new number
    for (g1, b1), (g2, b2) in pairwise(seen):
        assert g2 >= g1
        if g1 == g2:
            assert b2 <= b1
    best = run.best()
    assert best is not None and best.generation > before
    assert st.weights.kernels and run.status().weights == st.weights
    # its cost is the document's objective (the kernel's weights), by an evaluator of this test's own
    assert best.total == pytest.approx(Evaluator(run.problem, st.weights).total(best.x)[0], rel=1e-9)
    st.close_run()


def test_a_process_run_keeps_its_numbers_while_a_steering_command_is_on_its_way() -> None:
    """Between a weights (or restart) command and the child's next report, the status shown is the
    run's last one (its generation, best and evaluations), not a blank of generation 0."""
    from optimo_rt.model.builtin import waving
    from optimo_rt.solver.process import ProcessSession

    scene = waving()
    s = ProcessSession(build_problem(scene), scene.settings.weights, SolverOptions(max_evaluations=100_000))
    try:
        s.start()
        wait_until(lambda: s.status().evaluations > 20)
        before = s.status()
        heavier = Weights(regularization=1.0)
        s.set_weights(heavier)
        now = s.status()  # read before the child can have answered
        assert now.state == "running" and now.weights == heavier
        assert now.generation >= before.generation and now.evaluations >= before.evaluations
        assert now.best_total == now.best_total  # a number, not NaN
        wait_until(lambda: s.status().generation > before.generation)
        s.restart()
        assert s.status().evaluations > 0 and s.status().state == "running"
    finally:
        s.stop()
        s.close()


def test_the_progress_bar_counts_the_samples_of_a_long_evaluation_and_never_says_nan(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    from optimo_rt.model.builtin import waving
    from optimo_rt.solver import cancellation
    from optimo_rt.solver.cost import Evaluator
    from optimo_rt.solver.session import SessionState, SessionStatus
    from tests.test_evaluation_progress import HeldDynamics, _model
    from tests.ui.driver import Items

    # by hand: 1 evaluation done of 3000, the next 1,536 of 11,928 steps in
    st = SessionStatus(SessionState.RUNNING, 1, 0, 0.5, (0.5,), 0, 3.0, "", Weights(0.1),
                       steps_done=1536, steps_total=11928)  # fmt: skip
    fraction, label = optimizer_panel.progress_label(st, 3000)
    assert label == "1 / 3000 evaluations, next 13 %"  # 1536 / 11928 = 12.9 %
    assert optimizer_panel.samples_line(st).startswith("the evaluation in hand: 1,536 of 11,928 steps done")
    assert fraction == pytest.approx((1 + 1536 / 11928) / 3000)
    assert optimizer_panel.progress_label(replace(st, steps_done=0, steps_total=0), 3000) == (
        pytest.approx(1 / 3000), "1 / 3000 evaluations"
    )
    # in the editor: a run whose first gradient is held after its first slice of samples
    scene = waving()
    inner = _model(scene)
    monkeypatch.setattr(cancellation, "SLICE_SAMPLES", inner.copies)
    held = HeldDynamics(inner, held=2)
    state = EditorState(scene, worker="thread")
    options = SolverOptions(algorithm="lbfgs", max_evaluations=3000)
    state.runs.start(scene, options, "thread", held)  # type: ignore[arg-type]
    n = 2 * len(Evaluator(build_problem(scene)).times)  # one gradient's steps: two a sample
    bars: list[str] = []
    tips: list[str] = []
    real_bar, real_tip = imgui.progress_bar, imgui.set_item_tooltip

    def bar(fraction: float, size: imgui.ImVec2, overlay: str = "") -> None:
        bars.append(overlay)
        real_bar(fraction, size, overlay)

    try:
        assert held.waiting.wait(60)
        with Items() as items, monkeypatch.context() as m:
            m.setattr(optimizer_panel.imgui, "progress_bar", bar)
            m.setattr(optimizer_panel.imgui, "set_item_tooltip", lambda t: (tips.append(t), real_tip(t)))
            gui.frame(lambda: gui_optimizer_panel(state))
    finally:
        held.release.set()
    assert bars == [f"1 / 3000 evaluations, next {100 * inner.copies / n:.0f} %"]
    assert any(t.startswith(f"the evaluation in hand: {inner.copies:,} of {n:,} steps done") for t in tips)
    assert not any("nan" in t for t in items.texts)
    state.stop_optimization()
    settle_run(state)
    state.close_run()
