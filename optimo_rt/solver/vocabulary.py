"""The solver's words, typed: where a run's worker runs, the states a session reports, the commands a
session takes between evaluations, and the words of the pipe to a solver process.

One list each; the CLI, the editor and the sessions read them from here."""

from __future__ import annotations

from enum import StrEnum
from typing import Literal

Worker = Literal["process", "thread"]  # a child process, or nlopt's C API on a thread of this process
WORKERS: tuple[Worker, ...] = ("process", "thread")
DEFAULT_WORKER: Worker = "process"  # the UI's frames never share the GIL with the solver


class SessionState(StrEnum):
    """What a session reports of its optimization (``SessionStatus.state``)."""

    IDLE = "idle"  # set up, not started
    RUNNING = "running"
    FINISHED = "finished"  # ended (stopped, converged, out of budget...): its best is published
    FAILED = "failed"  # its worker failed: ``SessionStatus.error`` says why


# a command a running session takes at its next evaluation: none, new weights (a new generation from
# the best), or a new generation from the start
Pending = Literal["", "reweight", "restart"]

# the pipe to a solver process: what the editor sends, what the child reports
PipeCommand = Literal["start", "stop", "skip_check", "weights", "restart", "close"]
PipeReport = Literal["iterates", "status", "failed", "closed"]
