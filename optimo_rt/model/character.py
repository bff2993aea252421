"""Skinned characters: mesh data for linear-blend skinning, generated for any rig or read from glTF.

Pure data and numpy; the GPU side lives in :mod:`optimo_rt.render`. Positions are in the bind pose,
scene units; ``joints`` index the rig's joints (4 influences per vertex, weights summing to 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.rig import Rig, forward_kinematics

INFLUENCES = 4


@dataclass(frozen=True)
class CharacterMesh:
    positions: NDArray[np.float32]  # (V, 3) bind pose
    normals: NDArray[np.float32]  # (V, 3)
    uvs: NDArray[np.float32]  # (V, 2)
    joints: NDArray[np.int32]  # (V, 4) rig joint indices
    weights: NDArray[np.float32]  # (V, 4)
    indices: NDArray[np.uint32]  # (3F,) triangles
    inverse_bind: FloatArray  # (J, 4, 4) per rig joint: bind-pose world -> joint frame
    base_color: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)
    texture: NDArray[np.uint8] | None = None  # (H, W, 4) RGBA, rows top to bottom
    name: str = "character"

    def skin_matrices(self, world: FloatArray) -> FloatArray:
        """(..., J, 4, 4) skinning matrices ``world @ inverse_bind`` for joint world transforms."""
        return np.asarray(world @ self.inverse_bind)

    def skin_cpu(self, skin: FloatArray) -> FloatArray:
        """Linear-blend-skinned positions (V, 3) for one pose's skinning matrices (J, 4, 4): the reference."""
        p = np.concatenate([self.positions.astype(np.float64), np.ones((len(self.positions), 1))], axis=1)
        out = np.zeros((len(p), 3))
        for k in range(INFLUENCES):
            m = skin[self.joints[:, k]]  # (V, 4, 4)
            out += self.weights[:, k, None] * np.einsum("vij,vj->vi", m, p)[:, :3]
        return out


def flat_normals(positions: FloatArray, indices: NDArray[np.uint32]) -> NDArray[np.float32]:
    """Area-weighted vertex normals from triangles (each vertex averages the faces that use it)."""
    tri = indices.reshape(-1, 3)
    a, b, c = positions[tri[:, 0]], positions[tri[:, 1]], positions[tri[:, 2]]
    face = np.cross(b - a, c - a)
    normals = np.zeros_like(positions, dtype=np.float64)
    for k in range(3):
        np.add.at(normals, tri[:, k], face)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return (normals / np.where(length > 0, length, 1.0)).astype(np.float32)


def _smoothstep(x: FloatArray) -> FloatArray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _ring_triangles(rings: int, sides: int, base: int) -> NDArray[np.uint32]:
    """Triangles joining ``rings`` consecutive rings of ``sides`` vertices each (vertex ``base`` first)."""
    r_idx, s_idx = np.meshgrid(np.arange(rings - 1), np.arange(sides), indexing="ij")
    i0 = base + r_idx * sides + s_idx
    i1 = base + r_idx * sides + (s_idx + 1) % sides
    i2 = i0 + sides
    i3 = i1 + sides
    return np.stack([i0, i2, i1, i1, i2, i3], axis=-1).reshape(-1).astype(np.uint32)


def capsule_radius(length: float, size: float) -> float:
    """The radius of a generated character's capsule along a bone of ``length`` on a character of
    ``size`` (:meth:`Rig.size`), scene units: thicker for longer bones, within bounds of the size."""
    return min(float(np.clip(0.14 * length, 0.012 * size, 0.045 * size)), 0.45 * length)


