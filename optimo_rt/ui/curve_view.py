"""What the curve editor looks at and how: the visible frame/value ranges (pan, zoom, framing), the
display unit of values, snapping, the key selection and the active tool. Persistent across frames,
never saved with the scene. Pure numpy, no imgui: the curve editor draws from it, tests drive it.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.edits import handle_points
from optimo_rt.model.scene import ChannelRef, Scene
from optimo_rt.ui.key_selection import KeySelection

Color = tuple[float, float, float, float]
Tool = Literal["move", "scale"]  # the curve editor's tools: what dragging a selected key does
AXIS_HUES = (0.0, 120.0, 220.0)  # degrees: X red, Y green, Z blue, as Maya's and Blender's graph editors
# curves of one axis told apart: in turn a hue a little to either side, a paler or a deeper shade
SHADES = ((0.0, 0.7, 1.0), (28.0, 0.55, 1.0), (-28.0, 0.75, 0.95), (14.0, 0.4, 1.0), (-14.0, 0.85, 0.8))
LINE_PICK_PX = 5.0  # the pointer this near a curve's line (vertically) is on it
MIN_SPAN_FRAMES = 0.5
MIN_SPAN_VALUE = 1e-4
FRAME_PAD = 0.08  # of the framed range, on each side
MIN_FRAMED_SHARE = 0.2  # F on a few keys shows at least this share of their curves' value range
TICK_PIXELS = 60.0  # at least this far apart, time ticks when snapping
SAMPLE_PX = 3.0  # a drawn curve's samples are at most this far apart on screen (and over half of it)
SAMPLE_CHUNK = 256  # grid points evaluated (and kept) at a time


def unit_scale(ref: ChannelRef, degrees: bool) -> float:
    """Display units per stored unit: rotations are stored in radians and shown in degrees on demand;
    IK target positions are metres either way."""
    return 180.0 / math.pi if degrees and ref.kind == "joint" else 1.0


def unit_label(refs: list[ChannelRef], degrees: bool) -> str:
    kinds = {r.kind for r in refs}
    names = []
    if "joint" in kinds or not kinds:
        names.append("deg" if degrees else "rad")
    if "ik" in kinds:
        names.append("m")
    return "value (" + ", ".join(names) + ")"


@dataclass
class PlotRect:
    """The plot area on screen (pixels) and the ranges it shows: frames across, display values up."""

    x: float
    y: float
    w: float
    h: float
    t0: float
    t1: float
    v0: float
    v1: float

    def to_px(self, t: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        px = self.x + (np.asarray(t) - self.t0) / (self.t1 - self.t0) * self.w
        py = self.y + (1.0 - (np.asarray(v) - self.v0) / (self.v1 - self.v0)) * self.h
        return px, py

    def to_plot(self, px: float, py: float) -> tuple[float, float]:
        t = self.t0 + (px - self.x) / self.w * (self.t1 - self.t0)
        v = self.v0 + (1.0 - (py - self.y) / self.h) * (self.v1 - self.v0)
        return t, v

    def pixels_per_frame(self) -> float:
        return self.w / (self.t1 - self.t0)

    def pixels_per_value(self) -> float:
        return self.h / (self.v1 - self.v0)

    def origin(self) -> tuple[float, float]:
        """Where frame 0, value 0 is on screen: a point's pixels are the origin's plus (t * px per
        frame, -v * px per value)."""
        return self.x - self.t0 * self.pixels_per_frame(), self.y + self.h + self.v0 * self.pixels_per_value()

    def frames_per_pixel(self) -> float:
        return (self.t1 - self.t0) / max(self.w, 1.0)

    def values_per_pixel(self) -> float:
        return (self.v1 - self.v0) / max(self.h, 1.0)


@dataclass(frozen=True)
class SampleGrid:
    """Where a curve is sampled to be drawn: frames k * step for k0 <= k <= k1. The step is a power of
    two of frames, SAMPLE_PX/2 to SAMPLE_PX on screen, so the grid is anchored to frame 0 (panning
    keeps the samples where they were on the curve, only zooming by 2x changes them) and holds every
    whole frame once a frame spans SAMPLE_PX (baked keys, a key on every frame: the line meets them)."""

    step: float
    k0: int
    k1: int

    @staticmethod
    def over(rect: PlotRect, lo: float, hi: float) -> SampleGrid:
        """The grid across the plot, within [lo, hi] (frames), one point beyond each edge of the plot."""
        step = 2.0 ** math.floor(math.log2(SAMPLE_PX * rect.frames_per_pixel()))
        k0 = max(math.floor(rect.t0 / step), math.ceil(lo / step))
        k1 = min(math.ceil(rect.t1 / step), math.floor(hi / step))
        return SampleGrid(step, k0, max(k1, k0 + 1))

    def times(self) -> FloatArray:
        return np.arange(self.k0, self.k1 + 1, dtype=np.float64) * self.step


@dataclass
class CurveViewState:
    t_range: tuple[float, float] | None = None  # None: frame everything on the next draw
    v_range: tuple[float, float] | None = None
    keys: KeySelection = field(default_factory=KeySelection)
    active: set[ChannelRef] = field(default_factory=set)  # curves picked in the legend
    snap: bool = True  # key times and the current time on whole frames
    degrees: bool = True
    all_handles: bool = False  # every key's handles (where they can be told apart), or the selected keys'
    tool: Tool = "move"  # what dragging a selected key does
    fitted_for: tuple[ChannelRef, ...] = ()  # the curves the value axis was last fitted to

    # -- navigation ------------------------------------------------------------------------------
    def pan(self, rect: PlotRect, dx_px: float, dy_px: float) -> None:
        """Move the view with the mouse: the plot follows the pointer."""
        dt = -dx_px * rect.frames_per_pixel()
        dv = dy_px * rect.values_per_pixel()
        self.t_range = (rect.t0 + dt, rect.t1 + dt)
        self.v_range = (rect.v0 + dv, rect.v1 + dv)

    def zoom(self, rect: PlotRect, at: tuple[float, float], factor_t: float, factor_v: float) -> None:
        """Zoom about the plot point ``at``: a factor above 1 shows more (zooms out)."""
        t, v = at
        t0, t1 = t + (rect.t0 - t) * factor_t, t + (rect.t1 - t) * factor_t
        v0, v1 = v + (rect.v0 - v) * factor_v, v + (rect.v1 - v) * factor_v
        if t1 - t0 >= MIN_SPAN_FRAMES:
            self.t_range = (t0, t1)
        if v1 - v0 >= MIN_SPAN_VALUE:
            self.v_range = (v0, v1)

    def frame(self, t: tuple[float, float] | None, v: tuple[float, float] | None) -> None:
        """Show these ranges with a margin (either may be None: that axis stays)."""
        if t is not None:
            lo, hi = t
            span = max(hi - lo, 4.0)
            mid = 0.5 * (lo + hi)
            self.t_range = (mid - span * (0.5 + FRAME_PAD), mid + span * (0.5 + FRAME_PAD))
        if v is not None:
            lo, hi = v
            span = max(hi - lo, 0.1 * max(abs(lo), abs(hi)), 1e-3)
            mid = 0.5 * (lo + hi)
            self.v_range = (mid - span * (0.5 + FRAME_PAD), mid + span * (0.5 + FRAME_PAD))

    def frame_curves(self, scene: Scene, refs: list[ChannelRef], time_too: bool = True) -> None:
        """Frame all of these curves (A; the value axis when the shown curves change)."""
        times = np.linspace(scene.min_frame, scene.max_frame, 200)
        lo, hi = np.inf, -np.inf
        for ref in refs:
            values = scene.channel(ref).evaluate(times)[0] * unit_scale(ref, self.degrees)
            lo, hi = min(lo, float(values.min())), max(hi, float(values.max()))
        v = (lo, hi) if refs else (-1.0, 1.0)
        self.frame((scene.min_frame, scene.max_frame) if time_too else None, v)
        self.fitted_for = tuple(refs)

    def frame_selected(self, scene: Scene, refs: list[ChannelRef]) -> None:
        """Frame the selected keys, or the legend's curves, or all shown curves (F)."""
        if not self.keys:
            active = [r for r in refs if r in self.active]
            self.frame_curves(scene, active or refs)
            return
        ts, vs, whole = [], [], 0.0
        times = np.linspace(scene.min_frame, scene.max_frame, 200)
        for ref, idx in self.keys.indices().items():
            channel, scale = scene.channel(ref), unit_scale(ref, self.degrees)
            t_in, v_in, t_out, v_out = handle_points(channel.keys, np.asarray(idx, dtype=np.intp))
            keys = channel.keys[idx]
            ts += [keys[:, 0], t_in, t_out]  # the keys with their handles, as a graph editor frames them
            vs += [keys[:, 1] * scale, v_in * scale, v_out * scale]
            whole = max(whole, float(np.ptp(channel.evaluate(times)[0])) * scale)
        t, v = np.concatenate(ts), np.concatenate(vs)
        # never tighter than a fifth of the curves' own range: one key alone is seen in its curve's shape
        v_lo, v_hi = float(v.min()), float(v.max())
        pad = max(0.0, 0.5 * (MIN_FRAMED_SHARE * whole - (v_hi - v_lo)))
        self.frame((float(t.min()), float(t.max())), (v_lo - pad, v_hi + pad))

    def set_degrees(self, degrees: bool, refs: list[ChannelRef]) -> None:
        """Switch the display unit, keeping the same stretch of rotation curves in view."""
        if (
            self.v_range is not None
            and refs
            and all(r.kind == "joint" for r in refs)
            and degrees != self.degrees
        ):
            f = 180.0 / math.pi if degrees else math.pi / 180.0
            self.v_range = (self.v_range[0] * f, self.v_range[1] * f)
        self.degrees = degrees

    def snap_time(self, t: float) -> float:
        return float(round(t)) if self.snap else float(t)

    def min_gap(self) -> float:
        """How near a moved key may come to its neighbour, in frames."""
        return 1.0 if self.snap else 0.05


