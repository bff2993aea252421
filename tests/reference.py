"""An independent evaluator of the torque integral, for tests: its own Bezier evaluation, its own
Gauss-Legendre quadrature and Pinocchio's recursive Newton-Euler (a rigid-body library nobody here
wrote) on the same box bones (10 cm x 10 cm, water density, from each joint to its child).

Nothing here comes from optimo_rt's curves, sampling, cost or dynamics modules.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from optimo_rt.model.curves import Channel
from optimo_rt.model.scene import Scene

WIDTH = 0.1
DENSITY = 1000.0


def _box(pin: Any, offset: np.ndarray) -> Any:
    """Pinocchio's inertia of the box bone from a joint to its child at ``offset`` (None: no length)."""
    length = float(np.linalg.norm(offset))
    if length <= 0.0:
        return None
    mass = DENSITY * WIDTH * WIDTH * length
    d = offset / length
    # box inertia about its centre, long axis d: I = a (1 - d d^T) + b d d^T
    across = mass * (WIDTH**2 + length**2) / 12.0
    along = mass * (2 * WIDTH**2) / 12.0
    inertia = across * (np.eye(3) - np.outer(d, d)) + along * np.outer(d, d)
    return pin.Inertia(mass, offset / 2.0, inertia)


def bezier(channel: Channel, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Value, d/dt and d2/dt2 (per frame) from the Bernstein form, s found by bisection."""
    t = np.asarray(t, dtype=np.float64)
    if not channel.animated:
        return np.full_like(t, channel.value), np.zeros_like(t), np.zeros_like(t)
    k = channel.keys
    v = np.where(t <= k[0, 0], k[0, 1], k[-1, 1]).astype(np.float64)
    d1, d2 = np.zeros_like(t), np.zeros_like(t)
    for i in range(len(k) - 1):
        (t0, v0, th0, _, tf), (t1, v1, th1, tb, _) = k[i, :5], k[i + 1, :5]
        if k[i + 1, 6]:  # broken tangents: the next key's in side has its own angle (column 5)
            th1 = k[i + 1, 5]
        px = np.array([t0, t0 + tf, t1 + tb, t1])
        pv = np.array([v0, v0 + tf * np.tan(th0), v1 + tb * np.tan(th1), v1])
        on = (t > t0) & (t < t1)
        if not on.any():
            continue
        target = t[on]
        lo, hi = np.zeros_like(target), np.ones_like(target)
        for _ in range(80):
            s = 0.5 * (lo + hi)
            x = (
                ((1 - s) ** 3) * px[0]
                + 3 * s * (1 - s) ** 2 * px[1]
                + 3 * s * s * (1 - s) * px[2]
                + s**3 * px[3]
            )
            below = x < target
            lo, hi = np.where(below, s, lo), np.where(below, hi, s)
        s = 0.5 * (lo + hi)

        def d(p: np.ndarray, s: np.ndarray = s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            b = (1 - s) ** 3 * p[0] + 3 * s * (1 - s) ** 2 * p[1] + 3 * s * s * (1 - s) * p[2] + s**3 * p[3]
            b1 = 3 * ((1 - s) ** 2 * (p[1] - p[0]) + 2 * s * (1 - s) * (p[2] - p[1]) + s * s * (p[3] - p[2]))
            b2 = 6 * ((1 - s) * (p[2] - 2 * p[1] + p[0]) + s * (p[3] - 2 * p[2] + p[1]))
            return b, b1, b2

        _, x1, x2 = d(px)
        vv, v1_, v2_ = d(pv)
        v[on] = vv
        d1[on] = v1_ / x1
        d2[on] = (v2_ * x1 - v1_ * x2) / x1**3
    return v, d1, d2


class PinocchioRig:
    """The scene's rig as a Pinocchio model: three revolute joints z, y, x per joint with children."""

    def __init__(self, scene: Scene) -> None:
        import pinocchio as pin

        rig = scene.rig
        mpu = scene.settings.meters_per_unit
        self.model = pin.Model()
        self.model.gravity.linear = np.array(scene.settings.gravity, dtype=np.float64)
        last: dict[int, int] = {}  # our joint -> its x hinge in Pinocchio
        self.order: list[tuple[int, int]] = []  # (joint, axis) of each Pinocchio q entry
        offsets = np.array([j.offset for j in rig.joints], dtype=np.float64) * mpu
        parents = [j.parent for j in rig.joints]
        kids = {i: [k for k, p in enumerate(parents) if p == i] for i in range(len(rig.joints))}
        # depth first: Pinocchio's derivative algorithms take a subtree's joints to be consecutive
        depth_first: list[int] = []
        stack = [i for i in reversed(range(len(parents))) if parents[i] < 0]
        while stack:
            i = stack.pop()
            depth_first.append(i)
            stack.extend(reversed(kids[i]))
        for i in depth_first:
            j = rig.joints[i]
            if not kids[i]:
                continue
            parent_id = last[j.parent] if j.parent >= 0 else 0
            place = pin.SE3(np.eye(3), offsets[i])
            for axis, jm in ((2, pin.JointModelRZ()), (1, pin.JointModelRY()), (0, pin.JointModelRX())):
                parent_id = self.model.addJoint(parent_id, jm, place, f"{j.name}_{axis}")
                place = pin.SE3.Identity()
                self.order.append((i, axis))
            last[i] = parent_id
            for k in kids[i]:
                box = _box(pin, offsets[k])
                if box is not None:
                    self.model.appendBodyToJoint(parent_id, box, pin.SE3.Identity())
        self.data = self.model.createData()
        self.pin = pin

    def torques(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """RNEA per sample; q, v, a (N, J, 3) in rad, rad/s, rad/s^2; torques (N, nq) in ``order``."""
        idx = tuple(np.array(self.order).T)
        out = np.empty((len(q), len(self.order)))
        for s in range(len(q)):
            out[s] = self.pin.rnea(self.model, self.data, q[s][idx], v[s][idx], a[s][idx])
        return out


def motion(scene: Scene, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Angles, velocities and accelerations (N, J, 3) in SI units at frames t (FK rigs only)."""
    spf = scene.seconds_per_frame
    n, joints = len(t), len(scene.rig.joints)
    q, v, a = np.zeros((n, joints, 3)), np.zeros((n, joints, 3)), np.zeros((n, joints, 3))
    for i, j in enumerate(scene.rig.joints):
        for axis, c in enumerate(j.channels):
            q[:, i, axis], d1, d2 = bezier(c, t)
            v[:, i, axis], a[:, i, axis] = d1 / spf, d2 / spf**2
    return q, v, a


def torque_integral(scene: Scene, nodes: int = 16, piece: float = 0.25) -> float:
    """sum_j |tau_j|^2 integrated over [min_frame, max_frame] in N^2 m^2 s: Gauss-Legendre on pieces
    of at most ``piece`` frames between all key times."""
    times = [scene.min_frame, scene.max_frame]
    for j in scene.rig.joints:
        for c in j.channels:
            times += [float(x) for x in c.keys[:, 0] if scene.min_frame < x < scene.max_frame]
    edges = np.array(sorted(set(times)))
    x, w = np.polynomial.legendre.leggauss(nodes)
    ts, ws = [], []
    for a, b in itertools.pairwise(edges):
        cuts = np.linspace(a, b, int(np.ceil((b - a) / piece)) + 1)
        for lo, hi in itertools.pairwise(cuts):
            ts.append(lo + (hi - lo) * (x + 1) / 2)
            ws.append(w * (hi - lo) / 2)
    t, wt = np.concatenate(ts), np.concatenate(ws)
    tau = PinocchioRig(scene).torques(*motion(scene, t))
    return float(np.dot(wt * scene.seconds_per_frame, (tau * tau).sum(axis=1)))


def _euler(angles: np.ndarray) -> np.ndarray:
    """Rz(z) Ry(y) Rx(x) for one (x, y, z) triple, written out here."""
    x, y, z = angles
    rx = np.array([[1, 0, 0], [0, np.cos(x), -np.sin(x)], [0, np.sin(x), np.cos(x)]])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rz = np.array([[np.cos(z), -np.sin(z), 0], [np.sin(z), np.cos(z), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _axis(k: int) -> np.ndarray:
    return np.eye(3)[k]


def angular_motion(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """R, omega and alpha (in the parent's frame) of R = Rz Ry Rx with Euler angles q (x, y, z), their
    rates v and accelerations a: omega = z' e_z + y' Rz e_y + x' Rz Ry e_x, differentiated by hand."""
    x, y, z = q
    rz, rzy = _euler(np.array([0, 0, z])), _euler(np.array([0, y, z]))
    ey, ex = rz @ _axis(1), rzy @ _axis(0)
    w_z = v[2] * _axis(2)
    w_zy = w_z + v[1] * ey
    omega = w_zy + v[0] * ex
    alpha = a[2] * _axis(2) + a[1] * ey + v[1] * np.cross(w_z, ey) + a[0] * ex + v[0] * np.cross(w_zy, ex)
    return _euler(np.array([x, y, z])), omega, alpha


def translation_motion(scene: Scene, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions in the parent's frame (offset where a joint has no translation channels), velocities
    and accelerations (N, J, 3) in SI units at frames t, from this module's own Bezier evaluation."""
    spf, mpu = scene.seconds_per_frame, scene.settings.meters_per_unit
    n, joints = len(t), len(scene.rig.joints)
    p, v, a = np.zeros((n, joints, 3)), np.zeros((n, joints, 3)), np.zeros((n, joints, 3))
    for i, j in enumerate(scene.rig.joints):
        p[:, i] = np.array(j.offset) * mpu
        for axis, c in enumerate(j.translation or ()):
            value, d1, d2 = bezier(c, t)
            p[:, i, axis], v[:, i, axis], a[:, i, axis] = value * mpu, d1 * mpu / spf, d2 * mpu / spf**2
    return p, v, a


class PinocchioFreeFlyer:
    """The subtree of joint ``body`` as a Pinocchio model with a ``JointModelFreeFlyer`` root (placed at
    the still parent's world frame, from this module's own FK), three prismatic joints (x, y, z in the
    parent's frame) for each joint of ``slides`` below it, then three revolute joints z, y, x per joint
    with children, and the same box bones as :class:`PinocchioRig`. ``held``: the free flyer stays at
    the joint's offset (a fixed root) whatever its translation channels say."""

    def __init__(self, scene: Scene, body: int, slides: frozenset[int], held: bool = False) -> None:
        import pinocchio as pin

        rig = scene.rig
        mpu = scene.settings.meters_per_unit
        self.scene, self.body, self.slides, self.held, self.pin = scene, body, slides, held, pin
        self.model = pin.Model()
        self.model.gravity.linear = np.array(scene.settings.gravity, dtype=np.float64)
        offsets = np.array([j.offset for j in rig.joints], dtype=np.float64) * mpu
        parents = [j.parent for j in rig.joints]
        kids = {i: [k for k, p in enumerate(parents) if p == i] for i in range(len(rig.joints))}
        # the still ancestors' world frame (their channels hold values)
        chain, k = [], parents[body]
        while k >= 0:
            chain.append(k)
            k = parents[k]
        rot, pos = np.eye(3), np.zeros(3)
        for k in reversed(chain):
            pos = pos + rot @ offsets[k]
            still = [c.value if not c.animated else c.keys[0, 1] for c in rig.joints[k].channels]
            rot = rot @ _euler(np.array(still))
        self.parent_frame = (rot, pos)
        ff = self.model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3(rot, pos), "free_flyer")
        self.prismatic: list[tuple[int, int, int, int]] = []  # (q index, v index, joint, axis)
        self.revolute: list[tuple[int, int, int, int]] = []
        last = {body: ff}
        stack = [body]
        while stack:
            i = stack.pop()
            if i != body:
                parent_id = last[parents[i]]
                place = pin.SE3(np.eye(3), offsets[i])
                if i in slides:
                    sliding = ((0, pin.JointModelPX()), (1, pin.JointModelPY()), (2, pin.JointModelPZ()))
                    for axis, jm in sliding:
                        parent_id = self.model.addJoint(parent_id, jm, place, f"{i}_p{axis}")
                        place = pin.SE3.Identity()
                        self.prismatic.append((self._q(parent_id), self._v(parent_id), i, axis))
                for axis, jm in ((2, pin.JointModelRZ()), (1, pin.JointModelRY()), (0, pin.JointModelRX())):
                    parent_id = self.model.addJoint(parent_id, jm, place, f"{i}_{axis}")
                    place = pin.SE3.Identity()
                    self.revolute.append((self._q(parent_id), self._v(parent_id), i, axis))
                last[i] = parent_id
            for k in kids[i]:
                box = _box(pin, offsets[k])
                if box is not None:
                    self.model.appendBodyToJoint(last[i], box, pin.SE3.Identity())
            stack.extend(k for k in reversed(kids[i]) if kids[k])
        self.data = self.model.createData()
        self.mass = float(pin.computeTotalMass(self.model))

    def _q(self, joint_id: int) -> int:
        return int(self.model.joints[joint_id].idx_q)

    def _v(self, joint_id: int) -> int:
        return int(self.model.joints[joint_id].idx_v)

    def states(self, t: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Pinocchio's (q, v, a) at frames t, from this module's own sampling of the curves."""
        pin, model = self.pin, self.model
        mpu = self.scene.settings.meters_per_unit
        angles, rates, accels = motion(self.scene, t)
        place, speed, accel = translation_motion(self.scene, t)
        if self.held:
            speed[:, self.body], accel[:, self.body] = 0.0, 0.0
            place[:, self.body] = np.array(self.scene.rig.joints[self.body].offset) * mpu
        rest = np.array([j.offset for j in self.scene.rig.joints]) * mpu
        out = []
        for s in range(len(t)):
            q, v, a = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
            b = self.body
            r, omega, alpha = angular_motion(angles[s, b], rates[s, b], accels[s, b])
            pd, pdd = speed[s, b], accel[s, b]
            w_local, v_local = r.T @ omega, r.T @ pd
            q[:3] = place[s, b]
            q[3:7] = pin.Quaternion(r).coeffs()
            v[:3], v[3:6] = v_local, w_local
            a[:3], a[3:6] = r.T @ pdd - np.cross(w_local, v_local), r.T @ alpha
            for iq, iv, i, axis in self.prismatic:
                q[iq] = place[s, i, axis] - rest[i, axis]
                v[iv], a[iv] = speed[s, i, axis], accel[s, i, axis]
            for iq, iv, i, axis in self.revolute:
                q[iq], v[iv], a[iv] = angles[s, i, axis], rates[s, i, axis], accels[s, i, axis]
            out.append((q, v, a))
        return out

    def joint_torques(self, t: np.ndarray) -> np.ndarray:
        """(N, R) the revolute joints' torques (``self.revolute``'s order) of the free-floating body at
        frames t: ``pin.rnea`` with the free flyer's wrench whatever it needs (nothing holds it)."""
        pin, model, data = self.pin, self.model, self.data
        out = np.empty((len(t), len(self.revolute)))
        for s, (q, v, a) in enumerate(self.states(t)):
            tau = pin.rnea(model, data, q, v, a)
            out[s] = [tau[iv] for _, iv, _, _ in self.revolute]
        return out

    def wrench(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Torque about the centre of mass, force (world axes) and the centre of mass, each (N, 3), at
        frames t: [dL_G/dt ; m c''] from ``computeCentroidalMomentumTimeVariation``, less m g."""
        pin, model, data = self.pin, self.model, self.data
        g = np.array(self.scene.settings.gravity)
        out_t, out_f, out_c = np.empty((len(t), 3)), np.empty((len(t), 3)), np.empty((len(t), 3))
        for s, (q, v, a) in enumerate(self.states(t)):
            pin.computeCentroidalMomentumTimeVariation(model, data, q, v, a)
            pin.centerOfMass(model, data, q)
            out_t[s] = data.dhg.angular
            out_f[s] = data.dhg.linear - self.mass * g
            out_c[s] = data.com[0]
        return out_t, out_f, out_c
