"""The curve editor window (ImPlot), after the habits of Maya's and Blender's graph editors: curves of
the selected joints, keys and the selected keys' aligned tangent handles (every key's
on demand), the original curves as a ghost, the cost heat
band in its own strip above the plot, the time-varying weight and its kernels, the current-time cursor,
a scrollable legend.

Mouse: left on a key selects and moves it (the key always wins over handles near it), left on a handle
turns the tangent, left-drag on empty space box-selects (shift adds, ctrl removes), middle-drag (or
alt+middle) pans, the wheel zooms about the pointer (ctrl+wheel: time only, shift+wheel: values only),
alt+right-drag zooms one axis, right-click opens the key menu. Keys (over the editor): F frames the
selection, A frames all, W/R move/scale tool, 1-4 tangent presets, I inserts keys, Delete removes them.

Every edit is one undo step: a drag previews and its release commits. UI thread only.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from imgui_bundle import imgui, implot

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.scene import ChannelRef, Kernel, Scene
from optimo_rt.ui import curve_lod
from optimo_rt.ui.contact_bars import Strip, add_bar, bar_label, hit_bar, move_edge, remove_bar, strip_height
from optimo_rt.ui.curve_commands import hotkeys, key_menu, set_selected_frame, set_selected_value
from optimo_rt.ui.curve_gestures import CurveEditorView, DrawnCurve, Gesture, handle_mouse, pick
from optimo_rt.ui.curve_lod import covered_lines, covered_markers, line_samples
from optimo_rt.ui.curve_view import (
    CurveViewState,
    PlotRect,
    SampleGrid,
    Tool,
    curve_colors,
    curve_under,
    frame_text,
    frame_ticks,
    unit_label,
    unit_scale,
)
from optimo_rt.ui.heat_band import HeatBand
from optimo_rt.ui.limits_view import draw_limit_bands, shown_bands
from optimo_rt.ui.plausibility_view import findings_by_channel, legend_tooltip, outline_flagged
from optimo_rt.ui.residual_view import ResidualStrip
from optimo_rt.ui.state import EditorState

SELECTED = (1.0, 0.96, 0.7, 1.0)  # a selected key: pale white, larger, outlined dark (no curve colour)
SELECTED_EDGE = (0.05, 0.05, 0.05, 1.0)
HANDLE_LINE = (0.97, 0.97, 0.97, 0.95)  # a handle's line (it was grey, 1 px, at 70 %: lost on a bright curve)
HANDLE_LINE_PX = 1.5
HANDLE_POINT = (1.0, 1.0, 1.0, 1.0)
KEY_PX = 3.5  # marker radius of a key, and of a selected one
SELECTED_PX = 7.0
HELD = (1.0, 0.35, 0.1, 1.0)
HEAT_STRIP_PX = 22.0
MIXED = "— mixed"  # the hint of a field whose selected keys differ
KERNEL_GRAB_AT = 0.16  # of the plot's height: a kernel's centre grab point (its width handle: 0.08)
RESIDUAL_STRIP_PX = 20.0
BAR_MARGIN_PX = 2.0
BAR_COLORS = ((0.95, 0.6, 0.25, 0.9), (0.85, 0.5, 0.2, 0.75))  # contact bars, lane by lane
GROUNDED = (0.3, 0.3, 0.3, 0.6)  # the residual strip where a contact is scheduled
BOX_FILL = (0.4, 0.6, 1.0, 0.15)
BOX_EDGE = (0.4, 0.6, 1.0, 0.8)


def _vec4(c: tuple[float, float, float, float], alpha: float | None = None) -> imgui.ImVec4:
    return imgui.ImVec4(c[0], c[1], c[2], c[3] if alpha is None else alpha)


def _u32(c: tuple[float, float, float, float]) -> int:
    return imgui.get_color_u32(imgui.ImVec4(*c))


# -- picking ---------------------------------------------------------------------------------------
def _toolbar(state: EditorState, cv: CurveViewState, refs: list[ChannelRef], view: CurveEditorView) -> None:
    """One row that keeps its layout whatever is selected (the plot below never jumps)."""
    tools: tuple[tuple[Tool, str], ...] = (("move", "Move (W)"), ("scale", "Scale (R)"))
    for tool, name in tools:
        if imgui.radio_button(name, cv.tool == tool):
            cv.tool = tool
        imgui.same_line()
    _, cv.snap = imgui.checkbox("snap", cv.snap)
    imgui.same_line()
    changed, degrees = imgui.checkbox("deg", cv.degrees)
    if changed:
        cv.set_degrees(degrees, refs)
    imgui.same_line()
    _, cv.all_handles = imgui.checkbox("all handles", cv.all_handles)
    imgui.set_item_tooltip("tangent handles of every key (else of the selected keys only)")
    imgui.same_line()
    imgui.text("|")
    imgui.same_line()
    scene = state.shown_scene()
    n = len(cv.keys)
    frames = np.array([scene.channel(r).keys[k, 0] for r, k in cv.keys])
    values = np.array([scene.channel(r).keys[k, 1] * unit_scale(r, cv.degrees) for r, k in cv.keys])
    imgui.text("frame")
    imgui.same_line()
    frame = _numeric_field(state, "##frame", frames, 56, frame_format(cv.snap, frames))
    if frame is not None:
        set_selected_frame(state, cv, frame)
    imgui.same_line()
    imgui.text("value")
    imgui.same_line()
    value = _numeric_field(state, "##value", values, 72, "%.3f")
    if value is not None:
        set_selected_value(state, cv, value)
    imgui.same_line()
    if view.holding(state.document.scene):
        imgui.text_colored(_vec4(HELD), "held")  # short: the toolbar ends where the window does
        imgui.set_item_tooltip("held at the neighbour key: keys keep their order")
    else:
        imgui.text_disabled(f"{n} key{'' if n == 1 else 's'}")


def frame_format(snap: bool, frames: FloatArray) -> str:
    """How the frame field shows the selected keys' frame: whole frames while snapping, unless a key
    sits between frames (an import's, or moved with snap off): the field never rounds a key it shows."""
    whole = bool(np.all(np.abs(frames - np.round(frames)) < 5e-4))
    return "%.0f" if snap and whole else "%.2f"


def _numeric_field(
    state: EditorState, label: str, numbers: FloatArray, width: float, fmt: str
) -> float | None:
    """A toolbar field of the selected keys' frames or values: their number when they agree, empty with
    a "mixed" hint when they differ; what is entered (Enter) is returned, for every selected key."""
    imgui.set_next_item_width(width)
    enter = imgui.InputTextFlags_.enter_returns_true
    if len(numbers) and float(np.ptp(numbers)) > 1e-9:
        done, text = imgui.input_text_with_hint(label, MIXED, "", enter)
        if not done or not text.strip():
            return None
        try:
            return float(text)
        except ValueError:
            state.view.message = f"not a number: {text.strip()!r}"
            return None
    imgui.begin_disabled(len(numbers) == 0)
    done, number = imgui.input_float(label, float(numbers[0]) if len(numbers) else 0.0, 0.0, 0.0, fmt, enter)
    imgui.end_disabled()
    return float(number) if done and len(numbers) else None


def _legend(state: EditorState, cv: CurveViewState, refs: list[ChannelRef], labels: list[str]) -> None:
    """Every shown curve, scrollable, names whole; clicking picks curves (ctrl/shift: several); its
    tooltip, the channel's limits and what the plausibility report found on it."""
    flagged = findings_by_channel(state)
    bands = shown_bands(state, refs)
    for i, (ref, label, color) in enumerate(zip(refs, labels, curve_colors(refs), strict=True)):
        imgui.color_button(f"##c{i}", _vec4(color), imgui.ColorEditFlags_.no_tooltip, imgui.ImVec2(10, 10))
        imgui.same_line()
        mark = "  (!)" if label in flagged else ""  # the plausibility report names this curve
        clicked, _ = imgui.selectable(f"{label}{mark}##legend", ref in cv.active)
        legend_tooltip(flagged, label, bands[ref].text if ref in bands else "")
        if clicked:
            io = imgui.get_io()
            if io.key_ctrl or io.key_shift:
                cv.active ^= {ref}
            else:
                cv.active = set() if cv.active == {ref} else {ref}


def gui_curve_editor(state: EditorState, view: CurveEditorView) -> None:
    """Draw the curve editor into the current window."""
    cv = state.view.curves
    shown = state.shown_scene()
    refs = state.shown_channels()
    rig = state.document.scene.rig
    labels = [r.label(rig) for r in refs]
    cv.keys.prune(shown, refs)
    cv.active &= set(refs)
    if cv.t_range is None or cv.v_range is None:
        cv.frame_curves(shown, refs)
    elif tuple(refs) != cv.fitted_for:
        cv.frame_curves(shown, refs, time_too=False)  # the value axis refits to the selection
    hovered = imgui.is_window_hovered(imgui.HoveredFlags_.child_windows)
    _toolbar(state, cv, refs, view)
    avail = imgui.get_content_region_avail()
    widest = max((imgui.calc_text_size(s).x for s in labels), default=60.0)
    legend_w = float(min(widest + 48.0, max(avail.x * 0.35, 120.0)))
    imgui.begin_child(
        "##legend",
        imgui.ImVec2(legend_w, 0),
        imgui.ChildFlags_.borders,
        imgui.WindowFlags_.horizontal_scrollbar,
    )
    _heat_legend(state.heat.last())
    _legend(state, cv, refs, labels)
    imgui.end_child()
    imgui.same_line()
    _plots(state, view, cv, refs, labels, shown)
    if hovered and not imgui.get_io().want_text_input:
        hotkeys(state, cv, refs, shown)
    key_menu(state, view, cv, refs, shown)


def _plots(
    state: EditorState,
    view: CurveEditorView,
    cv: CurveViewState,
    refs: list[ChannelRef],
    labels: list[str],
    shown: Scene,
) -> None:
    avail = imgui.get_content_region_avail()
    height = max(avail.y, 80.0)
    scene = state.document.scene
    strips = [HEAT_STRIP_PX]  # the heat band, a free root's residual, the contact bars, then the curves
    residual = scene.settings.root == "free"
    if residual:
        strips.append(RESIDUAL_STRIP_PX)
    bars = strip_height(scene.settings.contacts)
    if bars:
        strips.append(bars + 2 * BAR_MARGIN_PX)
    rows = [px / height for px in strips]
    ratios = implot.SubplotsRowColRatios([*rows, max(1.0 - sum(rows), 0.1)], [1.0])
    flags = implot.SubplotFlags_.no_resize | implot.SubplotFlags_.no_menus | implot.SubplotFlags_.no_title
    if not implot.begin_subplots("##curve_plots", len(rows) + 1, 1, imgui.ImVec2(-1, height), flags, ratios):
        return
    assert cv.t_range is not None and cv.v_range is not None
    plot_flags = (
        implot.Flags_.no_title
        | implot.Flags_.no_legend
        | implot.Flags_.no_menus
        | implot.Flags_.no_box_select
        | implot.Flags_.no_mouse_text
    )
    if implot.begin_plot("##heat", imgui.ImVec2(-1, -1), plot_flags):
        none = (
            implot.AxisFlags_.no_tick_labels
            | implot.AxisFlags_.no_tick_marks
            | implot.AxisFlags_.no_grid_lines
        )
        implot.setup_axes("", "", none, none)
        implot.setup_axes_limits(cv.t_range[0], cv.t_range[1], 0.0, 1.0, implot.Cond_.always)
        _heat_strip(state, view, cv)
        implot.end_plot()
    strip_axes = (
        implot.AxisFlags_.no_tick_labels | implot.AxisFlags_.no_tick_marks | implot.AxisFlags_.no_grid_lines
    )
    quiet = plot_flags | implot.Flags_.no_inputs  # it only shows (an axis of one taking inputs lit up)
    if residual and implot.begin_plot("##residual", imgui.ImVec2(-1, -1), quiet):
        implot.setup_axes("", "", strip_axes, strip_axes)
        implot.setup_axes_limits(cv.t_range[0], cv.t_range[1], 0.0, 1.0, implot.Cond_.always)
        _residual_strip(state)
        implot.end_plot()
    if bars and implot.begin_plot("##contacts", imgui.ImVec2(-1, -1), plot_flags):
        implot.setup_axes("", "", strip_axes, strip_axes)
        implot.setup_axes_limits(cv.t_range[0], cv.t_range[1], 0.0, 1.0, implot.Cond_.always)
        _contact_strip(state, view, cv)
        implot.end_plot()
    if implot.begin_plot("##curves", imgui.ImVec2(-1, -1), plot_flags):
        implot.setup_axes("frame", unit_label(refs, cv.degrees))
        implot.setup_axes_limits(
            cv.t_range[0], cv.t_range[1], cv.v_range[0], cv.v_range[1], implot.Cond_.always
        )
        if cv.snap:  # whole-frame ticks (the width is last frame's: asking for this one ends setup)
            width = view.rect.w if view.rect is not None else avail.x
            implot.setup_axis_ticks(implot.ImAxis_.x1, frame_ticks(*cv.t_range, width))
        pos, size = implot.get_plot_pos(), implot.get_plot_size()
        rect = PlotRect(pos.x, pos.y, size.x, size.y, *cv.t_range, *cv.v_range)
        view.rect = rect
        _curve_plot(state, view, cv, refs, labels, shown, rect)
        implot.end_plot()
    implot.end_subplots()


def _heat_strip(state: EditorState, view: CurveEditorView, cv: CurveViewState) -> None:
    """The cost heat band in its own strip; a press (and drag) in it scrubs the current time."""
    band = state.heat_band()
    if band is not None:
        # the document's fixed log scale (the original's 5th percentile to its peak): see ui/heat_band.py
        values = band.levels()[None, :].astype(np.float64)
        implot.push_colormap(implot.Colormap_.hot)
        implot.plot_heatmap(
            "##heat",
            np.ascontiguousarray(values),
            0.0,
            1.0,
            "",
            implot.Point(float(band.times[0]), 0.0),
            implot.Point(float(band.times[-1]), 1.0),
        )
        implot.pop_colormap()
    draw = implot.get_plot_draw_list()
    view.strip = (implot.get_plot_pos().y, implot.get_plot_pos().y + implot.get_plot_size().y)
    p = implot.plot_to_pixels(state.view.time, 1.0)
    q = implot.plot_to_pixels(state.view.time, 0.0)
    draw.add_line(p, q, _u32((1.0, 1.0, 1.0, 0.9)), 1.5)
    draw.add_text(
        imgui.ImVec2(p.x + 3, p.y), _u32((1.0, 1.0, 1.0, 1.0)), frame_text(cv.snap, state.view.time)
    )
    io = imgui.get_io()
    g = view.gesture
    pos, size = implot.get_plot_pos(), implot.get_plot_size()
    over = imgui.is_window_hovered(imgui.HoveredFlags_.allow_when_blocked_by_active_item)
    inside = over and pos.x <= io.mouse_pos.x <= pos.x + size.x and pos.y <= io.mouse_pos.y <= pos.y + size.y
    if g is None and inside and imgui.is_mouse_clicked(imgui.MouseButton_.left):
        view.gesture = g = Gesture("scrub", (io.mouse_pos.x, io.mouse_pos.y), (0.0, 0.0))
    if g is not None and g.kind == "scrub":
        if imgui.is_mouse_down(imgui.MouseButton_.left):
            t = implot.get_plot_mouse_pos().x
            scene = state.document.scene
            state.view.time = float(np.clip(cv.snap_time(t), scene.min_frame, scene.max_frame))
        else:
            view.gesture = None


def _residual_strip(state: EditorState) -> None:
    """A free root's residual force over the weight, its own colour (dark: none, bright cyan: the whole
    weight); grey hatching where a contact is scheduled (ui/residual_view.py)."""
    strip = state.residual_strip()
    draw = implot.get_plot_draw_list()
    pos, size = implot.get_plot_pos(), implot.get_plot_size()
    if strip is None or len(strip.times) < 2:
        return
    levels = strip.levels()
    edges = np.concatenate([[strip.times[0]], 0.5 * (strip.times[1:] + strip.times[:-1]), [strip.times[-1]]])
    implot.push_plot_clip_rect()
    for k, level in enumerate(levels):
        a = implot.plot_to_pixels(float(edges[k]), 1.0)
        b = implot.plot_to_pixels(float(edges[k + 1]), 0.0)
        if np.isnan(level):
            draw.add_rect_filled(a, b, _u32(GROUNDED))
        else:
            x = float(level)
            draw.add_rect_filled(a, b, _u32((0.08 + 0.2 * x, 0.12 + 0.78 * x, 0.2 + 0.8 * x, 1.0)))
    implot.pop_plot_clip_rect()
    mouse = imgui.get_io().mouse_pos
    over = imgui.is_window_hovered(imgui.HoveredFlags_.allow_when_blocked_by_active_item)
    if over and pos.x <= mouse.x <= pos.x + size.x and pos.y <= mouse.y <= pos.y + size.y:
        imgui.set_tooltip(residual_tooltip(strip, implot.get_plot_mouse_pos().x))


def residual_tooltip(strip: ResidualStrip, t: float) -> str:
    """What the residual strip says at frame ``t``."""
    k = int(np.argmin(np.abs(strip.times - t)))
    force = strip.force[k]
    if np.isnan(force):
        return f"frame {strip.times[k]:.1f}: on the ground (the contacts carry what they can)"
    if not strip.contacts:
        return (
            f"frame {strip.times[k]:.1f}: residual {force:.2f} of the weight; no contact points, so nothing "
            "holds the character up (Edit > Detect contacts)"
        )
    return (
        f"frame {strip.times[k]:.1f}: residual {force:.2f} of the weight: in the air nothing can push; "
        f"{strip.in_air():.2f} on average in the air"
    )


def _contact_strip(state: EditorState, view: CurveEditorView, cv: CurveViewState) -> None:
    """The contact bars, a lane per contact point: drag an edge, double-click an empty stretch to add
    a bar, right-click one to remove it (each one undo step; ui/contact_bars.py)."""
    scene = state.document.scene
    contacts = state.shown_scene().settings.contacts
    pos, size = implot.get_plot_pos(), implot.get_plot_size()
    lanes = len(contacts.points)
    assert cv.t_range is not None
    t0, t1 = cv.t_range
    strip = Strip(pos.x, pos.y + BAR_MARGIN_PX, size.x, size.y - 2 * BAR_MARGIN_PX, t0, t1, lanes)
    view.contact_strip = strip
    draw = implot.get_plot_draw_list()
    implot.push_plot_clip_rect()
    for lane, intervals in enumerate(contacts.intervals):
        top, bottom = strip.lane_rows(lane)
        color = BAR_COLORS[lane % 2]
        for iv in intervals:
            a = imgui.ImVec2(strip.px(iv.start), top + 0.5)
            b = imgui.ImVec2(strip.px(iv.end), bottom - 0.5)
            draw.add_rect_filled(a, b, _u32(color))
    x = strip.px(state.view.time)
    draw.add_line(imgui.ImVec2(x, pos.y), imgui.ImVec2(x, pos.y + size.y), _u32((1.0, 1.0, 1.0, 0.9)), 1.0)
    implot.pop_plot_clip_rect()
    io = imgui.get_io()
    mx, my = io.mouse_pos.x, io.mouse_pos.y
    over = imgui.is_window_hovered(imgui.HoveredFlags_.allow_when_blocked_by_active_item)
    inside = over and pos.x <= mx <= pos.x + size.x and pos.y <= my <= pos.y + size.y
    drag = view.bar_drag
    if drag is not None:
        if imgui.is_mouse_down(imgui.MouseButton_.left):
            frame = cv.snap_time(strip.frame(mx))
            held = scene.settings.contacts
            moved = move_edge(held, drag.point, drag.k, drag.part, frame, scene.min_frame, scene.max_frame)
            if moved != scene.settings.contacts:
                state.set_contacts(moved, "move contact edge", gesture=True)
        else:
            if state.document.in_gesture:
                state.end_gesture("move contact edge")
            view.bar_drag = None
        return
    if not inside or view.gesture is not None:
        return
    hit = hit_bar(contacts, strip, mx, my)
    if hit is not None:
        imgui.set_tooltip(bar_label(contacts, hit))
        if hit.part != "body":
            imgui.set_mouse_cursor(imgui.MouseCursor_.resize_ew)
    if imgui.is_mouse_double_clicked(imgui.MouseButton_.left):
        row = strip.lane_at(my)
        if row is not None and row < lanes:
            added = add_bar(scene.settings.contacts, row, cv.snap_time(strip.frame(mx)), scene.min_frame,
                            scene.max_frame)  # fmt: skip
            if added is not None:
                state.set_contacts(added, "add contact")
    elif hit is not None and hit.part != "body" and imgui.is_mouse_clicked(imgui.MouseButton_.left):
        view.bar_drag = hit
    elif hit is not None and imgui.is_mouse_clicked(imgui.MouseButton_.right):
        state.set_contacts(remove_bar(scene.settings.contacts, hit.point, hit.k), "remove contact")


def heat_scale_label(low: float, median: float, peak: float) -> str:
    """The heat legend's words: "heat min 1.27e4, median 1.28e4, peak 5.91e4"."""

    def compact(v: float) -> str:
        return f"{v:.3g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")

    return f"heat min {compact(low)}, median {compact(median)}, peak {compact(peak)}"


