"""Evaluating the cost terms animators define (see :mod:`optimo_rt.model.terms`).

Each term gives a density per quadrature node whose integral over the motion (the cost's nodes and
weights) is the term's value, so the terms add up in the breakdown and in the heat band alike. All are
dimensionless.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from optimo_rt.errors import InputError
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.joint_limits import ResolvedLimits
from optimo_rt.model.pose import pose_angles
from optimo_rt.model.rig import ROTATION_CHANNELS
from optimo_rt.model.sampling import Sensitivity
from optimo_rt.model.terms import TermSpec
from optimo_rt.plugins import TermContext, call_term, registered
from optimo_rt.solver.problem import Problem

ANGLE_UNIT = 0.1  # radians: a violation or deviation of this size counts 1
# the joint limits' weight: a violation of ANGLE_UNIT held over the whole motion costs this much (the
# original motion's torque cost is 1), so the optimum stays within a fraction of a degree of a limit
LIMIT_WEIGHT = 100.0
LIMITS_LABEL = "limits"
# (w, w e) per node and parametrized channel for the values, then for the jerks: TermSet.least_squares
Squares = tuple[FloatArray, FloatArray, FloatArray, FloatArray]


@dataclass(frozen=True)
class Motion:
    """The sampled motion the terms read: per sample (N), joint (J), Euler channel."""

    angles: FloatArray  # (N, J, 3) rad
    velocities: FloatArray  # (N, J, 3) rad/s
    accelerations: FloatArray  # (N, J, 3) rad/s^2
    jerk: FloatArray | None  # (C, N) rad/s^3 of the parametrized channels, when a jerk term asks


class TermSet:
    """The scene's extra terms, resolved against its rig once."""

    def __init__(
        self,
        problem: Problem,
        specs: tuple[TermSpec, ...],
        times: FloatArray,
        dt: FloatArray,
        limits: ResolvedLimits | None = None,
    ) -> None:
        """``limits``: the joint limits in force (a penalty outside them, weighted ``LIMIT_WEIGHT``, on
        every joint the optimizer moves; None: no limits)."""
        scene = problem.scene
        self.specs = specs
        self.limits = limits
        self.times = times
        self.dt = dt
        self.duration = float(dt.sum()) or 1.0
        self.spf = scene.seconds_per_frame
        self.rig = scene.rig
        self.needs_jerk = any(s.kind == "jerk" for s in specs)
        ik = scene.rig.ik_joints()
        self._fk = np.array([i not in ik for i in range(len(scene.rig.joints))], dtype=bool)
        self._range: dict[int, tuple[int, int]] = {}
        self._pose: dict[int, FloatArray] = {}
        self._plugin: dict[int, Callable[[TermContext], FloatArray]] = {}
        self.jerk0: dict[int, float] = {}
        for k, spec in enumerate(specs):
            where = f"settings.terms[{k}]"
            if spec.kind == "range":
                joint, _, axis = spec.channel.partition(".")
                if joint not in scene.rig.names or axis not in ROTATION_CHANNELS:
                    raise InputError(
                        spec.label,
                        where,
                        f"no channel {spec.channel!r} in the rig (joints: {', '.join(scene.rig.names)})",
                    )
                self._range[k] = (scene.rig.index(joint), ROTATION_CHANNELS.index(axis))
            elif spec.kind == "pose":
                self._pose[k] = pose_angles(scene, np.array([spec.frame]))[0]
            elif spec.kind == "plugin":
                fn = registered(spec.name)
                if fn is None:
                    raise InputError(
                        spec.label,
                        where,
                        f"plugin term {spec.name!r} is not loaded: load its module with --plugin FILE.py",
                    )
                self._plugin[k] = fn
            elif spec.kind != "jerk":
                raise InputError(spec.label, where, f"unknown term kind {spec.kind!r}")

    def _limit_excess(self, angles: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
        """Signed excess beyond the limits: ``angle - hi`` above, ``angle - lo`` below, 0 inside."""
        return np.maximum(angles - hi, 0.0) - np.maximum(lo - angles, 0.0)

    def calibrate(self, motion0: Motion) -> None:
        """Reference values of the original motion (the jerk term is 1 there)."""
        for k, spec in enumerate(self.specs):
            if spec.kind == "jerk" and motion0.jerk is not None:
                j0 = float(np.dot(self.dt, (motion0.jerk**2).sum(axis=0)))
                self.jerk0[k] = j0 if j0 > 0 else 1.0

    def densities(self, motion: Motion) -> list[FloatArray]:
        """Per-sample density of each term (weight included); integrate with dt for the values."""
        out = []
        for k, spec in enumerate(self.specs):
            if spec.kind == "range":
                j, a = self._range[k]
                q = motion.angles[:, j, a]
                over = np.maximum(q - spec.hi, 0.0) + np.maximum(spec.lo - q, 0.0)
                density = (over / ANGLE_UNIT) ** 2 / self.duration
            elif spec.kind == "pose":
                diff = (motion.angles - self._pose[k])[:, self._fk]
                density = (diff**2).sum(axis=(1, 2)) / (
                    ANGLE_UNIT**2 * max(diff.shape[1] * 3, 1) * self.duration
                )
            elif spec.kind == "jerk":
                jerk = motion.jerk if motion.jerk is not None else np.zeros((0, len(self.times)))
                density = (jerk**2).sum(axis=0) / self.jerk0.get(k, 1.0)
            else:
                ctx = TermContext(
                    self.times,
                    self.spf,
                    tuple(self.rig.names),
                    motion.angles,
                    motion.velocities,
                    motion.accelerations,
                )
                density = call_term(spec.name, self._plugin[k], ctx) / self.duration
            out.append(spec.weight * density)
        if self.limits is not None:
            fk = self._fk
            e = self._limit_excess(motion.angles[:, fk], self.limits.lo[fk], self.limits.hi[fk])
            out.append(LIMIT_WEIGHT * ((e / ANGLE_UNIT) ** 2).sum(axis=(1, 2)) / self.duration)
        return out

    def least_squares(
        self, motion: Motion, ref_joint: NDArray[np.intp], ref_axis: NDArray[np.intp]
    ) -> Squares:
        """The range, pose and jerk terms as sums over nodes s and parametrized channels c of
        ``w[s, c] * e[s, c]^2``, each deviation e linear in one channel's value (range, pose) or jerk at
        one node: ``(w, w e)`` for values and for jerks, each (N, C), summed over the terms. Their
        gradient is ``2 sum w e de/dx`` and their Gauss-Newton matrix ``2 sum w de/dx de/dx^T`` (exact
        but for the curves' own curvature; a range's is zero inside it). Plugin terms are not here.

        ``ref_joint`` / ``ref_axis``: joint (-1 for IK targets) and Euler axis of each parametrized channel.
        """
        n, channels = len(self.times), len(ref_joint)
        w_value, we_value = np.zeros((n, channels)), np.zeros((n, channels))
        w_jerk, we_jerk = np.zeros((n, channels)), np.zeros((n, channels))
        fk = ref_joint >= 0
        angles = np.zeros((n, channels))
        angles[:, fk] = motion.angles[:, ref_joint[fk], ref_axis[fk]]
        per_time = self.dt[:, None] / self.duration
        for k, spec in enumerate(self.specs):
            if spec.kind == "range":
                rj, ra = self._range[k]
                on = fk & (ref_joint == rj) & (ref_axis == ra)
                q = angles[:, on]
                e = np.maximum(q - spec.hi, 0.0) - np.maximum(spec.lo - q, 0.0)
                w = np.where(e != 0.0, spec.weight * per_time / ANGLE_UNIT**2, 0.0)
                w_value[:, on] += w
                we_value[:, on] += w * e
            elif spec.kind == "pose":
                count = max(int(self._fk.sum()) * 3, 1)
                on = fk & self._fk[np.maximum(ref_joint, 0)]
                e = angles[:, on] - self._pose[k][ref_joint[on], ref_axis[on]]
                w = spec.weight * per_time / (ANGLE_UNIT**2 * count)
                w_value[:, on] += w
                we_value[:, on] += w * e
            elif spec.kind == "jerk" and motion.jerk is not None:
                w = spec.weight * self.dt[:, None] / self.jerk0.get(k, 1.0)
                w_jerk += w
                we_jerk += w * motion.jerk.T
        if self.limits is not None:
            joint = np.maximum(ref_joint, 0)
            e = self._limit_excess(angles, self.limits.lo[joint, ref_axis], self.limits.hi[joint, ref_axis])
            e[:, ~fk] = 0.0
            w = np.where(e != 0.0, LIMIT_WEIGHT * per_time / ANGLE_UNIT**2, 0.0)
            w_value += w
            we_value += w * e
        return w_value, we_value, w_jerk, we_jerk

    def gradient(self, squares: Squares, sens: Sensitivity) -> FloatArray:
        """d (range, pose and jerk terms) / d parameter, one value per sensitivity pair, from their
        :meth:`least_squares` form. Plugin terms have no gradient here (the evaluator differentiates
        the whole cost for them)."""
        _, we_value, _, we_jerk = squares
        out = 2.0 * we_value[sens.sample, sens.channel] * sens.value
        if sens.jerk is not None:
            out += 2.0 * we_jerk[sens.sample, sens.channel] * sens.jerk / self.spf**3
        return out

    def values(self, densities: list[FloatArray]) -> list[float]:
        return [float(np.dot(self.dt, d)) for d in densities]
