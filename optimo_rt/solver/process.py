"""The solver worker as a separate process, behind the same :class:`~optimo_rt.solver.session.Session`
interface as the thread worker.

The child process (a fresh interpreter: no GL or thread state is inherited) runs a
:class:`ThreadSession` and streams every new iterate and a status snapshot back through a pipe; the
parent keeps its own :class:`IterateHistory`, filled whenever it reads the pipe (``status``,
``finished``, ``wait``), so only immutable records cross. Controls go the other way.

Starting an interpreter and importing numpy, MuJoCo and nlopt takes most of a second, longer than a
run on a small scene needs to show its first iterate: :func:`prestart` starts a spare child ahead of
the next run (the editor keeps one while no run is running), which waits for its work with every
import done; a run takes it, or starts its own when there is none.

The child imports only the installed package and the plugins the user named: it runs in isolated
mode (``python -I``: neither the working directory nor ``PYTHONPATH`` nor the user's site directory is
on its ``sys.path``), loads this very package from the folder the parent imported it from (whether
installed, editable or a source tree) and receives its work through the pipe after that, so a
``selectors.py`` or ``numpy.py`` beside a scene never runs. Multiprocessing's ``spawn`` would run the
child with ``-c`` (the working directory first on the path) and then copy the parent's ``sys.path``.
"""

from __future__ import annotations

import atexit
import contextlib
import multiprocessing as mp
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from optimo_rt.errors import SolverError
from optimo_rt.model.scene import Scene, Weights
from optimo_rt.solver.cost import term_names
from optimo_rt.solver.dynamics import Dynamics
from optimo_rt.solver.history import Iterate, IterateHistory
from optimo_rt.solver.problem import Problem
from optimo_rt.solver.session import SessionResult, SessionStatus, SolverOptions, ThreadSession
from optimo_rt.solver.vocabulary import PipeCommand, PipeReport, SessionState

_REPORT_SECONDS = 0.01


# Run by ``python -I -c`` in the child, before anything but the standard library is imported: argv
# carries the pipe's descriptor and the folder of the parent's ``optimo_rt`` package, which is loaded
# from there (installed, editable or a source tree on PYTHONPATH alike) without touching sys.path.
_BOOTSTRAP = """
import signal, sys
signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl+C in the terminal is the parent's to handle
import importlib.util, os
folder = sys.argv[2]
spec = importlib.util.spec_from_file_location(
    "optimo_rt", os.path.join(folder, "__init__.py"), submodule_search_locations=[folder]
)
package = importlib.util.module_from_spec(spec)
sys.modules["optimo_rt"] = package
spec.loader.exec_module(package)
from optimo_rt.solver.process import worker_main
worker_main(int(sys.argv[1]))
"""
PACKAGE_FOLDER = str(Path(__file__).resolve().parents[1])


def worker_command(fd: int) -> list[str]:
    """The child's command line: this interpreter, isolated, running the bootstrap on pipe ``fd``."""
    return [sys.executable, "-I", "-c", _BOOTSTRAP, str(fd), PACKAGE_FOLDER]


def worker_main(fd: int) -> None:
    """Child process entry: read the work from the pipe, then serve it."""
    conn = Connection(fd)
    try:
        problem, weights, options, dynamics = conn.recv()
    except (EOFError, OSError):
        return  # a spare the parent never used
    try:
        _worker(problem, weights, options, dynamics, conn)
    except (EOFError, OSError):
        pass  # the parent went away: nothing to report to


