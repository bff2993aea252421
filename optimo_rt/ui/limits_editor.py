"""A joint's limits, edited in the hierarchy (its context menu): per rotation channel the limit in force
and its source; "set" makes it the joint's own (then edited as two numbers in degrees), "clear" gives the
channel back to the anatomical table or its keyed extent (``with_joint_limit``). Each change is one undo
step; a drag of the numbers is one step on release. UI thread only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from imgui_bundle import imgui

from optimo_rt.model.joint_limits import with_joint_limit
from optimo_rt.model.rig import ROTATION_CHANNELS, JointLimit
from optimo_rt.model.scene import Scene
from optimo_rt.ui.limits_view import shown_limits, source_name
from optimo_rt.ui.scene_edits import edit_scene, with_joint

if TYPE_CHECKING:
    from optimo_rt.ui.state import EditorState

MAX_DEGREES = 360.0


def set_joint_limit(
    state: EditorState, joint: str, axis: int, limit: JointLimit | None, gesture: bool = False
) -> None:
    """Set (or with None clear) ``joint``'s own limit on ``axis``: one undo step (``gesture``: part of a
    drag, one step when it ends). The bounds are put in order."""
    if limit is not None and limit.lo > limit.hi:
        limit = JointLimit(limit.hi, limit.lo)
    channel = f"{joint}.{ROTATION_CHANNELS[axis]}"
    label = f"limit {channel}" if limit is not None else f"clear the limit of {channel}"

    def change(scene: Scene) -> Scene:
        j = scene.rig.joints[scene.rig.index(joint)]
        return with_joint(scene, with_joint_limit(j, axis, limit))

    edit_scene(state, change, label, gesture)


def gui_limits_menu(state: EditorState, j: int) -> None:
    """The body of joint ``j``'s context menu (inside an open popup)."""
    scene = state.document.scene
    joint = scene.rig.joints[j]
    limits = shown_limits(state)
    imgui.text(f"limits of {joint.name}")
    imgui.separator()
    own = joint.limits or (None, None, None)
    for axis, name in enumerate(ROTATION_CHANNELS):
        c = limits.of(joint.name, axis)
        if c is None:
            continue
        imgui.push_id(f"{joint.name}{axis}")
        mine = own[axis]
        if mine is None:
            imgui.text(f"{name}: {np.degrees(c.lo):.1f} .. {np.degrees(c.hi):.1f} deg ({source_name(c)})")
            imgui.same_line()
            pressed = imgui.small_button(f"set##set {name}")
            imgui.set_item_tooltip("make this range the joint's own, to edit")
            if pressed:
                set_joint_limit(state, joint.name, axis, JointLimit(c.lo, c.hi))
        else:
            imgui.text(f"{name}:")
            imgui.same_line()
            imgui.set_next_item_width(150)
            values = [float(np.degrees(mine.lo)), float(np.degrees(mine.hi))]
            changed, values = imgui.drag_float2("deg", values, 0.5, -MAX_DEGREES, MAX_DEGREES, "%.1f")
            released = imgui.is_item_deactivated_after_edit()
            if changed:
                lo, hi = (float(np.radians(v)) for v in values)
                set_joint_limit(state, joint.name, axis, JointLimit(lo, hi), gesture=True)
            if released:
                state.document.end_gesture(f"limit {joint.name}.{name}")
            imgui.same_line()
            pressed = imgui.small_button(f"clear##clear {name}")
            imgui.set_item_tooltip("back to the anatomical table or the keyed extent")
            if pressed:
                set_joint_limit(state, joint.name, axis, None)
            if c.widened:
                orange = imgui.ImVec4(1.0, 0.6, 0.15, 1.0)
                imgui.text_colored(orange, "  widened: the original motion breaks it")
        imgui.pop_id()
    imgui.separator()
    imgui.text_disabled("the optimizer keeps to these when 'joint limits' is on (optimizer panel)")
