"""The joint limits in the curve editor: per shown rotation channel, the range the optimizer keeps it to
(:mod:`optimo_rt.model.joint_limits`) as a shaded band between two lines behind the curve, in the
curve's display unit; its source (the scene's own limit, the anatomical table's part, the keyed extent and
its margin) in the legend entry's tooltip (and a bound's, for curves picked in the legend), a bound
widened to the original motion drawn in orange.

Which motion the limits are read against (their keyed extents, and the widening to what the motion already
does) is the motion a run starts from: while a run's iterate is on screen, the run's start; else the
document's original motion (before its optimization) when it keeps one, else the document itself (what the
next run keeps to). The joints' own limits and the on/off switches are always the document's.

With both switches off (the paper's naive world) nothing is enforced: the joint limits are drawn as dashed
lines only, the tooltip says so. With curves picked in the legend,
only their bands are drawn. UI thread only.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from imgui_bundle import imgui, implot

from optimo_rt.model.joint_limits import (
    SOURCE_ANATOMY,
    SOURCE_KEYED,
    SOURCE_SCENE,
    ChannelLimit,
    ResolvedLimits,
    resolve_limits,
)
from optimo_rt.model.rig import Rig
from optimo_rt.model.scene import ChannelRef, Scene
from optimo_rt.ui.curve_lod import Rgba, composite_bands
from optimo_rt.ui.curve_view import PlotRect, unit_scale
from optimo_rt.ui.heat_band import original_motion

if TYPE_CHECKING:
    from optimo_rt.ui.state import EditorState

WIDENED = (1.0, 0.6, 0.15, 0.9)  # a bound widened to include the original motion
BAND_ALPHA = 0.07
LINE_ALPHA = 0.55
DASH_PX, GAP_PX = 10.0, 6.0
HOVER_PX = 4.0  # the pointer this close to a bound shows its tooltip
KEYED = "keyed extent + margin"


@dataclass(frozen=True)
class LimitBand:
    """One channel's limits as drawn: ``lo``/``hi`` in the curve's display unit."""

    ref: ChannelRef
    label: str
    lo: float
    hi: float
    enforced: bool  # the optimizer keeps the channel inside (False: the switches are off)
    lo_source: str  # "anatomy: elbow", "keyed extent + margin", "scene"
    hi_source: str
    widened: bool
    text: str  # the tooltip


def source_name(limit: ChannelLimit) -> str:
    """A limit's source in the animator's words."""
    if limit.source == SOURCE_ANATOMY:
        return f"anatomy: {limit.detail}"
    if limit.source == SOURCE_SCENE:
        return "scene"
    return KEYED


def start_of(scene: Scene, start: Scene) -> Scene:
    """``start``'s motion with ``scene``'s own joint limits and settings: what the limits are read on."""
    joints = tuple(
        replace(j0, limits=j.limits) for j0, j in zip(start.rig.joints, scene.rig.joints, strict=True)
    )
    return replace(scene, rig=Rig(joints, start.rig.ik_handles))


def on_screen(state: EditorState) -> Scene:
    """The motion drawn (the curve editor's, as it last caught up with a run: read only)."""
    return state.runs.drawn()[0]


def judged_start(state: EditorState) -> Scene | None:
    """The motion the shown one is judged against: the run's start while its iterate is on screen, else
    the document's original motion (None: the document keeps none, and no run shows an iterate)."""
    shown, it = state.runs.drawn()
    run = state.run
    if it is not None and run is not None:
        return run.base
    return original_motion(shown) if shown.original is not None else None


class LimitsCache:
    """The resolved limits of the motion on screen, kept while what they are read on stays: the motion
    they are read against (the same object), the joints' own limits, the switches and the range. A drag
    in progress keeps the last ones (they catch up when it ends: a large rig takes tens of ms)."""

    def __init__(self) -> None:
        self._key: tuple[object, ...] | None = None
        self._limits: ResolvedLimits | None = None
        self._bands_key: tuple[object, ...] | None = None
        self._bands: dict[ChannelRef, LimitBand] = {}

    def bands(
        self, limits: ResolvedLimits, scene: Scene, refs: list[ChannelRef], degrees: bool
    ) -> dict[ChannelRef, LimitBand]:
        """:func:`limit_bands` by channel, kept while the limits (the same object), the channels shown,
        the unit and the switches stay (the legend and the plot both read them every frame)."""
        s = scene.settings
        key = (limits, tuple(refs), degrees, s.joint_limits, s.keep_keyed_extent)
        if self._bands_key is None or self._bands_key[0] is not limits or self._bands_key[1:] != key[1:]:
            self._bands = {b.ref: b for b in limit_bands(limits, scene, refs, degrees)}
            self._bands_key = key
        return self._bands

    def limits(self, scene: Scene, start: Scene | None, hold: bool = False) -> ResolvedLimits:
        """The limits ``scene`` is kept to, read against ``start``'s motion (None: ``scene``'s own);
        ``hold``: the last ones, if any (a drag in progress)."""
        if hold and self._limits is not None:
            return self._limits
        s = scene.settings
        read = scene.rig if start is None else start.rig
        own = tuple(j.limits for j in scene.rig.joints)
        key = (read, own, s.joint_limits, s.keep_keyed_extent, scene.min_frame, scene.max_frame)
        if self._key is None or self._limits is None or self._key[0] is not read or self._key[1:] != key[1:]:
            rig = scene.rig if start is None else start_of(scene, start).rig
            self._limits = resolve_limits(
                rig, scene.min_frame, scene.max_frame, s.joint_limits, s.keep_keyed_extent
            )
            self._key = key
        return self._limits


def shown_limits(state: EditorState) -> ResolvedLimits:
    """The limits of the motion on screen (see the module's docstring)."""
    return state.limits.limits(on_screen(state), judged_start(state), hold=state.document.in_gesture)


def limit_bands(
    limits: ResolvedLimits, scene: Scene, refs: list[ChannelRef], degrees: bool
) -> list[LimitBand]:
    """The band of every shown rotation channel that has a limit (IK targets and the root have none)."""
    rig = scene.rig
    out = []
    for ref in refs:
        if ref.kind != "joint":
            continue
        limit = limits.of(rig.joints[ref.owner].name, ref.axis)
        if limit is None:
            continue
        scale = unit_scale(ref, degrees)
        lo, hi = float(limits.lo[ref.owner, ref.axis]), float(limits.hi[ref.owner, ref.axis])
        enforced = bool(np.isfinite(lo) and np.isfinite(hi))
        s = scene.settings
        if not enforced:
            lo, hi = limit.lo, limit.hi
            lo_source = hi_source = source_name(limit)
        elif not s.joint_limits:
            lo_source = hi_source = KEYED
        elif not s.keep_keyed_extent:
            lo_source = hi_source = source_name(limit)
        else:  # the tighter of the two binds
            lo_source = source_name(limit) if limit.lo >= limit.keyed_lo else KEYED
            hi_source = source_name(limit) if limit.hi <= limit.keyed_hi else KEYED
        unit = " deg" if scale != 1.0 else " rad"
        digits = 1 if scale != 1.0 else 3
        sources = lo_source if lo_source == hi_source else f"low: {lo_source}; high: {hi_source}"
        lines = [f"{limit.label}: {lo * scale:.{digits}f} .. {hi * scale:.{digits}f}{unit} ({sources})"]
        if not enforced:
            lines.append("not enforced: joint limits and the keyed extent are both switched off")
        if limit.widened:
            lines.append("widened to include the original motion, which breaks the limit")
        if enforced and limit.source != SOURCE_KEYED and s.joint_limits:
            lines.append(f"joint limit {limit.describe()}")
        if s.keep_keyed_extent or not enforced:
            a, b = np.degrees(limit.keyed_lo), np.degrees(limit.keyed_hi)
            lines.append(f"keyed extent + margin {a:.1f} .. {b:.1f} deg")
        out.append(
            LimitBand(
                ref,
                limit.label,
                lo * scale,
                hi * scale,
                enforced,
                lo_source,
                hi_source,
                limit.widened,
                "\n".join(lines),
            )
        )
    return out


def shown_bands(state: EditorState, refs: list[ChannelRef]) -> dict[ChannelRef, LimitBand]:
    """The bands of ``refs`` (the curves shown) in the curve editor's unit, by channel."""
    return state.limits.bands(shown_limits(state), on_screen(state), refs, state.view.curves.degrees)


def draw_limit_bands(
    state: EditorState,
    refs: list[ChannelRef],
    colors: list[tuple[float, float, float, float]],
    rect: PlotRect,
) -> list[LimitBand]:
    """Draw the shown channels' bands behind their curves (``colors``: each ref's curve colour); the
    tooltip of a bound under the pointer. Returns the bands (the legend's tooltips read them)."""
    active = state.view.curves.active  # curves picked in the legend: only their bands (six overlap)
    every = shown_bands(state, refs)
    bands = [every[r] for r in refs if r in every and (not active or r in active)]
    if not bands:
        return bands
    colour_of = dict(zip(refs, colors, strict=True))
    dashes: list[tuple[str, float, tuple[float, float, float, float]]] = []
    draw = implot.get_plot_draw_list()
    implot.push_plot_clip_rect()
    x0, x1 = rect.x, rect.x + rect.w
    fills: list[tuple[float, float, Rgba]] = []
    for b in bands:
        c = colour_of[b.ref]
        y_lo = implot.plot_to_pixels(rect.t0, b.lo).y
        y_hi = implot.plot_to_pixels(rect.t0, b.hi).y
        if b.enforced and y_lo != y_hi:
            fills.append((min(y_lo, y_hi), max(y_lo, y_hi), (c[0], c[1], c[2], BAND_ALPHA)))
    # every band spans the plot's width: filled as one layer of their composite (the same pixels)
    for y0, y1, rgba in composite_bands(fills):
        fill = imgui.get_color_u32(imgui.ImVec4(*rgba))
        draw.add_rect_filled(imgui.ImVec2(x0, y0), imgui.ImVec2(x1, y1), fill)
    for b in bands:
        c = colour_of[b.ref]
        y_lo = implot.plot_to_pixels(rect.t0, b.lo).y
        y_hi = implot.plot_to_pixels(rect.t0, b.hi).y
        line = WIDENED if b.widened else (c[0], c[1], c[2], LINE_ALPHA)
        u32 = imgui.get_color_u32(imgui.ImVec4(*line))
        for k, (y, v) in enumerate(((y_lo, b.lo), (y_hi, b.hi))):
            if b.enforced:
                draw.add_line(imgui.ImVec2(x0, y), imgui.ImVec2(x1, y), u32, 1.0)
            else:
                dashes.append((f"##limit{k}{b.label}", v, line))
    implot.pop_plot_clip_rect()
    for name, v, line in dashes:  # not enforced: dashed (ImPlot's segments, one call a line)
        _dashed(name, v, line, rect)
    io = imgui.get_io()
    mx, my = io.mouse_pos.x, io.mouse_pos.y
    over = imgui.is_window_hovered(imgui.HoveredFlags_.allow_when_blocked_by_active_item)
    inside = x0 <= mx <= x1 and rect.y <= my <= rect.y + rect.h
    # a bound's tooltip only for curves picked in the legend: else every pass of the pointer over the
    # plot met one (the legend entry's tooltip names every curve's limits)
    if active and over and inside and not imgui.is_any_item_active():
        near = [b.text for b in bands if _distance_px(b, rect, my) <= HOVER_PX]
        if near:
            imgui.set_tooltip("\n\n".join(near[:3]))
    return bands


def _distance_px(band: LimitBand, rect: PlotRect, y: float) -> float:
    """How far the pixel row ``y`` is from the nearer of ``band``'s two bounds."""
    return min(abs(y - implot.plot_to_pixels(rect.t0, v).y) for v in (band.lo, band.hi))


def _dashed(name: str, v: float, colour: tuple[float, float, float, float], rect: PlotRect) -> None:
    """A dashed horizontal line at value ``v`` across the plot (``DASH_PX`` dashes, ``GAP_PX`` gaps)."""
    per_px = (rect.t1 - rect.t0) / max(rect.w, 1.0)
    starts = np.arange(rect.t0, rect.t1, (DASH_PX + GAP_PX) * per_px)
    xs = np.ravel(np.column_stack([starts, np.minimum(starts + DASH_PX * per_px, rect.t1)]))
    spec = implot.Spec(line_color=imgui.ImVec4(*colour), line_weight=1.0, flags=implot.LineFlags_.segments)
    implot.plot_line(name, np.ascontiguousarray(xs), np.full(len(xs), v), spec)
