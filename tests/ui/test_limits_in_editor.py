"""Issue 18 in the editor: the limits as bands in the curve editor and edited in the hierarchy; the
optimize set apart from the curves shown; the regularization slider's default and naive end; the limits
switches; Auto's algorithm and why; the plausibility report's line and highlighted curves."""

from __future__ import annotations

import json
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.model.builtin import BUILTIN
from optimo_rt.model.curves import V
from optimo_rt.model.rig import JointLimit
from optimo_rt.model.scene import DEFAULT_REGULARIZATION, Scene, Weights
from optimo_rt.solver.session import SolverOptions
from optimo_rt.ui import curve_editor, limits_view, regularization_view
from optimo_rt.ui.curve_editor import CurveEditorView, gui_curve_editor
from optimo_rt.ui.hierarchy import gui_hierarchy
from optimo_rt.ui.limits_editor import set_joint_limit
from optimo_rt.ui.optimize_set import optimized_owners, set_optimized
from optimo_rt.ui.optimizer_panel import gui_optimizer_panel
from optimo_rt.ui.plausibility_view import findings_by_channel
from optimo_rt.ui.scene_edits import edit_settings
from optimo_rt.ui.state import EditorState
from tests.ui.driver import Items
from tests.ui.headless import HeadlessImGui, settle_run, wait_until

ELBOW = "right_elbow"


def waving() -> Scene:
    return BUILTIN["waving"]()


def naive(scene: Scene) -> Scene:
    """The paper's world: no regularization, no limits."""
    s = scene.settings
    return replace(
        scene, settings=replace(s, weights=Weights(0.0), joint_limits=False, keep_keyed_extent=False)
    )


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> list[list[limits_view.LimitBand]]:
    """The bands the curve editor drew, frame by frame."""
    frames: list[list[limits_view.LimitBand]] = []
    real = curve_editor.draw_limit_bands

    def record(*args, **kwargs):  # type: ignore[no-untyped-def]
        frames.append(real(*args, **kwargs))
        return frames[-1]

    monkeypatch.setattr(curve_editor, "draw_limit_bands", record)
    return frames


def elbow_band(
    gui: HeadlessImGui, st: EditorState, drawn: list[list[limits_view.LimitBand]]
) -> limits_view.LimitBand:
    st.view.selected = {ELBOW}
    view = CurveEditorView()
    for _ in range(2):
        gui.frame(lambda: gui_curve_editor(st, view))
    return next(b for b in drawn[-1] if b.label == f"{ELBOW}.rot_z")


def line(items: Items, start: str) -> str:
    """The last text drawn that starts with ``start``."""
    return next(t for t in reversed(items.texts) if t.startswith(start))


def test_the_band_is_the_enforced_range_of_right_elbow_on_waving(gui: HeadlessImGui, drawn) -> None:  # type: ignore[no-untyped-def]
    st = EditorState(waving())
    st.view.curves.degrees = True
    band = elbow_band(gui, st, drawn)
    # by hand: the keys' span plus max(20 deg, half the span) below; above, the elbow's anatomical
    # extension (10 deg: the keys bend it to the negative side), tighter than the keyed extent's top
    keys = np.degrees(st.document.scene.rig.joints[st.document.scene.rig.index(ELBOW)].channels[2].keys[:, V])
    span = keys.max() - keys.min()
    assert band.enforced and not band.widened
    assert np.isclose(band.lo, keys.min() - max(20.0, span / 2), atol=1e-9)
    assert np.isclose(band.hi, 10.0, atol=1e-9)
    assert (band.lo_source, band.hi_source) == ("keyed extent + margin", "anatomy: elbow")
    # and it is what the optimizer keeps to (the problem's limits)
    from optimo_rt.solver.problem import scene_limits

    limits = scene_limits(st.document.scene)
    j = st.document.scene.rig.index(ELBOW)
    np.testing.assert_allclose([band.lo, band.hi], np.degrees([limits.lo[j, 2], limits.hi[j, 2]]))


def test_with_the_limits_off_the_band_is_the_joint_limit_only_and_not_enforced(
    gui: HeadlessImGui, drawn
) -> None:  # type: ignore[no-untyped-def]
    st = EditorState(naive(waving()))
    st.view.curves.degrees = True
    band = elbow_band(gui, st, drawn)
    assert not band.enforced
    assert np.isclose(band.lo, -170.0) and np.isclose(band.hi, 10.0)  # the elbow's hinge, flexing negative
    assert "not enforced" in band.text


