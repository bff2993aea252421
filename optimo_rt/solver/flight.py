"""Keyed flights against gravity, in the animator's words (issue 19, item 5).

The keys are fixed, so some motions cannot become physical however the tangents move: a rise keyed
slower than gravity allows floats, one keyed faster snaps; a spin that changes in the air needs a
torque nothing there can apply. This module finds the flights of a keyed motion and says so, from the
residual root wrench's samples (:mod:`optimo_rt.solver.root_wrench`).

A flight, until contacts are scheduled (a later step), is a stretch where every joint of the character
is more than a clearance above the lowest any joint comes in the clip (the ground): take-off and
landing are where the lowest joint crosses that ground height, from the nodes on either side of the
clearance. Under gravity g a centre of mass that rises h to rest at the apex takes sqrt(2 h / g).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.scene import Scene
from optimo_rt.solver.root_wrench import RootWrench

CLEARANCE = 0.02  # of the character's size: how far above the ground every joint is in the air
TIME_TOLERANCE = 0.1  # a keyed rise or fall within this fraction of the ballistic time is ballistic
SPIN_TOLERANCE = 0.02  # residual torque in the air, as a fraction of weight x size, that is a turn


@dataclass(frozen=True)
class Flight:
    """One keyed flight: frames, the centre of mass's rise and fall (m) and their times (s)."""

    take_off: float  # frame
    apex: float  # frame
    landing: float  # frame
    rise: float  # m: the apex above the centre of mass at take-off
    fall: float  # m: the apex above it at landing
    keyed_rise: float  # s
    keyed_fall: float  # s
    gravity: float  # m/s^2
    spin_torque: float  # N m: the largest residual torque about the centre of mass in the air
    spin_tolerance: float  # N m: above this, the angular momentum turns mid-air

    @property
    def ballistic_rise(self) -> float:
        """Seconds gravity takes to bring the centre of mass up ``rise`` to rest."""
        return float(np.sqrt(2.0 * max(self.rise, 0.0) / self.gravity))

    @property
    def ballistic_fall(self) -> float:
        return float(np.sqrt(2.0 * max(self.fall, 0.0) / self.gravity))

    def lines(self, tolerance: float = TIME_TOLERANCE) -> list[str]:
        """What cannot become physical in this flight, one sentence each (none when it is ballistic)."""
        out = []
        legs = (
            ("rise", self.rise, "to the apex at frame", self.apex, self.keyed_rise, self.ballistic_rise),
            ("fall", self.fall, "from the apex to the landing at frame", self.landing, self.keyed_fall,
             self.ballistic_fall),
        )  # fmt: skip
        for what, height, where, frame, keyed, ballistic in legs:
            if height <= 0.0 or keyed <= 0.0 or abs(keyed - ballistic) <= tolerance * ballistic:
                continue
            felt = 2.0 * height / (keyed * keyed)
            out.append(
                f"this {height:.2f} m {what} {where} {frame:.0f} takes {ballistic:.2f} s under gravity; "
                f"keyed {keyed:.2f} s (as if gravity were {felt:.2g} m/s^2): move the apex key, or change "
                "gravity"
            )
        if self.spin_torque > self.spin_tolerance:
            out.append(
                f"the angular momentum turns mid-air between frames {self.take_off:.0f} and "
                f"{self.landing:.0f} (up to {self.spin_torque:.3g} N m about the centre of mass): nothing "
                "in the air can turn it; key the spin to keep its momentum, or land earlier"
            )
        return out


def feasibility_lines(scene: Scene, wrench: RootWrench) -> list[str]:
    """Every keyed flight's lines (:meth:`Flight.lines`) for ``scene``, whose wrench samples these are."""
    size = scene.rig.size() * scene.settings.meters_per_unit
    return [line for f in flights(wrench, scene.seconds_per_frame, size) for line in f.lines()]


def flights(wrench: RootWrench, seconds_per_frame: float, size_m: float) -> list[Flight]:
    """The complete flights of a motion (take-off and landing inside the clip) from its wrench samples.
    ``size_m``: the character's size in metres (the clearance and the spin tolerance scale with it)."""
    g = float(np.linalg.norm(wrench.gravity))
    if g <= 0.0 or len(wrench.times) < 3:
        return []
    low = wrench.lowest
    ground = float(low.min())
    clearance = CLEARANCE * size_m
    air = low > ground + clearance
    height = wrench.com @ wrench.up
    torque = np.linalg.norm(wrench.torque, axis=1)
    out = []
    step = np.diff(air.astype(np.int8))
    take_offs, landings = np.flatnonzero(step == 1), np.flatnonzero(step == -1)
    for a in map(int, take_offs):  # a flight the clip begins or ends in is no complete flight
        after = landings[landings > a]
        if not len(after):
            break
        b = int(after[0])
        first, last = a + 1, b  # the nodes in the air
        t0, h0 = _crossing(wrench.times, low, height, a, ground)
        t1, h1 = _crossing(wrench.times, low, height, b, ground)
        top = first + int(np.argmax(height[first : last + 1]))
        apex_h = float(height[top])
        out.append(
            Flight(
                take_off=t0,
                apex=float(wrench.times[top]),
                landing=t1,
                rise=apex_h - h0,
                fall=apex_h - h1,
                keyed_rise=(float(wrench.times[top]) - t0) * seconds_per_frame,
                keyed_fall=(t1 - float(wrench.times[top])) * seconds_per_frame,
                gravity=g,
                spin_torque=float(torque[first : last + 1].max()),
                spin_tolerance=SPIN_TOLERANCE * wrench.weight * size_m,
            )
        )
    return out


def _crossing(
    times: FloatArray, low: FloatArray, height: FloatArray, i: int, ground: float
) -> tuple[float, float]:
    """Where the lowest joint is at the ground between nodes i and i+1 (one on the ground, one in the
    air), on the line through them: the frame, and the centre of mass's height there."""
    rise = float(low[i + 1] - low[i])
    s = 0.0 if rise == 0.0 else float(np.clip((ground - low[i]) / rise, -1.0, 2.0))
    t = float(times[i] + s * (times[i + 1] - times[i]))
    return t, float(height[i] + s * (height[i + 1] - height[i]))