def generated_character(rig: Rig, sides: int = 12, rings: int = 8) -> CharacterMesh:
    """A capsule along every bone of ``rig`` (bind pose: all angles zero), weights blended at the joints.

    Along a bone owned by joint j from j to its child k, vertices belong to j, except that near j they
    blend towards j's parent and near k towards k (half and half right at a joint), so bends look smooth.
    """
    joints = len(rig.joints)
    rot, pos = forward_kinematics(rig, np.zeros((1, joints, 3)))
    rot, pos = rot[0], pos[0]
    size = rig.size()
    verts: list[FloatArray] = []
    norms: list[FloatArray] = []
    uvs: list[FloatArray] = []
    infl: list[NDArray[np.int32]] = []
    wts: list[FloatArray] = []
    tris: list[NDArray[np.uint32]] = []
    base = 0
    angles = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    for k, child in enumerate(rig.joints):
        owner = child.parent
        if owner < 0:
            continue
        start, end = pos[owner], pos[k]
        axis = end - start
        length = float(np.linalg.norm(axis))
        if length <= 1e-9:
            continue
        d = axis / length
        helper = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        u = np.cross(d, helper)
        u /= np.linalg.norm(u)
        v = np.cross(d, u)
        radius = capsule_radius(length, size)
        # rings along the bone: hemispherical cap, cylinder, cap; a = position along the bone in [0, 1]
        cap = np.linspace(0.0, np.pi / 2, 4)[:-1]
        along = np.concatenate(
            [-radius * np.cos(cap), np.linspace(0.0, length, rings), length + radius * np.sin(cap[::-1])]
        )
        ring_r = np.concatenate([radius * np.sin(cap), np.full(rings, radius), radius * np.sin(cap)])
        circle = np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v  # (S, 3)
        ring_pts = start + along[:, None, None] * d + ring_r[:, None, None] * circle[None]  # (R, S, 3)
        ring_n = circle[None].repeat(len(along), 0)
        ring_n[:3] = ring_n[:3] * np.sin(cap)[:, None, None] - d * np.cos(cap)[:, None, None]
        ring_n[-3:] = ring_n[-3:] * np.sin(cap[::-1])[:, None, None] + d * np.cos(cap[::-1])[:, None, None]
        a = along / length
        n_r = len(along)
        parent_owner = rig.joints[owner].parent
        w_owner = np.ones(n_r)
        w_start = np.zeros(n_r)
        w_end = np.zeros(n_r)
        blend = min(0.35, 1.5 * radius / length)
        if parent_owner >= 0:
            w_start = 0.5 * (1.0 - _smoothstep(a / blend))
        w_end = 0.5 * _smoothstep((a - (1.0 - blend)) / blend)
        w_owner = 1.0 - w_start - w_end
        ring_joints = np.array([owner, max(parent_owner, 0), k, 0], dtype=np.int32)
        ring_weights = np.stack([w_owner, w_start, w_end, np.zeros(n_r)], axis=1)
        verts.append(ring_pts.reshape(-1, 3))
        norms.append(ring_n.reshape(-1, 3))
        uvs.append(np.stack(np.meshgrid(np.arange(sides) / sides, a.clip(0, 1)), axis=-1).reshape(-1, 2))
        infl.append(np.tile(ring_joints, (n_r * sides, 1)))
        wts.append(np.repeat(ring_weights, sides, axis=0))
        tris.append(_ring_triangles(n_r, sides, base))
        base += n_r * sides
    if not verts:  # every bone has zero length (all joints at one place): a ball at each joint instead
        radius = 0.05 * size
        lat = np.linspace(-np.pi / 2, np.pi / 2, rings)
        circle = np.stack([np.cos(angles), np.sin(angles), np.zeros(sides)], axis=-1)  # (S, 3)
        up = np.array([0.0, 0.0, 1.0])
        normal = np.cos(lat)[:, None, None] * circle[None] + np.sin(lat)[:, None, None] * up  # (R, S, 3)
        ball_uv = np.stack(np.meshgrid(np.arange(sides) / sides, lat / np.pi + 0.5), axis=-1).reshape(-1, 2)
        for k in range(joints):
            verts.append((pos[k] + radius * normal).reshape(-1, 3))
            norms.append(normal.reshape(-1, 3))
            uvs.append(ball_uv)
            infl.append(np.tile(np.array([k, 0, 0, 0], dtype=np.int32), (rings * sides, 1)))
            wts.append(np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (rings * sides, 1)))
            tris.append(_ring_triangles(rings, sides, base))
            base += rings * sides
    world0 = np.zeros((joints, 4, 4))
    world0[:, :3, :3] = rot
    world0[:, :3, 3] = pos
    world0[:, 3, 3] = 1.0
    return CharacterMesh(
        positions=np.concatenate(verts).astype(np.float32),
        normals=np.concatenate(norms).astype(np.float32),
        uvs=np.concatenate(uvs).astype(np.float32),
        joints=np.concatenate(infl),
        weights=np.concatenate(wts).astype(np.float32),
        indices=np.concatenate(tris),
        inverse_bind=np.asarray(np.linalg.inv(world0), dtype=np.float64),
        base_color=(0.92, 0.86, 0.76, 1.0),
        name="generated",
    )
