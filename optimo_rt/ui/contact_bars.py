"""The contact bars' logic: the schedule of each contact point as bars in a strip under the heat band,
one lane per point, edited like the kernels (issue 19, item 6).

Drag a bar's edge to move it (it stops short of its neighbours and of the clip's ends, and keeps a
bar at least ``MIN_BAR`` frames long); double-click an empty stretch of a lane to add a bar there;
right-click a bar to remove it. Each is one undo step; a run uses the schedule as it was when it
started. The geometry (which lane, which bar and which edge is under the pointer) is plain arithmetic
on the strip's rectangle, so it is tested with no window. No imgui here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from optimo_rt.model.contacts import ContactInterval, Contacts

MIN_BAR = 0.5  # frames: the shortest bar a drag leaves
NEW_BAR = 4.0  # frames: how long a new bar is (shorter where the gap is)
EDGE_PX = 5.0  # pixels either side of an edge that grab it
LANE_PX = 6.0  # a lane's height in the strip
MAX_LANES = 16  # more points than this share the strip's height

Part = Literal["start", "end", "body"]


@dataclass(frozen=True)
class Strip:
    """Where the strip is on screen (pixels) and which frames it spans."""

    x: float
    y: float
    w: float
    h: float
    t0: float
    t1: float
    lanes: int

    def px(self, t: float) -> float:
        return self.x + (t - self.t0) / max(self.t1 - self.t0, 1e-12) * self.w

    def frame(self, x: float) -> float:
        return self.t0 + (x - self.x) / max(self.w, 1e-12) * (self.t1 - self.t0)

    def lane_rows(self, lane: int) -> tuple[float, float]:
        """The top and bottom pixel rows of ``lane``."""
        step = self.h / max(self.lanes, 1)
        return self.y + lane * step, self.y + (lane + 1) * step

    def lane_at(self, y: float) -> int | None:
        if not (self.y <= y < self.y + self.h) or self.lanes == 0:
            return None
        return min(int((y - self.y) / (self.h / self.lanes)), self.lanes - 1)


@dataclass(frozen=True)
class BarHit:
    """A bar under the pointer: point ``point``'s interval ``k``, and which part of it."""

    point: int
    k: int
    part: Part


def strip_height(contacts: Contacts) -> float:
    """The strip's height in pixels for ``contacts`` (0 without points)."""
    return LANE_PX * min(len(contacts.points), MAX_LANES)


def hit_bar(contacts: Contacts, strip: Strip, x: float, y: float) -> BarHit | None:
    """The bar (and its edge, if within ``EDGE_PX``) under pixel (x, y)."""
    lane = strip.lane_at(y)
    if lane is None or lane >= len(contacts.points):
        return None
    for k, iv in enumerate(contacts.intervals[lane]):
        a, b = strip.px(iv.start), strip.px(iv.end)
        if abs(x - a) <= EDGE_PX and abs(x - a) <= abs(x - b):
            return BarHit(lane, k, "start")
        if abs(x - b) <= EDGE_PX:
            return BarHit(lane, k, "end")
        if a < x < b:
            return BarHit(lane, k, "body")
    return None


def _with_intervals(contacts: Contacts, point: int, intervals: tuple[ContactInterval, ...]) -> Contacts:
    schedule = list(contacts.intervals)
    schedule[point] = intervals
    return contacts.with_schedule(tuple(schedule))


def move_edge(
    contacts: Contacts, point: int, k: int, part: Part, frame: float, first: float, last: float
) -> Contacts:
    """Point ``point``'s bar ``k`` with its ``part`` edge at ``frame``, held between its neighbours
    (and the clip's ``first`` and ``last`` frames) and at least ``MIN_BAR`` long."""
    intervals = list(contacts.intervals[point])
    iv = intervals[k]
    if part == "start":
        lo = intervals[k - 1].end + MIN_BAR if k > 0 else first
        iv = ContactInterval(min(max(frame, lo), iv.end - MIN_BAR), iv.end)
    elif part == "end":
        hi = intervals[k + 1].start - MIN_BAR if k + 1 < len(intervals) else last
        iv = ContactInterval(iv.start, max(min(frame, hi), iv.start + MIN_BAR))
    intervals[k] = iv
    return _with_intervals(contacts, point, tuple(intervals))


def add_bar(contacts: Contacts, point: int, at: float, first: float, last: float) -> Contacts | None:
    """A new bar on point ``point``'s lane centred on frame ``at`` (``NEW_BAR`` long, less where the
    gap it is in is shorter); None where ``at`` is on a bar or the gap has no room."""
    intervals = contacts.intervals[point]
    if any(iv.start <= at <= iv.end for iv in intervals):
        return None
    lo = max([iv.end + MIN_BAR for iv in intervals if iv.end < at], default=first)
    hi = min([iv.start - MIN_BAR for iv in intervals if iv.start > at], default=last)
    start, end = max(at - NEW_BAR / 2, lo), min(at + NEW_BAR / 2, hi)
    if end - start < MIN_BAR:
        return None
    new = sorted((*intervals, ContactInterval(start, end)), key=lambda iv: iv.start)
    return _with_intervals(contacts, point, tuple(new))


def remove_bar(contacts: Contacts, point: int, k: int) -> Contacts:
    intervals = contacts.intervals[point]
    return _with_intervals(contacts, point, intervals[:k] + intervals[k + 1 :])


def bar_label(contacts: Contacts, hit: BarHit) -> str:
    """The tooltip of a bar: its point and frames."""
    iv = contacts.intervals[hit.point][hit.k]
    return f"{contacts.points[hit.point].name}: on the ground in frames {iv.start:g}-{iv.end:g}"
