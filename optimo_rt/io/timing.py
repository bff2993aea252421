"""Time in exported and imported files: one origin rule and one sampling grid for every format.

- **Origin**: scene frame 1 is time 0 s; frame f is ``(f - 1) / fps`` seconds. A scene whose first
  frame is below 1 starts its glTF times at 0 s on its first frame and records that frame in the
  file (see :mod:`optimo_rt.io.gltf`), so that it comes back on the frames it left. A .anim keeps its
  frame numbers at equal rates and converts at other rates by the same rule.
- **Grid**: a sampled export (glTF, BVH) takes samples ``1 / rate`` seconds apart from the first frame
  (``rate`` defaults to the scene's fps). When the frame range is not a whole number of steps, the grid
  goes one step past the last frame (the curves hold their end values there), so that the sample
  spacing is exactly the file's frame time; glTF, whose samples need not be uniform, ends on the last
  frame instead.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.model import limits
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.scene import Scene

_VISIBLE_DEG = 0.01  # a difference from the original smaller than this at every sample is not shown

FIRST_FRAME = 1.0  # the frame at time 0 s
_GRID_TOL = 1e-4  # of a step: a last frame this close to the grid is on it (float32 durations)


# samples of one joint a sampled export may hold: each takes some 250 bytes while it is written
MAX_JOINT_SAMPLES = 20_000_000
SAMPLING_TOL_DEG = 0.5  # what --fps auto keeps between samples, and past which an export warns
_AUTO_RATES = (0.25, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0)  # --fps auto: these times the fps


def export_rate(scene: Scene, rate: float | None) -> float:
    """Samples per second of a sampled export: ``rate`` or the scene's fps; a bad one is an InputError."""
    if rate is None:
        return scene.fps
    if not np.isfinite(rate) or not limits.MIN_FPS <= rate <= limits.MAX_FPS:
        raise InputError(
            "--fps",
            str(rate),
            f"the sampling rate must be in [{limits.MIN_FPS:g}, {limits.MAX_FPS:g}] a second",
        )
    return float(rate)


def uniform_frames(scene: Scene, rate: float | None = None) -> FloatArray:
    """Scene frames of a uniform grid ``1 / rate`` s apart from the first frame, covering the last one."""
    step = scene.fps / export_rate(scene, rate)
    span = scene.max_frame - scene.min_frame
    count = span / step if span > 0 else 0.0
    if count * len(scene.rig.joints) > MAX_JOINT_SAMPLES:
        raise InputError(
            "--fps" if rate is not None else scene.name, f"{export_rate(scene, rate):g} a second",
            f"{count:.3g} samples of {len(scene.rig.joints)} joints are past the {MAX_JOINT_SAMPLES:g} "
            "joint samples a sampled export holds: a lower rate or a shorter range",
        )  # fmt: skip
    steps = int(np.ceil(count - _GRID_TOL)) if span > 0 else 0
    return scene.min_frame + step * np.arange(steps + 1, dtype=np.float64)


def between_samples_deg(scene: Scene, frames: FloatArray, inside: int = 4, chunk: int = 4096) -> float:
    """The most (degrees) any joint's rotation channel, IK solved, leaves the straight line between two
    consecutive samples at ``frames``: what a file that interpolates its samples linearly cannot show.
    Looked at every key of the scene and ``inside`` times a step (at least 4 times a frame)."""
    from optimo_rt.model.pose import JointSampler, pose_angles

    if len(frames) < 2:
        return 0.0
    sampler = JointSampler(scene)
    at = pose_angles(scene, frames, sampler)
    span = float(frames[-1] - frames[0])
    h = max(min(float(np.min(np.diff(frames))), 1.0) / inside, span / 1_000_000)  # a million looks at most
    keyed = [c.keys[:, 0] for j in scene.rig.joints for c in j.channels if c.animated]
    keyed += [c.keys[:, 0] for handle in scene.rig.ik_handles for c in handle.channels if c.animated]
    ik = scene.rig.ik_joints()
    measured = np.array(
        [
            [i in ik or not (c.animated and _keyed_at_every_sample(c.keys, frames)) for c in j.channels]
            for i, j in enumerate(scene.rig.joints)
        ]
    )
    grid = np.arange(frames[0], frames[-1], h)
    looks = np.unique(np.concatenate([grid, *keyed]).clip(frames[0], frames[-1]))
    worst = 0.0
    for a in range(0, len(looks), chunk):
        t = looks[a : a + chunk]
        seg = np.clip(np.searchsorted(frames, t, side="right") - 1, 0, len(frames) - 2)
        w = ((t - frames[seg]) / (frames[seg + 1] - frames[seg]))[:, None, None]
        line = at[seg] + w * (at[seg + 1] - at[seg])
        off = np.abs(pose_angles(scene, t, sampler) - line)[:, measured]
        worst = max(worst, float(np.degrees(off.max(initial=0.0))))
    return worst


