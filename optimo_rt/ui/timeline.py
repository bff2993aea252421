"""The timeline: play, pause, loop at the scene's frame rate; scrub time. UI thread only."""

from __future__ import annotations

from imgui_bundle import imgui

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


def gui_timeline(state: EditorState) -> None:
    scene = state.document.scene
    if imgui.button("Pause" if state.view.playing else "Play"):
        state.view.playing = not state.view.playing
    imgui.same_line()
    _, state.view.loop = imgui.checkbox("loop", state.view.loop)
    imgui.same_line()
    imgui.set_next_item_width(-1)
    changed, t = imgui.slider_float("##time", state.view.time, scene.min_frame, scene.max_frame, "frame %.1f")
    if changed:
        state.view.time = float(t)
