"""Issue 22 (the editor tells the truth on every screen) and issue 18 item 4 (steering never edits the
motion on its own), headless: each test fails on the editor before the fix."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from imgui_bundle import imgui

from optimo_rt.io.scenes import save_scene
from optimo_rt.model.builtin import fox_tail, waving
from optimo_rt.model.edits import handle_points, move_keys
from optimo_rt.model.scene import Kernel, Scene, Weights
from optimo_rt.solver.session import SolverOptions
from optimo_rt.ui import file_browser, files
from optimo_rt.ui.curve_editor import frame_format
from optimo_rt.ui.curve_view import unit_scale
from optimo_rt.ui.optimizer_panel import gui_optimizer_panel
from optimo_rt.ui.run_lifecycle import RunPhase
from optimo_rt.ui.run_view import STEER_SECONDS, OptimizerRun
from optimo_rt.ui.state import EditorState
from tests.ui.driver import Items
from tests.ui.headless import HeadlessImGui, menus_frame, optimized, settle_run, wait_until


def _nudge(st: EditorState, dv: float) -> None:
    """A hand edit: the second key of the first channel with two keys moves by ``dv`` (its unit)."""
    scene = st.document.scene
    ref = next(r for r in scene.channel_refs() if scene.channel(r).keys.shape[0] >= 2)
    moved, _ = move_keys(scene, {ref: [1]}, 0.0, {ref: dv})
    st.edit(moved, "move keys")


@pytest.fixture
def state_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    home = tmp_path / "state"
    monkeypatch.setenv("XDG_STATE_HOME", str(home))
    return home


def _panel(gui: HeadlessImGui, st: EditorState, items: Items) -> Callable[[], None]:
    def draw() -> None:
        items.clear()
        gui_optimizer_panel(st)
        st.end_frame(imgui.is_any_item_active())
        st.poll()

    for _ in range(3):
        gui.frame(draw)
    return draw


# -- 1. Save as on a built-in scene -----------------------------------------------------------------
def test_save_as_on_a_builtin_scene_proposes_its_name(
    tmp_path: Path, state_home: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    st = EditorState(fox_tail(), worker="thread")
    st.open(Path("builtin:waving"))
    assert st.doc.save_suggestion() == Path("waving.json")
    # after a crash: the autosave names no file for it, and the recovered document proposes the same
    _nudge(st, 0.1)
    assert st.autosave(force=True)
    monkeypatch.setattr(files, "_pid_alive", lambda pid: False)
    monkeypatch.setattr(files.os, "getpid", lambda: 999_999_999)
    (found,) = files.find_autosaves()
    raw = json.loads(found.file.read_text())
    assert raw["source"] is None  # not a cwd-relative "builtin:waving" file
    fresh = EditorState(fox_tail(), worker="thread")
    fresh.files.recover(found)
    fresh.new_document()
    assert fresh.doc.save_suggestion() == Path("waving.json")
    # an autosave written before the fix (its source a path ending in builtin:waving) recovers alike
    raw["source"] = str(tmp_path / "builtin:waving")
    found.file.write_text(json.dumps(raw))
    (old,) = files.find_autosaves()
    older = EditorState(fox_tail(), worker="thread")
    older.files.recover(old)
    older.new_document()
    assert older.doc.save_suggestion() == Path("waving.json") and older.doc.folder() is None


# -- 3. The frame field never rounds an off-frame key ------------------------------------------------
def test_the_frame_field_shows_an_off_frame_key_exactly_when_snapping() -> None:
    assert frame_format(True, np.array([30.63])) % 30.63 == "30.63"
    assert frame_format(True, np.array([30.0, 12.0])) % 30.0 == "30"
    assert frame_format(False, np.array([30.0])) % 30.0 == "30.00"


# -- 4 (issue 18). Steering never edits the motion on its own; one drag is one generation ------------
# (the drag before any run: tests/ui/test_document_files.py)
def test_one_drag_of_the_slider_during_a_run_is_one_new_generation(gui: HeadlessImGui) -> None:
    st = EditorState(fox_tail(), worker="thread")
    st.options = SolverOptions(max_evaluations=100_000)  # runs until stopped
    st.runs.clock = lambda: 0.0  # the drag is quicker than the throttle: its steps come at once
    items = Items()
    with items:
        draw = _panel(gui, st, items)
        st.optimize()
        run = st.run
        assert run is not None
        wait_until(lambda: run.status().evaluations >= 20)
        sent = _record_steering(run)
        x, y = items["##reg"]
        gui.drag(draw, (x - 200, y), (x - 60, y), steps=10)
        for _ in range(3):
            gui.frame(draw)
        wait_until(lambda: run.status().generation >= 1)  # the release's settings reached it
        for _ in range(3):
            gui.frame(draw)
        generation = run.status().generation
        st.stop_optimization()
    assert st.weights.regularization > 0
    assert sent == [st.weights]  # ten mouse steps: the run was steered once, with the last settings
    assert generation == 1  # one new generation


def _record_steering(run: OptimizerRun) -> list[Weights]:
    """The settings sent to ``run`` from now on (it still takes each)."""
    sent: list[Weights] = []
    real = run.set_weights

    def recording(weights: Weights) -> None:
        sent.append(weights)
        real(weights)

    run.set_weights = recording  # type: ignore[method-assign]
    return sent


def test_a_drag_longer_than_the_throttle_steers_during_it_and_on_release() -> None:
    st = EditorState(fox_tail(), worker="thread")
    step = STEER_SECONDS / 4  # the mouse moves every quarter of the throttle's interval
    now = [0.0]
    st.runs.clock = lambda: now[0]
    st.options = SolverOptions(max_evaluations=100_000)
    st.optimize()
    run = st.run
    assert run is not None
    wait_until(lambda: run.status().evaluations >= 5)
    sent = _record_steering(run)
    for k in range(1, 13):  # twelve mouse steps: three intervals of drag
        now[0] = step * k
        st.set_weights(Weights(regularization=k / 8))
        st.end_frame(any_item_active=True)
        st.poll()
    st.end_frame(any_item_active=False)  # released
    st.poll()
    st.stop_optimization()
    # the drag began at step 1: an interval later (step 5), another later (step 9), then the release's
    assert [w.regularization for w in sent] == [5 / 8, 9 / 8, 12 / 8]


def test_kernel_edits_outside_a_run_leave_the_motion_alone() -> None:
    st = optimized(fox_tail(), 60)
    assert st.runs.phase is RunPhase.SETTLED
    labels = st.document.undo_label()
    rig = st.document.scene.rig
    st.add_kernel(10.0)
    st.set_weights(replace(st.weights, kernels=(Kernel(14.0, 3.0),)))
    st.end_frame(any_item_active=False)
    st.poll()
    assert st.document.scene.rig is rig and st.run is not None and st.run.status().generation == 0
    st.undo()
    st.undo()
    assert st.document.undo_label() == labels


# -- 5. The Open browser lists BVH files -------------------------------------------------------------
def test_the_open_browser_lists_bvh_files_by_default(gui: HeadlessImGui, tmp_path: Path) -> None:
    (tmp_path / "walk.bvh").write_text("HIERARCHY\n")
    (tmp_path / "notes.txt").write_text("")
    browser = file_browser.FileBrowser(directory=tmp_path, use_native=False)
    browser.ask("open", "Open a scene", lambda p: None)
    with Items() as items:
        gui.frame(browser.gui)
        gui.frame(browser.gui)
    assert any("walk.bvh" in label for label in items.at)
    assert not any("notes.txt" in label for label in items.at)


# -- 6. Frame selected on one key ---------------------------------------------------------------------
def test_frame_selected_on_one_key_shows_its_handles_and_its_curve() -> None:
    st = EditorState(waving(), worker="thread")
    scene = st.document.scene
    ref = next(r for r in st.shown_channels() if scene.channel(r).keys.shape[0] >= 3)
    cv = st.view.curves
    cv.keys.select([(ref, 1)])
    cv.frame_selected(scene, [ref])
    assert cv.t_range is not None and cv.v_range is not None
    keys, scale = scene.channel(ref).keys, unit_scale(ref, cv.degrees)
    t_in, v_in, t_out, v_out = (float(a[0]) for a in handle_points(keys, np.array([1])))
    (t0, t1), (v0, v1) = cv.t_range, cv.v_range
    assert t0 <= t_in <= t_out <= t1
    assert v0 <= min(v_in, v_out) * scale and max(v_in, v_out) * scale <= v1
    # the curve's whole value range, sampled here on a grid of our own
    values = scene.channel(ref).evaluate(np.linspace(scene.min_frame, scene.max_frame, 1000))[0] * scale
    assert v1 - v0 >= 0.2 * float(np.ptp(values))


# -- 7. One heat-band scale per motion ----------------------------------------------------------------
def test_the_heat_band_scale_is_the_motions_whatever_the_kernels(tmp_path: Path) -> None:
    scene = waving()
    plain = EditorState(scene, worker="thread").heat_band()
    steered = replace(scene, settings=replace(scene.settings, weights=Weights(kernels=(Kernel(20.0, 4.0),))))
    path = tmp_path / "steered.json"
    save_scene(steered, path)
    opened = EditorState(fox_tail(), worker="thread")
    opened.open(path)
    band = opened.heat_band()
    assert plain is not None and band is not None
    assert band.scale == pytest.approx(plain.scale, rel=1e-9)
    np.testing.assert_allclose(band.knots, plain.knots, rtol=1e-9)
    assert band.original == pytest.approx(plain.original, rel=1e-9)


# -- 8. States that match the screen -----------------------------------------------------------------
def test_the_panel_gives_no_nan_at_a_runs_start(gui: HeadlessImGui) -> None:
    st = EditorState(fox_tail(), worker="thread")
    items = Items()
    with items:
        draw = _panel(gui, st, items)
        st.optimize()
        gui.frame(draw)  # the run is setting up: nothing evaluated yet
        texts = list(items.texts)
        st.stop_optimization()
        settle_run(st)
    assert not any("nan" in t for t in texts), texts


def test_after_revert_the_slider_stands_at_the_motion_before_the_run(gui: HeadlessImGui) -> None:
    st = optimized(fox_tail(), 200)
    run = st.run
    assert run is not None and st.runs.shown_index() not in (None, 0)
    st.revert()
    indices = run.iterate_indices(False)
    assert st.runs.shown_index() == 0 and int(indices[st.runs.slider_position(indices)]) == 0


def test_the_status_bar_drops_a_message_once_the_document_changes() -> None:
    st = optimized(fox_tail(), 200)
    assert st.status_message().startswith("optimized")
    _nudge(st, 0.05)
    assert st.status_message() == ""
    st.message = "saved tail.json"
    assert st.status_message() == "saved tail.json"
    _nudge(st, 0.05)
    assert st.status_message() == ""


def test_a_run_stopped_before_it_improved_says_it_was_stopped() -> None:
    st = EditorState(fox_tail(), worker="thread")
    st.optimize()
    st.stop_optimization()  # at once: before any improvement
    settle_run(st)
    assert st.document.undo_label() is None
    assert "stopped" in st.message and "no improvement" not in st.message
    note = st.runs.document_note()
    assert note is not None and "stopped" in note and "before the run" in note


def test_the_panel_gives_the_cost_of_the_motion_as_it_is_after_hand_edits(gui: HeadlessImGui) -> None:
    st = optimized(fox_tail(), 200)
    _nudge(st, 0.2)
    items = Items()
    with items:
        draw = _panel(gui, st, items)
        gui.frame(draw)
    band = st.heat_band()
    assert band is not None
    expected = _independent_total(st.document.scene)
    assert band.total == pytest.approx(expected, rel=1e-9)
    assert f"the motion as it is now: cost {expected:.5g}" in items.texts


def _independent_total(scene: Scene) -> float:
    """The scene's cost from an evaluator of its own (at the start of its own problem)."""
    from optimo_rt.solver.cost import Evaluator
    from optimo_rt.solver.problem import build_problem

    problem = build_problem(scene)
    return float(Evaluator(problem, scene.settings.weights).evaluate(problem.x0).total)


