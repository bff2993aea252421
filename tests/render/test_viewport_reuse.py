"""The editor's viewport renders its texture again only when what it shows changed."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from optimo_rt.model.builtin import waving
from optimo_rt.ui.state import EditorState
from optimo_rt.ui.viewport_panel import ViewportPanel
from tests.ui.headless import HeadlessImGui


@contextmanager
def _viewport(gl: Any) -> Iterator[tuple[EditorState, ViewportPanel, HeadlessImGui, Callable[[], None]]]:
    """The waving scene's editor state, its viewport panel on ``gl``, a headless imgui and the frame."""
    st = EditorState(waving(), worker="thread")
    panel = ViewportPanel()
    panel.ctx = gl
    gui = HeadlessImGui()
    try:
        yield st, panel, gui, lambda: panel.gui(st)
    finally:
        gui.close()
        panel.release()


def test_the_viewport_renders_only_when_pose_time_or_camera_change(gl: Any) -> None:
    with _viewport(gl) as (st, panel, gui, draw):
        for _ in range(5):
            gui.frame(draw)
        assert panel.renders == 1  # framed once, then nothing changed
        image = panel.viewport.read().copy() if panel.viewport is not None else None
        st.view.time += 3.0  # scrubbing: a new pose
        gui.frame(draw)
        gui.frame(draw)
        assert panel.renders == 2
        st.view.camera = st.view.camera.orbit(0.3, 0.0)
        gui.frame(draw)
        assert panel.renders == 3
        st.view.show_torque = True  # the tint is part of what it shows
        gui.frame(draw)
        assert panel.renders == 4
        st.view.show_torque = False
        st.view.time -= 3.0
        st.view.camera = st.view.camera.orbit(-0.3, 0.0)
        gui.frame(draw)
        assert panel.renders == 5
        assert panel.viewport is not None and image is not None
        assert (panel.viewport.read() == image).all()  # the same frame as the first, rendered again


def test_the_pose_is_evaluated_only_when_a_scene_time_camera_or_size_changes(
    gl: Any, monkeypatch: Any
) -> None:
    from optimo_rt.ui import viewport_panel

    evaluated: list[float] = []
    real = viewport_panel.pose_angles

    def counted(scene: Any, times: Any, sampler: Any = None) -> Any:
        evaluated.append(float(times[0]))
        return real(scene, times, sampler)

    monkeypatch.setattr(viewport_panel, "pose_angles", counted)
    with _viewport(gl) as (st, panel, gui, draw):
        for _ in range(6):
            gui.frame(draw)
        assert len(evaluated) == 1 and panel.reused == 5  # nothing changed: no evaluation, no render
        st.view.time += 2.0
        gui.frame(draw)
        gui.frame(draw)
        assert evaluated[-1] == st.view.time and len(evaluated) == 2 and panel.renders == 2
        # an edit: a new scene object (here one with the very same keys) is evaluated again
        scene = st.document.scene
        st.document.push(dataclasses.replace(scene, name=scene.name + " (copy)"), "rename")
        gui.frame(draw)
        gui.frame(draw)
        assert len(evaluated) == 3
        st.view.camera = st.view.camera.orbit(0.2, 0.0)
        gui.frame(draw)
        gui.frame(draw)
        assert len(evaluated) == 4 and panel.reused == 5 + 1 + 1 + 1
