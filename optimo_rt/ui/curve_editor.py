"""The curve editor window (ImPlot), after the habits of Maya's and Blender's graph editors: curves of
the selected joints, keys and aligned tangent handles, the original curves as a ghost, the cost heat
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

import math
from dataclasses import dataclass, field, replace

import numpy as np
from imgui_bundle import imgui, implot

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.edits import (
    delete_keys,
    drag_handle,
    insert_key,
    move_keys,
    scale_keys,
    set_key_values,
    tangent_preset,
)
from optimo_rt.model.scene import ChannelRef, Kernel, Scene
from optimo_rt.ui import curve_lod
from optimo_rt.ui.curve_view import CurveViewState, PlotRect, frame_ticks, unit_label, unit_scale
from optimo_rt.ui.state import EditorState

COLORS = [
    (0.95, 0.35, 0.35, 1.0),
    (0.35, 0.85, 0.4, 1.0),
    (0.4, 0.6, 1.0, 1.0),
    (0.95, 0.8, 0.3, 1.0),
    (0.8, 0.45, 0.95, 1.0),
    (0.3, 0.85, 0.9, 1.0),
]
SELECTED = (1.0, 0.85, 0.2, 1.0)
HELD = (1.0, 0.35, 0.1, 1.0)
KEY_PICK_PX = 8.0
HANDLE_PICK_PX = 7.0
DRAG_PX = 3.0  # a press that moves less than this is a click
HEAT_STRIP_PX = 22.0
WHEEL_ZOOM = 0.85
SCALE_PX = 150.0  # pixels of drag that double (or halve) a scale
PRESETS = (
    ("flat", "Flat", "1"),
    ("auto", "Auto (smooth)", "2"),
    ("linear", "Linear-like", "3"),
    ("optimizer", "Optimizer's result", "4"),
)


@dataclass
class DrawnCurve:
    """One curve as drawn this frame: where its keys and visible handles are on screen."""

    ref: ChannelRef
    label: str
    color: tuple[float, float, float, float]
    scale: float  # display units per stored unit
    kx: FloatArray
    ky: FloatArray
    with_handles: curve_lod.Indices  # key indices whose handles are drawn (and can be grabbed)
    hx: FloatArray  # (len(with_handles), 2): in and out handle pixels
    hy: FloatArray
    clear: np.ndarray  # (len(with_handles), 2) bool: handle point visible apart from its key


@dataclass
class Hit:
    curve: int
    k: int
    side: str  # "key", "in" or "out"


@dataclass
class Gesture:
    kind: str  # "move", "scale", "handle", "box", "pan", "zoom", "scrub"
    start: tuple[float, float]  # mouse pixels at the press
    at: tuple[float, float]  # plot point at the press (frames, display value)
    base: Scene | None = None
    hit: Hit | None = None
    mode: str = "replace"  # box selection
    axis: str = ""  # zoom: "t" or "v" once chosen
    dragged: bool = False


@dataclass
class CurveEditorView:
    """What the last frame drew where (screen pixels), for hit tests and the UI tests; the gesture in
    progress; the sampled curves of the scenes on screen."""

    curves: list[DrawnCurve] = field(default_factory=list)
    rect: PlotRect | None = None
    gesture: Gesture | None = None
    held_back: bool = False  # the last move or scale stopped at a neighbour key
    menu_items: dict[str, tuple[float, float]] = field(
        default_factory=dict
    )  # centres, while the menu is open
    strip: tuple[float, float] = (0.0, 0.0)  # the heat strip's top and bottom (pixels)
    open_menu: bool = False  # a right-click asked for the key menu (opened at the window's level)
    _samples: dict[tuple[int, ChannelRef], tuple[Scene, tuple[float, float, int], FloatArray]] = field(
        default_factory=dict
    )

    def pixel_of(self, label: str, k: int, side: str = "key") -> tuple[float, float]:
        """Where key ``k`` (side "key") or its "in"/"out" handle of the curve ``label`` was drawn."""
        for c in self.curves:
            if c.label != label:
                continue
            if side == "key":
                return float(c.kx[k]), float(c.ky[k])
            row = int(np.nonzero(c.with_handles == k)[0][0])
            col = 0 if side == "in" else 1
            return float(c.hx[row, col]), float(c.hy[row, col])
        raise KeyError(label)

    def curve(self, scene: Scene, ref: ChannelRef, times: FloatArray) -> FloatArray:
        key = (id(scene), ref)
        span = (float(times[0]), float(times[-1]), len(times))
        hit = self._samples.get(key)
        if hit is not None and hit[0] is scene and hit[1] == span:
            return hit[2]
        values = scene.channel(ref).evaluate(times)[0]
        if len(self._samples) > 512:
            self._samples.clear()
        self._samples[key] = (scene, span, values)
        return values


def _vec4(c: tuple[float, float, float, float], alpha: float | None = None) -> imgui.ImVec4:
    return imgui.ImVec4(c[0], c[1], c[2], c[3] if alpha is None else alpha)


def _u32(c: tuple[float, float, float, float]) -> int:
    return imgui.get_color_u32(imgui.ImVec4(*c))


# -- picking ---------------------------------------------------------------------------------------
def pick(curves: list[DrawnCurve], mx: float, my: float) -> Hit | None:
    """The key under the pointer, else the handle under it. A key within KEY_PICK_PX always wins,
    however near a handle is: short handles (baked keys, optimized tangents) sit on top of their key."""
    best: tuple[float, Hit] | None = None
    for i, c in enumerate(curves):
        if len(c.kx) == 0:
            continue
        d = np.hypot(c.kx - mx, c.ky - my)
        k = int(np.argmin(d))
        if d[k] <= KEY_PICK_PX and (best is None or d[k] < best[0]):
            best = (float(d[k]), Hit(i, k, "key"))
    if best is not None:
        return best[1]
    for i, c in enumerate(curves):
        if len(c.with_handles) == 0:
            continue
        d = np.where(c.clear, np.hypot(c.hx - mx, c.hy - my), np.inf)
        row, col = np.unravel_index(int(np.argmin(d)), d.shape)
        if d[row, col] <= HANDLE_PICK_PX and (best is None or d[row, col] < best[0]):
            best = (float(d[row, col]), Hit(i, int(c.with_handles[row]), "in" if col == 0 else "out"))
    return best[1] if best is not None else None


def keys_in_box(
    curves: list[DrawnCurve], a: tuple[float, float], b: tuple[float, float]
) -> list[tuple[ChannelRef, int]]:
    x0, x1 = sorted((a[0], b[0]))
    y0, y1 = sorted((a[1], b[1]))
    out: list[tuple[ChannelRef, int]] = []
    for c in curves:
        inside = np.nonzero((c.kx >= x0) & (c.kx <= x1) & (c.ky >= y0) & (c.ky <= y1))[0]
        out.extend((c.ref, int(k)) for k in inside)
    return out


def _mode(io: imgui.IO) -> str:
    return "remove" if io.key_ctrl else ("add" if io.key_shift else "replace")


# -- commands on the selection (menu, hotkeys, toolbar) -------------------------------------------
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
    """Numeric entry: the one selected key to ``frame`` (kept between its neighbours)."""
    (ref, k), *_ = list(cv.keys)
    scene = _edit_target(state)
    t0 = float(scene.channel(ref).keys[k, 0])
    moved, held = move_keys(scene, {ref: [k]}, cv.snap_time(frame) - t0, {}, cv.min_gap())
    state.edit(moved, "set key frame")
    if held:
        state.view.message = "keys keep their order: held next to the neighbour key"


def set_selected_value(state: EditorState, cv: CurveViewState, value: float) -> None:
    """Numeric entry: every selected key to ``value`` (display units)."""
    chosen = cv.keys.indices()
    values = {r: value / unit_scale(r, cv.degrees) for r in chosen}
    state.edit(set_key_values(_edit_target(state), chosen, values), "set key value")


# -- the window ------------------------------------------------------------------------------------
def _toolbar(state: EditorState, cv: CurveViewState, refs: list[ChannelRef], view: CurveEditorView) -> None:
    for tool, name in (("move", "Move (W)"), ("scale", "Scale (R)")):
        if imgui.radio_button(name, cv.tool == tool):
            cv.tool = tool
        imgui.same_line()
    _, cv.snap = imgui.checkbox("snap", cv.snap)
    imgui.same_line()
    changed, degrees = imgui.checkbox("degrees", cv.degrees)
    if changed:
        _set_degrees(cv, degrees, refs)
    imgui.same_line()
    _, cv.all_handles = imgui.checkbox("all handles", cv.all_handles)
    imgui.same_line()
    scene = state.shown_scene()
    if imgui.small_button("frame all (A)"):
        cv.frame_curves(scene, refs)
    imgui.same_line()
    if imgui.small_button("frame selected (F)"):
        cv.frame_selected(scene, refs)
    n = len(cv.keys)
    if n:
        imgui.same_line()
        (ref, k), *_ = list(cv.keys)
        key = scene.channel(ref).keys[k]
        unit = unit_scale(ref, cv.degrees)
        enter = imgui.InputTextFlags_.enter_returns_true
        imgui.set_next_item_width(70)
        if n == 1:
            done, frame = imgui.input_float(
                "frame##key", float(key[0]), 0.0, 0.0, "%.0f" if cv.snap else "%.2f", enter
            )
            if done:
                set_selected_frame(state, cv, frame)
            imgui.same_line()
        imgui.set_next_item_width(80)
        done, value = imgui.input_float("value##key", float(key[1]) * unit, 0.0, 0.0, "%.3f", enter)
        if done:
            set_selected_value(state, cv, value)
        imgui.same_line()
        imgui.text_disabled(f"{n} key{'s' if n > 1 else ''}")
    if view.held_back:
        imgui.same_line()
        imgui.text_colored(_vec4(HELD), "held at the neighbour key: keys keep their order")


def _set_degrees(cv: CurveViewState, degrees: bool, refs: list[ChannelRef]) -> None:
    """Switch the display unit, keeping the same stretch of curve in view."""
    if cv.v_range is not None and refs and all(r.kind == "joint" for r in refs):
        f = (
            (180.0 / math.pi)
            if degrees and not cv.degrees
            else (math.pi / 180.0 if cv.degrees and not degrees else 1.0)
        )
        cv.v_range = (cv.v_range[0] * f, cv.v_range[1] * f)
    cv.degrees = degrees


def _legend(state: EditorState, cv: CurveViewState, refs: list[ChannelRef], labels: list[str]) -> None:
    """Every shown curve, scrollable, names whole; clicking picks curves (ctrl/shift: several)."""
    for i, (ref, label) in enumerate(zip(refs, labels, strict=True)):
        color = COLORS[i % len(COLORS)]
        imgui.color_button(f"##c{i}", _vec4(color), imgui.ColorEditFlags_.no_tooltip, imgui.ImVec2(10, 10))
        imgui.same_line()
        clicked, _ = imgui.selectable(f"{label}##legend", ref in cv.active)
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
    _legend(state, cv, refs, labels)
    imgui.end_child()
    imgui.same_line()
    _plots(state, view, cv, refs, labels, shown)
    if hovered and not imgui.get_io().want_text_input:
        _hotkeys(state, cv, refs, shown)
    _menu(state, view, cv, refs, shown)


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
    ratios = implot.SubplotsRowColRatios([HEAT_STRIP_PX / height, 1.0 - HEAT_STRIP_PX / height], [1.0])
    flags = implot.SubplotFlags_.no_resize | implot.SubplotFlags_.no_menus | implot.SubplotFlags_.no_title
    if not implot.begin_subplots("##curve_plots", 2, 1, imgui.ImVec2(-1, height), flags, ratios):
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
        # square root: the eye should see moderate costs too, not only the peaks
        values = np.sqrt(np.clip(band.cost / band.scale, 0.0, 1.0))[None, :].astype(np.float64)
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
    draw.add_text(imgui.ImVec2(p.x + 3, p.y), _u32((1.0, 1.0, 1.0, 1.0)), _frame_text(cv, state.view.time))
    io = imgui.get_io()
    g = view.gesture
    if g is None and implot.is_plot_hovered() and imgui.is_mouse_clicked(imgui.MouseButton_.left):
        view.gesture = g = Gesture("scrub", (io.mouse_pos.x, io.mouse_pos.y), (0.0, 0.0))
    if g is not None and g.kind == "scrub":
        if imgui.is_mouse_down(imgui.MouseButton_.left):
            t = implot.get_plot_mouse_pos().x
            scene = state.document.scene
            state.view.time = float(np.clip(cv.snap_time(t), scene.min_frame, scene.max_frame))
        else:
            view.gesture = None


def _frame_text(cv: CurveViewState, t: float) -> str:
    return f"{round(t):d}" if cv.snap else f"{t:.1f}"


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


def _layout_curve(
    ref: ChannelRef,
    label: str,
    color: tuple[float, float, float, float],
    keys: FloatArray,
    scale: float,
    rect: PlotRect,
    all_handles: bool,
    selected: frozenset[int],
) -> DrawnCurve:
    kx, ky = rect.to_px(keys[:, 0], keys[:, 1] * scale)
    x0, x1 = rect.x, rect.x + rect.w
    with_h = curve_lod.keys_with_handles(kx, x0, x1)
    if not all_handles:
        with_h = with_h[np.isin(with_h, list(selected))]
    t, v, th, tb, tf = (keys[with_h, c] for c in range(5))
    slope = np.tan(th)
    hx_in, hy_in = rect.to_px(t + tb, (v + tb * slope) * scale)
    hx_out, hy_out = rect.to_px(t + tf, (v + tf * slope) * scale)
    hx, hy = np.stack([hx_in, hx_out], axis=1), np.stack([hy_in, hy_out], axis=1)
    clear = np.stack(
        [curve_lod.clear_of_key(hx[:, s], hy[:, s], kx[with_h], ky[with_h]) for s in (0, 1)], axis=1
    )
    return DrawnCurve(ref, label, color, scale, kx, ky, with_h, hx, hy, clear.reshape(-1, 2))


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
    scene = state.document.scene
    times = np.linspace(
        max(rect.t0, scene.min_frame - 1), min(rect.t1, scene.max_frame + 1), max(int(rect.w / 2), 32)
    )
    run = state.run
    view.curves = []
    draw = implot.get_plot_draw_list()
    implot.push_plot_clip_rect()
    for i, (ref, label) in enumerate(zip(refs, labels, strict=True)):
        color = COLORS[i % len(COLORS)]
        scale = unit_scale(ref, cv.degrees)
        weight = 3.0 if ref in cv.active else 2.0
        if run is not None and state.view.show_ghost:
            implot.plot_line(
                f"##ghost{i}",
                times,
                view.curve(run.base, ref, times) * scale,
                implot.Spec(line_color=_vec4(color, 0.3), line_weight=1.0),
            )
        implot.plot_line(
            f"##{label}",
            times,
            view.curve(shown, ref, times) * scale,
            implot.Spec(line_color=_vec4(color), line_weight=weight),
        )
        keys = shown.channel(ref).keys
        selected = cv.keys.keys.get(ref, frozenset())
        c = _layout_curve(ref, label, color, keys, scale, rect, cv.all_handles, selected)
        view.curves.append(c)
        _draw_handles(draw, c)
        drawn = curve_lod.drawn_keys(c.kx, rect.x, rect.x + rect.w)
        if len(drawn):
            implot.plot_scatter(
                f"##keys{i}",
                keys[drawn, 0],
                keys[drawn, 1] * scale,
                implot.Spec(
                    marker=implot.Marker_.circle,
                    marker_size=3.5,
                    marker_fill_color=_vec4(color),
                    marker_line_color=_vec4((0.05, 0.05, 0.05, 1.0)),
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
                    marker_size=4.5,
                    marker_fill_color=_vec4(mark),
                    marker_line_color=_vec4((0.0, 0.0, 0.0, 1.0)),
                ),
            )
    implot.pop_plot_clip_rect()
    io = imgui.get_io()
    mx, my = io.mouse_pos.x, io.mouse_pos.y
    inside = implot.is_plot_hovered()
    hit = pick(view.curves, mx, my) if inside and view.gesture is None else None
    busy = hit is not None or view.gesture is not None
    tool_busy = _kernels_and_cursor(state, cv, rect, busy)
    _mouse(state, view, cv, refs, shown, rect, hit if not tool_busy else None, inside and not tool_busy)
    g = view.gesture
    if g is not None and g.kind == "box" and g.dragged:
        draw.add_rect_filled(imgui.ImVec2(*g.start), imgui.ImVec2(mx, my), _u32((0.4, 0.6, 1.0, 0.15)))
        draw.add_rect(imgui.ImVec2(*g.start), imgui.ImVec2(mx, my), _u32((0.4, 0.6, 1.0, 0.8)))


def _draw_handles(draw: imgui.ImDrawList, c: DrawnCurve) -> None:
    grey = _u32((0.8, 0.8, 0.8, 0.7))
    point = _u32((0.92, 0.92, 0.92, 1.0))
    kx, ky = c.kx[c.with_handles], c.ky[c.with_handles]
    for r in range(len(c.with_handles)):
        for s in (0, 1):
            if c.clear[r, s]:
                h = imgui.ImVec2(float(c.hx[r, s]), float(c.hy[r, s]))
                draw.add_line(imgui.ImVec2(float(kx[r]), float(ky[r])), h, grey, 1.0)
                draw.add_circle_filled(h, 3.0, point)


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
        taken = taken or bool(hov or held or hov_w or held_w)
        if moved:
            kernels[k] = replace(kern, center=float(c))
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
    return taken or bool(hov or held)


def _mouse(
    state: EditorState,
    view: CurveEditorView,
    cv: CurveViewState,
    refs: list[ChannelRef],
    shown: Scene,
    rect: PlotRect,
    hit: Hit | None,
    inside: bool,
) -> None:
    io = imgui.get_io()
    mx, my = io.mouse_pos.x, io.mouse_pos.y
    left, middle, right = imgui.MouseButton_.left, imgui.MouseButton_.middle, imgui.MouseButton_.right
    g = view.gesture
    if g is None and inside:
        at = rect.to_plot(mx, my)
        if imgui.is_mouse_clicked(left) and not io.key_alt:
            if hit is not None and hit.side == "key":
                item = (view.curves[hit.curve].ref, hit.k)
                if item not in cv.keys:
                    cv.keys.select([item], "add" if (io.key_shift or io.key_ctrl) else "replace")
                elif io.key_ctrl:
                    cv.keys.select([item], "remove")
                    return
                view.gesture = Gesture(cv.tool, (mx, my), at, base=shown, hit=hit, mode=_mode(io))
            elif hit is not None:
                view.gesture = Gesture("handle", (mx, my), at, base=shown, hit=hit)
            else:
                view.gesture = Gesture("box", (mx, my), at, mode=_mode(io))
        elif imgui.is_mouse_clicked(middle):
            view.gesture = Gesture("pan", (mx, my), at)
        elif imgui.is_mouse_clicked(right) and io.key_alt:
            view.gesture = Gesture("zoom", (mx, my), at)
        elif imgui.is_mouse_released(right) and not io.key_alt:
            drag = io.mouse_drag_max_distance_sqr[1] if hasattr(io, "mouse_drag_max_distance_sqr") else 0.0
            view.open_menu = drag <= DRAG_PX * DRAG_PX
        if io.mouse_wheel:
            f = WHEEL_ZOOM**io.mouse_wheel
            cv.zoom(rect, at, 1.0 if io.key_shift else f, 1.0 if io.key_ctrl else f)
        return
    if g is None:
        return
    button = {"pan": middle, "zoom": right}.get(g.kind, left)
    down = imgui.is_mouse_down(button)
    dx, dy = mx - g.start[0], my - g.start[1]
    g.dragged = g.dragged or math.hypot(dx, dy) > DRAG_PX
    if g.kind == "pan":
        cv.pan(rect, io.mouse_delta.x, io.mouse_delta.y)
    elif g.kind == "zoom":
        if not g.axis and g.dragged:
            g.axis = "t" if abs(dx) >= abs(dy) else "v"
        d = io.mouse_delta.x if g.axis == "t" else -io.mouse_delta.y
        f = 0.99**d
        cv.zoom(rect, g.at, f if g.axis == "t" else 1.0, f if g.axis == "v" else 1.0)
    elif g.kind in ("move", "scale", "handle") and g.dragged and down:
        _drag(state, view, cv, g, rect, (mx, my), io.key_shift)
    if not down:
        if g.kind == "box":
            items = keys_in_box(view.curves, g.start, (mx, my)) if g.dragged else []
            if g.dragged or g.mode == "replace":
                cv.keys.select(items, g.mode)
        elif g.kind in ("move", "scale") and not g.dragged and g.mode == "replace" and g.hit is not None:
            cv.keys.select([(view.curves[g.hit.curve].ref, g.hit.k)], "replace")  # a click: that key alone
        elif g.kind in ("move", "scale", "handle") and state.document.in_gesture:
            label = {
                "move": "move keys" if len(cv.keys) > 1 else "move key",
                "scale": "scale keys",
                "handle": "drag tangent",
            }[g.kind]
            state.document.end_gesture(label)
        view.gesture = None
        view.held_back = view.held_back and g.kind in ("move", "scale")


def _drag(
    state: EditorState,
    view: CurveEditorView,
    cv: CurveViewState,
    g: Gesture,
    rect: PlotRect,
    mouse: tuple[float, float],
    constrain: bool,
) -> None:
    """One frame of a key move, a scale or a tangent drag: the edit from the gesture's start scene to
    where the pointer is now (previewed; committed when the button comes up)."""
    assert g.base is not None and g.hit is not None
    c = view.curves[g.hit.curve] if g.hit.curve < len(view.curves) else None
    if c is None:
        return
    t, v = rect.to_plot(*mouse)
    dt, dv = t - g.at[0], v - g.at[1]
    if constrain and g.kind == "move":  # shift-drag: along one axis only
        if abs(dt) / rect.frames_per_pixel() >= abs(dv) / rect.values_per_pixel():
            dv = 0.0
        else:
            dt = 0.0
    keys = g.base.channel(c.ref).keys
    if g.kind == "handle":
        scene = drag_handle(g.base, c.ref, g.hit.k, g.hit.side, t, v / c.scale)
        view.held_back = False
    elif g.kind == "move":
        grabbed = float(keys[g.hit.k, 0])
        dt = cv.snap_time(grabbed + dt) - grabbed
        chosen = cv.keys.indices()
        scene, held = move_keys(
            g.base, chosen, dt, {r: dv / unit_scale(r, cv.degrees) for r in chosen}, cv.min_gap()
        )
        view.held_back = held
    else:
        scene, held = _scaled(g, cv, rect, mouse, c, state.view.time)
        view.held_back = held
    state.preview_edit(scene)


def _scaled(
    g: Gesture, cv: CurveViewState, rect: PlotRect, mouse: tuple[float, float], c: DrawnCurve, pivot_t: float
) -> tuple[Scene, bool]:
    """Scale about the current frame (time) and each curve's selected keys' middle (value): the grabbed
    key follows the pointer where it can (else the factor doubles every SCALE_PX of drag)."""
    assert g.base is not None and g.hit is not None
    keys = g.base.channel(c.ref).keys
    key_t, key_v = float(keys[g.hit.k, 0]), float(keys[g.hit.k, 1]) * c.scale
    t, v = rect.to_plot(*mouse)
    dx, dy = mouse[0] - g.start[0], mouse[1] - g.start[1]
    chosen = cv.keys.indices()
    pivots = {r: float(np.mean(g.base.channel(r).keys[idx, 1])) for r, idx in chosen.items()}
    pv = pivots.get(c.ref, key_v / c.scale) * c.scale
    ft = (
        (key_t + t - g.at[0] - pivot_t) / (key_t - pivot_t)
        if abs(key_t - pivot_t) > 0.5
        else 2.0 ** (dx / SCALE_PX)
    )
    near = 4.0 * rect.values_per_pixel()
    fv = (key_v + v - g.at[1] - pv) / (key_v - pv) if abs(key_v - pv) > near else 2.0 ** (-dy / SCALE_PX)
    ft, fv = float(np.clip(ft, 0.02, 50.0)), float(np.clip(fv, -50.0, 50.0))
    return scale_keys(g.base, chosen, pivot_t, ft, pivots, fv, cv.min_gap(), cv.snap)


def _hotkeys(state: EditorState, cv: CurveViewState, refs: list[ChannelRef], shown: Scene) -> None:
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
        PRESETS, (imgui.Key._1, imgui.Key._2, imgui.Key._3, imgui.Key._4), strict=True
    ):
        if pressed(key):
            apply_preset(state, cv, preset)
    if pressed(imgui.Key.i):
        insert_keys(state, cv, refs)
    if pressed(imgui.Key.delete) or pressed(imgui.Key.backspace):
        remove_keys(state, cv)


def _menu(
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
    if item(f"Insert key at frame {_frame_text(cv, state.view.time)}", "I", False, bool(refs)):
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
        _set_degrees(cv, not cv.degrees, refs)
    if item("Handles of every key", "", cv.all_handles):
        cv.all_handles = not cv.all_handles
    imgui.end_popup()
