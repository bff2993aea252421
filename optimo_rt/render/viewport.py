"""The 3D viewport: the skinned character, a ghost of the original motion, the skeleton, a ground grid
(at the contacts' ground where the scene has contact points), and lines over it all (the centre of
mass's path and ballistic arcs: :func:`physics_lines`).

Draws into its own framebuffer (the editor shows its texture; offscreen users read it back). Only the
GL thread that owns ``ctx`` may call it; ``release`` frees the GL objects on that thread.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.character import CharacterMesh
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.pose import pose_angles, world_matrices
from optimo_rt.model.scene import Scene
from optimo_rt.render.camera import OrbitCamera
from optimo_rt.render.programs import program

MAX_BONES = 256
BACKGROUND = (0.2, 0.21, 0.24)
GHOST_COLOR = (0.45, 0.65, 1.0, 1.0)
SKELETON_COLOR = (1.0, 0.85, 0.3, 0.55)
LIGHT_DIR = (-0.4, -1.0, -0.5)


def torque_colors(norm: FloatArray) -> FloatArray:
    """RGBA per joint for torque magnitudes scaled to [0, 1]: blue (none) through yellow to red (most)."""
    x = np.clip(norm, 0.0, 1.0)[:, None]
    low = np.array([0.2, 0.35, 0.9])
    mid = np.array([1.0, 0.85, 0.2])
    high = np.array([0.9, 0.1, 0.1])
    rgb = np.where(x < 0.5, low + (mid - low) * (x / 0.5), mid + (high - mid) * ((x - 0.5) / 0.5))
    return np.concatenate([rgb, np.ones_like(x)], axis=1)


def _alive(obj: Any) -> bool:
    """A moderngl object that has not been released (released ones keep their class)."""
    return obj is not None and type(getattr(obj, "mglo", None)).__name__ != "InvalidObject"


@dataclass
class FrameTimes:
    """Seconds spent in the last frame's stages (the GL pipeline is drained between them)."""

    bones: float = 0.0
    draw: float = 0.0
    readback: float = 0.0


@dataclass
class Frame:
    """What one frame shows. ``torque``: per-joint magnitudes in [0, 1] to tint the mesh (None: no tint)."""

    angles: FloatArray  # (J, 3)
    camera: OrbitCamera
    ghost_angles: FloatArray | None = None
    torque: FloatArray | None = None
    show_mesh: bool = True
    show_skeleton: bool = True
    show_grid: bool = True
    time: float | None = None  # the frame shown: roots with translation channels travel (mocap)
    overlay: NDArray[np.float32] | None = None  # line segments (2K, 7): x y z r g b a, drawn over all


COM_PATH_COLOR = (0.35, 1.0, 0.45, 0.9)  # the centre of mass's keyed path
ARC_COLOR = (0.3, 0.85, 1.0, 1.0)  # the ballistic arc of a flight, from its take-off
COM_MARK_COLOR = (1.0, 1.0, 1.0, 1.0)  # a cross at the centre of mass now
CONTACT_COLOR = (0.95, 0.6, 0.25, 1.0)  # the contact points on the ground now (the contact bars' colour)


def _segments(path: FloatArray, color: tuple[float, float, float, float]) -> NDArray[np.float32]:
    """A polyline (N, 3) as line segments (2(N-1), 7) of one colour."""
    if len(path) < 2:
        return np.zeros((0, 7), dtype=np.float32)
    ends = np.stack([path[:-1], path[1:]], axis=1).reshape(-1, 3)
    return np.concatenate([ends, np.tile(color, (len(ends), 1))], axis=1).astype(np.float32)


Color = tuple[float, float, float, float]


def _crosses(points: FloatArray, size: float, color: Color) -> NDArray[np.float32]:
    """A small cross of three lines of ``size`` at each of ``points`` (K, 3)."""
    arms = np.eye(3) * size / 2
    parts = [_segments(np.stack([p - arm, p + arm]), color) for p in points for arm in arms]
    return np.concatenate(parts) if parts else np.zeros((0, 7), dtype=np.float32)


