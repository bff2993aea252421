"""The plausibility report in the editor (:mod:`optimo_rt.model.plausibility`): of the motion on screen
(a run's result, or the iterate shown while it runs) against the motion it started from, judged by the
limits of :mod:`optimo_rt.ui.limits_view`. The optimizer panel shows its summary line (plausible, or the
counts and the worst findings naming channel and frame); the curve editor outlines the curves it names in
red, with their findings in the legend's tooltip.

The report is made again when the motion on screen changes: while a run is followed, on a thread of its
own at most every ``FOLLOW_SECONDS``; at once otherwise (see :class:`PlausibilityCache`). UI thread only
(but for that thread, which only reads the scenes it is given).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from imgui_bundle import imgui, implot

from optimo_rt.model.joint_limits import ResolvedLimits
from optimo_rt.model.plausibility import Finding, Plausibility, plausibility
from optimo_rt.model.scene import Scene
from optimo_rt.solver import workers
from optimo_rt.solver.session import lower_thread_priority
from optimo_rt.ui.curve_view import PlotRect
from optimo_rt.ui.heat_band import HEAT_NICE
from optimo_rt.ui.limits_view import judged_start, on_screen, shown_limits
from optimo_rt.ui.text_fit import wrapped_colored, wrapped_disabled

if TYPE_CHECKING:
    from optimo_rt.ui.state import EditorState

FOLLOW_SECONDS = 0.5  # a followed run's report is made at most this often
SHOWN_FINDINGS = 2  # the summary line names this many findings; the tooltip, all
FLAG = (1.0, 0.2, 0.2, 0.85)  # the outline of a curve the report names
FLAG_PX = 6.0
RANK = {"spin": 0, "limit": 1, "extent": 2, "speed": 3}  # the worst first: a spin, then a broken limit
LINES: dict[str, str] = {}  # what the panel drew last frame (tests)


def ranked(report: Plausibility) -> list[Finding]:
    """The findings, the worst first: by kind (spin, limit, extent, speed), then by how far beyond."""
    return sorted(report.findings, key=lambda f: (RANK.get(f.kind, 9), -f.amount))


def summary_line(report: Plausibility) -> str:
    """One line: plausible, or the counts and the worst findings' channel and frame (their words are
    the tooltip's)."""
    if report.ok:
        return report.summary()
    worst = ranked(report)[:SHOWN_FINDINGS]
    more = len(report.findings) - len(worst)
    tail = f"; {more} more" if more > 0 else ""
    named = "; ".join(f"{f.channel} ({f.kind}) at frame {f.frame:.4g}" for f in worst)
    return f"{report.summary()}: {named}{tail}"


Wish = tuple[tuple[object, ...], Scene, Scene, ResolvedLimits]  # (key, shown, start, limits)


