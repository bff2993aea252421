"""What every local worker process does first: leave Ctrl+C to the driver.

A terminal's Ctrl+C (and its hang-up) goes to every process of the foreground group, the local
workers too; a worker that died of it would lose its clip's best. The driver decides: it stops
submitting and writes ``OUTDIR/STOP``, and each running clip ends at its best. Imported only where
``distributed`` is installed (by :mod:`.engine`).
"""

from __future__ import annotations

import signal
import threading
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

SIGNALS = tuple(s for s in (signal.SIGINT, getattr(signal, "SIGHUP", None)) if s is not None)


def ignore_interrupts() -> None:
    if threading.current_thread() is threading.main_thread():
        for s in SIGNALS:
            signal.signal(s, signal.SIG_IGN)


class LeaveInterruptsToTheDriver(WorkerPlugin):
    """Registered on a local cluster: runs in each worker process, restarted ones included."""

    name = "optimo-rt-leave-interrupts-to-the-driver"

    def setup(self, worker: Any) -> None:
        ignore_interrupts()
