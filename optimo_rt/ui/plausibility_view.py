"""The plausibility report in the editor (:mod:`optimo_rt.model.plausibility`): of the motion on screen
(a run's result, or the iterate shown while it runs) against the motion it started from, judged by the
limits of :mod:`optimo_rt.ui.limits_view`. The optimizer panel shows its summary line (plausible, or the
counts and the worst findings naming channel and frame); the curve editor outlines the curves it names in
red, with their findings in the legend's tooltip.

The report is made again when the motion on screen changes: at most every ``FOLLOW_SECONDS`` while a
run is followed (a large rig's report takes milliseconds), at once otherwise. UI thread only.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from imgui_bundle import imgui, implot

from optimo_rt.model.plausibility import Finding, Plausibility, plausibility
from optimo_rt.ui.curve_view import PlotRect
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
    """One line: plausible, or the counts and the worst findings (channel and frame)."""
    if report.ok:
        return report.summary()
    worst = ranked(report)[:SHOWN_FINDINGS]
    more = len(report.findings) - len(worst)
    tail = f"; {more} more" if more > 0 else ""
    return f"{report.summary()}: " + "; ".join(f.text for f in worst) + tail


class PlausibilityCache:
    """The report of the motion on screen, kept while that motion and what it is judged by stay."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self._key: tuple[object, ...] | None = None
        self._report: Plausibility | None = None
        self._at = -np.inf

    def report(self, state: EditorState) -> Plausibility | None:
        """The report on screen (None: nothing to judge: no run and no original motion)."""
        start = judged_start(state)
        if start is None:
            self._key, self._report = None, None
            return None
        shown = on_screen(state)
        limits = shown_limits(state)
        key = (shown.rig, start.rig, limits)
        if self._key is not None and all(a is b for a, b in zip(self._key, key, strict=True)):
            return self._report
        following = state.run is not None and state.runs.running() and state.runs.scrub is None
        now = self.clock()
        if following and self._report is not None and now - self._at < FOLLOW_SECONDS:
            return self._report  # the last one stays until it is time for the next
        self._report = plausibility(shown, start, limits)
        self._key, self._at = key, now
        return self._report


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