def _heat_legend(band: HeatBand | None) -> None:
    """The heat band's scale, atop the curve legend beside the strip: the original motion's minimum,
    median and peak cost (N^2 m^2) over a colour ramp (fixed per document, see ui/heat_band.py)."""
    if band is None:
        return
    knots = band.knots
    if len(knots) < 12:
        return
    # wrapped, labelled and compact: a narrow curve list cut "heat 1.27e+04 | 1.28e+0..." short
    imgui.push_style_color(imgui.Col_.text, imgui.get_style_color_vec4(imgui.Col_.text_disabled))
    imgui.text_wrapped(heat_scale_label(*band.original))  # the original motion's own numbers
    imgui.pop_style_color()
    if imgui.is_item_hovered():
        imgui.set_tooltip(
            "w(t)|tau|^2 in N^2 m^2, one scale per document, set by its original motion: its minimum,\n"
            "median and peak are shown (its deciles are evenly spaced colours, a tenth of its minimum\n"
            "is black; no steeper than 0.45 of the ramp per doubling: a near-uniform load reads\n"
            "near-uniform), so a cooler band is a cheaper motion"
        )
    draw = imgui.get_window_draw_list()
    origin = imgui.get_cursor_screen_pos()
    width, height, steps = max(imgui.get_content_region_avail().x, 40.0), 8.0, 16
    for k in range(steps):
        c = implot.sample_colormap((k + 0.5) / steps, implot.Colormap_.hot)
        a = imgui.ImVec2(origin.x + width * k / steps, origin.y)
        b = imgui.ImVec2(origin.x + width * (k + 1) / steps, origin.y + height)
        draw.add_rect_filled(a, b, _u32((c.x, c.y, c.z, 1.0)))
    imgui.dummy(imgui.ImVec2(width, height))
    imgui.separator()