class PlausibilityCache:
    """The report of the motion on screen, kept while that motion and what it is judged by stay the
    same objects. While a run is followed, reports are made on a thread of their own, at most every
    ``FOLLOW_SECONDS`` (the Fox's takes 0.15-0.2 s: never on the UI thread at each iterate); the last
    one stays on screen meanwhile. Otherwise (a result landed, undo, an edit) it is made at once; a drag
    in progress keeps the last one."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self._key: tuple[object, ...] | None = None
        self._report: Plausibility | None = None
        self._at = -np.inf
        self._slot = threading.Lock()  # guards the wish and the result (never held for long)
        self._wanted: Wish | None = None
        self._ready: tuple[tuple[object, ...], Plausibility] | None = None
        self._worker: threading.Thread | None = None

    def report(self, state: EditorState) -> Plausibility | None:
        """The report on screen (None: nothing to judge: no run and no original motion)."""
        start = judged_start(state)
        if start is None:
            self._key, self._report = None, None
            return None
        if state.document.in_gesture and self._report is not None:
            return self._report
        shown = on_screen(state)
        limits = shown_limits(state)
        key = (shown.rig, start.rig, limits)
        if self._key is not None and all(a is b for a, b in zip(self._key, key, strict=True)):
            return self._report
        following = state.runs.running() and state.runs.scrub is None
        with self._slot:
            ready, self._ready = self._ready, None
        if ready is not None and ready[0][1] is start.rig and (following or ready[0][0] is shown.rig):
            # a followed run's iterates come faster than their reports: a recent one's is shown
            self._key, self._report = ready
            if ready[0][0] is shown.rig:
                return self._report
        if not following:
            self._report, self._key = plausibility(shown, start, limits), key
            return self._report
        now = self.clock()
        if now - self._at >= FOLLOW_SECONDS:
            self._at = now
            self._want((key, shown, start, limits))
        return self._report

    def _want(self, wish: Wish) -> None:
        """Have ``wish`` reported on the cache's thread (the latest wish replaces older ones)."""
        with self._slot:
            self._wanted = wish
            if self._worker is None or not self._worker.is_alive():
                self._worker = workers.spawn("optimo-plausibility", self._work, self._drop_wishes)

    def _drop_wishes(self) -> None:
        with self._slot:
            self._wanted = None

    def _work(self) -> None:
        lower_thread_priority(HEAT_NICE)  # background work, as the heat band's: the UI thread goes first
        while True:
            with self._slot:
                wish, self._wanted = self._wanted, None
                if wish is None:
                    self._worker = None
                    return
            key, shown, start, limits = wish
            report = plausibility(shown, start, limits)
            with self._slot:
                self._ready = (key, report)


def gui_plausibility(state: EditorState) -> None:
    """The panel's report line (and every finding in its tooltip)."""
    report = state.plausibility.report(state)
    if report is None:
        LINES.pop("plausibility", None)
        return
    line = summary_line(report)
    LINES["plausibility"] = line
    if report.ok:
        wrapped_disabled(line)
    else:
        wrapped_colored(imgui.ImVec4(1.0, 0.45, 0.35, 1.0), line)
        if imgui.is_item_hovered() and report.findings:
            imgui.set_tooltip("\n".join(f.text for f in ranked(report)))


def findings_by_channel(state: EditorState) -> dict[str, list[Finding]]:
    """The report's findings by channel label ("joint.rot_z"): the curves to highlight."""
    report = state.plausibility.report(state)
    out: dict[str, list[Finding]] = {}
    if report is not None:
        for f in ranked(report):
            out.setdefault(f.channel, []).append(f)
    return out


def outline_flagged(
    flagged: dict[str, list[Finding]],
    labels: list[str],
    times: np.ndarray,
    values: list[np.ndarray],
    rect: PlotRect,
) -> None:
    """A red outline under each curve the report names (drawn before the curves); its findings in a
    tooltip when the pointer is on it."""
    if not flagged:
        return
    spec = implot.Spec(line_color=imgui.ImVec4(*FLAG), line_weight=FLAG_PX)
    io = imgui.get_io()
    mx, my = io.mouse_pos.x, io.mouse_pos.y
    over = imgui.is_window_hovered(imgui.HoveredFlags_.allow_when_blocked_by_active_item)
    inside = over and rect.x <= mx <= rect.x + rect.w and rect.y <= my <= rect.y + rect.h
    for i, label in enumerate(labels):
        found = flagged.get(label)
        if not found:
            continue
        implot.plot_line(f"##flag{i}", times, values[i], spec)
        if inside and not imgui.is_any_item_active():
            px, py = rect.to_px(times, values[i])
            if len(px) and float(np.min(np.hypot(px - mx, py - my))) <= FLAG_PX:
                imgui.set_tooltip("\n".join(f.text for f in found))


def legend_tooltip(flagged: dict[str, list[Finding]], label: str, band: str) -> None:
    """The legend entry's tooltip: the channel's limits and the report's findings on it."""
    found = flagged.get(label, [])
    parts = [band] if band else []
    parts += [f.text for f in found]
    if parts and imgui.is_item_hovered():
        imgui.set_tooltip("\n\n".join(parts))
