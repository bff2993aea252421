"""Ctrl+C, SIGTERM and SIGHUP as requests to stop, not as the end of the process.

While :func:`caught` is active, each of these signals is only remembered; a long command (``optimize``)
looks at :func:`requested` and stops its run, keeping the best result and writing its outputs as usual.
A second signal within milliseconds, or one that arrives while the command is still starting up, is
remembered the same way, so no signal ends such a command with a traceback or without its result.
Commands that have nothing to keep call :func:`release`: the usual behaviour comes back (a signal
that came meanwhile takes effect then). Only the standard library is imported here, so that the
entry point can catch signals before the heavy imports.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

STOP_SIGNALS = tuple(
    s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None
)
_received: list[int] = []


def _remember(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)


def requested() -> bool:
    """Whether a stop signal came since :func:`caught` (or :func:`catch`) began."""
    return bool(_received)


def received() -> tuple[int, ...]:
    return tuple(_received)


def catch(early: Iterable[int] = ()) -> None:
    """Remember stop signals from now on (the entry point's first act; main thread only); ``early``:
    those that came before (the entry point's own first handler holds them)."""
    if threading.current_thread() is not threading.main_thread():
        return
    _received.extend(early)
    for s in STOP_SIGNALS:
        if signal.getsignal(s) is not _remember:
            signal.signal(s, _remember)


@contextmanager
def caught() -> Iterator[None]:
    """Remember stop signals inside the block; the handlers before it come back after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before: dict[int, Callable[[int, FrameType | None], Any] | int | None] = {
        s: signal.getsignal(s) for s in STOP_SIGNALS
    }
    if any(h is not _remember for h in before.values()):
        _received.clear()  # not caught since the entry point: a fresh start (tests call main twice)
    catch()
    try:
        yield
    finally:
        for s, h in before.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


def release() -> None:
    """Give the usual meaning back to stop signals; one that came meanwhile takes effect now
    (Ctrl+C as KeyboardInterrupt, SIGTERM / SIGHUP ending the process)."""
    if threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGINT, signal.default_int_handler)
    for s in STOP_SIGNALS:
        if s != signal.SIGINT:
            signal.signal(s, signal.SIG_DFL)
    pending = list(_received)
    _received.clear()
    for s in pending[:1]:
        signal.raise_signal(s)