def physics_lines(
    path: FloatArray,
    arcs: list[FloatArray],
    now: FloatArray | None,
    size: float,
    touching: FloatArray | None = None,
) -> NDArray[np.float32]:
    """The centre of mass's ``path`` (N, 3), each flight's ballistic arc, a cross of ``size`` at the
    centre of mass ``now`` (3,) and smaller ones at the contact points ``touching`` (K, 3) the ground
    now, as line segments for :attr:`Frame.overlay`."""
    parts = [_segments(path, COM_PATH_COLOR)] + [_segments(a, ARC_COLOR) for a in arcs]
    if now is not None:
        parts.append(_crosses(now[None], size, COM_MARK_COLOR))
    if touching is not None:
        parts.append(_crosses(touching, size / 3, CONTACT_COLOR))
    return np.concatenate(parts)


def character_points(scene: Scene, character: CharacterMesh, frames: FloatArray) -> FloatArray:
    """Points of the character over ``frames`` (N, 3): every joint at each frame, the skinned mesh at
    a few of them."""
    angles = pose_angles(scene, frames)
    world = world_matrices(scene, angles, frames)
    pts = [world[:, :, :3, 3].reshape(-1, 3)]
    for k in range(0, len(frames), max(len(frames) // 4, 1)):
        pts.append(character.skin_cpu(character.skin_matrices(world[k])))
    return np.concatenate(pts)


class Viewport:
    def __init__(
        self, ctx: Any, scene: Scene, character: CharacterMesh, size: tuple[int, int] = (1280, 720)
    ) -> None:
        import moderngl

        if len(scene.rig.joints) > MAX_BONES:
            raise ValueError(f"the viewport draws rigs of up to {MAX_BONES} joints")
        self.ctx = ctx
        self.scene = scene
        self.character = character
        self.times = FrameTimes()
        self._mgl = moderngl
        self.skinned = program(ctx, "skinned")
        self.lines = program(ctx, "lines")
        c = character
        self._vbo = ctx.buffer(np.concatenate([c.positions, c.normals, c.uvs], axis=1).astype("f4").tobytes())
        self._jbo = ctx.buffer(c.joints.astype("i4").tobytes())
        self._wbo = ctx.buffer(c.weights.astype("f4").tobytes())
        self._ibo = ctx.buffer(c.indices.astype("u4").tobytes())
        self.vao = ctx.vertex_array(
            self.skinned,
            [
                (self._vbo, "3f 3f 2f", "in_position", "in_normal", "in_uv"),
                (self._jbo, "4i", "in_joints"),
                (self._wbo, "4f", "in_weights"),
            ],
            index_buffer=self._ibo,
        )
        self._bones = ctx.buffer(reserve=MAX_BONES * 64)
        self._tints = ctx.buffer(reserve=MAX_BONES * 16)
        self._ghost_bones = ctx.buffer(reserve=MAX_BONES * 64)
        self._no_tint = ctx.buffer(reserve=MAX_BONES * 16)
        self.skinned["Bones"].binding = 0
        self.skinned["Tints"].binding = 1
        self.texture = None
        if c.texture is not None:
            h, w = c.texture.shape[:2]
            self.texture = ctx.texture((w, h), 4, np.ascontiguousarray(c.texture).tobytes())
            self.texture.build_mipmaps()
            self.texture.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        self._line_vbo = ctx.buffer(reserve=7 * 4 * 4096, dynamic=True)
        self._line_vao = ctx.vertex_array(self.lines, [(self._line_vbo, "3f 4f", "in_position", "in_color")])
        self._grid = self._grid_lines()
        self.size = (0, 0)
        self.fbo: Any = None
        self.color: Any = None
        self._depth: Any = None
        self.resize(size)

    # -- resources -------------------------------------------------------------------------------
    def resize(self, size: tuple[int, int]) -> None:
        size = (max(int(size[0]), 1), max(int(size[1]), 1))
        if size == self.size:
            return
        for obj in (self.fbo, self.color, self._depth):
            if obj is not None:
                obj.release()
        self.size = size
        self.color = self.ctx.texture(size, 4)
        self._depth = self.ctx.depth_renderbuffer(size)
        self.fbo = self.ctx.framebuffer(color_attachments=[self.color], depth_attachment=self._depth)

    def release(self) -> None:
        """Free every GL object (call on the GL thread)."""
        for obj in (
            self.vao, self._vbo, self._jbo, self._wbo, self._ibo, self._bones, self._tints, self._ghost_bones,
            self._no_tint, self.texture, self._line_vao, self._line_vbo, self.fbo, self.color, self._depth,
            self.skinned, self.lines,
        ):  # fmt: skip
            if obj is not None:
                obj.release()

    def _grid_lines(self) -> NDArray[np.float32]:
        """A floor under the character's lowest point over its clip, wide enough for where it goes (its
        bind pose may stand elsewhere: a BVH's offsets, a glTF's rest pose)."""
        scene = self.scene
        pts = character_points(scene, self.character, np.linspace(scene.min_frame, scene.max_frame, 12))
        contacts = scene.settings.contacts
        ground = contacts.ground_height if contacts.points else float(pts[:, 1].min())
        height = float(np.ptp(pts[:, 1]))
        extent = max(float(np.abs(pts[:, [0, 2]]).max()) * 1.5, height) + 1e-3
        step = 10 ** np.floor(np.log10(extent / 5.0))
        n = int(np.ceil(extent / step))
        rows = []
        for i in range(-n, n + 1):
            c = 0.34 if i else 0.45
            rows.append([i * step, ground, -n * step, c, c, c, 1.0])
            rows.append([i * step, ground, n * step, c, c, c, 1.0])
            rows.append([-n * step, ground, i * step, c, c, c, 1.0])
            rows.append([n * step, ground, i * step, c, c, c, 1.0])
        return np.array(rows, dtype=np.float32)

    # -- drawing ---------------------------------------------------------------------------------
    def _skin_bytes(self, angles: FloatArray, time: float | None = None) -> tuple[bytes, FloatArray]:
        times = None if time is None else np.array([time])
        world = world_matrices(self.scene, angles[None], times)[0]
        skin = self.character.skin_matrices(world)
        # std140 mat4 is column-major: write each matrix transposed
        return np.ascontiguousarray(skin.transpose(0, 2, 1), dtype="f4").tobytes(), world

    def _draw_lines(
        self, data: NDArray[np.float32], mode: int, view_proj: FloatArray, point: float = 1.0
    ) -> None:
        if len(data) == 0:
            return
        raw = np.ascontiguousarray(data, dtype="f4").tobytes()
        if len(raw) > self._line_vbo.size:
            self._line_vbo.orphan(len(raw))
        self._line_vbo.write(raw)
        self.lines["view_proj"].write(np.ascontiguousarray(view_proj.T, dtype="f4").tobytes())
        self.lines["point_size"].value = point
        self.lines["round_points"].value = mode == self._mgl.POINTS
        self._line_vao.render(mode, vertices=len(data))

    def skeleton_lines(self, world: FloatArray) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        pos = world[:, :3, 3]
        parents = self.scene.rig.parents()
        segs = []
        for k, p in enumerate(parents):
            if p >= 0:
                segs.append([*pos[p], *SKELETON_COLOR])
                segs.append([*pos[k], *SKELETON_COLOR])
        points = np.concatenate([pos, np.tile([1.0, 0.45, 0.2, 1.0], (len(pos), 1))], axis=1)
        return np.array(segs, dtype=np.float32).reshape(-1, 7), points.astype(np.float32)

    def draw(self, frame: Frame, measure: bool = True) -> FrameTimes:
        """Render one frame into the viewport's framebuffer; returns the time of each stage.

        ``measure`` drains the GL pipeline between stages to time them; the editor skips that.
        """
        mgl = self._mgl
        ctx = self.ctx
        t0 = time.perf_counter()
        skin, world = self._skin_bytes(frame.angles, frame.time)
        self._bones.write(skin)
        if frame.torque is not None:
            self._tints.write(np.ascontiguousarray(torque_colors(frame.torque), dtype="f4").tobytes())
        if frame.ghost_angles is not None:
            self._ghost_bones.write(self._skin_bytes(frame.ghost_angles, frame.time)[0])
        if measure:
            ctx.finish()
        t1 = time.perf_counter()
        previous = ctx.fbo
        self.fbo.use()
        ctx.viewport = (0, 0, *self.size)
        ctx.clear(*BACKGROUND, 1.0, depth=1.0)
        ctx.enable(mgl.DEPTH_TEST | mgl.BLEND | mgl.PROGRAM_POINT_SIZE)
        ctx.disable(mgl.CULL_FACE)
        view_proj = frame.camera.view_proj(self.size[0] / self.size[1])
        if frame.show_grid:
            self._draw_lines(self._grid, mgl.LINES, view_proj)
        sk = self.skinned
        sk["view_proj"].write(np.ascontiguousarray(view_proj.T, dtype="f4").tobytes())
        sk["light_dir"].value = LIGHT_DIR
        if frame.show_mesh:
            sk["alpha"].value = 1.0
            sk["base_color"].value = self.character.base_color
            sk["use_texture"].value = self.texture is not None
            sk["tint_amount"].value = 0.75 if frame.torque is not None else 0.0
            if self.texture is not None:
                self.texture.use(0)
                sk["base_texture"].value = 0
            self._bones.bind_to_uniform_block(0)
            (self._tints if frame.torque is not None else self._no_tint).bind_to_uniform_block(1)
            self.vao.render(mgl.TRIANGLES)
        if frame.ghost_angles is not None:
            ctx.depth_mask = False
            sk["alpha"].value = 0.3
            sk["use_texture"].value = False
            sk["base_color"].value = GHOST_COLOR
            sk["tint_amount"].value = 0.0
            self._ghost_bones.bind_to_uniform_block(0)
            self._no_tint.bind_to_uniform_block(1)
            self.vao.render(mgl.TRIANGLES)
            ctx.depth_mask = True
        if frame.show_skeleton:
            ctx.disable(mgl.DEPTH_TEST)
            segs, points = self.skeleton_lines(world)
            self._draw_lines(segs, mgl.LINES, view_proj)
            self._draw_lines(points, mgl.POINTS, view_proj, point=max(3.0, self.size[1] / 160.0))
            ctx.enable(mgl.DEPTH_TEST)
        if frame.overlay is not None:
            ctx.disable(mgl.DEPTH_TEST)
            self._draw_lines(frame.overlay, mgl.LINES, view_proj)
            ctx.enable(mgl.DEPTH_TEST)
        if measure:
            ctx.finish()
        t2 = time.perf_counter()
        if _alive(previous) and previous is not self.fbo:
            previous.use()  # the editor's own framebuffer stays bound after the viewport draws
        self.times = FrameTimes(bones=t1 - t0, draw=t2 - t1)
        return self.times

    def read(self) -> NDArray[np.uint8]:
        """The last frame as an (H, W, 3) uint8 image, rows top to bottom."""
        t0 = time.perf_counter()
        raw = self.fbo.read(components=3, alignment=1)
        self.times.readback = time.perf_counter() - t0
        w, h = self.size
        return np.frombuffer(raw, dtype=np.uint8).reshape(h, w, 3)[::-1].copy()

    def skin_gpu(self, angles: FloatArray) -> FloatArray:
        """Skinned positions (V, 3) computed by the GPU (transform feedback of the skinning shader)."""
        tf = program(self.ctx, "skinned", varyings=["v_world"])
        out = self.ctx.buffer(reserve=len(self.character.positions) * 12)
        vao = self.ctx.vertex_array(
            tf,
            [
                (self._vbo, "3f 20x", "in_position"),  # normals and uvs play no part in the positions
                (self._jbo, "4i", "in_joints"),
                (self._wbo, "4f", "in_weights"),
            ],
        )
        try:
            tf["Bones"].binding = 0
            tf["Tints"].binding = 1
            self._bones.write(self._skin_bytes(angles)[0])
            self._bones.bind_to_uniform_block(0)
            self._no_tint.bind_to_uniform_block(1)
            tf["view_proj"].write(np.eye(4, dtype="f4").tobytes())
            vao.transform(out, mode=self._mgl.POINTS, vertices=len(self.character.positions))
            return np.frombuffer(out.read(), dtype="f4").reshape(-1, 3).astype(np.float64)
        finally:
            vao.release()
            out.release()
            tf.release()
