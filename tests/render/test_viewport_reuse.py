"""The editor's viewport renders its texture again only when what it shows changed."""

from __future__ import annotations

from typing import Any

from optimo_rt.model.builtin import waving
from optimo_rt.ui.state import EditorState
from optimo_rt.ui.viewport_panel import ViewportPanel
from tests.ui.headless import HeadlessImGui


def test_the_viewport_renders_only_when_pose_time_or_camera_change(gl: Any) -> None:
    st = EditorState(waving())
    panel = ViewportPanel()
    panel.ctx = gl
    gui = HeadlessImGui()
    try:
        draw = lambda: panel.gui(st)  # noqa: E731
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
    finally:
        gui.close()
        panel.release()
