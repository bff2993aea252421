"""Dear ImGui with no window: frames driven by hand, mouse events simulated (see STACK-NOTES)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from imgui_bundle import imgui, implot

from optimo_rt.model.scene import Scene
from optimo_rt.solver.session import SolverOptions
from optimo_rt.ui.state import EditorState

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
        self,
        draw: Callable[[], Any],
        start: tuple[float, float],
        end: tuple[float, float],
        steps: int = 6,
        button: int = 0,
        mods: tuple[str, ...] = (),
    ) -> None:
        """Press at ``start``, move to ``end`` over a few frames, release: one drag gesture (``button``
        0 left, 1 right, 2 middle; ``mods`` held throughout: "shift", "ctrl", "alt")."""
        io = imgui.get_io()
        self._mods(mods, True)
        io.add_mouse_pos_event(*start)
        self.frame(draw)
        io.add_mouse_button_event(button, True)
        self.frame(draw)
        for k in range(1, steps + 1):
            f = k / steps
            io.add_mouse_pos_event(start[0] + (end[0] - start[0]) * f, start[1] + (end[1] - start[1]) * f)
            self.frame(draw)
        io.add_mouse_button_event(button, False)
        self.frame(draw)
        self._mods(mods, False)
        self.frame(draw)

    def click(
        self, draw: Callable[[], Any], at: tuple[float, float], button: int = 0, mods: tuple[str, ...] = ()
    ) -> None:
        self.drag(draw, at, at, steps=1, button=button, mods=mods)

    def key(self, draw: Callable[[], Any], key: imgui.Key, mods: tuple[str, ...] = ()) -> None:
        """Press and release a key (with modifiers), a frame each."""
        io = imgui.get_io()
        self._mods(mods, True)
        io.add_key_event(key, True)
        self.frame(draw)
        io.add_key_event(key, False)
        self._mods(mods, False)
        self.frame(draw)

    def wheel(
        self, draw: Callable[[], Any], at: tuple[float, float], amount: float, mods: tuple[str, ...] = ()
    ) -> None:
        io = imgui.get_io()
        self._mods(mods, True)
        io.add_mouse_pos_event(*at)
        self.frame(draw)
        io.add_mouse_wheel_event(0.0, amount)
        self.frame(draw)
        self._mods(mods, False)
        self.frame(draw)

    def type_text(self, draw: Callable[[], Any], text: str) -> None:
        """Type into the focused field, then Enter."""
        io = imgui.get_io()
        for ch in text:
            io.add_input_character(ord(ch))
            self.frame(draw)
        self.key(draw, imgui.Key.enter)

    def _mods(self, mods: tuple[str, ...], down: bool) -> None:
        io = imgui.get_io()
        keys = {"shift": imgui.Key.mod_shift, "ctrl": imgui.Key.mod_ctrl, "alt": imgui.Key.mod_alt}
        for m in mods:
            io.add_key_event(keys[m], down)

    def close(self) -> None:
        implot.destroy_context(self.plot_ctx)
        imgui.destroy_context(self.ctx)


def wait_until(cond: Callable[[], Any], timeout: float = 120.0) -> None:
    """Poll ``cond`` until it holds (a bound against a broken run, not a timing assertion)."""
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, "condition not reached"
        time.sleep(0.005)


def settle_run(st: EditorState) -> None:
    """Wait for the editor's run to end and the editor to take (or refuse) its result."""
    run = st.run
    assert run is not None
    wait_until(lambda: run.ready or bool(run.error))
    assert run.session is not None and run.session.finished(120)
    st.poll()


def optimized(scene: Scene, max_evaluations: int) -> EditorState:
    """An editor on ``scene`` after a run of at most ``max_evaluations`` has ended and been taken."""
    st = EditorState(scene, worker="thread")
    st.options = SolverOptions(max_evaluations=max_evaluations)
    st.optimize()
    settle_run(st)
    return st


def menus_frame(app: Any) -> Callable[[], None]:
    """A frame of the editor's menu bar in a window of its own, then the app's windows and prompts."""

    def draw() -> None:
        imgui.set_next_window_pos(imgui.ImVec2(0, 0))
        imgui.set_next_window_size(imgui.ImVec2(400, 300))
        imgui.begin("menus", None, imgui.WindowFlags_.menu_bar)
        if imgui.begin_menu_bar():
            app.show_menus()
            imgui.end_menu_bar()
        imgui.end()
        app.show_gui()

    return draw
