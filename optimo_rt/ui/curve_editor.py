"""The curve editor window (ImPlot): curves of the selected joints, keys and aligned tangent handles,
the original curves as a ghost, the cost heat band, the time-varying weight and its kernels, the
current-time cursor.

One function draws the window each frame from the editor state; edits go back through the state
(a drag previews, its release is one undo step). UI thread only.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from imgui_bundle import imgui, implot

from optimo_rt.model.edits import drag_handle, handle_points, move_key
from optimo_rt.model.scene import ChannelRef, Kernel, Scene
from optimo_rt.ui.state import EditorState

COLORS = [
    (0.95, 0.35, 0.35, 1.0),
    (0.35, 0.85, 0.4, 1.0),
    (0.4, 0.6, 1.0, 1.0),
    (0.95, 0.8, 0.3, 1.0),
    (0.8, 0.45, 0.95, 1.0),
    (0.3, 0.85, 0.9, 1.0),
]
HEAT_BAND_FRACTION = 0.06  # of the plot height, along its top


@dataclass
class CurveEditorView:
    """What the last frame drew where (screen pixels), for hit tests and the UI tests, and the sampled
    curves of the scenes on screen (kept while those scenes stay the same)."""

    handle_pixels: dict[tuple[str, int, str], tuple[float, float]] = field(default_factory=dict)
    held: bool = False
    gesture: str = ""
    _samples: dict[tuple[int, str], tuple[Scene, np.ndarray]] = field(default_factory=dict)

    def curve(self, scene: Scene, ref: ChannelRef, times: np.ndarray) -> np.ndarray:
        key = (id(scene), ref.label(scene.rig))
        hit = self._samples.get(key)
        if hit is not None and hit[0] is scene and len(hit[1]) == len(times):
            return hit[1]
        values = scene.channel(ref).evaluate(times)[0]
        if len(self._samples) > 256:
            self._samples.clear()
        self._samples[key] = (scene, values)
        return values


def _vec4(c: tuple[float, float, float, float], alpha: float | None = None) -> imgui.ImVec4:
    return imgui.ImVec4(c[0], c[1], c[2], c[3] if alpha is None else alpha)


def _u32(c: tuple[float, float, float, float]) -> int:
    return imgui.get_color_u32(imgui.ImVec4(*c))


def _draw_weight_shading(state: EditorState, lo: float, hi: float) -> None:
    """Darken where the time-varying weight is low (paper, Fig. 8)."""
    if not state.weights.kernels:
        return
    limits = implot.get_plot_limits()
    t = np.linspace(limits.x.min, limits.x.max, 160)
    w = state.weights.time_weight(t)
    draw = implot.get_plot_draw_list()
    implot.push_plot_clip_rect()
    for k in range(len(t) - 1):
        dark = 1.0 - 0.5 * (w[k] + w[k + 1])
        if dark <= 0.01:
            continue
        p0 = implot.plot_to_pixels(t[k], hi)
        p1 = implot.plot_to_pixels(t[k + 1], lo)
        draw.add_rect_filled(p0, p1, _u32((0.0, 0.0, 0.0, 0.55 * dark)))
    implot.pop_plot_clip_rect()


def _draw_heat_band(state: EditorState, lo: float, hi: float) -> None:
    band = state.heat_band()
    if band is None:
        return
    # square root: the eye should see moderate costs too, not only the peaks
    values = np.sqrt(np.clip(band.cost / band.scale, 0.0, 1.0))[None, :].astype(np.float64)
    height = (hi - lo) * HEAT_BAND_FRACTION
    implot.push_colormap(implot.Colormap_.hot)
    implot.plot_heatmap(
        "##heat",
        np.ascontiguousarray(values),
        0.0,
        1.0,
        "",
        implot.Point(float(band.times[0]), hi - height),
        implot.Point(float(band.times[-1]), hi),
    )
    implot.pop_colormap()


def gui_curve_editor(state: EditorState, view: CurveEditorView) -> None:
    """Draw the curve editor into the current window."""
    scene = state.document.scene
    shown = state.shown_scene()
    refs = state.shown_channels()
    view.handle_pixels.clear()
    held_any = False
    times = np.linspace(
        scene.min_frame, scene.max_frame, max(int((scene.max_frame - scene.min_frame) * 4), 64)
    )
    # one plot per document: a newly opened scene starts with its own axis range
    plot_id = f"##curves{state.view.document_epoch}"
    if not implot.begin_plot(plot_id, imgui.ImVec2(-1, -1), implot.Flags_.no_title):
        return
    implot.setup_axes("frame", "value")
    implot.setup_legend(implot.Location_.north_east, implot.LegendFlags_.outside)
    values = [view.curve(shown, r, times) for r in refs] or [np.zeros(1)]
    lo = float(min(v.min() for v in values))
    hi = float(max(v.max() for v in values))
    pad = max((hi - lo) * 0.15, 0.1)
    implot.setup_axes_limits(
        scene.min_frame - 1, scene.max_frame + 1, lo - pad, hi + pad * 2.0, implot.Cond_.once
    )
    limits = implot.get_plot_limits()
    ylo, yhi = limits.y.min, limits.y.max
    _draw_weight_shading(state, ylo, yhi)
    _draw_heat_band(state, ylo, yhi)
    run = state.run
    for i, ref in enumerate(refs):
        color = COLORS[i % len(COLORS)]
        label = ref.label(scene.rig)
        if run is not None and state.view.show_ghost:
            implot.plot_line(f"##ghost{i}", times, view.curve(run.base, ref, times), implot.Spec(
                line_color=_vec4(color, 0.3), line_weight=1.0))  # fmt: skip
        implot.plot_line(
            label, times, view.curve(shown, ref, times), implot.Spec(line_color=_vec4(color), line_weight=2.0)
        )
        keys = shown.channel(ref).keys
        for k in range(len(keys)):
            pid = (i * 4096 + k) * 3
            t, v = float(keys[k, 0]), float(keys[k, 1])
            (tin, vin), (tout, vout) = handle_points(keys, k)
            draw = implot.get_plot_draw_list()
            grey = _u32((0.8, 0.8, 0.8, 0.7))
            implot.push_plot_clip_rect()
            draw.add_line(implot.plot_to_pixels(tin, vin), implot.plot_to_pixels(tout, vout), grey, 1.0)
            implot.pop_plot_clip_rect()
            for side, (hx, hy), offset in (("in", (tin, vin), 1), ("out", (tout, vout), 2)):
                moved, nx, ny, _, _, held = implot.drag_point(
                    pid + offset, hx, hy, _vec4((0.9, 0.9, 0.9, 1.0)), 4.0, 0, False, False, False
                )
                px = implot.plot_to_pixels(hx, hy)
                view.handle_pixels[(label, k, side)] = (px.x, px.y)
                held_any = held_any or bool(held)
                if moved:  # edits what is on screen: a running optimization stops, its iterate is the base
                    state.preview_edit(drag_handle(shown, ref, k, side, nx, ny))
                    view.gesture = "drag tangent"
                    scene = shown = state.document.scene
            moved, nt, nv, _, _, held = implot.drag_point(
                pid, t, v, _vec4(color), 6.0, 0, False, False, False
            )
            px = implot.plot_to_pixels(t, v)
            view.handle_pixels[(label, k, "key")] = (px.x, px.y)
            held_any = held_any or bool(held)
            if moved:
                state.preview_edit(move_key(shown, ref, k, nt, nv))
                view.gesture = "move key"
                scene = shown = state.document.scene
    # kernels of the time-varying weight: centre line and width handle
    kernels = list(state.weights.kernels)
    changed = False
    for k, kern in enumerate(kernels):
        moved, c, _, _, held = implot.drag_line_x(
            900000 + k, kern.center, _vec4((0.6, 0.6, 0.6, 1.0)), 1.0, 0, False, False, False
        )
        held_any = held_any or bool(held)
        y = ylo + (yhi - ylo) * 0.08
        moved_w, sx, _, _, _, held_w = implot.drag_point(
            910000 + k, kern.center + kern.sigma, y, _vec4((0.7, 0.7, 0.7, 1.0)), 5.0, 0, False, False, False
        )
        held_any = held_any or bool(held_w)
        if moved:
            kernels[k] = replace(kern, center=float(c))
            changed = True
        if moved_w:
            kernels[k] = Kernel(kernels[k].center, float(max(sx - kernels[k].center, 0.25)))
            changed = True
    if changed:
        state.set_weights(replace(state.weights, kernels=tuple(kernels)), live=state.view.live_kernels)
    # the current-time cursor
    moved, t, _, _, held = implot.drag_line_x(
        999999, state.view.time, _vec4((1.0, 1.0, 1.0, 0.8)), 1.5, 0, False, False, False
    )
    if moved:
        state.view.time = float(np.clip(t, scene.min_frame, scene.max_frame))
    implot.end_plot()
    if view.held and not held_any and state.document.in_gesture:
        state.document.end_gesture(view.gesture or "drag")
    view.held = held_any