def _worker(
    problem: Problem,
    weights: Weights | None,
    options: SolverOptions,
    dynamics: Dynamics | None,
    conn: Connection,
) -> None:
    """Child process: run a ThreadSession, obey commands, report iterates and status."""
    try:
        from optimo_rt.plugins import load_plugin

        for path in options.plugins:  # the parent's plugin terms, loaded here too
            load_plugin(path)
        session = ThreadSession(problem, weights, options, dynamics)
    except Exception as e:
        conn.send(("failed", f"{type(e).__name__}: {e}"))
        return
    sent = 0
    processed = 0
    closing = False
    while True:
        while conn.poll(0):
            command, arg = conn.recv()
            processed += 1
            if command == "start":
                session.start()
            elif command == "stop":
                session.stop()
            elif command == "skip_check":
                session.skip_check()
            elif command == "weights":
                session.set_weights(arg)
            elif command == "restart":
                session.restart()
            elif command == "close":
                closing = True
        total = len(session.history)
        batch = []
        for index in range(sent, total):
            try:
                it = session.history.get(index)
            except KeyError:
                continue
            batch.append((it.index, it.x, it.total, it.terms, it.is_best, it.generation))
        sent = total
        conn.send(("iterates", batch))
        conn.send(("status", (processed, session.status())))
        if closing:
            session.close()
            conn.send(("closed", None))
            return
        time.sleep(_REPORT_SECONDS)


class WorkerProcess:
    """A solver child process, started and waiting for its work on a pipe."""

    def __init__(self) -> None:
        self.conn, child = mp.Pipe()
        try:
            self.proc = subprocess.Popen(
                worker_command(child.fileno()), pass_fds=(child.fileno(),), stdin=subprocess.DEVNULL
            )
        finally:
            child.close()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def discard(self) -> None:
        """End an unused child: its pipe closes, it reads the end and exits."""
        self.conn.close()
        _reap(self.proc, 5.0)


_spare: WorkerProcess | None = None
_spare_lock = threading.Lock()


def prestart() -> None:
    """Have a solver process started and waiting for the next run (cheap when one is: call it often)."""
    global _spare
    with _spare_lock:
        if _spare is None or not _spare.alive():
            _spare = WorkerProcess()


def _take_worker() -> WorkerProcess:
    """The spare process when there is a live one, else a new one."""
    global _spare
    with _spare_lock:
        spare, _spare = _spare, None
    if spare is not None and spare.alive():
        return spare
    if spare is not None:
        spare.discard()
    return WorkerProcess()


@atexit.register
def discard_spare() -> None:
    """End the spare process (at exit, and wherever no more runs will come)."""
    global _spare
    with _spare_lock:
        spare, _spare = _spare, None
    if spare is not None:
        with contextlib.suppress(OSError):
            spare.discard()


