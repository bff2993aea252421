"""Cost terms written in Python, for power users: a plugin module the user loads explicitly.

A plugin is a Python file that calls :func:`register_term` for each term it offers::

    from optimo_rt.plugins import register_term

    def knee_ahead(ctx):  # one value per sample, dimensionless
        return (ctx.angles[:, ctx.joint("left_knee"), 2] - 0.2).clip(min=0) ** 2

    register_term("knee_ahead", knee_ahead)

A scene names the term (``plugin:knee_ahead``) but never runs code itself: optimizing such a scene
needs ``--plugin FILE.py``. A plugin that fails to load, or a term that raises, stops with a clear
message and leaves the scene as it was.
"""

from __future__ import annotations

import importlib.util
import sys
import traceback
from collections.abc import Callable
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
        raise InputError(str(p), line, f"the plugin failed to load: {what}") from None
    sys.modules[name] = module
    added = sorted(set(_REGISTRY) - before)
    if not added:
        raise InputError(str(p), "", "the plugin registered no term (call optimo_rt.plugins.register_term)")
    return added


def call_term(name: str, fn: TermFunction, ctx: TermContext) -> FloatArray:
    """Run a plugin term; its result must be one finite number per sample."""
    try:
        out = np.asarray(fn(ctx), dtype=np.float64)
    except SystemExit as e:  # the plugin's code, but the tool's process: the run ends, the tool goes on
        raise RuntimeError(f"plugin term {name!r} called sys.exit({e.code!r})") from None
    except Exception as e:
        raise RuntimeError(f"plugin term {name!r} raised {type(e).__name__}: {e}") from None
    if out.shape != ctx.times.shape or not np.all(np.isfinite(out)):
        raise RuntimeError(
            f"plugin term {name!r} must return {len(ctx.times)} finite numbers, one per sample"
        )
    return out
