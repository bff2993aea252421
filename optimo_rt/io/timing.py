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

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.scene import Scene

_VISIBLE_DEG = 0.01  # a difference from the original smaller than this at every sample is not shown

FIRST_FRAME = 1.0  # the frame at time 0 s
_GRID_TOL = 1e-4  # of a step: a last frame this close to the grid is on it (float32 durations)


def export_rate(scene: Scene, rate: float | None) -> float:
    """Samples per second of a sampled export: ``rate`` or the scene's fps; a bad one is an InputError."""
    if rate is None:
        return scene.fps
    if not np.isfinite(rate) or rate <= 0 or rate > 100_000:
        raise InputError("--fps", str(rate), "the sampling rate must be in (0, 100000] samples per second")
    return float(rate)


def uniform_frames(scene: Scene, rate: float | None = None) -> FloatArray:
    """Scene frames of a uniform grid ``1 / rate`` s apart from the first frame, covering the last one."""
    step = scene.fps / export_rate(scene, rate)
    span = scene.max_frame - scene.min_frame
    steps = int(np.ceil(span / step - _GRID_TOL)) if span > 0 else 0
    return scene.min_frame + step * np.arange(steps + 1, dtype=np.float64)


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