def frame_text(snap: bool, t: float) -> str:
    """A time as the animator reads it: whole frames when snapping is on."""
    return f"{round(t):d}" if snap else f"{t:.1f}"


def frame_ticks(t0: float, t1: float, width_px: float) -> list[float]:
    """Whole-frame ticks between t0 and t1 at a round step (1, 2, 5, 10, ...) at least TICK_PIXELS apart."""
    per_px = (t1 - t0) / max(width_px, 1.0)
    want = TICK_PIXELS * per_px
    step, k = 1.0, 0
    while step < want:
        k += 1
        step = (1.0, 2.0, 5.0)[k % 3] * 10.0 ** (k // 3)
    first = math.ceil(t0 / step) * step
    return [float(x) for x in np.arange(first, t1 + 1e-9, step)]


def curve_colors(refs: list[ChannelRef]) -> list[Color]:
    """Each curve's colour: its axis's hue (X red, Y green, Z blue), the curves of one axis in turn a
    little to either side of it and paler or deeper, so two joints' Z curves differ and any X curve still
    reads red."""
    seen = [0, 0, 0]
    out: list[Color] = []
    for ref in refs:
        shift, saturation, value = SHADES[seen[ref.axis] % len(SHADES)]
        seen[ref.axis] += 1
        r, g, b = colorsys.hsv_to_rgb(((AXIS_HUES[ref.axis] + shift) % 360.0) / 360.0, saturation, value)
        out.append((r, g, b, 1.0))
    return out


def curve_under(
    rect: PlotRect, times: FloatArray, curves: list[FloatArray], mx: float, my: float
) -> int | None:
    """The curve whose line passes nearest the pointer (within ``LINE_PICK_PX`` vertically), by its
    position in ``curves`` (each sampled at ``times``, display units); None: none near."""
    if not curves or not rect.x <= mx <= rect.x + rect.w:
        return None
    t, _ = rect.to_plot(mx, my)
    best: tuple[float, int] | None = None
    for i, values in enumerate(curves):
        _, py = rect.to_px(np.array([t]), np.array([np.interp(t, times, values)]))
        d = abs(float(py[0]) - my)
        if d <= LINE_PICK_PX and (best is None or d < best[0]):
            best = (d, i)
    return None if best is None else best[1]
