"""The centre of mass of a character's free body over its motion, and the ballistic arc it would follow
in each flight (issue 19, item 6: drawn in the editor's viewport).

The mass model is the physics' (:func:`optimo_rt.model.rig.bones`): a box of water density per bone,
fixed in its joint's frame, centred halfway along the child's rest offset. The body is the free body
(:func:`optimo_rt.model.rig.free_body`) and everything below it, as the residual root wrench counts it
(:mod:`optimo_rt.solver.root_wrench`): still joints above it are part of the world.

A flight is a stretch of the clip in which no contact point touches the ground by the schedule
(:mod:`optimo_rt.model.contacts`), begun and ended inside the clip. From the take-off (the state of
the centre of mass as the last contact ends) gravity alone gives the arc
``c(t) = c0 + v0 (t - t0) + g (t - t0)^2 / 2``: where the keyed path leaves it, the motion is not
ballistic. Positions in scene units. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.pose import pose_angles, world_matrices
from optimo_rt.model.rig import bones, free_body
from optimo_rt.model.scene import Scene

VELOCITY_STEP = 1e-3  # frames: the difference of the take-off velocity


def _subtree(scene: Scene, top: int) -> set[int]:
    out = {top}
    for i, j in enumerate(scene.rig.joints):  # parents come before their children
        if j.parent in out:
            out.add(i)
    return out


def com_path(scene: Scene, times: FloatArray) -> FloatArray:
    """The free body's centre of mass (T, 3), scene units, at frames ``times``."""
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    rig = scene.rig
    body = _subtree(scene, free_body(rig))
    boxes = [b for b in bones(rig, scene.settings.meters_per_unit) if b.joint in body]
    world = world_matrices(scene, pose_angles(scene, t), t)
    if not boxes:
        return np.asarray(world[:, free_body(rig)][..., :3, 3])
    joint = np.array([b.joint for b in boxes])
    half = rig.offsets()[[b.child for b in boxes]] / 2.0  # (B, 3) in the joint's frame
    mass = np.array([b.mass for b in boxes])
    frames = world[:, joint]  # (T, B, 4, 4)
    centres = np.einsum("tbij,bj->tbi", frames[..., :3, :3], half) + frames[..., :3, 3]
    return np.asarray(np.einsum("b,tbi->ti", mass, centres) / mass.sum())


@dataclass(frozen=True)
class BallisticArc:
    """One flight: take-off and landing frames, and the arc (T, 3) gravity gives from the take-off
    state at the frames ``times`` in between, beside the keyed path (T, 3) at the same frames."""

    take_off: float
    landing: float
    times: FloatArray
    arc: FloatArray
    keyed: FloatArray

    def largest_gap(self) -> float:
        """How far (scene units) the keyed path strays from the arc."""
        return float(np.linalg.norm(self.keyed - self.arc, axis=1).max())


def flights(scene: Scene, step: float = 0.25) -> list[tuple[float, float]]:
    """(take-off, landing) frames of every stretch with no contact scheduled, inside the clip: the last
    sample (``step`` frames apart) in contact before it and the first after it."""
    c = scene.settings.contacts
    if not c.points:
        return []
    t = np.arange(scene.min_frame, scene.max_frame + 1e-9, step)
    air = np.concatenate([[0], (c.active(t).max(axis=1) == 0).astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(air))  # each run of samples in the air: [start, end)
    return [
        (float(t[a - 1]), float(t[b]))
        for a, b in zip(edges[::2], edges[1::2], strict=True)
        if a > 0 and b < len(t)
    ]


def ballistic_arcs(scene: Scene, samples_per_frame: int = 4) -> list[BallisticArc]:
    """The arc of each flight (:func:`flights`), from the centre of mass's position and velocity at the
    take-off, under the scene's gravity."""
    out = []
    spf = scene.seconds_per_frame
    g = np.asarray(scene.settings.gravity, dtype=np.float64) / scene.settings.meters_per_unit
    for t0, t1 in flights(scene):
        t = np.linspace(t0, t1, max(round((t1 - t0) * samples_per_frame) + 1, 2))
        keyed = com_path(scene, t)
        # the velocity as it leaves the ground: a one-sided difference (second order) after t0, where
        # a key at the take-off may break the curve's slope
        c = com_path(scene, t0 + VELOCITY_STEP * np.arange(3.0))
        v0 = (-3 * c[0] + 4 * c[1] - c[2]) / (2 * VELOCITY_STEP * spf)  # scene units per second
        tau = (t - t0)[:, None] * spf
        arc = keyed[0] + v0 * tau + 0.5 * g * tau * tau
        out.append(BallisticArc(t0, t1, t, arc, keyed))
    return out
