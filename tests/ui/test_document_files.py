"""The document side of the editor with no window: steering settings as document commands, files,
the in-app file browser, runs that change nothing, the heat band's scale, autosave and recovery."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from imgui_bundle import imgui

from optimo_rt.app import EditorApp
from optimo_rt.io.scenes import load_scene, save_scene
from optimo_rt.model.builtin import fox_tail, waving
from optimo_rt.model.scene import ChannelRef, Kernel, Scene, Weights
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions
from optimo_rt.ui import file_browser, files
from optimo_rt.ui.heat_band import HeatBandCache
from optimo_rt.ui.optimizer_panel import gui_optimizer_panel
from optimo_rt.ui.state import EditorState
from tests.conftest import paper_world
from tests.ui.driver import Items
from tests.ui.headless import HeadlessImGui, menus_frame, optimized, settle_run, wait_until


@pytest.fixture
def state_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    home = tmp_path / "state"
    monkeypatch.setenv("XDG_STATE_HOME", str(home))
    return home


def _crashed(monkeypatch: pytest.MonkeyPatch) -> None:
    """From here on the editors that wrote the autosaves count as gone (as after a crash)."""
    monkeypatch.setattr(files, "_pid_alive", lambda pid: False)
    monkeypatch.setattr(files.os, "getpid", lambda: 999_999_999)


def _panel(gui: HeadlessImGui, st: EditorState):  # type: ignore[no-untyped-def]
    def draw() -> None:
        gui_optimizer_panel(st)
        st.end_frame(imgui.is_any_item_active())

    for _ in range(3):
        gui.frame(draw)
    return draw


def test_kernel_edits_are_undoable_mark_dirty_autosave_and_recover(
    gui: HeadlessImGui, tmp_path: Path, state_home: Path, monkeypatch: pytest.MonkeyPatch, items: Items
) -> None:
    path = tmp_path / "tail.json"
    save_scene(fox_tail(), path)
    st = EditorState(load_scene(path), path, worker="thread")
    draw = _panel(gui, st)
    st.view.time = 12.0
    gui.click(draw, items["+ kernel at the current frame"])
    assert st.weights.kernels == (Kernel(12.0, 3.0),)
    assert st.document.undo_label() == "add kernel" and st.document.dirty
    # drag the kernel's centre: the drag previews, its release is one undo step
    x, y = items["##centre0"]
    gui.drag(draw, (x, y), (x + 60, y), steps=8)
    moved = st.weights.kernels[0].center
    assert moved > 12.0 + 1.0  # 60 px at 0.1 frame per px
    assert st.document.undo_label() == "move kernel"
    st.undo()
    assert st.weights.kernels == (Kernel(12.0, 3.0),)  # the whole drag was one step
    st.redo()
    assert st.weights.kernels[0].center == moved
    gui.frame(draw)
    gui.click(draw, items["##k0"])
    assert st.weights.kernels == () and st.document.undo_label() == "remove kernel"
    st.undo()
    assert st.weights.kernels[0].center == moved
    # the autosave holds the steering settings; recovering brings them back with the document
    assert st.autosave(force=True)
    _crashed(monkeypatch)
    (found,) = files.find_autosaves()
    assert found.document == path.resolve() and str(path.resolve()) in found.title
    assert found.scene is not None and found.scene.settings.weights == st.weights
    fresh = EditorState(waving(), worker="thread")
    fresh.files.recover(found)
    fresh.new_document()
    assert fresh.document.path == path.resolve() and fresh.document.dirty
    assert fresh.weights.kernels[0].center == moved
    fresh.undo()  # recovery is one step on top of the file as it is on disk
    assert fresh.weights.kernels == ()


def test_a_joint_weight_drag_is_one_step_committed_on_release() -> None:
    st = EditorState(waving(), worker="thread")
    for value in (1.0, 2.0, 4.0):  # what the hierarchy's slider sends while it is dragged
        st.set_weights(Weights(joint_regularization={"left_elbow": value}))
        st.end_frame(any_item_active=True)
    assert st.document.undo_label() is None and st.document.in_gesture
    st.end_frame(any_item_active=False)  # released
    assert st.document.undo_label() == "joint weight" and st.document.dirty
    assert dict(st.weights.joint_regularization) == {"left_elbow": 4.0}
    st.undo()
    assert dict(st.weights.joint_regularization) == {} and not st.document.dirty


def test_the_regularization_slider_outside_a_run_changes_only_the_document(
    gui: HeadlessImGui, items: Items
) -> None:
    """Issue 18 item 4: before any run a drag of the global slider is one undo step of the setting; the
    motion stays as it is (no run starts, nothing is adopted)."""
    st = EditorState(fox_tail(), worker="thread")
    st.options = SolverOptions(max_evaluations=150)
    before = st.weights.regularization  # the document's default
    rig = st.document.scene.rig
    draw = _panel(gui, st)
    x, y = items["##reg"]
    gui.drag(draw, (x - 200, y), (x - 120, y))
    for _ in range(5):
        gui.frame(draw)
    reg = st.weights.regularization
    assert reg != before and st.run is None
    assert st.document.scene.rig is rig  # the motion itself: untouched
    assert st.document.undo_label() == "regularization"
    st.undo()
    assert st.weights.regularization == before and st.document.undo_label() is None and not st.document.dirty


def test_a_run_that_changes_nothing_adds_no_undo_step() -> None:
    st = EditorState(fox_tail(), worker="thread")
    st.options = SolverOptions(max_evaluations=1)  # the start is all it evaluates: no improvement
    st.optimize()
    settle_run(st)
    run = st.run
    assert run is not None and run.status().evaluations >= 1
    assert st.document.undo_label() is None and not st.document.dirty
    assert "no improvement" in st.message


def test_optimizing_a_converged_result_again_adds_no_undo_step() -> None:
    # the paper's world: with regularization each run is held near its own start, so a second run
    # from a result finds more (0.89 then 0.96 of its start under the defaults)
    st = EditorState(paper_world(fox_tail()), worker="thread")
    st.optimize()
    settle_run(st)
    assert st.document.undo_label() == "optimize" and st.run is not None and st.run.status().improved
    result = st.document.scene
    st.document.mark_saved()  # as if saved: the second run must leave it clean
    st.optimize()  # from the optimum: the session finds nothing better than the stop tolerance
    settle_run(st)
    status = st.run.status()
    assert status.stopped_reason == "no_improvement" and not status.improved
    assert st.document.scene is result and not st.document.dirty
    st.undo()
    assert st.document.undo_label() is None  # one step only: the first run's


def test_adopting_the_start_adds_no_undo_step() -> None:
    st = optimized(fox_tail(), 100)
    st.undo()  # back to the motion the run began from
    assert st.document.undo_label() is None
    st.runs.scrub = 0  # iterate 0: the start itself
    st.adopt()
    assert st.document.undo_label() is None and not st.document.dirty and "nothing changed" in st.message


def test_the_heat_band_has_one_scale_for_preview_and_adopted_iterate() -> None:
    scene = waving()
    st = EditorState(scene, worker="thread")
    before = st.heat_band()
    # the scale: the original motion's peak torque cost per sample
    peak = _peak_torque_cost(scene)
    assert before is not None and before.scale == pytest.approx(peak)
    st.options = SolverOptions(max_evaluations=400)
    st.optimize()
    settle_run(st)
    indices = st.run.iterate_indices(False)  # type: ignore[union-attr]
    st.runs.scrub = len(indices) - 2
    previewed = st.heat_band()
    assert previewed is not None and previewed.scale == pytest.approx(peak)
    assert previewed.cost.max() < 0.9 * peak  # the optimizer's work shows: a cooler band
    st.adopt()
    adopted = st.heat_band()
    assert adopted is not None and adopted.scale == previewed.scale
    np.testing.assert_allclose(adopted.cost, previewed.cost, rtol=1e-9, atol=1e-12)
    # the document's band, evaluated from the adopted scene by a cache of its own: the same numbers
    document = HeatBandCache(scene).band(st.document.scene, st.weights)
    assert document is not None
    np.testing.assert_allclose(adopted.cost, document.cost, rtol=1e-9, atol=1e-12)
    # and a saved, optimized scene reopened keeps the scale of its original motion
    reopened = EditorState(st.document.scene, worker="thread")
    assert reopened.heat.scale == pytest.approx(peak)


def _peak_torque_cost(scene: Scene) -> float:
    """max over the display cells of the mean of w(t) |tau(t)|^2 for the scene's own motion, from an
    evaluator of its own."""
    problem = build_problem(scene)
    result = Evaluator(problem, scene.settings.weights).evaluate(problem.x0)
    return float(result.quadrature.display(result.weight * result.sample_cost).max())


def _app(st: EditorState, directory: Path) -> EditorApp:
    app = EditorApp(st)
    app.browser.use_native = False  # as on a desktop with no zenity / kdialog
    app.browser.directory = directory
    app.exit_app = lambda: None  # type: ignore[method-assign]
    return app


def _opened(app: EditorApp) -> None:
    """The file being opened on its thread (ui/open_progress.py) read and made the document."""
    assert app.opening is not None and app.opening.wait(60)
    app.poll_opening()


def _edited_in_menus(gui: HeadlessImGui, tmp_path: Path) -> tuple[EditorState, EditorApp, Callable[[], None]]:
    """The fox tail with one unsaved edit, in the editor's menu-bar frame, drawn a few frames."""
    st = EditorState(fox_tail(), worker="thread")
    st.edit(_edited(st.document.scene), "edit")
    app = _app(st, tmp_path)
    draw = menus_frame(app)
    for _ in range(3):
        gui.frame(draw)
    return st, app, draw


