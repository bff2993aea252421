"""Revert after hand edits: the run's tangents go back, later edits stay; a key whose handles both the
run and the animator changed is asked about first; one undo step either way."""

from __future__ import annotations

import numpy as np
import pytest

from optimo_rt.model.builtin import fox_tail
from optimo_rt.model.curves import THETA, V
from optimo_rt.model.scene import ChannelRef, Scene
from optimo_rt.solver.session import SolverOptions
from optimo_rt.ui.optimizer_panel import gui_optimizer_panel
from optimo_rt.ui.state import EditorState
from tests.ui.driver import Items
from tests.ui.headless import HeadlessImGui, settle_run


def _optimized() -> tuple[EditorState, Scene, list[tuple[ChannelRef, int]]]:
    """fox-tail optimized; the scene before the run; keys (channel, index) whose tangents the run changed."""
    st = EditorState(fox_tail(), worker="thread")
    before = st.document.scene
    st.options = SolverOptions(max_evaluations=120)
    st.optimize()
    settle_run(st)
    assert st.document.undo_label() == "optimize"
    after = st.document.scene
    changed = [
        (ref, k)
        for ref in after.channel_refs()
        for k in range(len(after.channel(ref).keys))
        if not np.array_equal(after.channel(ref).keys[k, 2:], before.channel(ref).keys[k, 2:])
    ]
    assert len(changed) >= 3
    return st, before, changed


def _edit(st: EditorState, ref: ChannelRef, k: int, column: int, delta: float, label: str) -> None:
    scene = st.document.scene
    keys = scene.channel(ref).keys.copy()
    keys[k, column] += delta
    st.edit(scene.with_channel(ref, scene.channel(ref).with_keys(keys)), label)


def test_revert_keeps_a_later_edit_of_a_keys_value(gui: HeadlessImGui, items: Items) -> None:
    st, before, changed = _optimized()
    ref, k = changed[0]
    _edit(st, ref, k, V, 0.2, "move key")  # a hand edit after the run: the key's value, not its handles
    edited_value = st.document.scene.channel(ref).keys[k, V]
    draw = lambda: gui_optimizer_panel(st)  # noqa: E731
    gui.frame(draw)
    gui.click(draw, items["Revert"])
    assert st.runs.pending_revert is None  # nothing to ask: no handle was edited twice
    now = st.document.scene
    for r in now.channel_refs():  # every tangent is back as before the run...
        np.testing.assert_array_equal(now.channel(r).keys[:, 2:], before.channel(r).keys[:, 2:])
    assert now.channel(ref).keys[k, V] == edited_value  # ...and the hand edit stayed
    assert st.document.undo_label() == "revert optimization"
    st.undo()
    assert st.document.undo_label() == "move key"  # one step


@pytest.mark.parametrize("discard", [False, True])
def test_revert_asks_before_discarding_an_edit_of_handles_the_run_changed(
    gui: HeadlessImGui, discard: bool, items: Items
) -> None:
    st, before, changed = _optimized()
    ref, k = changed[1]
    _edit(st, ref, k, THETA, 0.05, "turn tangent")  # the animator turned a handle the run had turned
    edited = st.document.scene.channel(ref).keys[k].copy()
    draw = lambda: gui_optimizer_panel(st)  # noqa: E731
    gui.frame(draw)
    gui.click(draw, items["Revert"])
    assert st.runs.pending_revert is not None and st.runs.pending_revert.conflicts == ((ref, k),)
    assert st.document.undo_label() == "turn tangent"  # nothing changed while it asks
    gui.frame(draw)
    gui.click(draw, items["Revert them too (discard those edits)" if discard else "Keep my edits on them"])
    assert st.runs.pending_revert is None
    now = st.document.scene
    for r, j in changed:
        if (r, j) == (ref, k):
            expected = before.channel(r).keys[j] if discard else edited
            np.testing.assert_array_equal(now.channel(r).keys[j], expected)
        else:
            np.testing.assert_array_equal(now.channel(r).keys[j], before.channel(r).keys[j])
    assert st.document.undo_label() == "revert optimization"
    st.undo()
    assert st.document.undo_label() == "turn tangent"
    np.testing.assert_array_equal(st.document.scene.channel(ref).keys[k], edited)


def test_a_cancelled_revert_changes_nothing(gui: HeadlessImGui, items: Items) -> None:
    st, _, changed = _optimized()
    ref, k = changed[0]
    _edit(st, ref, k, THETA, -0.05, "turn tangent")
    scene = st.document.scene
    draw = lambda: gui_optimizer_panel(st)  # noqa: E731
    gui.frame(draw)
    gui.click(draw, items["Revert"])
    gui.frame(draw)
    gui.click(draw, items["Cancel"])
    assert st.document.scene is scene and st.runs.pending_revert is None
