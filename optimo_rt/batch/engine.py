"""The engine: Dask distributed, seen through the standard ``concurrent.futures`` interface.

``--workers N`` starts a :class:`distributed.LocalCluster` of N worker processes with one thread each
(the solver is single-threaded; processes keep one clip's crash from taking the others along);
``--address tcp://HOST:PORT`` joins a running cluster (``dask scheduler`` and ``dask worker``, or a
``dask-jobqueue`` cluster on SLURM, PBS, SGE, LSF, HTCondor). The work only sees
:class:`concurrent.futures.Executor` (``Client.get_executor``), so another engine can stand here.
A worker that dies while it runs a clip (killed, out of memory, a crash in native code) has that clip
rescheduled on another worker by the scheduler (up to its ``allowed-failures``); an exception the job
raises is retried ``retries`` times.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
from concurrent.futures import Executor
from types import TracebackType
from typing import Any

from optimo_rt.batch import require
from optimo_rt.errors import InputError

ALLOWED_FAILURES = 3  # times a clip's worker may die under it before it fails (distributed's default)


class Engine:
    """A context manager: ``executor`` (``concurrent.futures``), ``slots`` (clips that can run at
    once), ``dashboard`` (the dashboard's address, or None)."""

    def __init__(
        self,
        workers: int | None = None,
        address: str | None = None,
        dashboard: bool = False,
        retries: int = 2,
    ) -> None:
        self.workers = workers
        self.address = address
        self.want_dashboard = dashboard
        self.retries = retries
        self.dashboard: str | None = None
        self._cluster: Any = None
        self._client: Any = None
        self._executor: Executor | None = None

    def __enter__(self) -> Engine:
        dask = require("dask")
        distributed = require("distributed")
        if self.want_dashboard:
            require("bokeh", "--dashboard")
        dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES})
        if self.address is not None:
            try:
                self._client = distributed.Client(self.address, timeout="20s")
            except (OSError, TimeoutError) as e:
                raise InputError(
                    "--address", self.address, f"no Dask scheduler answers there ({e})"
                ) from None
        else:
            from optimo_rt.batch.worker_setup import SIGNALS, LeaveInterruptsToTheDriver

            n = self.workers or os.cpu_count() or 1
            held = _ignored(SIGNALS)
            try:
                self._cluster = distributed.LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address="127.0.0.1:8787" if self.want_dashboard else None,
                    silence_logs=logging.ERROR,
                )
            finally:
                _restore(held)
            self._client = distributed.Client(self._cluster)
            self._client.register_plugin(LeaveInterruptsToTheDriver())  # restarted workers too
        if self.want_dashboard:
            self.dashboard = str(self._client.dashboard_link)
        self._executor = self._client.get_executor(retries=self.retries, pure=False)
        return self

    @property
    def executor(self) -> Executor:
        assert self._executor is not None, "the engine is not started"
        return self._executor

    @property
    def slots(self) -> int:
        """Threads across the workers now (at least 1: a cluster whose workers are still coming)."""
        return max(1, sum(self._client.nthreads().values()))

    def worker_pids(self) -> list[int]:
        """The worker processes' ids (tests kill one)."""
        return sorted(self._client.run(os.getpid).values())

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def _ignored(signals: tuple[int, ...]) -> set[int]:
    """Hold the signals back (pending, not lost: the driver gets them when :func:`_restore` lets them
    through) while the workers start: a child process, and the engine's event-loop thread that
    restarts workers later, inherit the mask, so Ctrl+C never reaches them."""
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        return set()
    return set(signal.pthread_sigmask(signal.SIG_BLOCK, signals)) | {-1}


def _restore(held: set[int]) -> None:
    if held:
        signal.pthread_sigmask(signal.SIG_SETMASK, held - {-1})