# -- 9. No undo step that changes nothing ------------------------------------------------------------
def test_a_kernel_dragged_away_and_back_adds_no_undo_step() -> None:
    st = EditorState(fox_tail(), worker="thread")
    st.add_kernel(10.0)
    added = st.document.scene
    for center in (11.0, 12.0, 11.0, 10.0):  # one drag: away, and back to where it began
        st.set_weights(replace(st.weights, kernels=(Kernel(center, 3.0),)))
        st.end_frame(any_item_active=True)
    st.end_frame(any_item_active=False)  # released
    assert st.document.undo_label() == "add kernel"  # no "move kernel" step
    assert st.document.scene is added  # the very document it began from (the panel's notes hold)
    st.undo()
    assert st.weights.kernels == ()


# -- 11. The range-limit term can be edited, and is added once --------------------------------------
def test_a_range_limit_is_added_once_and_its_bounds_are_edited(gui: HeadlessImGui) -> None:
    st = EditorState(fox_tail(), worker="thread")
    add = "+ range limit (current extent)"
    items = Items()
    with items:
        draw = _panel(gui, st, items)
        at = items[add]
        gui.click(draw, at)
        gui.frame(draw)
        assert items[add] == at  # the button stays where it was
        gui.click(draw, at)  # a second click: that curve has its limit already
        gui.frame(draw)
        (term,) = st.document.scene.settings.terms
        assert term.kind == "range"
        x, y = items["##lo0"]
        gui.drag(draw, (x, y), (x + 40, y), steps=4)  # the lower bound, dragged up
        for _ in range(2):
            gui.frame(draw)
    (edited,) = st.document.scene.settings.terms
    assert edited.channel == term.channel and edited.hi == term.hi
    assert term.lo < edited.lo <= edited.hi
    assert st.document.undo_label() == "tune cost term"  # one step for the drag
    st.undo()
    assert st.document.scene.settings.terms == (term,)


