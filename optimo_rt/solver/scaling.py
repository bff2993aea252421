"""BOBYQA's initial step per parameter, from the cost's curvature at the start.

nlopt's BOBYQA rescales the variables by their initial steps, so one step per parameter is a diagonal
preconditioner: a parameter whose change costs much (a root joint's tangent) is probed with a small
step, one that costs little (a wrist's) with a large one, and the interpolation model sees a rounder
problem. The curvature is the Gauss-Newton model's diagonal (``Evaluator.gauss_newton``) in the
solver's unit coordinates: steps go as ``1 / sqrt(H_ii)``, the median parameter keeping the uniform
step, at least 1 % of it and at most 45 % of the parameter's range. Measured by
``benchmarks/convergence.py`` (reported cost, the true torque reduction by Pinocchio's integral): the
stick figure 0.205 -> 0.170 (79.5 % -> 83.0 %; 2,480 evaluations, was the 3,000 budget), waving
0.076 -> 0.053 (92.4 % -> 94.7 %; the 3,000 budget, was 1,980), the fox tail 0.522 -> 0.457
(47.8 % -> 54.3 %; 1,193 evaluations, was 1,420); but the skirt (325 parameters) ended worse at the
budget, 0.571 -> 0.639, so scenes over 100 parameters keep the uniform step, as do scenes without the
model (IK handles, plugin terms, deep rigs). Shrinking only the stiff parameters' steps (none larger
than the uniform one) was worse on all four: 0.203, 0.066, 0.512, 0.640.
"""

from __future__ import annotations

import numpy as np

from optimo_rt.model.curves import FloatArray
from optimo_rt.solver.cost import Evaluator, gauss_newton_refusal
from optimo_rt.solver.dynamics import InverseDynamics

SCALED_MAX_PARAMETERS = 100  # measured better at 30-66 parameters, worse at the skirt's 325
SMALLEST_STEP = 0.01  # of the uniform step


def curvature_steps(evaluator: Evaluator, x: FloatArray, step: float, span: FloatArray) -> FloatArray:
    """Initial steps (unit coordinates) for BOBYQA from ``x``: ``step`` scaled by the curvature, within
    45 % of each parameter's ``span`` (upper - lower); ``step`` alone where the scene has no model."""
    uniform = np.minimum(step, 0.45 * span)
    if not isinstance(evaluator.dynamics, InverseDynamics):
        return uniform
    problem = evaluator.problem
    if problem.n > SCALED_MAX_PARAMETERS or gauss_newton_refusal(problem):
        return uniform
    h = evaluator.gauss_newton(x)[3]
    curvature = np.sqrt(np.maximum(np.diag(h), 0.0)) * problem.scale  # d2 cost / du2, unit coordinates
    return steps_for(curvature, step, 0.45 * span)


def steps_for(curvature: FloatArray, step: float, cap: FloatArray) -> FloatArray:
    """``step * median(curvature) / curvature``, at least ``SMALLEST_STEP * step``, at most ``cap``; a
    parameter without curvature takes ``cap``."""
    positive = curvature[curvature > 0.0]
    if not len(positive):
        return np.minimum(step, cap)
    with np.errstate(divide="ignore"):
        ratio = np.where(curvature > 0.0, float(np.median(positive)) / curvature, np.inf)
    return np.minimum(step * np.maximum(ratio, SMALLEST_STEP), cap)
