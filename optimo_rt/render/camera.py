"""An orbit camera: yaw and pitch about a target, distance, vertical field of view; Y up."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from optimo_rt.model.curves import FloatArray


def perspective(fov_y: float, aspect: float, near: float, far: float) -> FloatArray:
    f = 1.0 / np.tan(fov_y / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def look_at(eye: FloatArray, target: FloatArray, up: FloatArray) -> FloatArray:
    f = target - eye
    f = f / np.linalg.norm(f)
    s = np.cross(f, up)
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


@dataclass(frozen=True)
class OrbitCamera:
    target: tuple[float, float, float] = (0.0, 1.0, 0.0)
    distance: float = 4.0
    yaw: float = 0.6  # radians about +Y, 0 looks down -Z
    pitch: float = 0.25  # radians above the horizon
    fov_y: float = np.radians(40.0)

    def eye(self) -> FloatArray:
        cp = np.cos(self.pitch)
        d = np.array([np.sin(self.yaw) * cp, np.sin(self.pitch), np.cos(self.yaw) * cp])
        return np.array(self.target) + self.distance * d

    def view(self) -> FloatArray:
        return look_at(self.eye(), np.array(self.target), np.array([0.0, 1.0, 0.0]))

    def projection(self, aspect: float) -> FloatArray:
        return perspective(self.fov_y, aspect, max(self.distance * 0.01, 1e-3), self.distance * 20.0)

    def view_proj(self, aspect: float) -> FloatArray:
        return self.projection(aspect) @ self.view()

    def orbit(self, d_yaw: float, d_pitch: float) -> OrbitCamera:
        return replace(self, yaw=self.yaw + d_yaw, pitch=float(np.clip(self.pitch + d_pitch, -1.5, 1.5)))

    def zoom(self, factor: float) -> OrbitCamera:
        return replace(self, distance=max(self.distance * factor, 1e-3))

    def pan(self, dx: float, dy: float) -> OrbitCamera:
        """Move the target in the view plane by fractions of the distance."""
        v = self.view()
        move = (v[0, :3] * dx + v[1, :3] * dy) * self.distance
        t = np.array(self.target) + move
        return replace(self, target=(float(t[0]), float(t[1]), float(t[2])))

    def framed(self, points: FloatArray, margin: float = 1.05) -> OrbitCamera:
        """Look at the centre of ``points`` (N, 3) from far enough to see them all."""
        lo, hi = points.min(axis=0), points.max(axis=0)
        centre = (lo + hi) / 2.0
        radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-3)
        distance = margin * radius / np.sin(self.fov_y / 2.0)
        return replace(self, target=(float(centre[0]), float(centre[1]), float(centre[2])), distance=distance)

    def fitted(self, points: FloatArray, aspect: float, margin: float = 1.08) -> OrbitCamera:
        """Look at the centre of ``points`` (N, 3) from this camera's direction, from as near as sees
        them all in a view ``aspect`` wide per unit of height (both fields of view, each point's own
        depth: a tall figure fills the height, a wide pose the width, ``margin`` left around)."""
        lo, hi = points.min(axis=0), points.max(axis=0)
        centre = (lo + hi) / 2.0
        aimed = replace(self, target=(float(centre[0]), float(centre[1]), float(centre[2])), distance=1.0)
        v = aimed.view()[:3, :3]  # rows: right, up, backward (towards the eye)
        rel = (points - centre) @ v.T
        tan_y = float(np.tan(self.fov_y / 2.0))
        tan_x = tan_y * max(aspect, 1e-3)
        # a point at depth d - z from the eye is seen when |x| <= (d - z) tan_x and |y| <= (d - z) tan_y
        need = rel[:, 2] + margin * np.maximum(np.abs(rel[:, 0]) / tan_x, np.abs(rel[:, 1]) / tan_y)
        size = float(np.linalg.norm(hi - lo))
        distance = max(float(need.max()), 1e-3, 0.05 * size)
        return replace(aimed, distance=distance)