def _draw_weight_shading(state: EditorState, rect: PlotRect) -> None:
    """Darken where the time-varying weight is low (paper, Fig. 8)."""
    if not state.weights.kernels:
        return
    t = np.linspace(rect.t0, rect.t1, 160)
    w = state.weights.time_weight(t)
    draw = implot.get_plot_draw_list()
    implot.push_plot_clip_rect()
    for k in range(len(t) - 1):
        dark = 1.0 - 0.5 * (w[k] + w[k + 1])
        if dark <= 0.01:
            continue
        p0 = implot.plot_to_pixels(t[k], rect.v1)
        p1 = implot.plot_to_pixels(t[k + 1], rect.v0)
        draw.add_rect_filled(p0, p1, _u32((0.0, 0.0, 0.0, 0.55 * dark)))
    implot.pop_plot_clip_rect()


def _curve_plot(
    state: EditorState,
    view: CurveEditorView,
    cv: CurveViewState,
    refs: list[ChannelRef],
    labels: list[str],
    shown: Scene,
    rect: PlotRect,
) -> None:
    _draw_weight_shading(state, rect)
    draw_limit_bands(state, refs, curve_colors(refs), rect)
    scene = state.document.scene
    grid = SampleGrid.over(rect, scene.min_frame - 1, scene.max_frame + 1)
    times = grid.times()
    ghost = state.ghost() if state.view.show_ghost else None
    view.curves = []
    draw = implot.get_plot_draw_list()
    implot.push_plot_clip_rect()
    laid = []  # every curve laid out first: what a later curve covers exactly is not drawn
    for i, (ref, label, color) in enumerate(zip(refs, labels, curve_colors(refs), strict=True)):
        scale = unit_scale(ref, cv.degrees)
        samples = view.curve(shown, ref, grid)  # the same array while the curve and the grid stay
        values = samples * scale
        keys = shown.channel(ref).keys
        selected = cv.keys.keys.get(ref, frozenset())
        c, drawn_t, drawn_v = view.layout(ref, label, color, keys, scale, rect, cv.all_handles, selected)
        view.curves.append(c)
        laid.append((i, ref, label, color, scale, values, keys, selected, c, drawn_t, drawn_v, samples))
    weights = [3.0 if ref in cv.active else 2.0 for ref in refs]
    # what covers what changes only with the view, the samples or the layouts (the same objects
    # while they stay): a still or playing frame reuses the last frame's answer
    inputs = ((rect.x, rect.y, rect.w, rect.h, rect.t0, rect.t1, rect.v0, rect.v1, curve_lod.SKIP_COVERED,
               curve_lod.LEVEL_OF_DETAIL), tuple(weights),
              *((x[11], x[8], x[4]) for x in laid))  # fmt: skip
    last = view.covered
    if last is not None and len(last[0]) == len(inputs) and _same_inputs(last[0], inputs):
        hidden_lines, hidden_keys, kept = last[1], last[2], last[3]
    else:
        paths = [rect.to_px(times, x[5])[1] for x in laid]
        hidden_lines = covered_lines(paths, weights)
        hidden_keys = covered_markers([rect.to_px(x[9], x[10]) for x in laid])
        kept = [line_samples(py, grid.k0) for py in paths]
        view.covered = (inputs, hidden_lines, hidden_keys, kept)
    outline_flagged(findings_by_channel(state), labels, times, [x[5] for x in laid], rect)
    for drawn, weight, line_hidden, keys_hidden, keep in zip(
        laid, weights, hidden_lines, hidden_keys, kept, strict=True
    ):
        i, ref, label, color, scale, values, keys, selected, c, drawn_t, drawn_v, _ = drawn
        if ghost is not None:
            implot.plot_line(
                f"##ghost{i}",
                times,
                view.curve(ghost, ref, grid, slot=1) * scale,
                implot.Spec(line_color=_vec4(color, 0.3), line_weight=1.0),
            )
        if not line_hidden:
            implot.plot_line(
                f"##{label}",
                np.ascontiguousarray(times[keep]),
                np.ascontiguousarray(values[keep]),
                implot.Spec(line_color=_vec4(color), line_weight=weight),
            )
        _draw_handles(draw, c)
        visible = ~keys_hidden
        if visible.any():
            implot.plot_scatter(
                f"##keys{i}",
                np.ascontiguousarray(drawn_t[visible]),
                np.ascontiguousarray(drawn_v[visible]),
                implot.Spec(
                    marker=implot.Marker_.circle,
                    marker_size=KEY_PX,
                    marker_fill_color=_vec4(color),
                    marker_line_color=_vec4(color, 0.0),  # no outline: half the vertices per key
                ),
            )
        if selected:
            idx = sorted(k for k in selected if k < len(keys))
            mark = HELD if view.held_back and view.gesture is not None else SELECTED
            implot.plot_scatter(
                f"##sel{i}",
                keys[idx, 0],
                keys[idx, 1] * scale,
                implot.Spec(
                    marker=implot.Marker_.square,
                    marker_size=SELECTED_PX,
                    marker_fill_color=_vec4(mark),
                    marker_line_color=_vec4(SELECTED_EDGE),
                    line_weight=2.0,
                ),
            )
    implot.pop_plot_clip_rect()
    io = imgui.get_io()
    mx, my = io.mouse_pos.x, io.mouse_pos.y
    # the pointer over the plot area (ImPlot's own hover test gives way to its drag tools: not here)
    over = imgui.is_window_hovered(imgui.HoveredFlags_.allow_when_blocked_by_active_item)
    inside = over and rect.x <= mx <= rect.x + rect.w and rect.y <= my <= rect.y + rect.h
    hit = pick(view.curves, mx, my) if inside and view.gesture is None else None
    line = None  # the curve whose line is under the pointer (away from its keys and handles)
    if inside and view.gesture is None and hit is None:
        line = curve_under(rect, times, [x[5] for x in laid], mx, my)
    busy = hit is not None or view.gesture is not None
    tool_busy = _kernels_and_cursor(state, cv, rect, busy)
    named = hit.curve if hit is not None else line
    if not tool_busy and view.gesture is None and named is not None:
        imgui.set_tooltip(labels[named])  # which curve this is
    line_ref = refs[line] if line is not None and not tool_busy else None
    handle_mouse(
        state, view, cv, refs, shown, rect, hit if not tool_busy else None, inside and not tool_busy, line_ref
    )
    g = view.gesture
    if g is not None and g.kind == "box" and g.dragged:
        _draw_box(g.start, (mx, my))


