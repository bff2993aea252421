"""Commands on the curve editor's key selection, from its right-click menu and hotkeys: tangent presets,
insert and delete keys, numeric entry of a key's frame and value, framing. Each edit is one undo step.
UI thread only.
"""

from __future__ import annotations

import numpy as np
from imgui_bundle import imgui

from optimo_rt.model.edits import delete_keys, insert_key, move_keys, set_key_values, tangent_preset
from optimo_rt.model.scene import ChannelRef, Scene
from optimo_rt.ui.curve_gestures import HELD_MESSAGE, CurveEditorView
from optimo_rt.ui.curve_view import CurveViewState, frame_text, unit_scale
from optimo_rt.ui.state import EditorState

PRESETS = (
    ("flat", "Flat", "1"),
    ("auto", "Auto (smooth)", "2"),
    ("linear", "Linear-like", "3"),
    ("optimizer", "Optimizer's result", "4"),
    ("break", "Break tangents", ""),
    ("unify", "Unify tangents", ""),
)


def _edit_target(state: EditorState) -> Scene:
    return state.shown_scene()


def apply_preset(state: EditorState, cv: CurveViewState, preset: str) -> None:
    if not cv.keys:
        state.view.message = "select keys first (click, or drag a box)"
        return
    source = state.run.scene_of() if state.run is not None else None
    if preset == "optimizer" and source is None:
        state.view.message = "no optimization to take tangents from"
        return
    scene = tangent_preset(_edit_target(state), cv.keys.indices(), preset, source)
    state.edit(scene, f"tangents: {preset}")


def insert_keys(state: EditorState, cv: CurveViewState, refs: list[ChannelRef]) -> None:
    """Keys at the current frame on the selected curves (the legend's, or those with selected keys;
    with neither, every curve shown)."""
    target = [r for r in refs if r in cv.active or r in cv.keys.channels()] or refs
    t = cv.snap_time(state.view.time)
    scene, n = insert_key(_edit_target(state), target, t)
    if n == 0:
        state.view.message = f"a key is already at frame {t:g}"
        return
    state.edit(scene, "insert key" if n == 1 else f"insert {n} keys")
    cv.keys.select([(r, int(np.argmin(np.abs(scene.channel(r).keys[:, 0] - t)))) for r in target], "replace")


def remove_keys(state: EditorState, cv: CurveViewState) -> None:
    if not cv.keys:
        return
    scene, n = delete_keys(_edit_target(state), cv.keys.indices())
    if n < len(cv.keys):
        state.view.message = "a curve keeps at least one key"
    if n:
        state.edit(scene, "delete key" if n == 1 else f"delete {n} keys")
    cv.keys.clear()


def set_selected_frame(state: EditorState, cv: CurveViewState, frame: float) -> None:
    """Numeric entry: the selected keys to ``frame``, one key a curve (each kept between its neighbours);
    several keys of one curve keep their spacing (drag them), so that is refused with a message."""
    chosen = cv.keys.indices()
    if any(len(ks) > 1 for ks in chosen.values()):
        state.view.message = "several keys of one curve cannot share a frame: drag them instead"
        return
    scene = _edit_target(state)
    held_any = False
    for ref, (k,) in chosen.items():
        t0 = float(scene.channel(ref).keys[k, 0])
        scene, held = move_keys(scene, {ref: [k]}, cv.snap_time(frame) - t0, {}, cv.min_gap())
        held_any = held_any or held
    state.edit(scene, "set key frame" if len(chosen) == 1 else "set key frames")
    if held_any:
        state.view.message = HELD_MESSAGE


def set_selected_value(state: EditorState, cv: CurveViewState, value: float) -> None:
    """Numeric entry: every selected key to ``value`` (display units)."""
    chosen = cv.keys.indices()
    values = {r: value / unit_scale(r, cv.degrees) for r in chosen}
    state.edit(set_key_values(_edit_target(state), chosen, values), "set key value")


# -- the window ------------------------------------------------------------------------------------
def hotkeys(state: EditorState, cv: CurveViewState, refs: list[ChannelRef], shown: Scene) -> None:
    io = imgui.get_io()
    if io.key_ctrl or io.key_super or io.key_alt:
        if io.key_ctrl and imgui.is_key_pressed(imgui.Key.a, False):
            cv.keys.select([(r, k) for r in refs for k in range(len(shown.channel(r).keys))], "replace")
        return

    def pressed(key: imgui.Key) -> bool:
        return imgui.is_key_pressed(key, False)

    if pressed(imgui.Key.f):
        cv.frame_selected(shown, refs)
    if pressed(imgui.Key.a):
        cv.frame_curves(shown, refs)
    if pressed(imgui.Key.w):
        cv.tool = "move"
    if pressed(imgui.Key.r):
        cv.tool = "scale"
    for (preset, _, _), key in zip(
        PRESETS[:4], (imgui.Key._1, imgui.Key._2, imgui.Key._3, imgui.Key._4), strict=True
    ):
        if pressed(key):
            apply_preset(state, cv, preset)
    if pressed(imgui.Key.i):
        insert_keys(state, cv, refs)
    if pressed(imgui.Key.delete) or pressed(imgui.Key.backspace):
        remove_keys(state, cv)


def key_menu(
    state: EditorState, view: CurveEditorView, cv: CurveViewState, refs: list[ChannelRef], shown: Scene
) -> None:
    view.menu_items.clear()
    if view.open_menu:
        imgui.open_popup("##curve_menu")
        view.open_menu = False
    if not imgui.begin_popup("##curve_menu"):
        return

    def item(name: str, shortcut: str = "", selected: bool = False, enabled: bool = True) -> bool:
        clicked = bool(imgui.menu_item(name, shortcut, selected, enabled)[0])
        a, b = imgui.get_item_rect_min(), imgui.get_item_rect_max()
        view.menu_items[name.split(" at ")[0]] = (0.5 * (a.x + b.x), 0.5 * (a.y + b.y))
        return clicked

    some = bool(cv.keys)
    imgui.text_disabled(f"tangents of {len(cv.keys)} selected key{'s' if len(cv.keys) != 1 else ''}")
    for preset, name, key in PRESETS:
        enabled = some and (preset != "optimizer" or state.run is not None)
        if item(name, key, False, enabled):
            apply_preset(state, cv, preset)
    imgui.separator()
    if item(f"Insert key at frame {frame_text(cv.snap, state.view.time)}", "I", False, bool(refs)):
        insert_keys(state, cv, refs)
    if item("Delete keys", "Del", False, some):
        remove_keys(state, cv)
    imgui.separator()
    if item("Frame all", "A"):
        cv.frame_curves(shown, refs)
    if item("Frame selected", "F"):
        cv.frame_selected(shown, refs)
    imgui.separator()
    if item("Snap to whole frames", "", cv.snap):
        cv.snap = not cv.snap
    if item("Values in degrees", "", cv.degrees):
        cv.set_degrees(not cv.degrees, refs)
    if item("Handles of every key", "", cv.all_handles):
        cv.all_handles = not cv.all_handles
    imgui.end_popup()
