"""The residual strip's data: how much of the weight the world would have to add to the keyed motion
of a free root, per quadrature node, drawn in its own colour under the heat band (issue 19, item 6).

The residual root wrench (:mod:`optimo_rt.solver.root_wrench`) is what the world must apply to the free
body to move it as keyed. Where no contact point touches the ground by the schedule (a flight) nothing
can, and all of it is the motion's physical error: the strip shows its force as a fraction of the
weight there. Where a contact is scheduled the ground can push, within its friction cone; what the
contact forces cannot explain is left for the contact solve of the cost, so the strip marks those
stretches "on the ground" rather than counting the weight the feet carry as an error.

Sampled at the centres of quarter-frame cells (never on a key, where a broken tangent's rate jumps),
the rates by central differences of the poses (IK solved), MuJoCo's model of a few copies (its
compile is most of the cost: 50 ms for the jump, where the cost's own evaluator took 0.35 s). Cached
by the scene on screen (its very object); kept while a drag is in progress. UI thread; no imgui.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.pose import pose_angles
from optimo_rt.model.scene import Scene
from optimo_rt.solver.root_wrench import RootWrenchModel

FULL = 1.0  # a residual of the whole weight is the strip's brightest
SAMPLES_PER_FRAME = 4
RATE_STEP = 1e-3  # frames: the central differences of the joints' rates
COPIES = 4  # of the character in MuJoCo's model


@dataclass(frozen=True)
class ResidualStrip:
    """Per node: frames, the residual force over the weight (NaN where a contact is scheduled)."""

    times: FloatArray
    force: FloatArray
    contacts: bool = True  # whether the scene has contact points (none: all of it is residual)

    def levels(self) -> FloatArray:
        """Brightness in [0, 1] (NaN on the ground)."""
        return np.asarray(np.minimum(self.force / FULL, 1.0))

    def in_air(self) -> float:
        """The mean residual over the nodes in the air (0 where there are none)."""
        air = ~np.isnan(self.force)
        return float(self.force[air].mean()) if air.any() else 0.0


def residual_strip(scene: Scene) -> ResidualStrip | None:
    """The strip of ``scene``; None unless its root is free."""
    if scene.settings.root != "free" or scene.key_count() == 0:
        return None
    cell = 1.0 / SAMPLES_PER_FRAME
    times = np.arange(scene.min_frame + cell / 2, scene.max_frame, cell)
    h, spf = RATE_STEP, scene.seconds_per_frame
    before, now, after = (pose_angles(scene, times + d) for d in (-h, 0.0, h))
    rates = (after - before) / (2 * h * spf)
    accelerations = (after - 2 * now + before) / (h * spf) ** 2
    w = RootWrenchModel(scene, copies=COPIES).evaluate(times, now, rates, accelerations)
    force = np.linalg.norm(w.force, axis=1) / w.weight
    grounded = scene.settings.contacts.active(w.times).max(axis=1, initial=0.0) > 0
    return ResidualStrip(w.times, np.where(grounded, np.nan, force), bool(scene.settings.contacts.points))


class ResidualCache:
    """The strip of the scene last asked for (one evaluation per scene shown)."""

    def __init__(self) -> None:
        self._scene: Scene | None = None
        self._strip: ResidualStrip | None = None

    def strip(self, scene: Scene, hold: bool = False) -> ResidualStrip | None:
        """``hold``: a drag in progress, the last strip stays until it ends."""
        if scene is not self._scene and not (hold and self._scene is not None):
            self._scene, self._strip = scene, residual_strip(scene)
        return self._strip
