"""Live physics while keying (ui/live_mode.py): a key drag let go re-optimizes the tangents near the
moved keys; the edit and its re-optimization are one undo step, keys never move, the edit's original
is the ghost; tangent drags, a disabled mode and a document that moved on start or land nothing."""

from __future__ import annotations

import numpy as np
import pytest

from optimo_rt.model.builtin import waving
from optimo_rt.model.curves import T, V
from optimo_rt.model.scene import ChannelRef, Scene
from optimo_rt.ui.state import EditorState


def _drag_key(st: EditorState, label: str = "move key", by: float = 0.2) -> tuple[Scene, ChannelRef]:
    """A drag of key 3 of the document's first channel with 7 keys or more, let go: its undo step."""
    scene = st.document.scene
    ref = next(r for r in scene.channel_refs() if len(scene.channel(r).keys) >= 7)
    keys = scene.channel(ref).keys.copy()
    keys[3, V] += by
    st.preview_edit(scene.with_channel(ref, scene.channel(ref).with_keys(keys)), label)
    st.end_frame(any_item_active=False)  # let go: the drag's undo step
    return scene, ref


def _landed(st: EditorState) -> None:
    st.poll()  # starts the re-optimization
    assert st.live.wait(120)
    st.poll()  # its result lands


@pytest.fixture
def live() -> EditorState:
    st = EditorState(waving())
    st.live.enabled = True
    return st


def test_a_key_edit_and_its_reoptimization_are_one_undo_step(live: EditorState) -> None:
    st = live
    before, ref = _drag_key(st)
    edited = st.document.scene
    _landed(st)
    result = st.document.scene
    assert st.live.landed == 1 and result is not edited and "re-optimized" in st.message
    assert st.document.undo_label() == "move key"
    assert st.ghost() is before  # the edit's original
    for r in before.channel_refs():  # keys where the edit put them, bit for bit
        np.testing.assert_array_equal(result.channel(r).keys[:, [T, V]], edited.channel(r).keys[:, [T, V]])
    assert np.any(result.channel(ref).keys != edited.channel(ref).keys)  # its tangents moved
    assert st.document.scene.settings == before.settings  # the document's settings, not the local problem's
    st.undo()
    assert st.document.scene is before and st.ghost() is None  # one step back: before the edit
    st.redo()
    assert st.document.scene is result
    st.poll()
    assert not st.live.busy()  # a redo starts nothing


def test_tangent_drags_and_a_disabled_mode_start_nothing(live: EditorState) -> None:
    st = live
    _drag_key(st, label="drag tangent")
    st.poll()
    assert not st.live.busy()
    st.live.enabled = False
    _drag_key(st)
    st.poll()
    assert not st.live.busy() and st.live.landed == 0


def test_a_newer_edit_drops_the_result_in_hand(live: EditorState) -> None:
    st = live
    _drag_key(st)
    st.poll()  # started
    _drag_key(st, label="drag tangent", by=0.1)  # the document moved on before the result landed
    newer = st.document.scene
    st.poll()
    assert st.live.wait(120)
    st.poll()
    assert st.document.scene is newer and st.live.landed == 0
