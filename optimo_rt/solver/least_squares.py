"""Levenberg-Marquardt inside a box, on the Gauss-Newton model of the cost.

The cost is (nearly) a weighted sum of squares: torques and position differences at the quadrature's
nodes, and the regularization. Its Gauss-Newton matrix H = 2 J^T W J (``Evaluator.gauss_newton``)
models its curvature well, so a damped Newton step converges in tens of iterations where L-BFGS needs
hundreds of gradients. Bounds: variables at a bound whose gradient points outward are held (an active
set); the step of the others is clipped into the box. The damping follows Nielsen's rule (Madsen,
Nielsen & Tingleff, "Methods for non-linear least squares problems", 2004, section 3.2): the gain
ratio of actual to predicted decrease shrinks or grows it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from optimo_rt.model.curves import FloatArray

Total = Callable[[FloatArray], float]
Model = Callable[[FloatArray], tuple[float, FloatArray, FloatArray]]  # total, gradient, H
INITIAL_DAMPING = 1e-3
MAX_DAMPING = 1e12  # times the curvature: no step the model trusts is left


def minimize_lm(
    total: Total, model: Model, u_start: FloatArray, lower: FloatArray, upper: FloatArray, ftol_rel: float
) -> tuple[str, BaseException | None]:
    """Minimize inside [lower, upper]. ``total(u)`` costs a trial point (the caller records it);
    ``model(u)`` gives the total, gradient and Gauss-Newton matrix at an accepted point.

    Returns the stop's name (as nlopt's: "ftol_reached", "xtol_reached", "success") and the exception
    a callback raised, if any (the caller's stop signals end the run that way).
    """
    try:
        return _run(total, model, u_start, lower, upper, ftol_rel), None
    except BaseException as e:  # the caller's Abort (stop, new weights) or a real error
        return "forced_stop", e


def _run(
    total: Total, model: Model, u0: FloatArray, lower: FloatArray, upper: FloatArray, ftol_rel: float
) -> str:
    u = np.clip(np.asarray(u0, dtype=np.float64), lower, upper)
    f = total(u)
    _, g, h = model(u)
    span = np.maximum(upper - lower, 1e-300)
    damping = INITIAL_DAMPING  # times each variable's own curvature (Marquardt's scaling)
    grow = 2.0
    while True:
        at_lower = u <= lower + 1e-12 * span
        at_upper = u >= upper - 1e-12 * span
        free = ~((at_lower & (g > 0)) | (at_upper & (g < 0)))
        if not free.any() or not np.any(g[free]):
            return "success"  # a stationary point of the box
        diag = np.diag(h)
        scale = np.maximum(diag, 1e-12 * max(float(diag.max(initial=0.0)), 1e-300))
        hf = h[np.ix_(free, free)] + damping * np.diag(scale[free])
        try:
            step_free = -np.linalg.solve(hf, g[free])
        except np.linalg.LinAlgError:
            damping *= grow
            grow *= 2.0
            continue
        trial = u.copy()
        trial[free] += step_free
        trial = np.clip(trial, lower, upper)
        step = trial - u
        if not np.any(step):
            return "xtol_reached"
        predicted = -(float(g @ step) + 0.5 * float(step @ h @ step))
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
        else:
            damping *= grow
            grow *= 2.0
            if damping > MAX_DAMPING:
                return "xtol_reached"  # no step the model trusts lowers the cost: converged