def test_a_limit_set_in_the_hierarchy_is_the_band_and_undo_takes_it_back(
    gui: HeadlessImGui, drawn, items: Items
) -> None:  # type: ignore[no-untyped-def]
    st = EditorState(waving())
    st.view.curves.degrees = True
    before = elbow_band(gui, st, drawn)
    draw_tree = lambda: gui_hierarchy(st)  # noqa: E731
    for _ in range(2):
        gui.frame(draw_tree)
    x, y = items[f"##opt_{ELBOW}"]
    gui.click(draw_tree, (x + 160.0, y), button=1)  # right-click the joint's name: its limits menu
    gui.frame(draw_tree)
    gui.click(draw_tree, items["##set rot_z"])
    joint = st.document.scene.rig.joints[st.document.scene.rig.index(ELBOW)]
    assert joint.limits is not None and joint.limits[2] is not None  # the anatomical range, now its own
    assert np.isclose(joint.limits[2].lo, np.radians(-170.0)) and np.isclose(
        joint.limits[2].hi, np.radians(10.0)
    )
    assert st.document.undo_label() == f"limit {ELBOW}.rot_z"
    # a tighter top: the band follows, its source the scene's
    set_joint_limit(st, ELBOW, 2, JointLimit(np.radians(5.0), np.radians(-60.0)))  # put in order
    band = elbow_band(gui, st, drawn)
    assert np.isclose(band.hi, 5.0) and np.isclose(band.lo, before.lo)  # the keyed extent still binds low
    assert band.hi_source == "scene"
    st.undo()
    st.undo()
    assert st.document.scene.rig.joints[st.document.scene.rig.index(ELBOW)].limits is None
    assert np.isclose(elbow_band(gui, st, drawn).hi, before.hi)
    st.redo()
    assert st.document.scene.rig.joints[st.document.scene.rig.index(ELBOW)].limits is not None


def test_the_opt_column_is_the_optimized_set_apart_from_the_curves_shown(
    gui: HeadlessImGui, items: Items
) -> None:
    st = EditorState(waving())
    shown = set(st.view.selected)
    draw_tree = lambda: gui_hierarchy(st)  # noqa: E731
    for _ in range(2):
        gui.frame(draw_tree)
    gui.click(draw_tree, items["##opt_left_elbow"])
    animated = set(st._animated_owners(st.document.scene))
    assert set(st.document.scene.settings.selected) == animated - {"left_elbow"}
    assert st.view.selected == shown  # the curves shown did not change
    assert st.document.undo_label() == "do not optimize left_elbow"
    st.undo()
    assert st.document.scene.settings.selected == ()


def test_the_slider_marks_the_default_and_names_zero_naive(gui: HeadlessImGui, items: Items) -> None:
    st = EditorState(replace(waving(), settings=replace(waving().settings, weights=Weights(0.0))))
    draw = lambda: gui_optimizer_panel(st)  # noqa: E731
    for _ in range(2):
        gui.frame(draw)
    assert regularization_view.regularization_format(0.0) == "naive (the paper's demonstration)"
    assert any("paper's demonstration of why regularization exists" in t for t in items.texts)
    assert regularization_view.regularization_format(DEFAULT_REGULARIZATION).endswith("(default)")
    # the mark: 0.1 sits in the middle of imgui's log slider from 0 (10^-3, its 3 decimals) to 10, by
    # hand log(0.1 / 1e-3) / log(10 / 1e-3) = 2 / 4; and imgui's own slider agrees: a click on the
    # middle sets the default (to a pixel)
    assert regularization_view.slider_fraction(DEFAULT_REGULARIZATION, 10.0) == pytest.approx(0.5)
    gui.click(draw, items["##reg"])
    reg = st.weights.regularization
    assert abs(np.log10(reg / DEFAULT_REGULARIZATION)) < 0.02
    assert st.document.undo_label() == "regularization"
    items.clear()
    gui.frame(draw)
    assert not any("paper's demonstration of why" in t for t in items.texts)


def test_the_limit_switches_are_undoable_settings(gui: HeadlessImGui, items: Items) -> None:
    st = EditorState(waving())
    draw = lambda: gui_optimizer_panel(st)  # noqa: E731
    for _ in range(2):
        gui.frame(draw)
    gui.click(draw, items["joint limits"])
    gui.click(draw, items["keyed extent"])
    s = st.document.scene.settings
    assert not s.joint_limits and not s.keep_keyed_extent
    st.undo()
    assert not st.document.scene.settings.joint_limits and st.document.scene.settings.keep_keyed_extent
    st.undo()
    assert st.document.scene.settings.joint_limits


def test_after_a_naive_run_the_panel_names_right_elbow_and_its_curve_is_flagged(
    gui: HeadlessImGui, items: Items
) -> None:
    st = EditorState(naive(waving()))
    draw = lambda: gui_optimizer_panel(st)  # noqa: E731
    gui.frame(draw)
    assert not any(t.startswith(("plausible", "implausible")) for t in items.texts)  # nothing judged yet
    st.optimize()
    settle_run(st)
    for _ in range(2):
        gui.frame(draw)
    assert ELBOW in line(items, "implausible")
    assert f"{ELBOW}.rot_z" in findings_by_channel(st)
    # Auto ran Levenberg-Marquardt and the panel says why
    assert st.run is not None and st.run.options.algorithm == "lm"
    assert st.run.algorithm_note.startswith("Auto: Levenberg-Marquardt")


