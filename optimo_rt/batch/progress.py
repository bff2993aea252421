"""What a batch shows while it runs: a progress bar (rich) for a person, JSON lines for a pipeline.

The bar counts clips done out of all (those done by an earlier run included), with ok, failed and
running beside it, the time left at this run's pace, and the slowest clip running now; each finished
clip also gets a line above the bar (its cost before and after, or its one-line reason), so a log of
the terminal reads as a report. ``--progress jsonl`` writes one JSON object a line to stdout: ``begin``,
one ``clip`` per finished clip (its manifest record), ``progress`` about once a second, ``end``.
"""

from __future__ import annotations

import json
import sys
import time
from collections import Counter
from collections.abc import Sequence
from typing import Any, TextIO

from optimo_rt.batch import require


def _cost_line(record: dict[str, Any]) -> str:
    status = record["status"]
    seconds = record.get("seconds")
    took = f" {seconds:.1f} s" if isinstance(seconds, int | float) else ""
    if status in ("ok", "stopped") and record.get("cost_before") is not None:
        before, after = float(record["cost_before"]), float(record["cost_after"])
        change = f" ({100 * (after - before) / before:+.1f} %)" if before else ""
        extra = " (done before)" if record.get("reused") else ""
        return f"{status:7s} {record['name']}: cost {before:.4g} -> {after:.4g}{change}{took}{extra}"
    return f"{status:7s} {record['name']}: {record.get('reason') or ''}{took}"


class _Pace:
    """Counts and the time left, from this run's finished clips."""

    def __init__(self) -> None:
        self.total = 0
        self.done = 0
        self.counts: Counter[str] = Counter()
        self.start = time.perf_counter()
        self.finished_now = 0
        self.slowest_done: tuple[str, float] | None = None

    def add(self, record: dict[str, Any]) -> None:
        self.done += 1
        self.finished_now += 1
        self.counts[str(record["status"])] += 1
        seconds = record.get("seconds")
        if isinstance(seconds, int | float) and (self.slowest_done is None or seconds > self.slowest_done[1]):
            self.slowest_done = (str(record["name"]), float(seconds))

    def eta(self) -> float | None:
        if not self.finished_now:
            return None
        return (time.perf_counter() - self.start) / self.finished_now * (self.total - self.done)


class NoProgress:
    """Nothing shown (the benchmark, tests, a caller with its own display)."""

    def begin(self, total: int, done_before: int, dashboard: str | None) -> None: ...
    def finished(self, record: dict[str, Any]) -> None: ...
    def update(self, running: Sequence[tuple[str, float]]) -> None: ...
    def note(self, text: str) -> None: ...
    def end(self, counts: dict[str, int], interrupted: bool) -> None: ...


class JsonLinesProgress:
    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stdout
        self.pace = _Pace()
        self.last = 0.0

    def _emit(self, event: dict[str, Any]) -> None:
        self.stream.write(json.dumps(event, default=str) + "\n")
        self.stream.flush()

    def begin(self, total: int, done_before: int, dashboard: str | None) -> None:
        self.pace.total, self.pace.done = total, done_before
        self._emit({"event": "begin", "total": total, "done_before": done_before, "dashboard": dashboard})

    def finished(self, record: dict[str, Any]) -> None:
        self.pace.add(record)
        self._emit({"event": "clip", **record})

    def update(self, running: Sequence[tuple[str, float]]) -> None:
        now = time.perf_counter()
        if now - self.last < 1.0:
            return
        self.last = now
        p = self.pace
        self._emit(
            {
                "event": "progress", "done": p.done, "total": p.total, "ok": p.counts["ok"],
                "failed": p.counts["failed"], "running": len(running), "eta_seconds": p.eta(),
                "slowest_running": list(running[0]) if running else None,
            }
        )  # fmt: skip

    def note(self, text: str) -> None:
        self._emit({"event": "note", "text": text})

    def end(self, counts: dict[str, int], interrupted: bool) -> None:
        self._emit({"event": "end", "counts": counts, "interrupted": interrupted,
                    "seconds": time.perf_counter() - self.pace.start})  # fmt: skip


class BarProgress:
    """rich's progress bar on stderr (a plain line per clip where stderr is no terminal)."""

    def __init__(self, stream: TextIO | None = None) -> None:
        require("rich")
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.console = Console(file=stream or sys.stderr, highlight=False)
        self.pace = _Pace()
        self.bar = Progress(
            TextColumn("clips"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[counts]}"),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            TextColumn("{task.fields[slowest]}"),
            console=self.console,
            transient=False,
        )
        self.task: Any = None

    def _counts(self, running: int) -> str:
        c = self.pace.counts
        return f"ok {c['ok']}  failed {c['failed']}  running {running}"

    def begin(self, total: int, done_before: int, dashboard: str | None) -> None:
        self.pace.total, self.pace.done = total, done_before
        if dashboard:
            self.console.print(f"Dask dashboard: {dashboard}")
        if done_before:
            self.console.print(f"{done_before} of {total} clips done before: skipped")
        self.bar.start()
        self.task = self.bar.add_task(
            "clips", total=total, completed=done_before, counts=self._counts(0), slowest=""
        )

    def finished(self, record: dict[str, Any]) -> None:
        self.pace.add(record)
        self.bar.console.print(_cost_line(record), markup=False)
        for line in record.get("warnings") or []:
            self.bar.console.print(f"        warning: {line}", markup=False, style="yellow")
        self.bar.update(self.task, completed=self.pace.done)

    def update(self, running: Sequence[tuple[str, float]]) -> None:
        slowest = f"slowest: {running[0][0]} {running[0][1]:.0f} s" if running else ""
        self.bar.update(self.task, counts=self._counts(len(running)), slowest=slowest)

    def note(self, text: str) -> None:
        self.bar.console.print(text, markup=False)

    def end(self, counts: dict[str, int], interrupted: bool) -> None:
        self.update([])
        self.bar.stop()
        summary = ", ".join(f"{n} {s}" for s, n in sorted(counts.items())) or "nothing to do"
        slowest = self.pace.slowest_done
        tail = f"; slowest {slowest[0]} {slowest[1]:.1f} s" if slowest else ""
        took = time.perf_counter() - self.pace.start
        self.console.print(
            f"{'stopped' if interrupted else 'done'} in {took:.1f} s: {summary}{tail}", markup=False
        )
