"""The optimization's starting point must have a finite cost: otherwise the input is at fault.

A non-finite cost of the original motion (a huge offset or key value, a degenerate frame rate, an
extreme weight that slipped past the bounds) is an input error naming what made it: the term, and for
the torque the joint and the frame where it stops being finite. The session calls it before a run
and keeps the start's evaluation as the run's first iterate.
"""

from __future__ import annotations

import math

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.model.curves import FloatArray
from optimo_rt.solver.cost import Evaluator


def check_start(evaluator: Evaluator, x0: FloatArray, source: str) -> tuple[float, tuple[float, ...]]:
    """Raise :class:`InputError` (naming ``source``) unless the cost at ``x0`` is finite (a plugin term
    that raises on the original motion is one too); else the start's total and terms, which a session
    records as its first iterate instead of evaluating the start again."""
    try:
        total, terms = evaluator.total(x0)
    except RuntimeError as e:  # plugins.call_term: "plugin term NAME raised ..."
        raise InputError(source, "the original motion", str(e)) from None
    if math.isfinite(total):
        return total, terms
    names = evaluator.term_names
    bad = [(n, v) for n, v in zip(names, terms, strict=True) if not math.isfinite(v)]
    detail = ", ".join(f"{n} = {v:g}" for n, v in bad) if bad else f"the terms overflow their sum ({total:g})"
    where = ""
    if not bad or bad[0][0] == "torque":
        where = _torque_place(evaluator, x0)
    raise InputError(
        source,
        "the original motion",
        f"its cost is not finite ({detail}){where}: check the offsets, keys, frame rate and weights",
    )


def _torque_place(evaluator: Evaluator, x0: FloatArray) -> str:
    """Where the torque stops being finite (or is largest): ' at joint NAME, frame F'."""
    ev = evaluator.evaluate(x0)
    rig = evaluator.problem.scene.rig
    for what, values in (("angle", ev.angles), ("torque", ev.joint_torque)):
        bad = np.argwhere(~np.isfinite(values))
        if len(bad):
            s, j = int(bad[0][0]), int(bad[0][1])
            return f": the {what} of joint {rig.joints[j].name!r} is not finite at frame {ev.times[s]:g}"
    torque = np.abs(ev.joint_torque)
    if torque.size == 0:
        return ""
    where = np.unravel_index(int(np.argmax(torque)), torque.shape)
    at, joint = int(where[0]), int(where[1])
    peak = torque[at, joint].max()
    return f": joint {rig.joints[joint].name!r} needs {peak:.3g} N m at frame {ev.times[at]:g}"
