"""Edit > Reduce keys in the editor: baked motion gets few keys as one undo step, and the import says so."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from optimo_rt.io.scenes import save_scene
from optimo_rt.model.builtin import waving
from optimo_rt.model.curves import Channel, auto_tangents
from optimo_rt.model.scene import Scene
from optimo_rt.ui.state import EditorState


def _baked(scene: Scene) -> Scene:
    """``scene`` with a key on every whole frame of every animated curve (as a glTF or mocap import)."""
    frames = np.arange(np.ceil(scene.min_frame), np.floor(scene.max_frame) + 1)
    rig = scene.rig
    for i, j in enumerate(rig.joints):
        channels = tuple(
            Channel(c.value, auto_tangents(frames, c.evaluate(frames)[0])) if c.animated else c
            for c in j.channels
        )
        rig = rig.with_joint_channels(i, channels)
    return replace(scene, rig=rig)


def _curves(scene: Scene) -> list[Channel]:
    return [c for j in scene.rig.joints for c in j.channels if c.animated]


def test_reduce_keys_is_one_undo_step_within_the_tolerance() -> None:
    baked = _baked(waving())
    st = EditorState(baked, worker="thread")
    before = baked.key_count()
    report = st.reduce_keys(0.5)
    after = st.document.scene.key_count()
    assert after == report.keys_after and after < 0.5 * before
    assert st.document.dirty and st.document.undo_label() == "reduce keys (0.5 deg)"
    # every frame (and between frames) within the tolerance, by sampling both sets of curves
    t = np.linspace(baked.min_frame, baked.max_frame, 2001)
    worst = max(
        float(np.max(np.abs(a.evaluate(t)[0] - b.evaluate(t)[0])))
        for a, b in zip(_curves(baked), _curves(st.document.scene), strict=True)
    )
    assert np.degrees(worst) <= 0.5 * 1.05
    st.undo()
    assert st.document.scene.key_count() == before and not st.document.dirty


def test_sparse_keys_are_left_alone() -> None:
    st = EditorState(waving(), worker="thread")  # hand-keyed: nothing to remove at a tight tolerance
    report = st.reduce_keys(0.01)
    assert report.keys_after == report.keys_before and st.document.undo_label() is None


def test_opening_baked_motion_offers_key_reduction(tmp_path: Path) -> None:
    path = tmp_path / "baked.json"
    save_scene(_baked(waving()), path)
    st = EditorState(waving(), worker="thread")
    warnings = st.files.open(path)
    assert any("Reduce keys" in w for w in warnings), warnings
    path2 = tmp_path / "hand.json"
    save_scene(waving(), path2)
    assert not any("Reduce keys" in w for w in st.files.open(path2))
