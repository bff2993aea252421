"""nlopt through its C API (ctypes), so the optimization releases the GIL.

The ``nlopt`` Python module holds the GIL through all of nlopt's own bookkeeping (0.3-1 ms per
evaluation for BOBYQA at n = 78), which stalls a UI thread. Its wheel ships ``_nlopt.so`` with the C
API exported; calling ``nlopt_optimize`` through ctypes releases the GIL for the whole run and takes it
again only inside the objective callback.

Use from any one thread at a time per :class:`Optimizer`.
"""

from __future__ import annotations

import ctypes
import glob
import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from optimo_rt.model.curves import FloatArray

ALGORITHMS = {"bobyqa": 34, "lbfgs": 11, "slsqp": 40, "mma": 24}  # nlopt_algorithm enum values
GRADIENT_ALGORITHMS = frozenset({"lbfgs", "slsqp", "mma"})

RESULTS = {
    1: "success",
    2: "stopval_reached",
    3: "ftol_reached",
    4: "xtol_reached",
    5: "maxeval_reached",
    6: "maxtime_reached",
    -1: "failure",
    -2: "invalid_args",
    -3: "out_of_memory",
    -4: "roundoff_limited",
    -5: "forced_stop",
}

_OBJECTIVE = ctypes.CFUNCTYPE(
    ctypes.c_double,
    ctypes.c_uint,
    ctypes.POINTER(ctypes.c_double),
    ctypes.POINTER(ctypes.c_double),
    ctypes.c_void_p,
)
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)

_lib: ctypes.CDLL | None = None


def _library() -> ctypes.CDLL:
    global _lib
    if _lib is None:
        import nlopt  # the wheel that carries the shared library

        here = os.path.dirname(nlopt.__file__)
        found = sorted(
            glob.glob(os.path.join(here, "_nlopt*.so")) + glob.glob(os.path.join(here, "_nlopt*.pyd"))
        )
        if not found:
            raise RuntimeError(f"nlopt's shared library was not found beside {nlopt.__file__}")
        lib = ctypes.CDLL(found[0])
        lib.nlopt_create.restype = ctypes.c_void_p
        lib.nlopt_create.argtypes = [ctypes.c_int, ctypes.c_uint]
        lib.nlopt_destroy.argtypes = [ctypes.c_void_p]
        lib.nlopt_set_min_objective.argtypes = [ctypes.c_void_p, _OBJECTIVE, ctypes.c_void_p]
        for name in ("nlopt_set_lower_bounds", "nlopt_set_upper_bounds", "nlopt_set_initial_step"):
            getattr(lib, name).argtypes = [ctypes.c_void_p, _DOUBLE_P]
        for name in ("nlopt_set_ftol_rel", "nlopt_set_ftol_abs", "nlopt_set_xtol_rel", "nlopt_set_xtol_abs1"):
            getattr(lib, name).argtypes = [ctypes.c_void_p, ctypes.c_double]
        lib.nlopt_set_maxeval.argtypes = [ctypes.c_void_p, ctypes.c_int]
        lib.nlopt_force_stop.argtypes = [ctypes.c_void_p]
        lib.nlopt_optimize.argtypes = [ctypes.c_void_p, _DOUBLE_P, _DOUBLE_P]
        lib.nlopt_optimize.restype = ctypes.c_int
        _lib = lib
    return _lib


@dataclass(frozen=True)
class Tolerances:
    ftol_rel: float = 1e-6
    ftol_abs: float = 0.0
    xtol_abs: float = 1e-4
    max_evaluations: int = 3000


Objective = Callable[[FloatArray, FloatArray | None], float]


class Abort(Exception):
    """Raised by an objective to end the run at once (the session's stop and restart)."""


