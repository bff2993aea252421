"""Pictures with no display: contact sheets and PNG sequences of a motion (EGL offscreen)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.character import CharacterMesh
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.pose import pose_angles
from optimo_rt.model.scene import Scene
from optimo_rt.render.camera import OrbitCamera
from optimo_rt.render.viewport import BACKGROUND, Frame, Viewport, character_points

Image = NDArray[np.uint8]


def framing_camera(scene: Scene, character: CharacterMesh, frames: FloatArray) -> OrbitCamera:
    """A camera that keeps the skinned character in view over ``frames``."""
    return OrbitCamera().framed(character_points(scene, character, frames))


def render_frames(
    ctx: Any,
    scene: Scene,
    character: CharacterMesh,
    frames: FloatArray,
    size: tuple[int, int],
    original: Scene | None = None,
    camera: OrbitCamera | None = None,
    torque: Callable[[float], FloatArray] | None = None,
) -> list[tuple[Image, Image | None]]:
    """(optimized, original or None) images per frame; the optimized one carries the original's ghost."""
    viewport = Viewport(ctx, scene, character, size)
    try:
        cam = camera or framing_camera(scene, character, frames)
        angles = pose_angles(scene, frames)
        ghost = pose_angles(original, frames) if original is not None else None
        out: list[tuple[Image, Image | None]] = []
        for k, f in enumerate(frames):
            tint = torque(float(f)) if torque is not None else None
            before_angles = None if ghost is None else ghost[k]
            viewport.draw(Frame(angles[k], cam, ghost_angles=before_angles, torque=tint, time=float(f)))
            main = viewport.read()
            before = None
            if ghost is not None:
                viewport.draw(Frame(ghost[k], cam, time=float(f)))
                before = viewport.read()
            out.append((main, before))
        return out
    finally:
        viewport.release()


def contact_sheet(tiles: list[Image], columns: int | None = None, gap: int = 4) -> Image:
    """Tiles of equal size in a grid, row by row."""
    if not tiles:
        raise ValueError("no frames to lay out")
    h, w = tiles[0].shape[:2]
    cols = columns or math.ceil(math.sqrt(len(tiles)))
    rows = math.ceil(len(tiles) / cols)
    bg = (np.array(BACKGROUND) * 0.6 * 255).astype(np.uint8)
    sheet = np.empty((rows * h + (rows + 1) * gap, cols * w + (cols + 1) * gap, 3), dtype=np.uint8)
    sheet[:] = bg
    for i, t in enumerate(tiles):
        r, c = divmod(i, cols)
        y, x = gap + r * (h + gap), gap + c * (w + gap)
        sheet[y : y + h, x : x + w] = t[:, :, :3]
    return sheet


def side_by_side(left: Image, right: Image, gap: int = 2) -> Image:
    h = left.shape[0]
    mid = np.zeros((h, gap, 3), dtype=np.uint8)
    return np.concatenate([left[:, :, :3], mid, right[:, :, :3]], axis=1)


def original_scene(scene: Scene) -> Scene | None:
    """The motion before optimization, when the scene keeps it."""
    return None if scene.original is None else replace(scene, rig=scene.original, original=None)