# -- 10. Restart is not where a missed Stop lands ------------------------------------------------------
def test_a_click_at_optimize_during_a_run_never_restarts_it(gui: HeadlessImGui) -> None:
    st = EditorState(fox_tail(), worker="thread")
    st.options = SolverOptions(max_evaluations=100_000)
    items = Items()
    with items:
        draw = _panel(gui, st, items)
        at = items["Optimize"]
        gui.click(draw, at)
        run = st.run
        assert run is not None
        wait_until(lambda: run.status().evaluations >= 20)
        gui.frame(draw)
        assert items["Optimize"] == at and "Restart" not in items
        gui.click(draw, at)  # the place of Optimize, beside Stop, during the run
        assert st.run is run and run.status().generation == 0 and st.runs.phase is RunPhase.RUNNING
        gui.click(draw, items["Stop"])
        settle_run(st)


# -- 13. The unreadable-autosave prompt stays in the window and can discard it ------------------------
def test_an_unreadable_autosave_is_shown_inside_the_window_and_can_be_discarded(
    gui: HeadlessImGui, tmp_path: Path, items: Items
) -> None:
    from optimo_rt.app import EditorApp
    from tests.ui.headless import SIZE

    left = tmp_path / "left.optimo-autosave"
    left.write_text("{ not json")
    error = "not a scene: " + "expected a value at line 1 column 3; " * 8  # a long reason
    st = EditorState(fox_tail(), worker="thread")
    app = EditorApp(
        st, None, [files.Autosave(left, None, "untitled (started earlier)", "12:00", None, error)]
    )
    for _ in range(3):
        gui.frame(app.show_gui)
    width = SIZE[0]
    shown = [box for text, box in items.text_boxes.items() if "cannot be read" in text]
    assert shown and all(0 <= x0 and x1 <= width for x0, _, x1, _ in shown)  # wrapped inside the window
    gui.click(app.show_gui, items["Discard"])  # offered for it too (it offered only "Later")
    assert not left.exists() and app.recovered == []


