"""The residual strip's data: how much of the weight the world would have to add to the keyed motion
of a free root, per quadrature node, drawn in its own colour under the heat band (issue 19, item 6).

The residual root wrench (:mod:`optimo_rt.solver.root_wrench`) is what the world must apply to the free
body to move it as keyed. Where no contact point touches the ground by the schedule (a flight) nothing
can, and all of it is the motion's physical error: the strip shows its force as a fraction of the
weight there. Where a contact is scheduled the ground can push, within its friction cone; what the
contact forces cannot explain is left for the contact solve of the cost, so the strip marks those
stretches "on the ground" rather than counting the weight the feet carry as an error.

Cached by the scene on screen (its very object); kept while a drag is in progress. UI thread; no imgui.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.scene import Scene
from optimo_rt.solver.root_wrench import scene_root_wrench

FULL = 1.0  # a residual of the whole weight is the strip's brightest


@dataclass(frozen=True)
class ResidualStrip:
    """Per node: frames, the residual force over the weight (NaN where a contact is scheduled)."""

    times: FloatArray
    force: FloatArray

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
    w = scene_root_wrench(scene)
    force = np.linalg.norm(w.force, axis=1) / w.weight
    grounded = scene.settings.contacts.active(w.times).max(axis=1, initial=0.0) > 0
    return ResidualStrip(w.times, np.where(grounded, np.nan, force))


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
