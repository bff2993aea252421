"""Would an animator keep this motion? A report on a result against the motion it started from.

The cost says how physical a motion is; this says whether it is still the animator's and a body's:

- ``limit``: a channel beyond its joint limit (its own, the anatomical table's: see
  :mod:`optimo_rt.model.joint_limits`) by more than ``LIMIT_TOLERANCE``;
- ``extent``: a channel beyond its keyed extent (the key values' span) by more than its margin,
  ``max(20 deg, half the span)``;
- ``spin``: a segment on which a channel sweeps more than half a turn beyond what the start motion swept
  there (its keys and its curve);
- ``speed``: the peak angular speed of a channel more than ``SPEED_RATIO`` times the start motion's peak
  on any channel (and at least ``SPEED_FLOOR`` faster): a whip the keys did not have.

Every finding names the channel and the frame. The curves are read where the limits read them
(``joint_limits.sample_times``), over the scene's frame range. Rotation channels of joints not solved by
IK only (IK targets are positions; the solved joints follow them). Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from optimo_rt.model.curves import FloatArray, T, V
from optimo_rt.model.joint_limits import (
    SOURCE_KEYED,
    ResolvedLimits,
    keyed_extent,
    resolve_limits,
    sample_times,
)
from optimo_rt.model.rig import ROTATION_CHANNELS
from optimo_rt.model.scene import Scene

LIMIT_TOLERANCE = np.radians(0.5)  # a soft limit's optimum may rest this close beyond it
SPIN = np.pi  # half a turn
SPEED_RATIO = 3.0
SPEED_FLOOR = np.radians(180.0)  # per second


@dataclass(frozen=True)
class Finding:
    kind: str  # "limit", "extent", "spin" or "speed"
    channel: str  # "joint.rot_z"
    frame: float
    text: str  # one line in the animator's words
    amount: float  # degrees beyond (limit, extent), degrees swept (spin), speed ratio (speed)


@dataclass(frozen=True)
class PeakSpeed:
    channel: str
    frame: float
    result: float  # deg/s
    original: float  # deg/s: the start motion's peak over every channel


@dataclass(frozen=True)
class Plausibility:
    findings: tuple[Finding, ...]
    peak_speed: PeakSpeed | None
    checked_channels: int = 0
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.findings

    def of_kind(self, kind: str) -> list[Finding]:
        return [f for f in self.findings if f.kind == kind]

    def channels(self) -> set[str]:
        """The channels that have a finding (the editor highlights their curves)."""
        return {f.channel for f in self.findings}

    def summary(self) -> str:
        if self.ok:
            return f"plausible: every one of {self.checked_channels} channels inside its limits, no spin"
        parts = [f"{n} {kind}" for kind, n in self.counts.items() if n]
        return "implausible: " + ", ".join(parts)

    def as_json(self) -> dict[str, Any]:
        return {
            "ok": self.ok,
            "summary": self.summary(),
            "channels_checked": self.checked_channels,
            "counts": dict(self.counts),
            "findings": [
                {"kind": f.kind, "channel": f.channel, "frame": f.frame, "amount": f.amount, "text": f.text}
                for f in self.findings
            ],
            "peak_speed": None
            if self.peak_speed is None
            else {
                "channel": self.peak_speed.channel,
                "frame": self.peak_speed.frame,
                "deg_per_s": self.peak_speed.result,
                "original_deg_per_s": self.peak_speed.original,
            },
        }


def _sweeps(t: FloatArray, v: FloatArray, keys_t: FloatArray) -> FloatArray:
    """(K-1,): the span (max - min) of ``v`` over each key segment."""
    seg = np.clip(np.searchsorted(keys_t, t, side="right") - 1, 0, len(keys_t) - 2)
    lo = np.full(len(keys_t) - 1, np.inf)
    hi = np.full(len(keys_t) - 1, -np.inf)
    np.minimum.at(lo, seg, v)
    np.maximum.at(hi, seg, v)
    # a key belongs to both segments it bounds
    at_key = np.isin(t, keys_t)
    prev = np.clip(seg[at_key] - 1, 0, None)
    np.minimum.at(lo, prev, v[at_key])
    np.maximum.at(hi, prev, v[at_key])
    return np.where(np.isfinite(lo), hi - lo, 0.0)


def plausibility(result: Scene, start: Scene, limits: ResolvedLimits | None) -> Plausibility:
    """The report on ``result`` (the optimized motion) against ``start`` (the motion it began from; same
    rig and keys). ``limits``: the limits the result was held to (None: only keyed extents count)."""
    rig = result.rig
    ik = rig.ik_joints()
    findings: list[Finding] = []
    spf = result.seconds_per_frame
    start_peak = 0.0
    peaks: list[tuple[float, str, float]] = []  # (deg/s, channel, frame) of the result
    checked = 0
    for j, joint in enumerate(rig.joints):
        if j in ik:
            continue
        for axis in range(3):
            c, c0 = joint.channels[axis], start.rig.joints[j].channels[axis]
            if not c.animated:
                continue
            checked += 1
            label = f"{joint.name}.{ROTATION_CHANNELS[axis]}"
            keys_t = np.asarray(c.keys[:, T])
            t = sample_times(result.min_frame, result.max_frame, keys_t)
            v, d1, _ = c.evaluate(t)
            v0, d10, _ = c0.evaluate(t)
            speed, speed0 = np.abs(d1) / spf, np.abs(d10) / spf
            start_peak = max(start_peak, float(speed0.max()))
            k = int(np.argmax(speed))
            peaks.append((float(speed[k]), label, float(t[k])))
            # keyed extent and margin
            limit = limits.of(joint.name, axis) if limits is not None else None
            a, b = (limit.keyed_lo, limit.keyed_hi) if limit is not None else keyed_extent(c.keys[:, V])
            tol = float(LIMIT_TOLERANCE) if limit is not None else 0.0
            findings += _beyond("extent", label, t, v, a, b, tol, "its keyed extent and margin")
            if limit is not None and limit.source != SOURCE_KEYED:
                what = f"its {limit.origin}"
                findings += _beyond("limit", label, t, v, limit.lo, limit.hi, float(LIMIT_TOLERANCE), what)
            if len(keys_t) >= 2:
                sweep = _sweeps(t, v, keys_t)
                sweep0 = np.maximum(_sweeps(t, v0, keys_t), np.abs(np.diff(np.asarray(c.keys[:, V]))))
                over = np.flatnonzero(sweep > sweep0 + SPIN)
                for i in over[:3]:
                    findings.append(
                        Finding(
                            "spin",
                            label,
                            float(keys_t[i]),
                            f"{label} turns {np.degrees(sweep[i]):.0f} deg between frames {keys_t[i]:.4g} "
                            f"and {keys_t[i + 1]:.4g}, where the keys turn {np.degrees(sweep0[i]):.0f} deg",
                            float(np.degrees(sweep[i])),
                        )
                    )
    peak = None
    if peaks:
        top = max(peaks)
        peak = PeakSpeed(top[1], top[2], float(np.degrees(top[0])), float(np.degrees(start_peak)))
        fast = [p for p in peaks if p[0] > SPEED_RATIO * start_peak and p[0] > start_peak + SPEED_FLOOR]
        for rate, label, frame in sorted(fast, reverse=True)[:5]:
            findings.append(
                Finding(
                    "speed",
                    label,
                    frame,
                    f"{label} turns at {np.degrees(rate):.0f} deg/s at frame {frame:.4g}, "
                    f"{rate / max(start_peak, 1e-12):.1f}x the start motion's fastest channel "
                    f"({np.degrees(start_peak):.0f} deg/s)",
                    rate / max(start_peak, 1e-12),
                )
            )
    counts = {kind: sum(f.kind == kind for f in findings) for kind in ("limit", "extent", "spin", "speed")}
    return Plausibility(tuple(findings), peak, checked, counts)


def judge(result: Scene, start: Scene) -> Plausibility:
    """The report on ``result`` against every limit of ``start``'s rig, whether or not the run was held to
    them (a naive run's report names what it broke)."""
    return plausibility(result, start, resolve_limits(start.rig, start.min_frame, start.max_frame))


def _beyond(
    kind: str, label: str, t: FloatArray, v: FloatArray, lo: float, hi: float, tolerance: float, what: str
) -> list[Finding]:
    out = []
    below, above = lo - v, v - hi
    for side, excess, bound in (("below", below, lo), ("above", above, hi)):
        k = int(np.argmax(excess))
        if excess[k] > tolerance:
            out.append(
                Finding(
                    kind,
                    label,
                    float(t[k]),
                    f"{label} reaches {np.degrees(v[k]):.1f} deg at frame {t[k]:.4g}, "
                    f"{np.degrees(excess[k]):.1f} deg {side} {what} ({np.degrees(bound):.1f} deg)",
                    float(np.degrees(excess[k])),
                )
            )
    return out
