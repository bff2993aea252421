"""Issue 22 item 12: F fills the view with the character (both fields of view, each point's own depth),
and the floor lies under the character's feet over its clip, wide enough for where it goes."""

from __future__ import annotations

from typing import Any

import numpy as np

from optimo_rt.io.scenes import load_scene
from optimo_rt.model.pose import pose_angles, world_matrices
from optimo_rt.render.camera import OrbitCamera
from optimo_rt.render.viewport import Viewport
from optimo_rt.ui.viewport_panel import load_character
from tests.conftest import shared_file


def _ndc(cam: OrbitCamera, aspect: float, points: np.ndarray) -> np.ndarray:
    """The points' normalized device coordinates (x, y), by the camera's own matrices."""
    h = np.c_[points, np.ones(len(points))] @ cam.view_proj(aspect).T
    return h[:, :2] / h[:, 3:4]


def _figure() -> np.ndarray:
    """A standing figure's box: 0.5 wide, 0.3 deep, 1.8 tall, with its corners and its middle."""
    xs, ys, zs = np.meshgrid([-0.25, 0.25], [0.0, 1.8], [-0.15, 0.15])
    return np.c_[xs.ravel(), ys.ravel(), zs.ravel()]


def test_framing_a_standing_figure_fills_the_height_of_a_wide_view() -> None:
    aspect, margin = 16 / 9, 1.08
    cam = OrbitCamera(yaw=0.6, pitch=0.25).fitted(_figure(), aspect, margin)
    xy = _ndc(cam, aspect, _figure())
    assert np.all(np.abs(xy) <= 1.0 + 1e-9)  # everything seen
    assert np.abs(xy[:, 1]).max() > 0.99 / margin  # and the figure is as tall as the margin allows


def test_framing_a_wide_pose_in_a_tall_view_fits_its_width() -> None:
    aspect, margin = 0.5, 1.08
    wide = _figure()[:, [1, 0, 2]]  # lying along x: 1.8 wide, 0.5 tall
    xy = _ndc(OrbitCamera(yaw=0.0, pitch=0.0).fitted(wide, aspect, margin), aspect, wide)
    assert np.all(np.abs(xy) <= 1.0 + 1e-9)
    assert np.abs(xy[:, 0]).max() > 0.99 / margin


def test_the_floor_is_under_a_bvh_characters_feet_and_as_wide_as_its_path(gl: Any) -> None:
    scene = load_scene(shared_file("bvh/cmu_via_bvh11/131_01.bvh"))
    character, _ = load_character(scene)
    frames = np.linspace(scene.min_frame, scene.max_frame, 60)
    joints = world_matrices(scene, pose_angles(scene, frames), frames)[:, :, :3, 3].reshape(-1, 3)
    vp = Viewport(gl, scene, character, (64, 64))
    try:
        floor = vp._grid[:, :3]
    finally:
        vp.release()
    ground = float(floor[0, 1])
    assert np.all(floor[:, 1] == ground)
    # the lowest joint over the clip (a toe) stands at the floor, not a bind pose's height above it
    height = float(np.ptp(joints[:, 1]))
    assert abs(joints[:, 1].min() - ground) < 0.05 * height
    # the floor reaches past where the character goes
    assert np.abs(floor[:, [0, 2]]).max() >= np.abs(joints[:, [0, 2]]).max()


def test_f_in_the_viewport_frames_the_pose_now_filling_the_view(gl: Any) -> None:
    from optimo_rt.ui.state import EditorState
    from optimo_rt.ui.viewport_panel import ViewportPanel
    from tests.ui.headless import HeadlessImGui

    st = EditorState(load_scene(shared_file("bvh/cmu_via_bvh11/131_01.bvh")), worker="thread")
    panel, gui = ViewportPanel(), HeadlessImGui()
    panel.ctx = gl
    try:
        gui.frame(lambda: panel.gui(st))
        st.view.time = st.document.scene.max_frame  # where the clip ends
        st.view.frame_request = "pose"  # F
        gui.frame(lambda: panel.gui(st))
        assert panel.viewport is not None
        w, h = panel.viewport.size
    finally:
        gui.close()
        panel.release()
    scene = st.document.scene
    now = np.array([st.view.time])
    joints = world_matrices(scene, pose_angles(scene, now), now)[0, :, :3, 3]
    xy = _ndc(st.view.camera, w / h, joints)
    assert np.all(np.abs(xy) <= 1.0)  # the character is in view...
    assert max(np.ptp(xy[:, 0]) / 2, np.ptp(xy[:, 1]) / 2) > 0.6  # ...and fills it (its whole path did not)
