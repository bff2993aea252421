"""The timeline: play, pause, loop at the scene's frame rate; scrub time; the current frame's label and
ticks where the shown curves have keys (selected keys highlighted); stepping frames (arrow keys) and
keys (`,` `.`). UI thread only."""

from __future__ import annotations

import math

import numpy as np
from imgui_bundle import imgui

from optimo_rt.model.curves import FloatArray
from optimo_rt.ui.curve_view import frame_text
from optimo_rt.ui.state import EditorState


def advance(state: EditorState, seconds: float) -> None:
    """Move the current time on by ``seconds`` of playback (wrapping or stopping at the end)."""
    if not state.view.playing:
        return
    scene = state.document.scene
    t = state.view.time + seconds * scene.fps
    if t > scene.max_frame:
        if state.view.loop:
            t = scene.min_frame + (t - scene.max_frame) % max(scene.max_frame - scene.min_frame, 1e-9)
        else:
            t = scene.max_frame
            state.view.playing = False
    state.view.time = t


def frame_label(state: EditorState) -> str:
    """The current frame as the animator reads it: whole frames when snapping is on."""
    return "frame " + frame_text(state.view.curves.snap, state.view.time)


def key_times(state: EditorState) -> FloatArray:
    """The times of the keys of the curves shown, sorted, without repeats."""
    scene = state.shown_scene()
    times = [scene.channel(r).keys[:, 0] for r in state.shown_channels()]
    return np.unique(np.concatenate(times)) if times else np.zeros(0)


def step_frame(state: EditorState, by: int) -> None:
    """One whole frame on or back (from a fractional time: to the next whole frame that way)."""
    scene = state.document.scene
    t = state.view.time
    target = math.floor(t + 1e-6) + 1 if by > 0 else math.ceil(t - 1e-6) - 1
    state.view.playing = False
    state.view.time = float(np.clip(target, scene.min_frame, scene.max_frame))


def step_key(state: EditorState, by: int) -> None:
    """To the next (``by`` > 0) or previous key of the curves shown."""
    times = key_times(state)
    t = state.view.time
    later, earlier = times[times > t + 1e-6], times[times < t - 1e-6]
    if by > 0 and len(later):
        state.view.time = float(later[0])
    elif by < 0 and len(earlier):
        state.view.time = float(earlier[-1])
    state.view.playing = False


def timeline_shortcuts(state: EditorState) -> None:
    """Arrow keys step frames, `,` and `.` step keys (anywhere but in a text field)."""
    if imgui.get_io().want_text_input:
        return
    if imgui.is_key_pressed(imgui.Key.right_arrow):
        step_frame(state, 1)
    if imgui.is_key_pressed(imgui.Key.left_arrow):
        step_frame(state, -1)
    if imgui.is_key_pressed(imgui.Key.period):
        step_key(state, 1)
    if imgui.is_key_pressed(imgui.Key.comma):
        step_key(state, -1)


def gui_timeline(state: EditorState) -> None:
    scene = state.document.scene
    cv = state.view.curves
    if imgui.button("Pause" if state.view.playing else "Play"):
        state.view.playing = not state.view.playing
    imgui.same_line()
    _, state.view.loop = imgui.checkbox("loop", state.view.loop)
    imgui.same_line()
    imgui.text(frame_label(state))
    imgui.same_line()
    imgui.set_next_item_width(-1)
    fmt = "%.0f" if cv.snap else "%.1f"
    changed, t = imgui.slider_float("##time", state.view.time, scene.min_frame, scene.max_frame, fmt)
    if changed:
        state.view.time = cv.snap_time(float(t))
    _key_ticks(state, scene.min_frame, scene.max_frame)


def _key_ticks(state: EditorState, lo: float, hi: float) -> None:
    """Ticks on the slider where the shown curves have keys; the selected keys' in yellow."""
    a, b = imgui.get_item_rect_min(), imgui.get_item_rect_max()
    grab = imgui.get_style().grab_min_size * 0.5 + imgui.get_style().frame_padding.x * 0.5
    x0, x1 = a.x + grab, b.x - grab
    draw = imgui.get_window_draw_list()
    span = max(hi - lo, 1e-9)
    plain = imgui.get_color_u32(imgui.ImVec4(0.85, 0.85, 0.85, 0.55))
    # one tick per pixel column (a mocap clip's key on every frame is a tick per column or more)
    columns = np.unique(np.round(x0 + (key_times(state) - lo) / span * (x1 - x0)))
    for x in columns.tolist():
        draw.add_line(imgui.ImVec2(x, b.y - 5), imgui.ImVec2(x, b.y - 1), plain, 1.0)
    shown = state.shown_scene()
    picked = imgui.get_color_u32(imgui.ImVec4(1.0, 0.85, 0.2, 1.0))
    for ref, k in state.view.curves.keys:
        keys = shown.channel(ref).keys
        if k < len(keys):
            x = x0 + (keys[k, 0] - lo) / span * (x1 - x0)
            draw.add_line(imgui.ImVec2(x, a.y + 1), imgui.ImVec2(x, b.y - 1), picked, 2.0)
