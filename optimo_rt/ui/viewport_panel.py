"""The 3D viewport window: the moderngl viewport rendered into a texture and shown as an image;
orbit (left drag), pan (right or middle drag), zoom (wheel), F (over it) frames the character.
UI/GL thread only."""

from __future__ import annotations

import operator
from typing import Any

import numpy as np
from imgui_bundle import imgui
from numpy.typing import NDArray

from optimo_rt.model.centre_of_mass import ballistic_arcs, com_path
from optimo_rt.model.contacts import point_positions
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.pose import JointSampler, pose_angles
from optimo_rt.model.rig import Rig
from optimo_rt.model.scene import Scene
from optimo_rt.render.characters import load_character
from optimo_rt.render.context import collect_garbage, window_context
from optimo_rt.render.viewport import Frame, Viewport, character_points, physics_lines
from optimo_rt.ui.heat_band import HeatBand
from optimo_rt.ui.state import EditorState

RENDER_EVERY_FRAME = False  # render the texture even when nothing changed (as before; benchmarks)
PATH_SAMPLES = 240  # the centre of mass's path over the clip


class ViewportPanel:
    def __init__(self) -> None:
        self.ctx: Any = None
        self.viewport: Viewport | None = None
        self.rig: Rig | None = None
        self.warnings: list[str] = []
        self.renders = 0  # frames rendered into the viewport's texture (the rest reused it)
        self._drawn: tuple[object, ...] | None = None  # what the texture holds now
        self._inputs: tuple[tuple[object, ...], tuple[object, ...]] | None = None  # rendered from (held)
        self.reused = 0  # frames that did not evaluate the pose: the same inputs as the texture's
        self._samplers: list[JointSampler] = []  # of the scene and the ghost's, while they are shown
        self._physics: tuple[Scene, FloatArray, FloatArray, list[FloatArray]] | None = None  # com, arcs

    def init_gl(self) -> None:
        """Call once the window's GL context is current (hello_imgui's post_init)."""
        self.ctx = window_context()

    def release(self) -> None:
        if self.viewport is not None:
            self.viewport.release()
            self.viewport = None
        if self.ctx is not None:
            collect_garbage(self.ctx)

    def _ensure(self, state: EditorState) -> Viewport:
        scene = state.document.scene
        same = (
            self.rig is not None
            and self.rig.names == scene.rig.names
            and self.rig.offsets().tobytes() == scene.rig.offsets().tobytes()
        )
        if self.viewport is None or not same:
            self._drawn = None
            if self.viewport is not None:
                self.viewport.release()
            character, self.warnings = load_character(scene)
            self.viewport = Viewport(self.ctx, scene, character, (640, 360))
            state.view.frame_request = "clip"
        self.rig = scene.rig
        return self.viewport

    def _sampler(self, scene: Scene) -> JointSampler:
        """The scene's channels gathered for one-pass poses (kept for the scene and the ghost's)."""
        for s in self._samplers:
            if s.scene is scene:
                return s
        s = JointSampler(scene)
        self._samplers = [s, *self._samplers[:1]]
        return s

    def physics_overlay(self, scene: Scene, time: float) -> NDArray[np.float32] | None:
        """The centre of mass's path over the clip, its ballistic arc in each flight, a cross where it
        is at ``time`` and small ones at the contact points on the ground then (a free root only; the
        path and arcs kept while the scene on screen stays the same)."""
        if scene.settings.root != "free":
            return None
        held = self._physics
        if held is None or held[0] is not scene:
            times = np.linspace(scene.min_frame, scene.max_frame, PATH_SAMPLES)
            arcs = [a.arc for a in ballistic_arcs(scene)]
            held = self._physics = (scene, times, com_path(scene, times), arcs)
        _, times, path, arcs = held
        now = np.array([np.interp(time, times, path[:, k]) for k in range(3)])
        contacts = scene.settings.contacts
        touching = None
        if contacts.points:
            on = contacts.active(np.array([time]))[0] > 0
            points = tuple(p for p, o in zip(contacts.points, on, strict=True) if o)
            touching = point_positions(scene, points, np.array([time]))[0] if points else None
        return physics_lines(path, arcs, now, 0.04 * scene.rig.size(), touching)

    def _render(
        self, vp: Viewport, scene: Scene, base: Scene | None, band: HeatBand | None, size: tuple[int, int],
        state: EditorState,
    ) -> None:  # fmt: skip
        now = np.array([state.view.time])
        angles = pose_angles(scene, now, self._sampler(scene))[0]
        ghost = None if base is None else pose_angles(base, now, self._sampler(base))[0]
        torque = None
        if band is not None:
            torque = band.joint_torque[int(np.argmin(np.abs(band.times - state.view.time)))]
        overlay = self.physics_overlay(scene, state.view.time) if state.view.show_physics else None
        frame = Frame(angles, state.view.camera, ghost_angles=ghost, torque=torque, time=state.view.time,
                      overlay=overlay)  # fmt: skip
        # the texture is rendered again only when what it shows changed (pose, ghost, tint, camera,
        # size, time): an idle editor's frame then costs no 3D work (llvmpipe renders on the CPU)
        shows = (
            id(vp), id(scene), size, angles.tobytes(), None if ghost is None else ghost.tobytes(),
            None if torque is None else torque.tobytes(), state.view.camera, state.view.time,
            state.view.show_physics,
        )  # fmt: skip
        if shows != self._drawn or RENDER_EVERY_FRAME:
            vp.draw(frame, measure=False)
            self._drawn = shows
            self.renders += 1

    def gui(self, state: EditorState) -> None:
        if self.ctx is None:
            imgui.text_disabled("no GL context")
            return
        vp = self._ensure(state)
        collect_garbage(self.ctx)
        scene, _ = state.shown()
        vp.scene = scene
        avail = imgui.get_content_region_avail()
        size = (max(int(avail.x), 16), max(int(avail.y) - 4, 16))
        vp.resize(size)
        request = state.view.frame_request
        if request is not None:  # from the camera's direction, fitting the view's width and height
            clip = np.linspace(scene.min_frame, scene.max_frame, 12)
            times = clip if request == "clip" else np.array([state.view.time])
            points = character_points(scene, vp.character, times)
            state.view.camera = state.view.camera.fitted(points, size[0] / size[1])
            state.view.frame_request = None
        base = state.ghost() if state.view.show_ghost else None
        band = state.heat_band() if state.view.show_torque else None  # the heat band's evaluation
        # what the texture was rendered from: while the very same scenes and band and the same camera,
        # size and time are shown, the pose is the same and nothing is evaluated (the Fox's 72
        # channels cost ~2.5 ms a frame in Python); objects are held, so identity is not reused
        held = (vp, scene, base, band)
        values = (size, state.view.camera, state.view.time, state.view.show_physics)
        last = self._inputs
        same = last is not None and values == last[1] and all(map(operator.is_, held, last[0]))
        if same and not RENDER_EVERY_FRAME:
            self.reused += 1
        else:
            self._inputs = (held, values)
            self._render(vp, scene, base, band, size, state)
        imgui.image(
            imgui.ImTextureRef(vp.color.glo), imgui.ImVec2(*size), imgui.ImVec2(0, 1), imgui.ImVec2(1, 0)
        )
        if imgui.is_item_hovered():
            io = imgui.get_io()
            plain = not (io.key_ctrl or io.key_super or io.want_text_input)
            if plain and imgui.is_key_pressed(imgui.Key.f, False):
                state.view.frame_request = "pose"  # F over the viewport frames the character now
            cam = state.view.camera
            if imgui.is_mouse_dragging(imgui.MouseButton_.left):
                cam = cam.orbit(-io.mouse_delta.x * 0.01, io.mouse_delta.y * 0.01)
            if imgui.is_mouse_dragging(imgui.MouseButton_.right) or imgui.is_mouse_dragging(
                imgui.MouseButton_.middle
            ):
                cam = cam.pan(-io.mouse_delta.x / size[1], io.mouse_delta.y / size[1])
            if io.mouse_wheel:
                cam = cam.zoom(0.9**io.mouse_wheel)
            state.view.camera = cam
