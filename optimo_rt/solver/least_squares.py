"""Levenberg-Marquardt inside a box, on the Gauss-Newton model of the cost.

The cost is (nearly) a weighted sum of squares: torques and position differences at the quadrature's
nodes, and the regularization. Its Gauss-Newton matrix H = 2 J^T W J (``Evaluator.gauss_newton``)
models its curvature well, so a damped Newton step converges in tens of iterations where L-BFGS needs
hundreds of gradients. Bounds: variables at a bound whose gradient points outward are held (an active
set); the step of the others is clipped into the box. The damping follows Nielsen's rule (Madsen,
Nielsen & Tingleff, "Methods for non-linear least squares problems", 2004, section 3.2): the gain
ratio of actual to predicted decrease shrinks or grows it. It ends once a step gains less than the
session's tolerance and the model promises less than that from there on.

H comes dense (n x n, solved by LAPACK) or sparse (banded in time: a long clip's, solved by SuperLU's
sparse LU with a minimum-degree order of H + H^T, which keeps the factors near H's own size: the
parameters' coupling in time is an interval graph, which has an elimination order without fill).
``SPARSE_AFTER_PARAMETERS`` is the switch (benchmarks/sparse_lm.py, "switch"): one iteration costs the
same either way within the noise from 54 to 1,317 parameters (the model's assembly dominates, the
solve is a tenth of it), and past that the dense matrix's memory grows with n squared (the CMU clip's
18,327 parameters: 2.7 GB) where the sparse one's grows with the clip.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from optimo_rt.model.curves import FloatArray
from optimo_rt.solver.gauss_newton import Hessian

Total = Callable[[FloatArray], float]
Model = Callable[[FloatArray], tuple[float, FloatArray, Hessian]]  # total, gradient, H
INITIAL_DAMPING = 1e-3
MAX_DAMPING = 1e12  # times the curvature: no step the model trusts is left
SPARSE_AFTER_PARAMETERS = 400  # more parameters: H sparse (benchmarks/sparse_lm.py measures the switch)


def minimize_lm(
    total: Total,
    model: Model,
    u_start: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    ftol_rel: float,
    gain_tol: float = 0.0,
) -> tuple[str, BaseException | None]:
    """Minimize inside [lower, upper]. ``total(u)`` costs a trial point (the caller records it);
    ``model(u)`` gives the total, gradient and Gauss-Newton matrix at an accepted point.

    ``gain_tol``: "converged" once the last accepted step gained less than this fraction of the cost
    and the model's own minimum in the box (its undamped step) promises less than that fraction too:
    what is left to gain, by the model, is below the tolerance (0: never).

    Returns the stop's name (as nlopt's: "ftol_reached", "xtol_reached", "success", or "converged") and
    the exception a callback raised, if any (the caller's stop signals end the run that way).
    """
    try:
        return _run(total, model, u_start, lower, upper, ftol_rel, gain_tol), None
    except BaseException as e:  # the caller's Abort (stop, new weights) or a real error
        return "forced_stop", e


def damped_step(
    u: FloatArray, g: FloatArray, h: Hessian, lower: FloatArray, upper: FloatArray, damping: float
) -> tuple[FloatArray, float] | None:
    """The damped step from u inside the box and the model's decrease along it; None where the free
    variables' damped matrix is singular. Variables held at their bounds (:func:`_held`) stay."""
    free = ~_held(u, g, lower, upper)
    diag = h.diagonal() if sp.issparse(h) else np.diag(h)
    scale = np.maximum(diag, 1e-12 * max(float(diag.max(initial=0.0)), 1e-300))
    step_free = _solve(h, free, damping * scale[free], g[free])
    if step_free is None:
        return None
    trial = u.copy()
    trial[free] += step_free
    step = np.clip(trial, lower, upper) - u
    return step, -(float(g @ step) + 0.5 * float(step @ (h @ step)))


def _solve(h: Hessian, free: NDArray[np.bool_], damping: FloatArray, g: FloatArray) -> FloatArray | None:
    """-(H_ff + diag(damping))^-1 g on the free variables f; None where that matrix is singular."""
    if not sp.issparse(h):
        try:
            return -np.linalg.solve(h[np.ix_(free, free)] + np.diag(damping), g)
        except np.linalg.LinAlgError:
            return None
    index = np.flatnonzero(free)
    hf = sp.csc_matrix(h[index][:, index]) + sp.diags(damping, format="csc")
    try:
        lu = spla.splu(hf, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError:  # SuperLU: "Factor is exactly singular"
        return None
    out = -lu.solve(g)
    return out if np.all(np.isfinite(out)) else None


def _held(u: FloatArray, g: FloatArray, lower: FloatArray, upper: FloatArray) -> NDArray[np.bool_]:
    """The variables at a bound whose gradient points out of the box (an active set)."""
    span = np.maximum(upper - lower, 1e-300)
    return ((u <= lower + 1e-12 * span) & (g > 0)) | ((u >= upper - 1e-12 * span) & (g < 0))


def _stationary(u: FloatArray, g: FloatArray, lower: FloatArray, upper: FloatArray) -> bool:
    """No variable can move downhill: every non-zero gradient points out of the box at its bound."""
    return not np.any(g[~_held(u, g, lower, upper)])


def _run(
    total: Total,
    model: Model,
    u0: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    ftol_rel: float,
    gain_tol: float,
) -> str:
    u = np.clip(np.asarray(u0, dtype=np.float64), lower, upper)
    f = total(u)
    _, g, h = model(u)
    damping = INITIAL_DAMPING  # times each variable's own curvature (Marquardt's scaling)
    grow = 2.0
    while True:
        if _stationary(u, g, lower, upper):
            return "success"  # a stationary point of the box
        proposal = damped_step(u, g, h, lower, upper, damping)
        if proposal is None:
            damping *= grow
            grow *= 2.0
            continue
        step, predicted = proposal
        if not np.any(step):
            return "xtol_reached"
        trial = u + step
        f_trial = total(trial)
        if np.isfinite(f_trial) and f_trial < f:
            gain = (f - f_trial) / predicted if predicted > 0.0 else 0.0
            relative = (f - f_trial) / max(abs(f), 1e-300)
            u, f = trial, f_trial
            _, g, h = model(u)
            damping *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
            grow = 2.0
            if relative < ftol_rel:
                return "ftol_reached"
            if relative < gain_tol and _left_to_gain(u, g, h, lower, upper, damping) < gain_tol * abs(f):
                return "converged"
        else:
            damping *= grow
            grow *= 2.0
            if damping > MAX_DAMPING:
                return "xtol_reached"  # no step the model trusts lowers the cost: converged


def _left_to_gain(
    u: FloatArray, g: FloatArray, h: Hessian, lower: FloatArray, upper: FloatArray, damping: float
) -> float:
    """What the model promises from u: the larger decrease of its undamped step (a hair of damping
    keeps a singular matrix solvable) and of the next damped one, both clipped into the box (a clipped
    step can promise less than the box's minimum; the two together seldom both do)."""
    promised = [p[1] for d in (1e-9, damping) if (p := damped_step(u, g, h, lower, upper, d)) is not None]
    return max(promised) if promised else float("inf")
