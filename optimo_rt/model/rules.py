"""What an optimization setting may hold: one set of rules for the command line and the scene readers.

Each check returns ``None`` for an acceptable value, else the end of the one-line message (the caller
names the option or the file and place). A scene file may hold nothing the command line refuses: a
negative torque weight would turn the optimizer into a torque maximizer.
"""

from __future__ import annotations

import math

from optimo_rt.model.limits import MAX_FRAME, MAX_SIGMA, MAX_WEIGHT, MIN_SIGMA


def weight_problem(value: float) -> str | None:
    """A weight: the regularization, a joint's, the torque term's, a cost term's."""
    if not math.isfinite(value) or value < 0:
        return f"a weight must be a finite number >= 0, got {value:g}"
    if value > MAX_WEIGHT:
        return f"a weight must be at most {MAX_WEIGHT:g}, got {value:g}"
    return None


def kernel_problem(center: float, sigma: float) -> str | None:
    """A Gaussian kernel of the time-varying cost weight: a finite centre and a width (frames) > 0."""
    if not math.isfinite(center):
        return f"a kernel's centre must be a finite number of frames, got {center:g}"
    if not math.isfinite(sigma) or sigma <= 0:
        return f"a kernel's sigma must be a finite number of frames > 0, got {sigma:g}"
    if abs(center) > MAX_FRAME or not MIN_SIGMA <= sigma <= MAX_SIGMA:
        return (
            f"a kernel's centre must lie within +-{MAX_FRAME:g} frames and its sigma from {MIN_SIGMA:g} "
            f"to {MAX_SIGMA:g} frames, got {center:g}:{sigma:g}"
        )
    return None


def count_problem(value: float, most: float = math.inf) -> str | None:
    """A count that must be whole, at least 1 and at most ``most``: the evaluation budget, samples per
    frame (their bounds in :mod:`optimo_rt.model.limits`)."""
    if not math.isfinite(value) or value != int(value) or value < 1:
        return f"must be a whole number >= 1, got {value:g}"
    if value > most:
        return f"must be at most {most:g}, got {value:g}"
    return None