def _pick(gui: HeadlessImGui, draw: Callable[[], None], items: Items, *labels: str) -> None:
    """Click through a menu: each label in turn, a frame between."""
    for k, label in enumerate(labels):
        if k:
            gui.frame(draw)
        gui.click(draw, items[label])


def _ref(scene: Scene) -> ChannelRef:
    """The scene's first animated channel."""
    return next(r for r in scene.channel_refs() if len(scene.channel(r).keys) >= 2)


def _edited(scene: Scene) -> Scene:
    ref = _ref(scene)
    keys = scene.channel(ref).keys.copy()
    keys[1, 1] += 0.3
    return scene.with_channel(ref, scene.channel(ref).with_keys(keys))


def test_open_with_unsaved_changes_asks_first(
    items: Items, gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    other = tmp_path / "waving.json"
    save_scene(waving(), other)
    st = EditorState(fox_tail(), worker="thread")
    st.edit(_edited(st.document.scene), "edit")
    app = _app(st, tmp_path)
    draw = app.show_gui
    gui.frame(draw)
    gui.key(draw, imgui.Key.o, mods=("ctrl",))  # Ctrl+O
    assert app.unsaved_then is not None and not app.browser.active  # it asks before it browses
    gui.frame(draw)
    gui.click(draw, items["Cancel"])
    assert st.document.undo_label() == "edit" and not app.browser.active  # nothing lost
    gui.key(draw, imgui.Key.o, mods=("ctrl",))
    gui.frame(draw)
    gui.click(draw, items["Discard changes"])
    assert app.browser.active and app.browser.request is not None and app.browser.request.mode == "open"
    st.view.curves.t_range = (100.0, 200.0)  # the animator had zoomed the old scene's curves
    gui.click(draw, items["waving.json"])
    gui.click(draw, items["Open"])
    assert not app.browser.active
    _opened(app)
    assert st.document.path == other and st.document.scene.name == waving().name
    assert st.document.undo_label() is None and not st.document.dirty  # its own history
    assert st.view.curves.t_range is None  # the curve view frames the new scene on its next draw
    assert st.view.time == st.document.scene.min_frame


def test_save_with_no_native_dialog_saves_through_the_in_app_browser(
    items: Items, gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    st = EditorState(fox_tail(), worker="thread")  # untitled
    st.edit(_edited(st.document.scene), "edit")
    app = _app(st, tmp_path)
    draw = app.show_gui
    gui.frame(draw)
    gui.key(draw, imgui.Key.s, mods=("ctrl",))
    assert app.browser.active and app.browser.request is not None and app.browser.request.mode == "save"
    gui.frame(draw)
    gui.key(draw, imgui.Key.a, mods=("ctrl",))  # the field has focus and the suggested name: replace it
    gui.type_text(draw, "missing/take.json")  # then Enter
    assert app.browser.active and "no such folder" in app.browser.error  # shown, not swallowed
    gui.click(draw, items["##path"])
    gui.key(draw, imgui.Key.a, mods=("ctrl",))
    gui.type_text(draw, "take2")  # no extension: the scene format's is added
    target = tmp_path / "take2.json"
    assert not app.browser.active and target.is_file()
    assert st.document.path == target and not st.document.dirty
    saved = json.loads(target.read_text())  # a third party's view of the file: plain JSON
    assert saved["format"] == "optimo-rt-scene"
    reread = load_scene(target)
    ref = ChannelRef("joint", 0, 1)
    np.testing.assert_array_equal(reread.channel(ref).keys, st.document.scene.channel(ref).keys)


def test_the_close_prompts_save_saves_then_quits(
    items: Items, gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    st = EditorState(fox_tail(), worker="thread")
    st.edit(_edited(st.document.scene), "edit")
    app = _app(st, tmp_path)
    draw = app.show_gui
    gui.frame(draw)
    assert app.confirm_exit() is False  # the window stays: the prompt asks
    gui.frame(draw)
    gui.frame(draw)
    gui.click(draw, items["Save"])
    assert app.browser.active and not app.quitting
    gui.key(draw, imgui.Key.a, mods=("ctrl",))
    gui.type_text(draw, "closing.json")  # and Enter
    assert (tmp_path / "closing.json").is_file() and app.quitting and app.confirm_exit()


def test_recovery_with_two_scenes_and_two_editors(
    tmp_path: Path, state_home: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    save_scene(fox_tail(), a)
    save_scene(waving(), b)
    editor_a = EditorState(load_scene(a), a, worker="thread")
    editor_b = EditorState(load_scene(b), b, worker="thread")
    editor_a.edit(_edited(editor_a.document.scene), "edit a")
    editor_b.edit(_edited(editor_b.document.scene), "edit b")
    editor_b.edit(_edited(editor_b.document.scene), "edit b again")
    assert editor_a.autosave(force=True) and editor_b.autosave(force=True)
    # side by side: one autosave each, and neither is offered while its editor runs
    assert len(list(files.autosave_dir().glob("*" + files.AUTOSAVE_SUFFIX))) == 2
    assert files.find_autosaves() == []
    # an undo reaches the autosave: it holds the document as it is now
    editor_b.undo()
    editor_b.autosave(force=True)
    wanted_b = editor_b.document.scene
    # a third file, unreadable, is reported and kept
    broken = files.autosave_dir() / f"c-0123456789-12345{files.AUTOSAVE_SUFFIX}"
    broken.write_text('{"format": "optimo-rt-autosave", "scene": {"format": "optimo-rt"')
    _crashed(monkeypatch)
    found = {f.file.name: f for f in files.find_autosaves()}
    assert len(found) == 3
    by_doc = {f.document: f for f in found.values() if f.scene is not None}
    assert set(by_doc) == {a.resolve(), b.resolve()}
    assert str(a.resolve()) in by_doc[a.resolve()].title and str(b.resolve()) in by_doc[b.resolve()].title
    bad = found[broken.name]
    assert bad.scene is None and "malformed JSON" in bad.error and broken.exists()
    ref = _ref(wanted_b)
    got_b = by_doc[b.resolve()].scene
    assert got_b is not None
    np.testing.assert_array_equal(got_b.channel(ref).keys, wanted_b.channel(ref).keys)
    # open B, recover A's autosave: the editor now holds A (its path), so Save writes A, never B
    editor = EditorState(load_scene(b), b, worker="thread")
    b_before = b.read_text()
    editor.view.time = 30.0
    editor.files.recover(by_doc[a.resolve()])
    editor.new_document()
    assert editor.document.path == a.resolve() and editor.document.dirty
    assert editor.view.time == editor.document.scene.min_frame  # every panel shows the recovered scene
    assert editor.view.selected == {"tail_01", "tail_02", "tail_03"}  # the recovered rig's joints
    assert editor.heat.scale == EditorState(fox_tail(), worker="thread").heat.scale
    editor.save()
    assert b.read_text() == b_before
    ref_a = _ref(fox_tail())
    np.testing.assert_array_equal(load_scene(a).channel(ref_a).keys, _edited(fox_tail()).channel(ref_a).keys)
    assert broken.exists()  # never deleted


def test_an_autosave_is_removed_when_the_document_is_back_to_its_file(
    tmp_path: Path, state_home: Path
) -> None:
    path = tmp_path / "tail.json"
    save_scene(fox_tail(), path)
    st = EditorState(load_scene(path), path, worker="thread")
    st.edit(_edited(st.document.scene), "edit")
    assert st.autosave(force=True)
    own = st.files.autosave_file()
    assert own.exists()
    st.undo()  # back to the file on disk: nothing to recover
    st.autosave(force=True)
    assert not own.exists()


def test_esc_closes_a_menu_and_the_next_click_is_not_swallowed(
    gui: HeadlessImGui, tmp_path: Path, state_home: Path, items: Items
) -> None:
    st = EditorState(fox_tail(), worker="thread")
    app = _app(st, tmp_path)
    menu: dict[str, tuple[float, float]] = {}

    def draw() -> None:
        gui_optimizer_panel(st)
        imgui.set_next_window_pos(imgui.ImVec2(500, 300))
        imgui.set_next_window_size(imgui.ImVec2(400, 300))
        imgui.begin("menus", None, imgui.WindowFlags_.menu_bar)  # the menus, as the editor's menu bar
        if imgui.begin_menu_bar():
            app.show_menus()
            lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()  # the last menu: Display
            menu["display"] = ((lo.x + hi.x) / 2, (lo.y + hi.y) / 2)
            imgui.end_menu_bar()
        imgui.end()
        app.show_gui()

    for _ in range(3):
        gui.frame(draw)
    any_popup = imgui.PopupFlags_.any_popup_id | imgui.PopupFlags_.any_popup_level

    def menu_open() -> bool:
        flag = False

        def probe() -> None:
            nonlocal flag
            draw()
            flag = imgui.is_popup_open("", any_popup)

        gui.frame(probe)
        return flag

    gui.click(draw, menu["display"])
    assert menu_open()
    gui.key(draw, imgui.Key.escape)
    assert not menu_open()
    gui.click(draw, items["+ kernel at the current frame"])
    assert len(st.weights.kernels) == 1  # the first click did its job


def test_the_ui_thread_never_waits_for_the_worker(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    import threading

    from optimo_rt.ui import run_view

    gate = threading.Event()
    waits: list[float] = []
    real = run_view.ThreadSession

    class HeldSession(real):  # type: ignore[misc, valid-type]
        """A worker whose MuJoCo setup takes as long as the test wants; records every wait on it."""

        def __init__(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
            assert threading.current_thread() is not threading.main_thread()  # built off the UI thread
            gate.wait(60)
            super().__init__(*args, **kwargs)

        def finished(self, timeout: float = 0.0) -> bool:
            if threading.current_thread() is threading.main_thread():
                waits.append(timeout)
            return bool(super().finished(timeout))

        def ended(self, timeout: float = 0.0) -> bool:
            if threading.current_thread() is threading.main_thread():
                waits.append(timeout)
            return bool(super().ended(timeout))

    monkeypatch.setattr(run_view, "ThreadSession", HeldSession)
    st = EditorState(waving(), worker="thread")
    st.options = SolverOptions(algorithm="bobyqa")  # long enough to act on while it runs (Auto: LM, tens)
    draw = _panel(gui, st)
    st.optimize()  # returns while the run is still being set up
    run = st.run
    assert run is not None and not run.ready and run.status().state == "running"
    gui.frame(draw)  # the panel draws meanwhile ("setting up")
    st.poll()
    gate.set()
    wait_until(lambda: run.ready)
    wait_until(lambda: run.status().evaluations >= 50)
    st.stop_optimization()  # returns at once; the result lands on a later frame
    wait_until(lambda: run.session is not None and run.session.finished())
    st.poll()
    assert st.document.undo_label() == "optimize"
    st.optimize()  # the old run closes on its own thread
    st.undo()  # cancels the new, live one
    st.close_run()
    assert waits and all(t == 0.0 for t in waits)  # the editor only ever asked, never waited


def test_after_adopt_the_slider_and_status_show_the_adopted_iterate(gui: HeadlessImGui, items: Items) -> None:
    st = optimized(fox_tail(), 200)
    run = st.run
    assert run is not None
    indices = run.iterate_indices(False)
    st.runs.scrub = 1
    chosen = int(indices[1])
    st.adopt()
    assert st.runs.scrub is None and st.runs.shown_index() == chosen
    assert st.runs.slider_position(indices) == 1  # not the latest: the one the document holds
    assert st.message.startswith(f"adopted iterate {chosen}")

    def draw() -> None:  # a narrow panel: the "live" button stays beside the slider, inside it
        imgui.begin_child("narrow", imgui.ImVec2(280, 680))
        gui_optimizer_panel(st)
        imgui.end_child()

    for _ in range(3):
        gui.frame(draw)
    live_x, live_y = items["live"]
    scrub_x, scrub_y = items["##scrub"]
    assert scrub_x < live_x < 280 and abs(live_y - scrub_y) < 4


def test_import_warnings_are_shown_in_the_window(
    gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    from optimo_rt.io.gltf import scene_from_gltf
    from tests.conftest import shared_file

    fox = shared_file("gltf/Fox/glTF-Binary/Fox.glb")
    _, expected = scene_from_gltf(str(fox), None)  # what the importer itself reports
    assert expected
    st = EditorState(fox_tail(), worker="thread")
    app = _app(st, tmp_path)
    st.open(fox)
    # each note names the file once (the importer's own lines begin with the path it read)
    assert st.notes[: len(expected)] == [f"Fox.glb: {w.removeprefix(f'{fox}: ')}" for w in expected]
    assert all(note.count("Fox.glb") == 1 for note in st.notes)
    assert len(st.notes) == len(expected) + 1 and "Edit > Reduce keys" in st.notes[-1]  # a key every frame
    assert "import warning" in st.message
    shown: list[bool] = []

    def draw() -> None:
        app.show_gui()
        shown.append(imgui.is_popup_open("Notes"))

    for _ in range(3):
        gui.frame(draw)
    assert shown[-1]  # a prompt lists them until the animator dismisses it


def test_an_edit_during_a_run_is_two_steps_the_run_as_drawn_then_the_edit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from optimo_rt.ui import run_view

    monkeypatch.setattr(run_view, "FOLLOW_SECONDS", 0.0)  # the view catches up with every new best
    st = EditorState(waving(), worker="thread")
    st.options = SolverOptions(algorithm="bobyqa")  # long enough to act on while it runs (Auto: LM, tens)
    before = st.document.scene
    st.optimize()
    run = st.run
    assert run is not None
    wait_until(lambda: run.status().evaluations >= 150)
    drawn = st.shown_scene()  # what the curve editor drew this frame, and edits
    drawn_index = st.shown()[1]
    assert drawn_index is not None
    wait_until(lambda: (b := run.best()) is not None and b.index != drawn_index.index)  # the run moved on
    st.preview_edit(_edited(drawn), "move key")
    st.end_frame(any_item_active=False)
    assert st.document.undo_label() == "move key"
    st.undo()
    assert st.document.undo_label() == "optimize"
    for r in st.document.scene.channel_refs():  # the run's step is the motion that was on screen
        np.testing.assert_array_equal(st.document.scene.channel(r).keys, drawn.channel(r).keys)
    st.undo()
    assert st.document.scene is before
    assert run.finished(60)
    st.poll()
    assert st.document.scene is before  # the stopped run is not adopted over the animator's choice


_NATIVE_DIALOG_SCRIPT = """
import json, sys
from pathlib import Path
from optimo_rt.ui.file_browser import FileBrowser, native_dialogs_available
from tests.ui.headless import HeadlessImGui, settle_run, wait_until
assert native_dialogs_available()
gui = HeadlessImGui()
browser = FileBrowser()
chosen = []
browser.ask("save", "Save the scene", chosen.append, Path(sys.argv[1]) / "scene.json")
frames = 0
while browser.active and frames < 5_000_000:  # (a bound, not a time limit: a broken dialog ends it)
    gui.frame(browser.gui)  # the editor keeps drawing while the dialog is up
    frames += 1
print(json.dumps({"chosen": [str(c) for c in chosen], "frames": frames}))
"""


def test_a_native_dialog_is_used_where_one_exists_and_never_blocks_a_frame(tmp_path: Path) -> None:
    import subprocess
    import sys

    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    answer = tmp_path / "picked.json"
    fake = bin_dir / "zenity"  # a stand-in for the desktop's dialog: answers after a while
    fake.write_text(f"#!/bin/sh\nsleep 0.3\necho {answer}\n")
    fake.chmod(0o755)
    root = Path(__file__).resolve().parents[2]
    env = {k: v for k, v in os.environ.items() if k != "OPTIMO_RT_NO_NATIVE_DIALOGS"}
    env.update(PATH=f"{bin_dir}:{os.environ.get('PATH', '')}", PYTHONPATH=str(root))
    # its own process: the dialog library looks for zenity once per process, so an earlier test's
    # search (without the stand-in on PATH) must not decide this one
    proc = subprocess.run(
        [sys.executable, "-c", _NATIVE_DIALOG_SCRIPT, str(tmp_path)],
        capture_output=True, text=True, env=env, cwd=root, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["chosen"] == [str(answer)] and out["frames"] > 1


def test_file_open_built_in_asks_about_unsaved_changes_then_opens_the_scene(
    items: Items, gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    from optimo_rt.model.builtin import conductor

    st, app, draw = _edited_in_menus(gui, tmp_path)
    _pick(gui, draw, items, "File", "Open built-in", "conductor")
    assert app.unsaved_then is not None and st.document.undo_label() == "edit"  # it asks first
    gui.frame(draw)
    gui.click(draw, items["Discard changes"])
    _opened(app)
    expected = conductor()
    assert st.document.scene.name == expected.name and st.document.path is None  # Save asks for a name
    assert sorted(r.label(expected.rig) for r in expected.channel_refs()) == sorted(
        r.label(st.document.scene.rig) for r in st.document.scene.channel_refs()
    )
    assert st.document.undo_label() is None and not st.document.dirty


def test_the_in_app_open_browser_takes_a_builtin_name(
    items: Items, gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    from optimo_rt.model.builtin import skirt

    st = EditorState(fox_tail(), worker="thread")
    app = _app(st, tmp_path)
    draw = app.show_gui
    gui.frame(draw)
    gui.key(draw, imgui.Key.o, mods=("ctrl",))
    assert app.browser.active
    gui.type_text(draw, "builtin:nosuch")
    assert app.browser.active and "no such built-in scene" in app.browser.error
    gui.click(draw, items["Cancel"])
    assert not app.browser.active
    gui.key(draw, imgui.Key.o, mods=("ctrl",))
    gui.type_text(draw, "builtin:skirt")
    _opened(app)
    assert not app.browser.active and not app.error
    assert st.document.scene.name == skirt().name and st.document.path is None


def test_import_notes_can_be_read_again_after_the_prompt_is_dismissed(
    items: Items, gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    from optimo_rt.io.gltf import scene_from_gltf
    from tests.conftest import shared_file

    fox = shared_file("gltf/Fox/glTF-Binary/Fox.glb")
    from optimo_rt.model.key_reduction import reduction_hint

    imported, warnings = scene_from_gltf(str(fox), None)  # what the importer itself reports
    expected = [f"Fox.glb: {w.removeprefix(f'{fox}: ')}" for w in [*warnings, reduction_hint(imported)]]
    assert len(expected) >= 2 and any("centimetres" in w for w in expected)
    st = EditorState(fox_tail(), worker="thread")
    app = _app(st, tmp_path)
    st.open(fox)
    menus = menus_frame(app)

    def draw() -> None:
        menus()
        imgui.set_next_window_pos(imgui.ImVec2(0, 650))
        imgui.set_next_window_size(imgui.ImVec2(1000, 50))
        imgui.begin("status")  # the status bar's line
        app.show_status()
        imgui.end()

    def notes_open() -> bool:
        seen: list[bool] = []
        gui.frame(lambda: (draw(), seen.append(imgui.is_popup_open("Notes"))))
        return seen[0]

    for _ in range(3):
        gui.frame(draw)
    assert notes_open()
    gui.click(draw, items["OK"])
    assert not notes_open() and st.notes == []  # dismissed...
    assert st.import_notes == expected  # ...but kept
    gui.click(draw, items["Display"])
    gui.frame(draw)
    gui.click(draw, items[f"Import notes ({len(expected)})"])
    assert notes_open() and st.notes == expected  # Display > Import notes shows them again
    gui.click(draw, items["OK"])
    assert not notes_open()
    gui.click(draw, items[f"{len(expected)} import note(s)"])
    assert notes_open() and st.notes == expected  # and so does the status bar's notes button
    gui.click(draw, items["OK"])
    app.open_builtin("waving")  # a document's notes are its own: opening another drops them
    _opened(app)
    assert st.document.scene.name == waving().name and st.import_notes == []


def test_esc_in_the_filter_dropdown_closes_only_the_dropdown(
    items: Items, gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    st = EditorState(fox_tail(), worker="thread")
    app = _app(st, tmp_path)
    draw = app.show_gui
    gui.frame(draw)
    gui.key(draw, imgui.Key.o, mods=("ctrl",))
    gui.frame(draw)
    assert app.browser.active
    gui.click(draw, items["##filter"])
    items.clear()
    gui.frame(draw)
    filters = [label for label, _ in file_browser.OPEN_FILTERS]
    assert all(label in items for label in filters)  # the dropdown lists the filters
    gui.key(draw, imgui.Key.escape)
    items.clear()
    gui.frame(draw)
    assert app.browser.active  # the dialog stays
    assert not any(label in items for label in filters)  # the dropdown went
    gui.key(draw, imgui.Key.escape)  # a second Esc cancels the dialog
    assert not app.browser.active


def test_a_recovery_prompt_and_import_notes_come_one_after_the_other(
    items: Items, gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    """A crash's autosave and a file's import notes at start-up: the recovery prompt first, then the
    notes; each takes its clicks (both opened in one frame, they displaced each other and the window
    took no input)."""
    st = EditorState(fox_tail(), worker="thread")
    app = _app(st, tmp_path)
    left = tmp_path / "left.optimo-autosave"
    app.recovered = [files.Autosave(left, None, "untitled (started earlier)", "12:00", waving())]
    st.notes = ["Fox.glb: translation channels held at rest"]
    draw = app.show_gui

    def open_popups() -> list[str]:
        seen: list[str] = []
        gui.frame(
            lambda: (draw(), seen.extend(n for n in ("Recover work", "Notes") if imgui.is_popup_open(n)))
        )
        return seen

    for _ in range(3):
        assert open_popups() == ["Recover work"]
    gui.click(draw, items["Later (keep them)"])
    assert app.recovered == []
    gui.frame(draw)
    assert open_popups() == ["Notes"]
    gui.click(draw, items["OK"])
    assert open_popups() == [] and st.notes == []


def test_autosaves_of_unsaved_imports_are_named_by_their_scenes(
    tmp_path: Path, state_home: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two documents without a native file (an import, a new scene): the recovery prompt tells them
    apart by their scenes' names (both were "untitled (started ...)")."""
    editors = [EditorState(fox_tail(), worker="thread"), EditorState(waving(), worker="thread")]
    for editor in editors:
        editor.edit(_edited(editor.document.scene), "edit")
        assert editor.autosave(force=True)
    _crashed(monkeypatch)
    titles = sorted(f.title for f in files.find_autosaves())
    assert len(titles) == 2 and titles[0] != titles[1]
    for editor in editors:
        assert sum(editor.document.scene.name in t for t in titles) == 1
    assert all(t.startswith("untitled: ") for t in titles)


def test_recovery_drops_the_import_notes_of_the_file_it_replaces(
    gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    """Open a file with import notes, then recover another document: the notes were the replaced file's
    (the tester saw the Fox's warnings over the recovered stick figure)."""
    st = EditorState(fox_tail(), worker="thread")
    app = _app(st, tmp_path)
    st.import_notes = ["Fox.glb: translation channels held at rest"]
    st.notes = [*st.import_notes, "another message"]
    app._recover(files.Autosave(tmp_path / "w.optimo-autosave", None, "untitled: waving", "12:00", waving()))
    assert st.document.scene.name == waving().name
    assert st.import_notes == [] and st.notes == ["another message"]


def test_save_as_on_a_recovered_import_starts_beside_the_imported_file(
    gui: HeadlessImGui, tmp_path: Path, state_home: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An import has no file of its own: Save as proposes its name as a scene, in its folder; after a
    crash, the recovered work still knows where it was imported from (not the working folder)."""
    from tests.conftest import shared_file

    stick = shared_file("optimo-scenes/scene-stick-figure.json")  # OptiMo's format: an import
    work = tmp_path / "elsewhere"
    work.mkdir()
    monkeypatch.chdir(work)
    st = EditorState(fox_tail(), worker="thread")
    st.open(stick)
    assert st.document.path is None  # Save never overwrites the imported file
    app = _app(st, work)
    app.save(as_new=True)
    assert (
        app.browser.directory == stick.parent.resolve()
        and app.browser.text == "scene-stick-figure-optimo-rt.json"
    )  # not the import itself
    app.browser.request = None
    st.edit(_edited(st.document.scene), "edit")
    assert st.autosave(force=True)
    _crashed(monkeypatch)
    found = [
        f for f in files.find_autosaves() if f.scene is not None and f.scene.name == st.document.scene.name
    ]
    assert len(found) == 1
    again = EditorState(waving(), worker="thread")  # a new editor, its browser in the working folder
    app = _app(again, work)
    app._recover(found[0])
    assert again.document.scene.name == st.document.scene.name and again.document.dirty
    app.save(as_new=True)
    assert app.browser.directory == stick.parent.resolve()
    assert app.browser.text == "scene-stick-figure-optimo-rt.json"  # not the import itself


def test_save_as_suggests_an_imports_name_as_a_scene_beside_it(tmp_path: Path) -> None:
    from optimo_rt.ui.document_controller import DocumentController

    glb, optimo, own = tmp_path / "Fox.glb", tmp_path / "take.json", tmp_path / "mine.json"
    assert DocumentController(waving(), None, glb).save_suggestion() == tmp_path / "Fox.json"
    assert DocumentController(waving(), None, optimo).save_suggestion() == tmp_path / "take-optimo-rt.json"
    assert DocumentController(waving(), own).save_suggestion() == own  # its own file
    assert DocumentController(waving()).save_suggestion() == Path(f"{waving().name}.json")


def test_file_new_asks_about_unsaved_changes_then_gives_an_untitled_default_scene(
    items: Items, gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    st, app, draw = _edited_in_menus(gui, tmp_path)
    _pick(gui, draw, items, "File", "New")
    assert app.unsaved_then is not None and st.document.undo_label() == "edit"  # it asks first
    gui.frame(draw)
    gui.click(draw, items["Cancel"])
    assert st.document.undo_label() == "edit" and st.document.dirty  # Cancel keeps the work
    _pick(gui, draw, items, "File", "New")
    gui.frame(draw)
    gui.click(draw, items["Discard changes"])
    expected = waving()  # the default character, as a fresh launch has it
    doc = st.document
    assert doc.scene.name == "untitled" and doc.path is None and not doc.dirty and doc.undo_label() is None
    assert [r.label(expected.rig) for r in expected.channel_refs()] == [
        r.label(doc.scene.rig) for r in doc.scene.channel_refs()
    ]
    assert st.doc.save_suggestion() == Path("untitled.json") and st.doc.folder() is None
    assert st.view.time == expected.min_frame and st.run is None
    # a saved (clean) document: Ctrl+N makes the new scene at once, no prompt
    save_scene(fox_tail(), tmp_path / "fox.json")
    st.open(tmp_path / "fox.json")
    gui.frame(draw)
    gui.key(draw, imgui.Key.n, mods=("ctrl",))
    assert app.unsaved_then is None and st.document.scene.name == "untitled" and st.document.path is None


def test_file_animation_chooses_another_of_a_gltfs_animations(
    items: Items, gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    import pygltflib

    from optimo_rt.io.gltf import scene_from_gltf
    from tests.conftest import shared_file

    fox = shared_file("gltf/Fox/glTF-Binary/Fox.glb")
    names = [a.name for a in pygltflib.GLTF2().load(str(fox)).animations]  # the file's, read by pygltflib
    assert names == ["Survey", "Walk", "Run"]
    st = EditorState(fox_tail(), worker="thread")
    app = _app(st, tmp_path)
    draw = menus_frame(app)
    gui.frame(draw)
    gui.click(draw, items["File"])
    gui.frame(draw)
    assert "Animation" in items  # the menu is there, but greyed: the fox tail has no animations to choose
    gui.click(draw, items["Animation"])
    gui.frame(draw)
    assert "Walk" not in items
    gui.key(draw, imgui.Key.escape)
    app.open_path(fox)
    _opened(app)
    assert st.animations.names == tuple(names) and st.animations.chosen == "Survey"  # the first
    assert "animation 'Survey' of 3" in st.message
    st.edit(_edited(st.document.scene), "edit")
    for _ in range(2):
        gui.frame(draw)
    gui.click(draw, items["OK"])  # the import notes' prompt, read
    gui.click(draw, items["File"])
    gui.frame(draw)
    gui.click(draw, items["Animation"])
    gui.frame(draw)
    assert all(n in items for n in names)
    gui.click(draw, items["Walk"])
    assert app.unsaved_then is not None and app.opening is None  # unsaved changes: it asks first
    gui.frame(draw)
    gui.click(draw, items["Discard changes"])
    _opened(app)
    walk, _ = scene_from_gltf(str(fox), "Walk")  # the importer's reading of that animation
    doc = st.document.scene
    assert st.animations.chosen == "Walk" and not st.document.dirty and st.document.undo_label() is None
    assert (doc.min_frame, doc.max_frame) == (walk.min_frame, walk.max_frame)
    ref = next(r for r in walk.channel_refs() if walk.channel(r).animated)
    np.testing.assert_array_equal(doc.channel(ref).keys, walk.channel(ref).keys)
    survey, _ = scene_from_gltf(str(fox), "Survey")
    assert (survey.min_frame, survey.max_frame) != (walk.min_frame, walk.max_frame)  # another motion


def test_the_animation_chosen_at_launch_is_the_one_the_menu_checks(state_home: Path) -> None:
    from optimo_rt.cli import build_parser, editor_window
    from tests.conftest import shared_file

    fox = shared_file("gltf/Fox/glTF-Binary/Fox.glb")
    window = editor_window(
        build_parser().parse_args(["gui", str(fox), "--animation", "Run", "--frames", "1"])
    )
    animations = window.app.state.animations
    assert animations.chosen == "Run" and animations.names == ("Survey", "Walk", "Run")
    assert animations.source == fox.resolve()
    window.app.state.close_run()