# -- 14. Recent files ----------------------------------------------------------------------------------
def test_recent_files_newest_first_without_the_gone_and_open_from_the_file_menu(
    items: Items, gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    from optimo_rt.app import EditorApp
    from optimo_rt.ui.recent import RECENT_MAX, recent, remember

    paths = [tmp_path / f"take{k}.json" for k in range(RECENT_MAX + 2)]
    for p in paths:
        save_scene(waving(), p)
    remember(paths[0])
    remember(paths[1])
    remember(paths[0])  # again: first, and once
    remember(Path("builtin:waving"))  # no file
    assert recent() == [paths[0].resolve(), paths[1].resolve()]
    paths[1].unlink()
    assert recent() == [paths[0].resolve()]  # a file no longer there is left out
    for p in paths[2:]:
        remember(p)
    assert recent() == [p.resolve() for p in reversed(paths[2:])][:RECENT_MAX]
    # File > Open recent lists them by name and opens one
    st = EditorState(fox_tail(), worker="thread")
    app = EditorApp(st)
    draw = menus_frame(app)

    for _ in range(2):
        gui.frame(draw)
    gui.click(draw, items["File"])
    gui.frame(draw)
    gui.click(draw, items["Open recent"])
    gui.frame(draw)
    newest = paths[-1]
    gui.click(draw, items[newest.name])
    wait_until(lambda: (gui.frame(draw), app.opening is None)[1])
    assert st.document.path == newest.resolve() and recent()[0] == newest.resolve()
