"""The editor's logic with no window: imgui driven by simulated mouse events, and the editor state."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.model.builtin import fox_tail, waving
from optimo_rt.model.commands import Document
from optimo_rt.model.scene import ChannelRef, Weights
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions
from optimo_rt.ui.curve_editor import CurveEditorView, gui_curve_editor
from optimo_rt.ui.files import autosave_dir, find_autosaves
from optimo_rt.ui.state import EditorState
from tests.ui.headless import HeadlessImGui, wait_until


def _channels(scene):  # type: ignore[no-untyped-def]
    return {
        r.label(scene.rig): scene.channel(r).keys.copy()
        for r in scene.channel_refs()
        if scene.channel(r).animated
    }


def _elbow_editor(gui: HeadlessImGui) -> tuple[EditorState, CurveEditorView, object]:
    st = EditorState(waving(), worker="thread")
    st.view.selected = {"left_elbow"}
    view = CurveEditorView()

    def draw() -> None:
        gui_curve_editor(st, view)

    for _ in range(3):
        gui.frame(draw)
    return st, view, draw


def test_dragging_a_tangent_handle_changes_only_that_handle(gui: HeadlessImGui) -> None:
    st, view, draw = _elbow_editor(gui)
    gui.click(draw, view.pixel_of("left_elbow.rot_z", 2))  # type: ignore[arg-type]
    before = _channels(st.document.scene)
    x, y = view.pixel_of("left_elbow.rot_z", 2, "out")  # a selected key shows its handles
    gui.drag(draw, (x, y), (x + 12, y - 25))  # type: ignore[arg-type]
    after = _channels(st.document.scene)
    changed = {k for k in before if not np.array_equal(before[k], after[k])}
    assert changed == {"left_elbow.rot_z"}
    b, a = before["left_elbow.rot_z"], after["left_elbow.rot_z"]
    rows = {int(r) for r in np.nonzero(np.any(a != b, axis=1))[0]}
    assert rows == {2}
    assert a[2, 0] == b[2, 0] and a[2, 1] == b[2, 1]  # the key itself stays
    assert a[2, 3] == b[2, 3]  # aligned: the other handle keeps its length
    assert a[2, 2] > b[2, 2]  # dragged up: a steeper tangent
    assert a[2, 4] > b[2, 4]  # and to the right: a longer forward handle
    assert st.document.undo_label() == "drag tangent"
    st.document.undo()
    assert np.array_equal(_channels(st.document.scene)["left_elbow.rot_z"], b)  # the whole drag is one step
    assert st.document.undo_label() is None


def test_dragging_a_key_moves_it_between_its_neighbours(gui: HeadlessImGui) -> None:
    st, view, draw = _elbow_editor(gui)
    b = _channels(st.document.scene)["left_elbow.rot_z"]
    x, y = view.pixel_of("left_elbow.rot_z", 3, "key")
    x_next, _ = view.pixel_of("left_elbow.rot_z", 4, "key")
    gui.drag(draw, (x, y), (x_next + 80, y + 30))  # type: ignore[arg-type]
    a = _channels(st.document.scene)["left_elbow.rot_z"]
    assert a[2, 0] < a[3, 0] < a[4, 0]  # held before the next key
    assert a[3, 1] < b[3, 1]  # dragged down
    assert np.all(np.diff(a[:, 0]) > 0)
    assert st.document.undo_label() == "move key"


def _finished_run(scene, max_evals: int = 300) -> EditorState:  # type: ignore[no-untyped-def]
    st = EditorState(scene, worker="thread")
    st.options = SolverOptions(max_evaluations=max_evals)
    st.optimize()
    settle(st)
    return st


def settle(st: EditorState) -> None:
    """Wait for the run to end and the editor to take its result (as the next frames would)."""
    run = st.run
    assert run is not None
    wait_until(lambda: run.ready or bool(run.error), 120)
    assert run.session is not None
    run.session.finished(120)
    st.poll()


def test_a_finished_optimization_is_one_undo_step() -> None:
    st = _finished_run(fox_tail())
    original = st.run.base  # type: ignore[union-attr]
    assert st.document.undo_label() == "optimize"
    assert st.document.scene is not original
    st.undo()
    for k, v in _channels(original).items():
        np.testing.assert_array_equal(_channels(st.document.scene)[k], v)


def test_scrubbing_previews_without_touching_the_document() -> None:
    st = _finished_run(fox_tail())
    doc = st.document.scene
    undo = st.document.undo_label()
    st.runs.scrub = 3
    shown, it = st.shown()
    assert it is not None and shown is not doc
    assert st.document.scene is doc and st.document.undo_label() == undo
    ref = ChannelRef("joint", doc.rig.index("tail_01"), 1)
    assert not np.array_equal(shown.channel(ref).keys, doc.channel(ref).keys)
    band = st.heat_band()
    assert band is not None and band.scale == st.heat.scale
    st.poll()  # a scrub position holds: nothing adopted behind the animator's back
    assert st.document.scene is doc


def test_adopt_is_one_undo_step_and_takes_the_scrubbed_iterate() -> None:
    st = _finished_run(fox_tail())
    before = st.runs.started_from  # the motion before Optimize (the run's result landed on it)
    assert before is not None and st.document.scene is not before
    st.runs.scrub = 2
    preview, it = st.shown()
    assert it is not None
    st.adopt()  # replaces the run's own step: Optimize and its Adopt are one step
    assert st.document.undo_label() == f"adopt iterate {it.index}"
    for k, v in _channels(preview).items():
        np.testing.assert_array_equal(_channels(st.document.scene)[k], v)
    st.undo()
    assert st.document.scene is before and st.document.undo_label() is None
    st.redo()
    st.revert()
    assert st.document.undo_label() == "revert optimization"
    for k, v in _channels(st.run.base).items():  # type: ignore[union-attr]
        np.testing.assert_array_equal(_channels(st.document.scene)[k], v)


def test_stop_keeps_the_best() -> None:
    st = EditorState(waving(), worker="thread")
    st.optimize()
    run = st.run
    assert run is not None
    wait_until(lambda: run.status().evaluations >= 200)
    st.stop_optimization()
    settle(st)
    status = run.status()
    assert status.state == "finished" and status.stopped_reason == "stopped"
    best = run.session.history.best()
    assert best is not None and best.total < 1.0
    assert st.document.undo_label() == "optimize"
    np.testing.assert_array_equal(build_problem(st.document.scene).x0, best.x)  # the best is the motion


def test_regularization_slider_reoptimizes_live() -> None:
    st = EditorState(waving(), worker="thread")
    st.optimize()
    run = st.run
    assert run is not None
    wait_until(lambda: run.status().evaluations >= 100)
    st.set_weights(Weights(2.0))  # a one-step drag of the slider, let go
    st.end_frame(any_item_active=False)
    st.poll()
    deadline = time.monotonic() + 60
    while run.status().generation < 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert run.status().generation == 1 and run.status().weights == Weights(2.0)
    st.stop_optimization()
    st.close_run()


def test_a_hand_edit_stops_a_running_optimization(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    from optimo_rt.ui import run_view
    from optimo_rt.ui.state import FOLLOW_SECONDS

    st, view, draw = _elbow_editor(gui)
    before = st.document.scene
    st.optimize()
    run = st.run
    assert run is not None
    wait_until(lambda: run.status().evaluations >= 200)  # the curves on screen now follow the run's best
    time.sleep(FOLLOW_SECONDS * 1.5)
    gui.frame(draw)
    shown, it = st.shown()
    assert it is not None and shown is not before
    monkeypatch.setattr(run_view, "FOLLOW_SECONDS", 1e9)  # the view holds this iterate through the drag
    x, y = view.pixel_of("left_elbow.rot_z", 1, "key")
    gui.drag(draw, (x, y), (x, y - 10))  # type: ignore[arg-type]
    assert run.session is not None and run.session.finished(60)
    assert run.status().stopped_reason == "stopped"
    st.poll()  # the stopped run is not adopted over the hand edit
    assert st.document.undo_label() == "move key"
    edited = _channels(st.document.scene)
    on_screen = _channels(shown)
    # the edit starts from what was on screen (the run's best): every other channel is the iterate's
    assert all(np.array_equal(edited[k], on_screen[k]) for k in edited if k != "left_elbow.rot_z")
    assert not np.array_equal(edited["left_elbow.rot_z"], on_screen["left_elbow.rot_z"])
    st.undo()  # the edit is a step of its own
    assert _channels(st.document.scene).keys() == on_screen.keys()
    assert all(np.array_equal(_channels(st.document.scene)[k], v) for k, v in on_screen.items())
    assert st.document.undo_label() == "optimize"  # and before it, the run's result (what was on screen)
    st.undo()
    assert st.document.scene is before


def test_autosave_and_recovery(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path))
    st = EditorState(fox_tail(), worker="thread")
    assert not st.autosave(force=True)  # nothing changed: nothing written
    ref = ChannelRef("joint", 0, 1)
    keys = st.document.scene.channel(ref).keys.copy()
    keys[1, 1] += 0.2
    st.edit(st.document.scene.with_channel(ref, st.document.scene.channel(ref).with_keys(keys)), "edit")
    assert st.autosave(force=True)
    assert st.files.autosave_file().parent == autosave_dir() == tmp_path / "optimo-rt" / "autosave"
    monkeypatch.setattr("optimo_rt.ui.files._pid_alive", lambda pid: False)  # as if this editor had crashed
    monkeypatch.setattr("os.getpid", lambda: 1)
    (found,) = find_autosaves()
    assert found.scene is not None
    np.testing.assert_array_equal(found.scene.channel(ref).keys, keys)


def test_document_undo_redo_and_amend() -> None:
    s0 = fox_tail()
    doc = Document(s0)
    s1 = s0.with_weights(Weights(1.0))
    s2 = s0.with_weights(Weights(2.0))
    tag = object()
    doc.amend(s1, "optimize", tag)
    doc.amend(s2, "optimize", tag)  # the same run again: amends, no new step
    assert doc.scene is s2 and doc.dirty
    doc.undo()
    assert doc.scene is s0 and not doc.dirty
    doc.redo()
    assert doc.scene is s2
    doc.preview(s1)
    doc.preview(s0.with_weights(Weights(3.0)))
    doc.end_gesture("drag")
    doc.undo()
    assert doc.scene is s2


def test_the_selection_chooses_what_the_optimizer_changes() -> None:
    st = EditorState(waving(), worker="thread")
    st.options = SolverOptions(max_evaluations=200)
    st.view.selected = {"left_elbow", "spine"}
    st.optimize()
    run = st.run
    assert run is not None
    settle(st)
    assert run.problem is not None and set(run.problem.owner) == {"left_elbow", "spine"}
    before, after = _channels(run.base), _channels(st.document.scene)
    changed = {k.split(".")[0] for k in before if not np.array_equal(before[k], after[k])}
    assert changed == {"left_elbow", "spine"}
    st.view.selected = set()
    st.optimize()
    assert "select the joints" in st.message


def test_cost_terms_edited_in_the_editor_reach_the_optimizer(gui: HeadlessImGui) -> None:
    from optimo_rt.model.terms import TermSpec
    from optimo_rt.ui.optimizer_panel import gui_optimizer_panel

    st = EditorState(fox_tail(), worker="thread")
    st.options = SolverOptions(max_evaluations=120)
    for _ in range(2):
        gui.frame(lambda: gui_optimizer_panel(st))  # the panel draws with no run and no terms
    st.set_terms((TermSpec("jerk", 2.0), TermSpec("range", 10.0, channel="tail_01.rot_y", lo=-0.4, hi=0.4)))
    assert st.document.undo_label() == "edit cost terms"
    st.optimize()
    settle(st)
    assert st.run is not None and st.run.session is not None
    names = st.run.session.term_names  # by name: the joint limits' term comes after the scene's own
    assert names.index("jerk") < names.index("range(tail_01.rot_y)")
    for _ in range(2):
        gui.frame(lambda: gui_optimizer_panel(st))  # and with a finished run and its terms
    st.undo()  # the optimization
    st.undo()  # the terms
    assert st.document.scene.settings.terms == ()


def test_a_large_rig_opens_with_one_joint_selected() -> None:
    from optimo_rt.model.builtin import skirt

    assert EditorState(waving(), worker="thread").view.selected == {
        "spine",
        "left_shoulder",
        "left_elbow",
        "right_shoulder",
        "right_elbow",
    }
    big = EditorState(skirt(), worker="thread")
    assert len(big.view.selected) == 1  # 25 animated joints: curves of one, "all" selects the rest


def test_the_heat_band_carries_the_viewports_torque_tint() -> None:
    st = EditorState(waving(), worker="thread")
    band = st.heat_band()
    assert band is not None
    n, joints = len(band.times), len(st.document.scene.rig.joints)
    assert band.joint_torque.shape == (n, joints)
    np.testing.assert_allclose(band.joint_torque.max(axis=0)[band.joint_torque.max(axis=0) > 0], 1.0)