def test_with_the_defaults_the_same_run_is_plausible(gui: HeadlessImGui, items: Items) -> None:
    st = EditorState(waving())
    st.optimize()
    settle_run(st)
    draw = lambda: gui_optimizer_panel(st)  # noqa: E731
    for _ in range(2):
        gui.frame(draw)
    assert not any(t.startswith("implausible") for t in items.texts)
    assert line(items, "plausible: every one of")
    assert not findings_by_channel(st)


def test_bobyqa_is_one_click_away(gui: HeadlessImGui, items: Items) -> None:
    st = EditorState(waving())
    assert st.options.algorithm == "auto"
    draw = lambda: gui_optimizer_panel(st)  # noqa: E731
    for _ in range(2):
        gui.frame(draw)
    gui.click(draw, items["BOBYQA"])
    assert st.options.algorithm == "bobyqa"


def test_only_the_bands_of_the_curves_picked_in_the_legend_are_drawn(gui: HeadlessImGui, drawn) -> None:  # type: ignore[no-untyped-def]
    st = EditorState(waving())
    view = CurveEditorView()
    for _ in range(2):
        gui.frame(lambda: gui_curve_editor(st, view))
    assert len(drawn[-1]) == len(st.shown_channels())  # every shown rotation channel has one
    elbow = next(r for r in st.shown_channels() if r.label(st.document.scene.rig) == f"{ELBOW}.rot_z")
    st.view.curves.active = {elbow}
    gui.frame(lambda: gui_curve_editor(st, view))
    assert [b.label for b in drawn[-1]] == [f"{ELBOW}.rot_z"]


def test_a_followed_run_is_judged_off_the_ui_thread_against_limits_read_once(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch, items: Items
) -> None:
    from optimo_rt.ui import plausibility_view

    threads: list[bool] = []  # per report made: on the UI (main) thread?
    resolved: list[int] = []
    real_report, real_resolve = plausibility_view.plausibility, limits_view.resolve_limits

    def report(*args, **kwargs):  # type: ignore[no-untyped-def]
        threads.append(threading.current_thread() is threading.main_thread())
        time.sleep(0.2)  # as long as the Fox's: the run's iterates move on before it is ready
        return real_report(*args, **kwargs)

    def resolve(*args, **kwargs):  # type: ignore[no-untyped-def]
        resolved.append(1)
        return real_resolve(*args, **kwargs)

    monkeypatch.setattr(plausibility_view, "plausibility", report)
    monkeypatch.setattr(limits_view, "resolve_limits", resolve)
    st = EditorState(naive(waving()), worker="thread")
    st.options = SolverOptions(algorithm="bobyqa", max_evaluations=1_000_000)  # runs until stopped
    view = CurveEditorView()

    def draw() -> None:  # the curve editor follows the run, the panel reports on what it shows
        gui_curve_editor(st, view)
        gui_optimizer_panel(st)

    st.optimize()
    run = st.run
    assert run is not None
    wait_until(lambda: run.ready and len(run.iterate_indices(False)) >= 3)
    end = time.monotonic() + 1.5  # several iterates followed (reports at most every 0.5 s)
    while time.monotonic() < end or not any(t.startswith("implausible") for t in items.texts):
        gui.frame(draw)
        time.sleep(0.02)
    assert st.runs.running() and threads and not any(threads)
    assert len(resolved) == 1  # the run's start and the document's limits: read once for every iterate
    st.stop_optimization()
    st.close_run()


def test_limits_the_optimized_set_and_the_switches_are_saved_and_reopened(tmp_path: Path) -> None:
    st = EditorState(waving())
    set_joint_limit(st, ELBOW, 2, JointLimit(np.radians(-90.0), np.radians(5.0)))
    set_optimized(st, "left_elbow", False)
    edit_settings(st, "keep the keyed extent off", keep_keyed_extent=False)
    path = st.save(tmp_path / "limited.json")
    doc = json.loads(path.read_text())  # the file as any JSON reader sees it
    (elbow,) = [j for j in doc["joints"] if j["name"] == ELBOW]
    np.testing.assert_allclose(elbow["limits"]["rot_z"], np.radians([-90.0, 5.0]))
    again = EditorState(waving())
    again.open(path)
    scene = again.document.scene
    limits = scene.rig.joints[scene.rig.index(ELBOW)].limits
    assert limits is not None and limits[0] is None and limits[2] is not None
    assert np.isclose(limits[2].lo, np.radians(-90.0)) and np.isclose(limits[2].hi, np.radians(5.0))
    assert "left_elbow" not in optimized_owners(scene) and ELBOW in optimized_owners(scene)
    assert scene.settings.joint_limits and not scene.settings.keep_keyed_extent


def test_a_reopened_naive_result_is_judged_against_the_original_it_keeps(
    gui: HeadlessImGui, tmp_path: Path, items: Items
) -> None:
    st = EditorState(naive(waving()))
    st.optimize()
    settle_run(st)
    path = st.save(tmp_path / "naive.json")
    again = EditorState(waving())
    again.open(path)
    assert again.run is None and again.document.scene.original is not None
    gui.frame(lambda: gui_optimizer_panel(again))
    assert ELBOW in line(items, "implausible") and f"{ELBOW}.rot_z" in findings_by_channel(again)