def _same_inputs(a: tuple[object, ...], b: tuple[object, ...]) -> bool:
    """The same view and weights, and per curve the very same samples and layout, the same scale."""
    return (
        a[:2] == b[:2]
        and all(
            x[0] is y[0] and x[1] is y[1] and x[2] == y[2]  # type: ignore[index]
            for x, y in zip(a[2:], b[2:], strict=True)
        )
    )


def _draw_box(a: tuple[float, float], b: tuple[float, float]) -> None:
    """The rubber band of a box selection, whichever way it was dragged (ImGui draws no rectangle whose
    corners come in the wrong order)."""
    lo = imgui.ImVec2(min(a[0], b[0]), min(a[1], b[1]))
    hi = imgui.ImVec2(max(a[0], b[0]), max(a[1], b[1]))
    draw = implot.get_plot_draw_list()
    implot.push_plot_clip_rect()
    draw.add_rect_filled(lo, hi, _u32(BOX_FILL))
    draw.add_rect(lo, hi, _u32(BOX_EDGE))
    implot.pop_plot_clip_rect()


def _draw_handles(draw: imgui.ImDrawList, c: DrawnCurve) -> None:
    """Handle lines and points, bright and outlined: they read over any curve's colour and the plot."""
    line, point, edge = _u32(HANDLE_LINE), _u32(HANDLE_POINT), _u32(SELECTED_EDGE)
    kx, ky = c.kx[c.with_handles], c.ky[c.with_handles]
    for r in range(len(c.with_handles)):
        for s in (0, 1):
            if c.clear[r, s]:
                h = imgui.ImVec2(float(c.hx[r, s]), float(c.hy[r, s]))
                draw.add_line(imgui.ImVec2(float(kx[r]), float(ky[r])), h, line, HANDLE_LINE_PX)
                draw.add_circle_filled(h, 3.5, edge)
                draw.add_circle_filled(h, 2.5, point)


