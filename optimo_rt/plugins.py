"""Cost terms written in Python, for power users: a plugin module the user loads explicitly.

A plugin is a Python file that calls :func:`register_term` for each term it offers::

    from optimo_rt.plugins import register_term

    def knee_ahead(ctx):  # one value per sample, dimensionless
        return (ctx.angles[:, ctx.joint("left_knee"), 2] - 0.2).clip(min=0) ** 2

    register_term("knee_ahead", knee_ahead)

A scene names the term (``plugin:knee_ahead``) but never runs code itself: optimizing such a scene
needs ``--plugin FILE.py``. A plugin that fails to load, or a term that raises, stops with a clear
message and leaves the scene as it was.

The tool stays in charge of its process: a plugin's code (its module while it loads, a term while it
runs) may grow the process's address space by at most :func:`memory_budget` bytes (2 GiB, or
``OPTIMO_PLUGIN_MEMORY_MB``; Linux ``RLIMIT_AS``, held for the whole process meanwhile): past it the
plugin gets a MemoryError, which ends that run with one line, instead of the machine swapping or the
kernel killing the tool.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import resource
import sys
import threading
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.model.curves import FloatArray


@dataclass(frozen=True)
class TermContext:
    """What a plugin term sees of a motion: per sample (N) and joint (J)."""

    times: FloatArray  # (N,) frames
    seconds_per_frame: float
    joint_names: tuple[str, ...]
    angles: FloatArray  # (N, J, 3) radians (rot_x, rot_y, rot_z)
    velocities: FloatArray  # (N, J, 3) rad/s
    accelerations: FloatArray  # (N, J, 3) rad/s^2

    def joint(self, name: str) -> int:
        return self.joint_names.index(name)


TermFunction = Callable[[TermContext], FloatArray]
_REGISTRY: dict[str, TermFunction] = {}


def register_term(name: str, fn: TermFunction) -> None:
    if not name or not callable(fn):
        raise ValueError("register_term needs a name and a callable")
    _REGISTRY[name] = fn


def registered(name: str) -> TermFunction | None:
    return _REGISTRY.get(name)


PLUGIN_MEMORY_MB = 2048  # default budget of a plugin's code, MiB of address space beyond the tool's
_guard = threading.Lock()
_guarding = [0]  # plugin calls inside the guard now (threads may call terms side by side)
_limit_before: list[tuple[int, int]] = []


def memory_budget() -> int:
    """Bytes a plugin's code may add to the process: ``OPTIMO_PLUGIN_MEMORY_MB`` MiB, else 2 GiB."""
    text = os.environ.get("OPTIMO_PLUGIN_MEMORY_MB", "")
    try:
        mb = float(text) if text else PLUGIN_MEMORY_MB
    except ValueError:
        mb = PLUGIN_MEMORY_MB
    return int(max(mb, 1.0) * 2**20)


def _address_space() -> int | None:
    """The process's address space now (bytes), where the system says (Linux)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


@contextlib.contextmanager
def memory_guard() -> Iterator[None]:
    """Hold the process's address space to its size at the first entry plus :func:`memory_budget`
    while plugin code runs (nested and concurrent entries share one limit; the last one out restores
    the limit before). Where the limit cannot be set, the code runs unguarded."""
    with _guard:
        if _guarding[0] == 0:
            size = _address_space()
            try:
                before = resource.getrlimit(resource.RLIMIT_AS)
                if size is not None:
                    cap = size + memory_budget()
                    hard = before[1]
                    resource.setrlimit(
                        resource.RLIMIT_AS, (cap if hard == resource.RLIM_INFINITY else min(cap, hard), hard)
                    )
                    _limit_before.append(before)
            except (ValueError, OSError):
                pass
        _guarding[0] += 1
    try:
        yield
    finally:
        with _guard:
            _guarding[0] -= 1
            if _guarding[0] == 0 and _limit_before:
                with contextlib.suppress(ValueError, OSError):
                    resource.setrlimit(resource.RLIMIT_AS, _limit_before.pop())


def _out_of_memory() -> str:
    return (
        f"it ran out of memory (a plugin may use {memory_budget() / 2**20:,.0f} MiB beyond the tool's: "
        "OPTIMO_PLUGIN_MEMORY_MB)"
    )


def load_plugin(path: str | Path) -> list[str]:
    """Run a plugin module; the names it registered. Failures become an InputError naming the line."""
    p = Path(path)
    if not p.is_file():
        raise InputError(str(p), "", "no such plugin file")
    before = set(_REGISTRY)
    name = f"optimo_rt_plugin_{abs(hash(str(p.resolve())))}"
    spec = importlib.util.spec_from_file_location(name, p)
    if spec is None or spec.loader is None:
        raise InputError(str(p), "", "not a Python module")
    module = importlib.util.module_from_spec(spec)
    try:
        with memory_guard():
            spec.loader.exec_module(module)
    except SyntaxError as e:
        raise InputError(str(p), f"line {e.lineno}", f"syntax error: {e.msg}") from None
    except (Exception, KeyboardInterrupt, SystemExit) as e:  # a plugin may not end the tool at import
        line = ""
        for frame in reversed(traceback.extract_tb(e.__traceback__)):
            if Path(frame.filename).resolve() == p.resolve():
                line = f"line {frame.lineno}"
                break
        for n in set(_REGISTRY) - before:
            del _REGISTRY[n]
        what = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
        if isinstance(e, SystemExit):
            what = f"it called sys.exit({e.code!r})"
        if isinstance(e, MemoryError):
            what = _out_of_memory()
        raise InputError(str(p), line, f"the plugin failed to load: {what}") from None
    sys.modules[name] = module
    added = sorted(set(_REGISTRY) - before)
    if not added:
        raise InputError(str(p), "", "the plugin registered no term (call optimo_rt.plugins.register_term)")
    return added


def call_term(name: str, fn: TermFunction, ctx: TermContext) -> FloatArray:
    """Run a plugin term; its result must be one finite number per sample."""
    try:
        with memory_guard():
            out = np.asarray(fn(ctx), dtype=np.float64)
    except SystemExit as e:  # the plugin's code, but the tool's process: the run ends, the tool goes on
        raise RuntimeError(f"plugin term {name!r} called sys.exit({e.code!r})") from None
    except MemoryError:
        raise RuntimeError(f"plugin term {name!r}: {_out_of_memory()}") from None
    except Exception as e:
        raise RuntimeError(f"plugin term {name!r} raised {type(e).__name__}: {e}") from None
    if out.shape != ctx.times.shape or not np.all(np.isfinite(out)):
        raise RuntimeError(
            f"plugin term {name!r} must return {len(ctx.times)} finite numbers, one per sample"
        )
    return out
