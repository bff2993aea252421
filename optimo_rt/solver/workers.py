"""Threads that call into MuJoCo or nlopt end before the interpreter does.

A worker is a daemon thread (the UI never waits for one), but a daemon thread still inside native code
when Python finalizes crashes the process with SIGSEGV (exit status 139 instead of the process's own,
output still buffered lost): on its way back from a MuJoCo call that releases the GIL (``mj_inverse``,
``mj_comVel``...) it asks for the GIL, CPython 3.11 ends the thread with ``pthread_exit``, and the forced
unwind runs through MuJoCo's pybind11 frames, which cannot be unwound that way. The core dump of a
script that exited while its ThreadSession ran (the editor quitting mid-run and the solver process
losing its parent crashed the same way)::

    #4  ?? (a jump into libpython's data)
    #5-#8  mujoco/_functions.cpython-311-x86_64-linux-gnu.so
    #10 _Unwind_ForcedUnwind () from libgcc_s.so.1
    #13 __GI___pthread_exit ()
    #14 PyThread_exit_thread () at Python/thread_pthread.h:366
    #15 take_gil () at Python/ceval_gil.h:289
    #16 PyEval_RestoreThread ()
    #17 mujoco/_functions...so (the GIL taken back after the MuJoCo call)
        Python: dynamics.py -> mujoco.mj_inverse, cost.py total, session.py objective, nlopt_c.py minimize

So every such thread is started through :func:`spawn`, and an :mod:`atexit` hook (atexit runs before
finalization, while daemon threads still run normally) stops each one and joins it. A thread ends
promptly once stopped: the solver at its next evaluation, the editor's run setup once the models are
built.
"""

from __future__ import annotations

import atexit
import threading
from collections.abc import Callable

_lock = threading.Lock()
_running: dict[threading.Thread, Callable[[], object]] = {}  # live workers and how to stop each
_hooked = False


def spawn(name: str, target: Callable[[], object], stop: Callable[[], object]) -> threading.Thread:
    """Start ``target`` on a daemon thread named ``name``; at exit ``stop()`` is called and the thread
    joined before the interpreter finalizes. ``stop`` must make ``target`` return soon (any thread)."""
    global _hooked

    def run() -> None:
        try:
            target()
        finally:
            with _lock:
                _running.pop(threading.current_thread(), None)

    thread = threading.Thread(target=run, name=name, daemon=True)
    with _lock:
        if not _hooked:
            atexit.register(end_all)
            _hooked = True
        _running[thread] = stop
        thread.start()  # under the lock: end_all sees every started worker
    return thread


def running() -> list[threading.Thread]:
    """The workers still running."""
    with _lock:
        return list(_running)


def end_all() -> None:
    """Stop every worker and wait for it to end, including workers those start meanwhile (a run's setup
    starts its solver). Registered with :mod:`atexit` by the first :func:`spawn`; never call it from a
    worker."""
    while True:
        with _lock:
            workers = list(_running.items())
        if not workers:
            return
        for _, stop in workers:
            stop()
        for thread, _ in workers:
            thread.join()