def _kernels_and_cursor(state: EditorState, cv: CurveViewState, rect: PlotRect, busy: bool) -> bool:
    """Kernels of the time-varying weight (centre line, width handle) and the current-time cursor.
    They give way to a key or handle under the pointer. Returns whether one of them has the mouse."""
    lock = implot.DragToolFlags_.no_inputs if busy else 0
    kernels = list(state.weights.kernels)
    changed = False
    taken = False
    for k, kern in enumerate(kernels):
        moved, c, _, hov, held = implot.drag_line_x(
            900000 + k, kern.center, _vec4((0.6, 0.6, 0.6, 1.0)), 1.0, lock, False, False, False
        )
        y = rect.v0 + (rect.v1 - rect.v0) * 0.08
        moved_w, sx, _, _, hov_w, held_w = implot.drag_point(
            910000 + k,
            kern.center + kern.sigma,
            y,
            _vec4((0.7, 0.7, 0.7, 1.0)),
            5.0,
            lock,
            False,
            False,
            False,
        )
        # a grab point on the centre line too: a new kernel's line lies on the time cursor's
        moved_c, cx, _, _, hov_c, held_c = implot.drag_point(
            920000 + k,
            kern.center,
            rect.v0 + (rect.v1 - rect.v0) * KERNEL_GRAB_AT,
            _vec4((0.85, 0.85, 0.85, 1.0)),
            5.0,
            lock,
            False,
            False,
            False,
        )
        taken = taken or bool(hov or held or hov_w or held_w or hov_c or held_c)
        if moved or moved_c:
            kernels[k] = replace(kern, center=cv.snap_time(float(cx if moved_c else c)))
            changed = True
        if moved_w:
            kernels[k] = Kernel(kernels[k].center, float(max(sx - kernels[k].center, 0.25)))
            changed = True
    if changed:
        state.set_weights(replace(state.weights, kernels=tuple(kernels)), live=state.view.live_kernels)
    moved, t, _, hov, held = implot.drag_line_x(
        999999, state.view.time, _vec4((1.0, 1.0, 1.0, 0.8)), 1.5, lock, False, False, False
    )
    if moved:
        scene = state.document.scene
        state.view.time = float(np.clip(cv.snap_time(t), scene.min_frame, scene.max_frame))
    return not busy and (taken or bool(hov or held))  # a locked tool may still say it is hovered