def minimize_with_module(
    algorithm: str,
    objective: Objective,
    x_start: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    step: float | FloatArray,
    tol: Tolerances,
) -> tuple[str, BaseException | None]:
    """The same as :func:`minimize` through nlopt's Python module, which holds the GIL throughout.

    Kept to measure what the C API path buys (benchmarks/ui_frames.py); not the default.
    """
    import nlopt

    n = len(x_start)
    opt = nlopt.opt(ALGORITHMS[algorithm], n)
    raised: list[BaseException] = []

    def f(x: FloatArray, grad: FloatArray) -> float:
        if raised:  # stopped: some algorithms call again before they see the forced stop
            raise nlopt.ForcedStop()
        try:
            value = float(objective(np.array(x), grad if grad.size else None))
            return value if np.isfinite(value) else float(np.finfo(np.float64).max)
        except BaseException as e:
            raised.append(e)
            raise nlopt.ForcedStop() from None

    opt.set_min_objective(f)
    opt.set_lower_bounds(np.asarray(lower, dtype=np.float64))
    opt.set_upper_bounds(np.asarray(upper, dtype=np.float64))
    opt.set_initial_step(np.broadcast_to(step, (n,)).astype(np.float64))
    opt.set_ftol_rel(tol.ftol_rel)
    opt.set_ftol_abs(tol.ftol_abs)
    opt.set_xtol_abs(tol.xtol_abs)
    opt.set_maxeval(int(tol.max_evaluations))
    try:
        opt.optimize(np.clip(x_start, lower, upper))
        code = opt.last_optimize_result()
    except nlopt.ForcedStop:
        code = -5
    return RESULTS.get(code, f"nlopt_result {code}"), (raised[0] if raised else None)


def _ptr(a: FloatArray) -> ctypes._Pointer[ctypes.c_double]:
    return a.ctypes.data_as(_DOUBLE_P)


def minimize(
    algorithm: str,
    objective: Objective,
    x_start: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    step: float | FloatArray,
    tol: Tolerances,
) -> tuple[str, BaseException | None]:
    """Minimize ``objective(x, grad)`` (grad is None for derivative-free algorithms) inside the box.

    Returns nlopt's result name and the exception the objective raised, if any (an :class:`Abort`
    or a real error); either ends the run through nlopt's forced stop. The best point is the caller's
    to record: nlopt does not return it on a forced stop.
    """
    lib = _library()
    n = len(x_start)
    opt = lib.nlopt_create(ALGORITHMS[algorithm], n)
    if not opt:
        raise RuntimeError(f"nlopt could not create {algorithm} for n={n}")
    raised: list[BaseException] = []
    wants_grad = algorithm in GRADIENT_ALGORITHMS

    def callback(
        count: int,
        x_ptr: ctypes._Pointer[ctypes.c_double],
        grad_ptr: ctypes._Pointer[ctypes.c_double],
        _: object,
    ) -> float:
        if raised:  # stopped: some algorithms (L-BFGS) call again before they see the forced stop
            lib.nlopt_force_stop(opt)
            return float("nan")
        try:
            x = np.ctypeslib.as_array(x_ptr, shape=(count,)).copy()  # nlopt reuses its buffer
            grad = np.ctypeslib.as_array(grad_ptr, shape=(count,)) if (wants_grad and grad_ptr) else None
            value = float(objective(x, grad))
            if not np.isfinite(value):
                value = float(np.finfo(np.float64).max)
            return value
        except BaseException as e:
            raised.append(e)
            lib.nlopt_force_stop(opt)
            return float("nan")

    c_callback = _OBJECTIVE(callback)
    try:
        lb = np.ascontiguousarray(lower, dtype=np.float64)
        ub = np.ascontiguousarray(upper, dtype=np.float64)
        dx = np.ascontiguousarray(np.broadcast_to(step, (n,)), dtype=np.float64)
        x = np.ascontiguousarray(np.clip(x_start, lb, ub), dtype=np.float64)
        fmin = ctypes.c_double(0.0)
        lib.nlopt_set_min_objective(opt, c_callback, None)
        lib.nlopt_set_lower_bounds(opt, _ptr(lb))
        lib.nlopt_set_upper_bounds(opt, _ptr(ub))
        lib.nlopt_set_initial_step(opt, _ptr(dx))
        lib.nlopt_set_ftol_rel(opt, tol.ftol_rel)
        lib.nlopt_set_ftol_abs(opt, tol.ftol_abs)
        lib.nlopt_set_xtol_abs1(opt, tol.xtol_abs)
        lib.nlopt_set_maxeval(opt, int(tol.max_evaluations))
        code = lib.nlopt_optimize(opt, _ptr(x), ctypes.byref(fmin))
    finally:
        lib.nlopt_destroy(opt)
    return RESULTS.get(code, f"nlopt_result {code}"), (raised[0] if raised else None)
