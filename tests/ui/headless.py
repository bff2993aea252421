"""Dear ImGui with no window: frames driven by hand, mouse events simulated (see STACK-NOTES)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from imgui_bundle import imgui, implot

SIZE = (1000.0, 700.0)


class HeadlessImGui:
    def __init__(self) -> None:
        self.ctx = imgui.create_context()
        self.plot_ctx = implot.create_context()
        io = imgui.get_io()
        io.display_size = imgui.ImVec2(*SIZE)
        io.delta_time = 1.0 / 60.0
        io.set_ini_filename(None)
        io.backend_flags |= imgui.BackendFlags_.renderer_has_textures

    def frame(self, draw: Callable[[], Any]) -> None:
        imgui.new_frame()
        imgui.set_next_window_pos(imgui.ImVec2(0, 0))
        imgui.set_next_window_size(imgui.ImVec2(*SIZE))
        imgui.begin("test window")
        draw()
        imgui.end()
        imgui.render()
        for tex in imgui.get_platform_io().textures:
            if tex.status != imgui.ImTextureStatus.ok:
                tex.set_tex_id(1)
                tex.status = imgui.ImTextureStatus.ok

    def drag(
        self, draw: Callable[[], Any], start: tuple[float, float], end: tuple[float, float], steps: int = 6
    ) -> None:
        """Press at ``start``, move to ``end`` over a few frames, release: one drag gesture."""
        io = imgui.get_io()
        io.add_mouse_pos_event(*start)
        self.frame(draw)
        io.add_mouse_button_event(0, True)
        self.frame(draw)
        for k in range(1, steps + 1):
            f = k / steps
            io.add_mouse_pos_event(start[0] + (end[0] - start[0]) * f, start[1] + (end[1] - start[1]) * f)
            self.frame(draw)
        io.add_mouse_button_event(0, False)
        self.frame(draw)
        self.frame(draw)

    def click(self, draw: Callable[[], Any], at: tuple[float, float], frames_after: int = 2) -> None:
        """Move to ``at``, press and release the left button: one click."""
        io = imgui.get_io()
        io.add_mouse_pos_event(*at)
        self.frame(draw)
        io.add_mouse_button_event(0, True)
        self.frame(draw)
        io.add_mouse_button_event(0, False)
        for _ in range(frames_after):
            self.frame(draw)

    def type_text(self, draw: Callable[[], Any], text: str, select_all: bool = True) -> None:
        """Type ``text`` into the focused text field (replacing what it held with ``select_all``)."""
        io = imgui.get_io()
        if select_all:
            self.key(draw, imgui.Key.a, ctrl=True)
        io.add_input_characters_utf8(text)
        self.frame(draw)

    def key(self, draw: Callable[[], Any], key: imgui.Key, ctrl: bool = False, shift: bool = False) -> None:
        """Press and release ``key`` (with ctrl / shift held)."""
        io = imgui.get_io()
        for mod, down in ((imgui.Key.mod_ctrl, ctrl), (imgui.Key.mod_shift, shift)):
            if down:
                io.add_key_event(mod, True)
        io.add_key_event(key, True)
        self.frame(draw)
        io.add_key_event(key, False)
        for mod, down in ((imgui.Key.mod_ctrl, ctrl), (imgui.Key.mod_shift, shift)):
            if down:
                io.add_key_event(mod, False)
        self.frame(draw)

    def close(self) -> None:
        implot.destroy_context(self.plot_ctx)
        imgui.destroy_context(self.ctx)
