"""What keeps a result the animator's, in the optimizer panel: the global regularization slider's
default (``DEFAULT_REGULARIZATION``, marked on the slider; one click back to it), its naive end (0: the
paper's demonstration of why regularization exists, said so on the slider and in a line under it), and
the two switches of the limits (``Settings.joint_limits``, ``Settings.keep_keyed_extent``), undoable as
any setting. UI thread only.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from imgui_bundle import imgui

from optimo_rt.model.scene import DEFAULT_REGULARIZATION
from optimo_rt.ui.scene_edits import edit_settings
from optimo_rt.ui.text_fit import wrapped_colored, wrapped_disabled

if TYPE_CHECKING:
    from optimo_rt.ui.state import EditorState

NAIVE = "naive (the paper's demonstration)"
NAIVE_NOTE = (
    "no regularization: the paper's demonstration of why regularization exists; bends and spins are "
    "likely (the plausibility report names them)"
)
NOTE = f"{DEFAULT_REGULARIZATION:g} (marked) = default; 0 = naive; per-joint weights in the hierarchy"
LOG_ZERO = 1e-3  # imgui's logarithmic slider puts 0 at 10^-precision (the format's 3 decimals)
GRAB_PADDING = 2.0  # imgui's slider keeps its grab this far inside the frame
MARK = (1.0, 0.85, 0.3, 0.9)


def regularization_format(reg: float) -> str:
    """The slider's text (an imgui format): the naive end named, the default marked."""
    if reg == 0.0:
        return NAIVE
    default = " (default)" if np.isclose(reg, DEFAULT_REGULARIZATION, rtol=1e-4) else ""
    return f"global %.3f{default}"


def slider_fraction(value: float, top: float) -> float:
    """Where ``value`` sits along imgui's logarithmic slider from 0 to ``top`` (0 .. 1)."""
    if value <= LOG_ZERO:
        return 0.0
    return float(np.clip(np.log(value / LOG_ZERO) / np.log(top / LOG_ZERO), 0.0, 1.0))


def mark_default(top: float) -> None:
    """A tick on the slider just drawn where the default sits (its tooltip names it)."""
    lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()
    grab = imgui.get_style().grab_min_size
    usable = hi.x - lo.x - 2 * GRAB_PADDING - grab
    x = lo.x + GRAB_PADDING + grab / 2 + usable * slider_fraction(DEFAULT_REGULARIZATION, top)
    colour = imgui.get_color_u32(imgui.ImVec4(*MARK))
    draw = imgui.get_window_draw_list()
    draw.add_line(imgui.ImVec2(x, hi.y - 5), imgui.ImVec2(x, hi.y), colour, 2.0)
    draw.add_line(imgui.ImVec2(x, lo.y), imgui.ImVec2(x, lo.y + 3), colour, 2.0)


def gui_regularization_note(state: EditorState) -> None:
    """The line under the slider (the naive one at 0), and the button back to the default."""
    reg = state.weights.regularization
    if not np.isclose(reg, DEFAULT_REGULARIZATION, rtol=1e-4):
        pressed = imgui.small_button(f"default {DEFAULT_REGULARIZATION:g}")
        if pressed:
            state.set_weights(replace(state.weights, regularization=DEFAULT_REGULARIZATION), gesture=False)
    note = NAIVE_NOTE if reg == 0.0 else NOTE
    if reg == 0.0:
        wrapped_colored(imgui.ImVec4(1.0, 0.7, 0.3, 1.0), note)
    else:
        wrapped_disabled(note)


def gui_limit_switches(state: EditorState) -> None:
    """The two limits switches (each change one undo step; the next run keeps to them)."""
    s = state.document.scene.settings
    changed, on = imgui.checkbox("joint limits", s.joint_limits)
    if changed:
        edit_settings(state, f"joint limits {'on' if on else 'off'}", joint_limits=on)
    imgui.same_line()
    changed, on = imgui.checkbox("keyed extent", s.keep_keyed_extent)  # short: the panel is narrow
    imgui.set_item_tooltip("keep each curve within its keys' span and a margin of max(20 deg, half the span)")
    if changed:
        edit_settings(state, f"keep the keyed extent {'on' if on else 'off'}", keep_keyed_extent=on)
    if not (s.joint_limits or s.keep_keyed_extent):
        wrapped_disabled("no limits: the optimizer may bend any joint any way (the paper's naive world)")