def _keyed_at_every_sample(keys: FloatArray, frames: FloatArray) -> bool:
    """Whether a channel has a key on every sample and none between (mocap written at its own rate):
    the file then holds its keys exactly, and the curve between them is one interpolation among others."""

    def covered(points: FloatArray, by: FloatArray) -> bool:
        k = np.clip(np.searchsorted(by, points), 1, len(by) - 1)
        return bool(np.all(np.minimum(np.abs(by[k] - points), np.abs(by[k - 1] - points)) < 1e-6))

    inside = keys[(keys[:, 0] >= frames[0] - 1e-6) & (keys[:, 0] <= frames[-1] + 1e-6), 0]
    return len(inside) >= 2 and covered(frames, keys[:, 0]) and covered(inside, frames)


def auto_rate(scene: Scene, sampled: Callable[[Scene, float], FloatArray]) -> tuple[float, float]:
    """``--fps auto``: the lowest of a few multiples of the scene's fps (a quarter to 16 times) whose
    samples (``sampled(scene, rate)``: the format's grid) keep the motion within
    ``SAMPLING_TOL_DEG`` between them, and that distance; the highest where none does."""
    rate, loss = scene.fps, float("inf")
    for factor in _AUTO_RATES:
        rate = scene.fps * factor
        try:
            frames = sampled(scene, rate)
        except InputError:
            break  # past the samples an export holds: the last rate that fits
        loss = between_samples_deg(scene, frames)
        if loss <= SAMPLING_TOL_DEG:
            return rate, loss
    return rate, loss


def sampling_warning(scene: Scene, frames: FloatArray, rate: float, fmt: str) -> str | None:
    """A warning when the motion moves more than ``SAMPLING_TOL_DEG`` off the straight line between the
    samples: the figure, and the rate that keeps it within."""
    loss = between_samples_deg(scene, frames)
    if loss <= SAMPLING_TOL_DEG:
        return None
    return (
        f"{fmt} samples at {rate:g} a second miss up to {loss:.3g} deg of the motion between them "
        f"(a reader draws straight lines between samples): --fps auto picks the lowest rate within "
        f"{SAMPLING_TOL_DEG:g} deg"
    )


def exact_frames(scene: Scene, rate: float | None = None) -> FloatArray:
    """The grid of :func:`uniform_frames`, ending exactly on the last frame (non-uniform last step)."""
    frames = uniform_frames(scene, rate)
    if len(frames) > 1 and frames[-1] > scene.max_frame:
        frames[-1] = scene.max_frame
    return frames


def time_origin(scene: Scene) -> float:
    """The frame at 0 s in files written from ``scene``: 1, or the first frame when that is below 1."""
    return min(FIRST_FRAME, scene.min_frame)


def seconds(frames: FloatArray, scene: Scene) -> FloatArray:
    return np.asarray((frames - time_origin(scene)) / scene.fps)


def sampling_loss(scene: Scene, frames: FloatArray) -> str | None:
    """A warning when ``scene`` differs from its original (optimized motion) between the sampled
    ``frames`` but not at them: the sampled file cannot show what the optimizer changed."""
    from dataclasses import replace

    from optimo_rt.model.pose import pose_angles

    if scene.original is None:
        return None
    before = replace(scene, rig=scene.original)
    step = float(np.min(np.diff(frames))) if len(frames) > 1 else 1.0
    fine = np.linspace(frames[0], frames[-1], max(8 * (len(frames) - 1) + 1, 2))
    at_samples = float(np.degrees(np.max(np.abs(pose_angles(scene, frames) - pose_angles(before, frames)))))
    between = float(np.degrees(np.max(np.abs(pose_angles(scene, fine) - pose_angles(before, fine)))))
    if at_samples < _VISIBLE_DEG and between >= 10 * _VISIBLE_DEG:
        rate = scene.fps / step
        return (
            f"the optimized motion differs from the original by up to {between:.3g} deg between the "
            f"samples ({rate:g} a second) but only {at_samples:.2g} deg at them: the file shows the "
            f"original; sample faster (--fps {4 * rate:g}) or reduce the keys before optimizing "
            "(--reduce-keys)"
        )
    return None
