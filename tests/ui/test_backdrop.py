"""The docked area's background is painted by the frame's clear, in the colour ImGui's two translucent
layers gave; floating windows keep their own background; a theme chosen meanwhile is kept."""

from __future__ import annotations

import pytest
from imgui_bundle import hello_imgui, imgui

from optimo_rt.ui.backdrop import Backdrop, composite, docked_in_dock_space
from tests.ui.headless import HeadlessImGui


def test_composite_is_imguis_blending_layer_over_layer() -> None:
    # by hand: half-transparent red once over black is (0.5, 0, 0); a second layer adds half of
    # what is left: 0.5 + 0.5 * 0.5 = 0.75
    assert composite((1.0, 0.0, 0.0, 0.5), 1) == pytest.approx((0.5, 0.0, 0.0, 1.0))
    assert composite((1.0, 0.0, 0.0, 0.5), 2) == pytest.approx((0.75, 0.0, 0.0, 1.0))
    # over white: 0.5 * 0 + 0.5 * 1 = 0.5 in green and blue
    assert composite((1.0, 0.0, 0.0, 0.5), 1, (1.0, 1.0, 1.0, 1.0)) == pytest.approx((1.0, 0.5, 0.5, 1.0))
    # darcula-darker's WindowBg (35, 36, 38, alpha 221 of 255) twice over black: 255 * a * c * (2 - a)
    a = 221 / 255
    got = composite((35 / 255, 36 / 255, 38 / 255, a), 2)
    assert [round(255 * g) for g in got[:3]] == [round(c * a * (2 - a)) for c in (35, 36, 38)] == [34, 35, 37]


def _window_bg() -> tuple[float, float, float, float]:
    c = imgui.get_style().color_(imgui.Col_.window_bg)
    return (c.x, c.y, c.z, c.w)


def test_window_bg_is_transparent_between_frames_and_a_new_theme_is_kept(gui: HeadlessImGui) -> None:
    params = hello_imgui.RunnerParams()
    backdrop = Backdrop(lambda: params)
    backdrop.active = True
    style = imgui.get_style()
    style.set_color_(imgui.Col_.window_bg, imgui.ImVec4(0.2, 0.3, 0.4, 0.8))
    backdrop.begin_frame()
    clear = params.imgui_window_params.background_color
    # two layers of alpha 0.8: 0.8 c + 0.2 * 0.8 c = 0.96 c
    assert (clear.x, clear.y, clear.z, clear.w) == pytest.approx((0.192, 0.288, 0.384, 1.0))
    backdrop.end_frame()
    assert _window_bg() == (0.0, 0.0, 0.0, 0.0)  # the dock space, drawn first next frame, draws nothing
    backdrop.begin_frame()
    assert _window_bg() == pytest.approx((0.2, 0.3, 0.4, 0.8))  # back for the windows
    backdrop.end_frame()
    style.set_color_(imgui.Col_.window_bg, imgui.ImVec4(0.9, 0.9, 0.9, 1.0))  # View > Theme, meanwhile
    backdrop.begin_frame()
    assert _window_bg() == pytest.approx((0.9, 0.9, 0.9, 1.0))
    clear = params.imgui_window_params.background_color
    assert (clear.x, clear.y, clear.z) == pytest.approx((0.9, 0.9, 0.9))


def test_only_a_window_docked_in_the_dock_space_goes_without_its_background(gui: HeadlessImGui) -> None:
    params = hello_imgui.RunnerParams()
    for label in ("Docked", "Floating"):
        w = hello_imgui.DockableWindow()
        w.label = label
        params.docking_params.dockable_windows = [*params.docking_params.dockable_windows, w]
    backdrop = Backdrop(lambda: params)
    backdrop.active = True
    imgui.get_io().config_flags |= imgui.ConfigFlags_.docking_enable
    seen: dict[str, bool] = {}

    def draw() -> None:
        dock = imgui.dock_space(imgui.get_id("space"), imgui.ImVec2(600, 400))
        imgui.end()  # the test window hosts the dock space; the two windows are top level
        for label in ("Docked", "Floating"):
            if label == "Docked":
                imgui.set_next_window_dock_id(dock)
            else:
                imgui.set_next_window_pos(imgui.ImVec2(700, 100))
            imgui.begin(label)
            seen[label] = docked_in_dock_space()
            backdrop.window(label, lambda: None)()
            imgui.end()
        imgui.begin("test window")

    for _ in range(3):
        gui.frame(draw)
    assert seen == {"Docked": True, "Floating": False}
    flags = {w.label: w.imgui_window_flags for w in params.docking_params.dockable_windows}
    assert flags == {"Docked": imgui.WindowFlags_.no_background, "Floating": 0}
