"""The docked area's background painted by the frame's clear rather than blended by ImGui, twice.

ImGui fills the docked area with the theme's translucent WindowBg two times over: the dock space's
own background (drawn when hello_imgui calls DockSpace() at the start of a frame), then each docked
window's over it. On llvmpipe (Mesa's CPU rasterizer: Xvfb, remote desktops, machines without a GPU)
blending one 1280x720 layer costs about 11 ms, a third of the Fox's frame; the clear that starts every
frame costs almost nothing. So the clear paints the very colour those two layers composite to, and
neither is drawn: a window docked in the dock space draws no background (NoBackground, set for the
next frame while it is docked; a floating window, or one in a floating dock node, keeps its own), and
WindowBg is transparent from the end of a frame's submission (:meth:`Backdrop.end_frame`) to the first
of the app's callbacks after DockSpace() (:meth:`Backdrop.begin_frame`), which puts it back. A theme
chosen meanwhile (View > Theme) is kept: the clear follows whatever WindowBg is. UI thread only.
"""

from __future__ import annotations

from collections.abc import Callable

from imgui_bundle import hello_imgui, imgui

Rgba = tuple[float, float, float, float]
Params = hello_imgui.RunnerParams
CLEAR: Rgba = (0.0, 0.0, 0.0, 0.0)  # hello_imgui's default clear colour, under everything ImGui draws
TRANSPARENT = imgui.ImVec4(0.0, 0.0, 0.0, 0.0)
LAYERS = 2  # the dock space's background, then the docked window's
CLEAR_PAINTS = True  # False: ImGui blends both layers, as before (the frame benchmark's reference)


def composite(color: Rgba, layers: int, under: Rgba = CLEAR) -> Rgba:
    """The opaque colour that ``layers`` fills of ``color`` blended over ``under`` leave on screen
    (ImGui's blending: rgb = a * src + (1 - a) * dst; the alpha channel: a + (1 - a) * dst)."""
    r, g, b, a = color
    out = under
    for _ in range(layers):
        out = (
            a * r + (1 - a) * out[0],
            a * g + (1 - a) * out[1],
            a * b + (1 - a) * out[2],
            a + (1 - a) * out[3],
        )
    return (out[0], out[1], out[2], 1.0)


def docked_in_dock_space() -> bool:
    """Whether the current window is docked in a dock space (not floating, not in a floating node)."""
    node = imgui.internal.get_current_window().dock_node
    while node is not None and node.parent_node is not None:
        node = node.parent_node
    return node is not None and node.is_dock_space()


class Backdrop:
    def __init__(self, params: Callable[[], Params] = hello_imgui.get_runner_params) -> None:
        self.params = params  # the running app's (tests: their own)
        self.window_bg: Rgba | None = None  # the theme's WindowBg while end_frame made it transparent
        self.active = False  # set once hello_imgui runs the frames (headless tests draw without it)

    def window(self, label: str, gui: Callable[[], None]) -> Callable[[], None]:
        """``gui`` of the dockable window ``label``, which draws no background while it is docked."""

        def framed() -> None:
            if self.active:
                docked = CLEAR_PAINTS and docked_in_dock_space()
                w = self.params().docking_params.dockable_window_of_name(label)
                if w is not None:
                    w.imgui_window_flags = imgui.WindowFlags_.no_background if docked else 0
            gui()

        return framed

    def begin_frame(self) -> None:
        """WindowBg back (unless a theme replaced it meanwhile); the clear paints the docked area."""
        if not (self.active and CLEAR_PAINTS):
            return
        style = imgui.get_style()
        c = style.color_(imgui.Col_.window_bg)
        if self.window_bg is not None and (c.x, c.y, c.z, c.w) == CLEAR:
            style.set_color_(imgui.Col_.window_bg, imgui.ImVec4(*self.window_bg))
            c = style.color_(imgui.Col_.window_bg)
        self.window_bg = None
        params = self.params().imgui_window_params
        params.background_color = imgui.ImVec4(*composite((c.x, c.y, c.z, c.w), LAYERS))

    def end_frame(self) -> None:
        """Every window of this frame is submitted: WindowBg transparent until :meth:`begin_frame`."""
        if not (self.active and CLEAR_PAINTS):
            return
        style = imgui.get_style()
        c = style.color_(imgui.Col_.window_bg)
        self.window_bg = (c.x, c.y, c.z, c.w)
        style.set_color_(imgui.Col_.window_bg, TRANSPARENT)
