"""The curve editor's pointer: what was drawn where (keys and handles in screen pixels), picking (a key
always wins over handles near it), and the gestures of the graph editors: move or scale the selected
keys, turn a tangent, box-select, pan, zoom. Each edit gesture previews from the scene it started on
and is one undo step when the button comes up. UI thread only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from imgui_bundle import imgui

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.edits import drag_handle, handle_points, move_keys, scale_keys
from optimo_rt.model.scene import ChannelRef, Scene
from optimo_rt.ui import curve_lod
from optimo_rt.ui.contact_bars import BarHit, Strip
from optimo_rt.ui.curve_view import SAMPLE_CHUNK, CurveViewState, PlotRect, SampleGrid, unit_scale
from optimo_rt.ui.key_selection import SelectionMode
from optimo_rt.ui.state import EditorState

# what a press in the plot began: a key's move or scale, a handle's drag, a box selection, a pan or
# zoom of the view, the time cursor's scrub
GestureKind = Literal["move", "scale", "handle", "box", "pan", "zoom", "scrub"]

KEY_PICK_PX = 8.0
HANDLE_PICK_PX = 7.0
DRAG_PX = 3.0  # a press that moves less than this is a click
WHEEL_ZOOM = 0.85
SCALE_PX = 150.0  # pixels of drag that double (or halve) a scale


@dataclass
class DrawnCurve:
    """One curve as drawn this frame: where its keys and visible handles are on screen."""

    ref: ChannelRef
    label: str
    color: tuple[float, float, float, float]
    scale: float  # display units per stored unit
    keys: FloatArray  # the channel's keys these pixels were computed from
    kx: FloatArray
    ky: FloatArray
    with_handles: curve_lod.Indices  # key indices whose handles are drawn (and can be grabbed)
    hx: FloatArray  # (len(with_handles), 2): in and out handle pixels
    hy: FloatArray
    clear: np.ndarray  # (len(with_handles), 2) bool: handle point visible apart from its key
    drawn: curve_lod.Indices  # key indices drawn as markers (the level of detail's, in view)


@dataclass
class Hit:
    curve: int
    k: int
    side: str  # "key", "in" or "out"


@dataclass
class Gesture:
    kind: GestureKind
    start: tuple[float, float]  # mouse pixels at the press
    at: tuple[float, float]  # plot point at the press (frames, display value)
    base: Scene | None = None
    hit: Hit | None = None
    mode: SelectionMode = "replace"  # box selection
    axis: str = ""  # zoom: "t" or "v" once chosen
    dragged: bool = False
    curve: ChannelRef | None = None  # box: the curve whose line was pressed on (a click selects it)


@dataclass
class CurveEditorView:
    """What the last frame drew where (screen pixels), for hit tests and the UI tests; the gesture in
    progress; the sampled curves of the scenes on screen."""

    curves: list[DrawnCurve] = field(default_factory=list)
    rect: PlotRect | None = None
    gesture: Gesture | None = None
    held_back: bool = False  # the move or scale in progress stopped at a neighbour key
    held_in: Scene | None = None  # the document a move or scale that stopped at a neighbour key made
    menu_items: dict[str, tuple[float, float]] = field(
        default_factory=dict
    )  # centres, while the menu is open
    strip: tuple[float, float] = (0.0, 0.0)  # the heat strip's top and bottom (pixels)
    contact_strip: Strip | None = None  # where the contact bars were drawn (ui/contact_bars.py)
    bar_drag: BarHit | None = None  # the contact bar edge being dragged
    open_menu: bool = False  # a right-click asked for the key menu (opened at the window's level)
    _samples: dict[tuple[int, ChannelRef, float, int], tuple[FloatArray, FloatArray]] = field(
        default_factory=dict
    )
    _layouts: dict[ChannelRef, _Laid] = field(default_factory=dict)
    _slices: dict[tuple[int, ChannelRef], tuple[SampleGrid, FloatArray, FloatArray]] = field(
        default_factory=dict
    )
    # what the last frame found (see curve_editor): its inputs, hidden lines, hidden key markers and
    # each line's samples drawn
    covered: tuple[tuple[object, ...], list[bool], list[np.ndarray], list[curve_lod.Indices]] | None = None

    def holding(self, document: Scene) -> bool:
        """Whether to say a key is held at its neighbour: during the move that holds it, and after it
        while the document is still the one that move made (not after undo, a run, another edit)."""
        return (self.gesture is not None and self.held_back) or self.held_in is document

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

    def curve(self, scene: Scene, ref: ChannelRef, grid: SampleGrid, slot: int = 0) -> FloatArray:
        """The channel's values at the grid's times, evaluated SAMPLE_CHUNK grid points at a time and
        kept while its keys (the very array) stay: panning evaluates only the chunks it uncovers,
        and the samples stay put on the curve (they are anchored to frame 0, not to the view)."""
        keys = scene.channel(ref).keys
        kept = self._slices.get((slot, ref))
        if kept is not None and kept[0] == grid and kept[1] is keys:
            return kept[2]  # the very array of the last frame (the covered curves' cache holds it)
        first, last = grid.k0 // SAMPLE_CHUNK, grid.k1 // SAMPLE_CHUNK
        parts = []
        for chunk in range(first, last + 1):
            hit = self._samples.get((slot, ref, grid.step, chunk))
            if hit is None or hit[0] is not keys:
                k = np.arange(chunk * SAMPLE_CHUNK, (chunk + 1) * SAMPLE_CHUNK, dtype=np.float64)
                if len(self._samples) > 4096:
                    self._samples.clear()
                hit = (keys, scene.channel(ref).evaluate(k * grid.step)[0])
                self._samples[(slot, ref, grid.step, chunk)] = hit
            parts.append(hit[1])
        start = grid.k0 - first * SAMPLE_CHUNK
        values = np.concatenate(parts)[start : start + grid.k1 - grid.k0 + 1]
        if len(self._slices) > 1024:
            self._slices.clear()
        self._slices[(slot, ref)] = (grid, keys, values)
        return values

    def layout(
        self, ref: ChannelRef, label: str, color: tuple[float, float, float, float], keys: FloatArray,
        scale: float, rect: PlotRect, all_handles: bool, selected: frozenset[int],
    ) -> tuple[DrawnCurve, FloatArray, FloatArray]:  # fmt: skip
        """The curve's key and handle pixels and the keys to draw (times, display values). What the
        zoom decides (level of detail, handles, their pixels from the view's origin) is kept while the
        keys, the zoom and the selection stay; panning only moves it (and cuts it to the view)."""
        ppf, ppv = rect.pixels_per_frame(), rect.pixels_per_value()
        zoom = (scale, all_handles, selected, label, color)
        laid = self._layouts.get(ref)
        if laid is None or laid.keys is not keys or laid.zoom != zoom or not laid.same_scale(ppf, ppv):
            if len(self._layouts) > 1024:
                self._layouts.clear()
            laid = _Laid.of(keys, zoom, ppf, ppv, all_handles, selected)
            self._layouts[ref] = laid
        where = (*rect.origin(), rect.x, rect.x + rect.w)
        if laid.placed is None or laid.placed[0] != where:
            laid.placed = (where, laid.place(ref, label, color, scale, *where))
        return laid.placed[1]


@dataclass
class _Laid:
    """A curve laid out at one zoom, in pixels from the view's origin (frame 0, value 0): what
    panning does not change. :meth:`place` puts it on screen."""

    keys: FloatArray
    zoom: tuple[object, ...]
    ppf: float  # pixels per frame, per display value
    ppv: float
    x: FloatArray  # the keys' pixels from the origin
    y: FloatArray
    lod: curve_lod.Indices  # the keys drawn as markers (one per KEY_MIN_PX column), all of them
    roomy: curve_lod.Indices  # the keys whose handles are drawn, all of them
    hx: FloatArray  # (len(roomy), 2): their in and out handle pixels from the origin
    hy: FloatArray
    clear: np.ndarray  # (len(roomy), 2) bool: handle point visible apart from its key
    placed: tuple[tuple[float, ...], tuple[DrawnCurve, FloatArray, FloatArray]] | None = None

    @staticmethod
    def of(
        keys: FloatArray, zoom: tuple[object, ...], ppf: float, ppv: float, all_handles: bool,
        selected: frozenset[int],
    ) -> _Laid:  # fmt: skip
        scale = float(zoom[0])  # type: ignore[arg-type]
        x, y = keys[:, 0] * ppf, -keys[:, 1] * scale * ppv
        # the selected keys' handles always (they are what the animator edits, however near their
        # neighbours); with "all handles" every key's that can be told apart from its neighbours' too
        chosen = np.array(sorted(k for k in selected if k < len(keys)), dtype=np.intp)
        roomy = np.union1d(curve_lod.keys_with_handles(x), chosen) if all_handles else chosen
        t_in, v_in, t_out, v_out = handle_points(keys, roomy)
        hx = np.stack([t_in * ppf, t_out * ppf], axis=1)
        hy = np.stack([-v_in * scale * ppv, -v_out * scale * ppv], axis=1)
        kx, ky = x[roomy], y[roomy]
        clear = np.stack([curve_lod.clear_of_key(hx[:, s], hy[:, s], kx, ky) for s in (0, 1)], axis=1)
        return _Laid(keys, zoom, ppf, ppv, x, y, curve_lod.drawn_keys(x), roomy, hx, hy, clear.reshape(-1, 2))

    def same_scale(self, ppf: float, ppv: float) -> bool:
        """The same zoom, to rounding (a pan moves both ends of the range by the same amount)."""
        return abs(ppf - self.ppf) <= 1e-9 * abs(ppf) and abs(ppv - self.ppv) <= 1e-9 * abs(ppv)

    def place(
        self, ref: ChannelRef, label: str, color: tuple[float, float, float, float], scale: float,
        ox: float, oy: float, x0: float, x1: float,
    ) -> tuple[DrawnCurve, FloatArray, FloatArray]:  # fmt: skip
        kx, ky = self.x + ox, self.y + oy
        inside = curve_lod.in_view(kx, x0, x1)
        drawn = self.lod[inside[self.lod]]
        h = inside[self.roomy]
        c = DrawnCurve(ref, label, color, scale, self.keys, kx, ky, self.roomy[h], self.hx[h] + ox,
                       self.hy[h] + oy, self.clear[h], drawn)  # fmt: skip
        return c, np.ascontiguousarray(self.keys[drawn, 0]), np.ascontiguousarray(self.keys[drawn, 1] * scale)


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


def _mode(io: imgui.IO) -> SelectionMode:
    return "remove" if io.key_ctrl else ("add" if io.key_shift else "replace")


HELD_MESSAGE = "keys keep their order: held next to the neighbour key"


# -- the gestures ----------------------------------------------------------------------------------
def handle_mouse(
    state: EditorState,
    view: CurveEditorView,
    cv: CurveViewState,
    refs: list[ChannelRef],
    shown: Scene,
    rect: PlotRect,
    hit: Hit | None,
    inside: bool,
    line: ChannelRef | None = None,
) -> None:
    """The mouse over the plot: ``hit``, the key or handle under it; ``line``, else the curve whose
    line is under it (a click there selects that curve's keys)."""
    io = imgui.get_io()
    mx, my = io.mouse_pos.x, io.mouse_pos.y
    left, middle, right = imgui.MouseButton_.left, imgui.MouseButton_.middle, imgui.MouseButton_.right
    g = view.gesture
    if g is None and inside:
        view.held_back = False  # a new gesture holds nothing yet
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
                view.gesture = Gesture("box", (mx, my), at, mode=_mode(io), curve=line)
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
        if g.kind == "box" and not g.dragged and g.curve is not None:  # a click on a curve: its keys
            cv.keys.select(((g.curve, k) for k in range(len(shown.channel(g.curve).keys))), g.mode)
        elif g.kind == "box":
            items = keys_in_box(view.curves, g.start, (mx, my)) if g.dragged else []
            if g.dragged or g.mode == "replace":
                cv.keys.select(items, g.mode)
        elif g.kind in ("move", "scale") and not g.dragged and g.mode == "replace" and g.hit is not None:
            cv.keys.select([(view.curves[g.hit.curve].ref, g.hit.k)], "replace")  # a click: that key alone
        elif g.kind in ("move", "scale", "handle") and state.document.in_gesture:
            state.document.end_gesture(_label(g, cv))
        view.gesture = None
        held = view.held_back and g.dragged and g.kind in ("move", "scale")  # a key was actually held
        view.held_back = False
        view.held_in = state.document.scene if held else None
        if held:
            state.view.message = HELD_MESSAGE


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
    state.preview_edit(scene, _label(g, cv))


def _label(g: Gesture, cv: CurveViewState) -> str:
    """The undo step's name of an edit gesture."""
    if g.kind == "handle":
        return "drag tangent"
    return "scale keys" if g.kind == "scale" else ("move keys" if len(cv.keys) > 1 else "move key")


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
