"""glTF animation samplers -> keys: what a file's LINEAR, STEP and CUBICSPLINE interpolation becomes.

- LINEAR: segments exactly linear in the channel's values (:func:`linear_keys`: handles a third of
  each gap along the segment, broken tangents on every key, so the optimizer holds them). For
  rotations the values are the Euler angles of the file's quaternions at its keys: linear in Euler
  angles, which is not the file's slerp between two keys (the two agree as the step shrinks).
- STEP: no stepped keys in optimo-rt's curves: flat tangents (a warning).
- CUBICSPLINE (glTF 2.0, Appendix C "Interpolation"): each key stores an in-tangent a, a value v and an
  out-tangent b; between keys k and k+1, ``u = (t - t_k) / d`` with ``d = t_{k+1} - t_k``,
  ``p(u) = (2u^3 - 3u^2 + 1) v_k + d (u^3 - 2u^2 + u) b_k + (-2u^3 + 3u^2) v_{k+1} + d (u^3 - u^2) a_{k+1}``
  (rotations: the quaternion so made, normalized). For translations that Hermite is a Bezier with
  handles at thirds, kept exactly (:func:`hermite_keys`). For rotations the file's spline lives on
  quaternion components: its Euler angles are sampled, and each key takes them and their one-sided
  rates there, the segment between becoming the Euler Hermite with those end values and slopes; a
  segment further than ``FIT_DEG`` from the file's spline gets a key in its middle, until all are
  within it (the keys added and the worst angle are reported).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from optimo_rt.model.curves import Channel, FloatArray, auto_tangents, full_keys, hermite_keys, linear_keys
from optimo_rt.model.ik import euler_xyz_track
from optimo_rt.model.rig import euler_xyz

INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")
FIT_DEG = 0.05  # a CUBICSPLINE rotation segment off by more than this gets a key in its middle
_SPLITS = 6  # rounds of splitting at most
_MAX_KEYS_FACTOR = 8  # ... and at most this many keys per key of the file
_RATE_STEP = 1e-4  # of the gap: the one-sided differences that measure a key's Euler rates
_INNER = 16  # samples inside each segment where a fitted rotation is measured
_SAME_RATE = 1e-6  # radians: two sides of a fitted key closer than this are one (aligned) tangent


@dataclass(frozen=True)
class Sampler:
    """A glTF sampler read: ``times`` (K,) seconds, ``values`` (K, W); for CUBICSPLINE the in and out
    tangents (K, W), per second."""

    times: FloatArray
    values: FloatArray
    interpolation: str
    in_tangents: FloatArray | None = None
    out_tangents: FloatArray | None = None

    @staticmethod
    def of(times: FloatArray, output: FloatArray, interpolation: str) -> Sampler:
        """From the accessors: a CUBICSPLINE output holds (in-tangent, value, out-tangent) per key."""
        if interpolation == "CUBICSPLINE":
            return Sampler(times, output[1::3], interpolation, output[0::3], output[2::3])
        return Sampler(times, output, interpolation)

    def hermite(self, seg: np.ndarray, u: FloatArray) -> FloatArray:
        """The CUBICSPLINE value (M, W) at ``u`` in [0, 1] of segments ``seg`` (M,), as the spec writes it."""
        assert self.in_tangents is not None and self.out_tangents is not None
        d = (self.times[seg + 1] - self.times[seg])[:, None]
        u = u[:, None]
        u2, u3 = u * u, u * u * u
        return np.asarray(
            (2 * u3 - 3 * u2 + 1) * self.values[seg]
            + d * (u3 - 2 * u2 + u) * self.out_tangents[seg]
            + (-2 * u3 + 3 * u2) * self.values[seg + 1]
            + d * (u3 - u2) * self.in_tangents[seg + 1]
        )


def translation_keys(s: Sampler, frames: FloatArray, fps: float, fold: FloatArray) -> list[FloatArray]:
    """Keys of the three position channels of a translation sampler, through the affine ``fold`` (4, 4)
    (a root's non-joint ancestors): linear stays exactly linear, a cubic spline exactly that spline."""
    rot, shift = fold[:3, :3], fold[:3, 3]
    values = s.values @ rot.T + shift
    if s.interpolation == "CUBICSPLINE" and len(frames) > 1:
        assert s.in_tangents is not None and s.out_tangents is not None
        slopes_in, slopes_out = s.in_tangents @ rot.T / fps, s.out_tangents @ rot.T / fps
        return [hermite_keys(frames, values[:, a], slopes_in[:, a], slopes_out[:, a]) for a in range(3)]
    return [value_keys(frames, values[:, a], s.interpolation) for a in range(3)]


def value_keys(frames: FloatArray, values: FloatArray, interpolation: str) -> FloatArray:
    """Keys of one channel with ``values`` at ``frames`` under LINEAR (exactly linear) or STEP (flat)."""
    if len(frames) == 0:
        return full_keys([])
    if interpolation == "LINEAR":
        return linear_keys(frames, values)
    return full_keys(auto_tangents(frames, values, "flat"))


Matrices = Callable[[FloatArray], FloatArray]


def cubic_rotation_keys(
    s: Sampler, first: float, fps: float, to_matrices: Matrices, start: FloatArray
) -> tuple[list[FloatArray], float, int]:
    """Euler XYZ keys (three channels) fitted to a CUBICSPLINE rotation sampler, the worst angle
    (degrees) between them and the file's spline at the samples inside the segments, and how many
    keys were added: a segment off by more than ``FIT_DEG`` is split at its middle (at most
    ``_SPLITS`` times over), the file's keys always kept.

    ``first``: the frame at 0 s; ``to_matrices``: quaternions (M, 4) -> the rotations (M, 3, 3) the
    joint takes (normalized, the skeleton's fold applied); ``start``: the Euler angles the track starts
    nearest (the rest pose).
    """
    seconds = s.times.copy()
    for _ in range(_SPLITS + 1):
        channels, errors = _fit_rotation(s, seconds, first, fps, to_matrices, start)
        bad = np.nonzero(errors > FIT_DEG)[0]
        if not len(bad) or len(seconds) > _MAX_KEYS_FACTOR * len(s.times):
            break
        seconds = np.sort(np.concatenate([seconds, 0.5 * (seconds[bad] + seconds[bad + 1])]))
    return channels, float(errors.max()), len(seconds) - len(s.times)


def _fit_rotation(
    s: Sampler, seconds: FloatArray, first: float, fps: float, to_matrices: Matrices, start: FloatArray
) -> tuple[list[FloatArray], FloatArray]:
    """Keys at ``seconds`` (within the sampler's range) on the file's spline with its one-sided Euler
    rates there, and each segment's worst angle (degrees) to the spline."""
    k = len(seconds)
    h = _RATE_STEP
    inner = list(np.arange(1, _INNER + 1) / (_INNER + 1))
    u_row = np.array([0.0, h, 2 * h, *inner, 1 - 2 * h, 1 - h, 1.0])
    gaps_s = np.diff(seconds)
    when = (seconds[:-1, None] + u_row[None, :] * gaps_s[:, None]).reshape(-1)
    seg = np.clip(np.searchsorted(s.times, when, side="right") - 1, 0, len(s.times) - 2)
    u = np.clip((when - s.times[seg]) / (s.times[seg + 1] - s.times[seg]), 0.0, 1.0)
    euler = euler_xyz_track(to_matrices(s.hermite(seg, u)), start).reshape(k - 1, len(u_row), 3)
    frames = first + seconds * fps
    gaps = np.diff(frames)[:, None]
    values = np.concatenate([euler[:, 0], euler[-1:, -1]])
    out_rate = (-3 * euler[:, 0] + 4 * euler[:, 1] - euler[:, 2]) / (2 * h * gaps)  # per frame
    in_rate = (3 * euler[:, -1] - 4 * euler[:, -2] + euler[:, -3]) / (2 * h * gaps)
    slopes_out = np.concatenate([out_rate, out_rate[-1:]])
    slopes_in = np.concatenate([in_rate[:1], in_rate])
    channels = [
        hermite_keys(frames, values[:, a], slopes_in[:, a], slopes_out[:, a], _SAME_RATE) for a in range(3)
    ]
    inside = np.arange(3, 3 + _INNER)
    t = (frames[:-1, None] + u_row[None, inside] * gaps).reshape(-1)
    ours = np.stack([Channel(0.0, c).evaluate(t)[0] for c in channels], axis=-1)
    theirs = euler[:, inside].reshape(-1, 3)
    rel = np.einsum("nji,njk->nik", euler_xyz(theirs), euler_xyz(ours))
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return channels, np.degrees(np.arccos(cos)).reshape(k - 1, _INNER).max(axis=1)
