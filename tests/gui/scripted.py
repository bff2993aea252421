"""A test-side driver of the real editor window: scripted sessions and a frame-time report.

Run as the ``gui`` command is, with four options of its own before the editor's::

    python -m tests.gui.scripted builtin:waving --frames 150 --session "optimize;evaluations:50;stop" \
        --report out.json [--optimize] [--scrub-and-adopt] [the gui command's options...]

The product keeps only what users need (``--frames``, ``--screenshot``); this module chains its own
callbacks onto the editor window's runner (:class:`optimo_rt.app.EditorWindow`): after each frame it
times the frame and plays the next step, and before the window closes it writes the report (JSON).

Steps (see :data:`STEPS`), one after the other, each once the one before has taken effect; the window
closes a few frames after the last (or at ``--frames``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:  # run as a script from another folder (the isolation test does)
    sys.path.insert(0, str(ROOT))

from optimo_rt.app import EditorApp, EditorWindow  # noqa: E402
from optimo_rt.errors import InputError  # noqa: E402

# what a scripted session can do, as "name" or "name:argument"
STEPS = ("open:PATH", "algorithm:NAME", "optimize", "evaluations:N", "stop", "finished", "scrub:FRACTION",
         "adopt", "save-as:PATH", "save", "reopen", "frames:N")  # fmt: skip
SETTLE_FRAMES = 8  # frames drawn after the last step before the window closes
SKIPPED_FRAMES = 5  # the window's first frames (start-up) are left out of the times


@dataclass
class FrameTimes:
    """Each frame's wall time, this process's CPU time (every thread: llvmpipe's too) and whether a run
    was running, from one frame's end to the next."""

    wall: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    running: list[bool] = field(default_factory=list)
    _last: float = field(default_factory=time.perf_counter)
    _last_cpu: float = field(default_factory=time.process_time)

    def tick(self, running: bool) -> None:
        now, cpu = time.perf_counter(), time.process_time()
        self.wall.append(now - self._last)
        self.cpu.append(cpu - self._last_cpu)
        self.running.append(running)
        self._last, self._last_cpu = now, cpu

    def of(self, series: list[float], running: bool | None) -> list[float]:
        """``series``' frames after start-up, those while running (True), idle (False) or all (None)."""
        pairs = list(zip(series, self.running, strict=True))[SKIPPED_FRAMES:]
        return [t for t, r in pairs if running is None or r == running]


def quantile_ms(times: list[float], q: float) -> float:
    """The ``q`` quantile of ``times`` (seconds) in milliseconds: the value at index floor(q * n) of
    the sorted list, the last at most (0 with none)."""
    s = sorted(times) or [0.0]
    return 1e3 * s[min(int(len(s) * q), len(s) - 1)]


@dataclass
class ScriptedSession:
    """Plays ``steps`` on ``app`` frame by frame (see :data:`STEPS`); ``optimize``: start a run at the
    second frame; ``scrub_and_adopt``: near the frame limit, stop, preview the middle iterate, adopt."""

    app: EditorApp
    steps: list[str]
    optimize: bool = False
    scrub_and_adopt: bool = False
    done: list[str] = field(default_factory=list)
    times: FrameTimes = field(default_factory=FrameTimes)
    frame: int = 0
    report: dict[str, Any] = field(default_factory=dict)
    _step_since: int = 0
    _open_started: bool = False

    def install(self, window: EditorWindow) -> None:
        """Chain onto the window's callbacks: after each frame, and before the window closes."""
        callbacks = window.runner.callbacks
        show, before_exit = callbacks.show_gui, callbacks.before_exit

        def shown() -> None:
            show()
            self.after_frame()

        def closing() -> None:
            self.report = self.summary()  # before the editor closes its run
            before_exit()

        callbacks.show_gui, callbacks.before_exit = shown, closing

    def after_frame(self) -> None:
        app, st = self.app, self.app.state
        self.frame += 1
        self.times.tick(st.runs.running())
        frames = app.limit.frames or 0
        if self.optimize and self.frame == 2:
            st.optimize()
            self.done.append("optimize")
        if self.scrub_and_adopt and st.run is not None:
            if self.frame == frames - 6:
                st.stop_optimization()
                st.preview(max(len(st.run.iterate_indices(False)) // 2, 0))
                self.done.append("scrub")
            if self.frame == frames - 3:
                st.adopt()
                self.done.append("adopt")
        if self.steps and self.frame > 2 and self.step(self.steps[0]):
            self.done.append(self.steps.pop(0))
            self._step_since = self.frame
        ended = not self.steps and self.done and self.frame - self._step_since > SETTLE_FRAMES
        if ended and not self.optimize and not self.scrub_and_adopt:
            app.exit_app()

    def step(self, step: str) -> bool:
        """Play one step; False while what it waits for has not happened yet."""
        app, st = self.app, self.app.state
        name, _, arg = step.partition(":")
        run = st.run
        if name in ("open", "reopen"):  # done once the file is open (or failed to)
            if not self._open_started:
                path = Path(arg) if name == "open" else st.document.path
                if path is not None:
                    app.open_path(path)
                self._open_started = app.opening is not None
                return not self._open_started
            if app.opening is not None:
                return False
            self._open_started = False
        elif name == "optimize":
            st.optimize()
        elif name == "algorithm":
            st.options = replace(st.options, algorithm=arg)
        elif name == "evaluations":
            return run is None or run.status().evaluations >= int(arg) or not st.runs.running()
        elif name == "stop":
            st.stop_optimization()
        elif name == "finished":
            return run is None or (not st.runs.running() and (run.session is None or run.session.finished()))
        elif name == "scrub" and run is not None:
            indices = run.iterate_indices(st.runs.all_probes)
            st.preview(round(float(arg) * max(len(indices) - 1, 0)))
        elif name == "adopt":
            st.adopt()
        elif name == "save-as":
            if not app.browser.active:  # through the file browser, as the animator would
                app.save(as_new=True)
                app.browser.text = arg
                return False
            app.browser.submit()
        elif name == "save":
            app.save(as_new=st.document.path is None)
        elif name == "frames":
            return self.frame - self._step_since >= int(arg)
        else:
            raise ValueError(f"{step}: not a step of {', '.join(STEPS)}")
        return True

    def summary(self) -> dict[str, Any]:
        """What happened: the steps done, the document, the run, the frame times (ms)."""
        st = self.app.state
        run = st.run
        session = run.session if run is not None else None
        if run is not None and session is not None and not st.runs.running():
            session.finished(10.0)  # a worker process may still be sending its last iterates
        evaluations = run.status().evaluations if run is not None else 0  # read before the history's size
        t = self.times
        solving, idle, every = t.of(t.wall, True), t.of(t.wall, False), t.of(t.wall, None)
        return {
            "script": list(self.done),
            "frames": self.frame,
            "solving_ms_median": quantile_ms(solving, 0.5),
            "solving_ms_p95": quantile_ms(solving, 0.95),
            "solving_ms_p99": quantile_ms(solving, 0.99),
            "solving_frames": len(solving),
            "idle_ms_median": quantile_ms(idle, 0.5),
            "idle_ms_p95": quantile_ms(idle, 0.95),
            "idle_ms_p99": quantile_ms(idle, 0.99),
            "idle_frames": len(idle),
            "idle_cpu_ms_median": quantile_ms(t.of(t.cpu, False), 0.5),  # the work a frame, whatever the load
            "frame_ms_median": quantile_ms(every, 0.5),
            "frame_ms_p99": quantile_ms(every, 0.99),
            "dirty": st.document.dirty,
            "undo": st.document.undo_label(),
            "path": str(st.document.path) if st.document.path else None,
            "message": st.message,
            "notes": list(st.notes),
            "evaluations": evaluations,
            "run_seconds": run.status().elapsed if run is not None else 0.0,
            "iterates": len(session.history) if session is not None else 0,
        }


def parse(argv: Sequence[str]) -> tuple[argparse.Namespace, list[str]]:
    """This driver's options, and the rest: the ``gui`` command's."""
    p = argparse.ArgumentParser(prog="python -m tests.gui.scripted", description=__doc__)
    p.add_argument("--session", default="", help="steps separated by ';' (" + " ".join(STEPS) + ")")
    p.add_argument("--report", help="write what happened as JSON")
    p.add_argument("--optimize", action="store_true", help="start an optimization at the second frame")
    p.add_argument("--scrub-and-adopt", action="store_true", help="stop, scrub back and adopt at the end")
    return p.parse_known_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    from optimo_rt.cli import _dash_values, build_parser, editor_window

    ours, rest = parse(sys.argv[1:] if argv is None else argv)
    rest = rest[1:] if rest[:1] == ["gui"] else rest  # the command's name is optional, as for optimo-rt
    parser = build_parser()
    args = parser.parse_args(_dash_values(parser, ["gui", *rest]))
    if (ours.session or ours.scrub_and_adopt) and args.frames is None:
        print("scripted: error: --session and --scrub-and-adopt need --frames N", file=sys.stderr)
        return 2
    try:
        window = editor_window(args)
        session = ScriptedSession(
            window.app, [s for s in ours.session.split(";") if s], ours.optimize, ours.scrub_and_adopt
        )
        session.install(window)
        code = window.run()
    except InputError as e:
        print(f"scripted: error: {e.line()}", file=sys.stderr)
        return 2
    if ours.report:
        Path(ours.report).write_text(json.dumps(session.report, indent=2))
    return code


if __name__ == "__main__":
    sys.exit(main())
