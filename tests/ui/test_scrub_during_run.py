"""The iterate slider during a run: scrubbing previews an iterate while the run goes on; "live" follows
the run again; Adopt during a run stops it and lands the iterate on screen."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from optimo_rt.model.builtin import fox_tail
from optimo_rt.solver.session import SolverOptions
from optimo_rt.ui.optimizer_panel import gui_optimizer_panel
from optimo_rt.ui.run_lifecycle import RunPhase
from optimo_rt.ui.state import EditorState
from tests.ui.driver import Items
from tests.ui.headless import HeadlessImGui, settle_run, wait_until


def _running(gui: HeadlessImGui) -> tuple[EditorState, Callable[[], None]]:
    st = EditorState(fox_tail(), worker="thread")
    st.options = SolverOptions(max_evaluations=1_000_000)  # runs until stopped

    def draw() -> None:
        gui_optimizer_panel(st)
        st.poll()

    st.optimize()
    run = st.run
    assert run is not None
    wait_until(lambda: run.ready and len(run.iterate_indices(False)) >= 6)
    gui.frame(draw)
    return st, draw


def test_scrubbing_a_running_run_previews_and_live_follows_it_again(gui: HeadlessImGui, items: Items) -> None:
    st, draw = _running(gui)
    run = st.run
    assert run is not None and run.problem is not None
    before = st.document.scene
    x, y = items["##scrub"]
    gui.drag(draw, (x, y), (x - 400.0, y))  # to the first iterates
    index = st.runs.scrubbed_index()
    assert index is not None
    evaluations = run.status().evaluations
    wait_until(lambda: run.status().evaluations > evaluations + 20)  # the run goes on
    assert run.status().state == "running" and not run.stopped
    shown, it = st.shown()
    assert it is not None and it.index == index  # the curves and character show the scrubbed iterate
    scene = run.problem.apply(run.iterate(index).x)
    ref = next(r for r in scene.channel_refs() if scene.channel(r).animated)
    np.testing.assert_array_equal(shown.channel(ref).keys, scene.channel(ref).keys)
    assert st.document.scene is before  # a preview: the document untouched
    gui.click(draw, items["live"])
    assert st.runs.scrub is None and st.runs.following() and st.runs.phase is RunPhase.RUNNING
    best = run.best()
    assert best is not None
    wait_until(lambda: (b := run.best()) is not None and b.index > best.index)  # new bests keep coming
    _, it = st.shown()
    following = run.following()
    assert it is not None and following is not None and it.index >= best.index  # the view follows the run
    gui.click(draw, items["Stop"])
    settle_run(st)
    assert st.document.undo_label() == "optimize"  # the run's best landed, as a Stop does
    st.close_run()


def test_adopt_during_a_run_stops_it_and_lands_the_previewed_iterate(
    gui: HeadlessImGui, items: Items
) -> None:
    st, draw = _running(gui)
    run = st.run
    assert run is not None
    x, y = items["##scrub"]
    gui.drag(draw, (x, y), (x * 0.6, y))  # an iterate between start and best
    index = st.runs.scrubbed_index()
    assert index is not None and index > 0 and run.status().state == "running"
    it = run.iterate(index)
    gui.click(draw, items["Adopt"])
    assert run.stopped and st.document.undo_label() == f"adopt iterate {index}"
    settle_run(st)
    assert st.document.undo_label() == f"adopt iterate {index}"  # the run's end does not replace it
    landed = st.runs.landed()
    assert landed is not None and landed.index == it.index
    st.close_run()
