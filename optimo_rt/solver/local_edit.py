"""Re-optimizing the tangents near an edited key: the editor's live mode (ui/live_mode.py).

After the animator moves keys, the tangents of those keys and of ``EACH_SIDE`` keys on each side of
them, on the same channels, are optimized by Levenberg-Marquardt from where they are (the edited
motion is the start and the reference of the regularization), the rest of the motion held as it is.
A handful of parameters on a few channels: the model moves the hinges of those channels alone, so a
re-optimization takes tens of milliseconds on the paper's scenes. Keys never move (only tangent
parameters are in x).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import FloatArray, T, V
from optimo_rt.model.scene import ChannelRef, Scene, Weights
from optimo_rt.solver.cost import Evaluator, gauss_newton_refusal
from optimo_rt.solver.dynamics import Dynamics
from optimo_rt.solver.gauss_newton import Hessian, scaled
from optimo_rt.solver.least_squares import minimize_lm
from optimo_rt.solver.problem import Problem, build_problem

EACH_SIDE = 2  # keys on each side of an edited key whose tangents follow it
FTOL_REL = 1e-6
# A live edit is a touch-up, not a run: converged once a step gains less than 1 % (the session's 0.1 %
# took twice the time for the last 1 % of the gain on waving and the stick figure), and at most
# MAX_EVALUATIONS trial points.
GAIN_TOL = 1e-2
MAX_EVALUATIONS = 12


class Cancelled(Exception):
    """The re-optimization was given up (a newer edit came)."""


class _Enough(Exception):
    pass


def moved_keys(before: Scene, after: Scene) -> dict[ChannelRef, NDArray[np.intp]]:
    """The keys whose time or value an edit changed, per channel (same number of keys on both sides;
    a channel whose keys were added or removed counts every key)."""
    out: dict[ChannelRef, NDArray[np.intp]] = {}
    for ref in after.curve_refs():
        a, b = before.channel(ref).keys, after.channel(ref).keys
        if a.shape != b.shape:
            out[ref] = np.arange(len(b), dtype=np.intp)
            continue
        changed = np.flatnonzero(np.any(a[:, [T, V]] != b[:, [T, V]], axis=1))
        if len(changed):
            out[ref] = changed.astype(np.intp)
    return out


def restrict(problem: Problem, keep: NDArray[np.bool_]) -> Problem:
    """``problem`` with the parameters ``keep`` alone: the other tangents held as they are, and the
    channels left without a parameter out of x (the evaluator then moves none of their hinges)."""
    channel = np.searchsorted(problem.key_offset, problem.rows, side="right") - 1
    used = np.unique(channel[keep])
    offset = [0]
    shift = np.zeros(len(problem.refs), dtype=np.intp)
    for c in used:
        lo, hi = problem.key_offset[c], problem.key_offset[c + 1]
        shift[c] = offset[-1] - lo
        offset.append(offset[-1] + hi - lo)
    keys = [problem.keys[problem.key_offset[c] : problem.key_offset[c + 1]] for c in used]
    return replace(
        problem,
        refs=tuple(problem.refs[c] for c in used),
        key_offset=np.array(offset, dtype=np.intp),
        keys=np.concatenate(keys) if keys else problem.keys[:0],
        x0=problem.x0[keep],
        lower=problem.lower[keep],
        upper=problem.upper[keep],
        scale=problem.scale[keep],
        owner=tuple(o for o, k in zip(problem.owner, keep, strict=True) if k),
        rows=problem.rows[keep] + shift[channel[keep]],
        cols=problem.cols[keep],
    )


def local_problem(
    scene: Scene, moved: Mapping[ChannelRef, NDArray[np.intp]], each_side: int = EACH_SIDE
) -> Problem:
    """The tangents of the ``moved`` keys and of ``each_side`` keys on each side of each, on the same
    channels (``moved_keys``), as a problem of ``scene``; the rest of the motion held. Its own scene
    selects the moved keys' joints: apply its results onto ``scene`` (``problem.apply(x, scene)``)."""
    owners = tuple(sorted({r.owner_name(scene.rig) for r in moved}))
    whole = build_problem(replace(scene, settings=replace(scene.settings, selected=owners)))
    channel = np.searchsorted(whole.key_offset, whole.rows, side="right") - 1
    key = whole.rows - whole.key_offset[channel]
    keep = np.zeros(whole.n, dtype=bool)
    for c, ref in enumerate(whole.refs):
        near = moved.get(ref)
        if near is None or not len(near):
            continue
        on = channel == c
        keep[on] = np.min(np.abs(key[on][:, None] - near[None, :]), axis=1) <= each_side
    return restrict(whole, keep)


def refusal(problem: Problem) -> str:
    """Why a live edit cannot re-optimize ``problem`` ("" when it can)."""
    if not problem.n:
        return "no tangent near the edited keys is free"
    return gauss_newton_refusal(problem)


def reoptimize(
    problem: Problem,
    weights: Weights,
    dynamics: Dynamics | None = None,
    cancelled: Callable[[], bool] = lambda: False,
    max_evaluations: int = MAX_EVALUATIONS,
) -> tuple[FloatArray, Evaluator]:
    """The best tangents Levenberg-Marquardt finds from ``problem.x0`` within ``max_evaluations``, and
    the evaluator (its physics model is the caller's to reuse). Raises :class:`Cancelled` once
    ``cancelled()`` (asked before each evaluation)."""
    ev = Evaluator(problem, weights, dynamics=dynamics)
    best: list[tuple[float, FloatArray]] = []
    evaluations = 0

    def total(u: FloatArray) -> float:
        nonlocal evaluations
        if cancelled():
            raise Cancelled
        x = problem.from_unit(u)
        value = ev.total(x)[0]
        evaluations += 1
        if not best or value < best[0][0]:
            best[:] = [(value, x)]
        if evaluations >= max_evaluations:
            raise _Enough
        return value

    def model(u: FloatArray) -> tuple[float, FloatArray, Hessian]:
        if cancelled():
            raise Cancelled
        value, _, g, h = ev.gauss_newton(problem.from_unit(u))
        return value, g * problem.scale, scaled(h, problem.scale)

    lower, upper = problem.to_unit(problem.lower), problem.to_unit(problem.upper)
    _, raised = minimize_lm(total, model, np.zeros(problem.n), lower, upper, FTOL_REL, gain_tol=GAIN_TOL)
    if isinstance(raised, Cancelled):
        raise raised
    if raised is not None and not isinstance(raised, _Enough):
        raise raised
    return (best[0][1] if best else problem.x0.copy()), ev