class ProcessSession:
    """The solver in a child process. Any thread of the parent may call it (one at a time)."""

    def __init__(
        self,
        problem: Problem,
        weights: Weights | None = None,
        options: SolverOptions | None = None,
        dynamics: Dynamics | None = None,
    ) -> None:
        """``dynamics``: a physics model of the scene's rig, sent to the child (which then compiles none)."""
        self.problem = problem
        self.options = options or SolverOptions()
        self.term_names = term_names(problem)
        self.history = IterateHistory(problem.n, self.options.history_budget_bytes, len(self.term_names))
        self._weights = weights if weights is not None else problem.scene.settings.weights
        worker = _take_worker()
        self._conn, self._proc = worker.conn, worker.proc
        self._status: SessionStatus | None = None
        self._error = ""
        try:
            self._conn.send((problem, self._weights, self.options, dynamics))
        except OSError:  # the child ended before reading its work (it could not start)
            self._error = "the solver process could not start"
        self._started = False
        self._commands = 0
        self._closed = False

    # -- the pipe ----------------------------------------------------------------------------------
    def _drain(self, timeout: float = 0.0) -> None:
        """Read what the child sent (waiting up to ``timeout`` for the first message)."""
        try:
            if not self._conn.poll(timeout):
                if self._proc.poll() is not None and not self._error and not self._closed:
                    self._error = "the solver process ended unexpectedly"
                return
            while self._conn.poll(0):
                self._handle(*self._conn.recv())
        except (OSError, EOFError):
            if not self._error and not self._closed:
                self._error = "the solver process ended unexpectedly"

    def _handle(self, kind: PipeReport, payload: Any) -> None:
        if kind == "iterates":
            for index, x, total, terms, is_best, generation in payload:
                it = Iterate(index, np.asarray(x), total, tuple(terms), is_best, generation)
                self.history.append(it)
        elif kind == "status":
            processed, status = payload
            if processed == self._commands:  # a snapshot taken after every command sent so far
                self._status = status
        elif kind == "failed":
            self._error = payload

    def _send(self, command: PipeCommand, arg: Any = None) -> None:
        self._commands += 1
        st = self._status
        if command in ("weights", "restart") and st is not None and st.state is SessionState.RUNNING:
            # a running run keeps its generation and best until the child starts the next generation
            self._status = replace(st, weights=arg) if command == "weights" else st
        elif command in ("start", "weights", "restart") and st is not None:
            self._status = None  # stale until the child reports after this command
        try:
            self._conn.send((command, arg))
        except (OSError, BrokenPipeError):
            self._error = self._error or "the solver process is gone"

    # -- Session -----------------------------------------------------------------------------------
    def start(self) -> None:
        self._started = True
        self._send("start")

    def stop(self) -> None:
        self._send("stop")

    def skip_check(self) -> None:
        self._send("skip_check")

    def set_weights(self, weights: Weights) -> None:
        self._weights = weights
        self._send("weights", weights)

    def restart(self) -> None:
        self._send("restart")

    def status(self) -> SessionStatus:
        self._drain()
        st = self._status
        if self._error:
            nan = (float("nan"),) * len(self.term_names)
            return SessionStatus(
                SessionState.FAILED, 0, 0, float("nan"), nan, -1, 0.0, "error", self._weights, self._error
            )
        if st is None:
            nan = (float("nan"),) * len(self.term_names)
            state = SessionState.RUNNING if self._started else SessionState.IDLE
            return SessionStatus(state, 0, 0, float("nan"), nan, -1, 0.0, "", self._weights)
        return st

    def finished(self, timeout: float = 0.0) -> bool:
        """Whether the run and its result check have ended and every iterate has arrived."""
        return self._until(lambda st: not st.checking, timeout)

    def ended(self, timeout: float = 0.0) -> bool:
        """Whether the run's optimization has ended and every iterate has arrived (the check may run)."""
        return self._until(lambda st: True, timeout)

    def _until(self, also: Callable[[SessionStatus], bool], timeout: float) -> bool:
        """Whether the run failed, or ended with every iterate here and ``also(status)``, waiting up to
        ``timeout`` seconds."""
        end = time.monotonic() + timeout
        while True:
            self._drain(min(0.05, max(end - time.monotonic(), 0.0)))
            st = self.status()
            done = st.state is SessionState.FAILED or (
                st.state is SessionState.FINISHED and len(self.history) >= st.evaluations and also(st)
            )
            if done or time.monotonic() >= end:
                return done

    def wait(self, timeout: float | None = None) -> SessionResult:
        limit = float("inf") if timeout is None else timeout
        start = time.monotonic()
        while not self.finished(0.1):
            if time.monotonic() - start > limit:
                raise TimeoutError("the optimization is still running")
        st = self.status()
        if st.state is SessionState.FAILED:
            raise SolverError(st.error)
        best = self.history.best()
        if best is None:
            raise SolverError("the optimization made no evaluation")
        return SessionResult(
            best.x, best.total, best.terms, st.evaluations, st.elapsed, st.stopped_reason, best.index,
            st.improved, st.checked_cost, st.check_relative_error, st.check_skipped,
        )  # fmt: skip

    def adopt(self, index: int | None = None, scene: Scene | None = None) -> Scene:
        self._drain()
        it = self.history.get(index) if index is not None else self.history.best()
        if it is None:
            raise SolverError("nothing to adopt: the optimization has not evaluated anything yet")
        return self.problem.apply(it.x, scene)

    def close(self) -> None:
        self._closed = True
        if self._proc.poll() is None:
            self._send("close")
            if not _reap(self._proc, 10.0, kill=False):
                self._proc.terminate()
                _reap(self._proc, 5.0)
        self._conn.close()


def _reap(proc: subprocess.Popen[bytes], grace: float, kill: bool = True) -> bool:
    """Wait up to ``grace`` seconds for ``proc`` to exit; past that, kill it (with ``kill``) and wait.
    Whether it exited by itself."""
    try:
        proc.wait(grace)
        return True
    except subprocess.TimeoutExpired:
        if kill:
            proc.kill()
            proc.wait()
        return False
