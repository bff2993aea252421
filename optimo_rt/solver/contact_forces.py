"""The cheapest contact forces that explain a root wrench, node by node, all nodes at once.

At a node, contact point k may push with a force inside the friction pyramid inscribed in its cone
(``PYRAMID_EDGES`` edges on the cone ``|f_t| <= mu f_n``): f_k = sum_e b_ke E_e, b >= 0. With the
columns A (6, E) of the wrench each edge makes about the centre of mass (moment rows divided by the
character's height: everything in units of its weight), the forces solve

    min_b |A b - w|^2 + eps |b|^2,    b >= 0

(w: the residual root wrench in the same units; eps makes the solution unique where several force
distributions explain it). What they cannot explain, w - A b, is the residual.

Solved by a primal-dual active set (Hintermueller, Ito, Kunisch 2002) over every node together: each
step solves the free edges' normal equations through the 6 x 6 matrix A_F A_F^T + eps I (Woodbury:
as many unknowns as edges, six rows), so one step costs a few 6 x 6 solves a node, whatever the number
of contact points. A node whose active set still changes after ``MAX_STEPS`` steps (rare: the set
usually settles in 2-4) is finished by Lawson-Hanson (scipy's ``nnls``) on its own.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import nnls

from optimo_rt.model.curves import FloatArray

PYRAMID_EDGES = 8
REGULARIZATION = 1e-6  # eps, in units of the weight squared: b moves by eps / (its curvature)
MAX_STEPS = 30


def pyramid_edges(up: FloatArray, friction: float) -> FloatArray:
    """(PYRAMID_EDGES, 3): the pyramid's edges, unit normal part ``up`` plus ``friction`` times a unit
    tangent, every 45 degrees from the first tangent (``tangent_axes(up)[0]``): on the friction cone."""
    t1, t2 = tangent_axes(up)
    angle = 2.0 * np.pi * np.arange(PYRAMID_EDGES) / PYRAMID_EDGES
    return np.asarray(
        up[None, :] + friction * (np.cos(angle)[:, None] * t1[None, :] + np.sin(angle)[:, None] * t2[None, :])
    )


def tangent_axes(up: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors spanning the ground plane of normal ``up`` (unit): world x projected, if it
    is not along ``up``, else world z."""
    seed = np.array([1.0, 0.0, 0.0]) if abs(float(up[0])) < 0.9 else np.array([0.0, 0.0, 1.0])
    t1 = seed - float(seed @ up) * up
    t1 = t1 / np.linalg.norm(t1)
    return t1, np.cross(up, t1)


def wrench_columns(points: FloatArray, com: FloatArray, edges: FloatArray, height: float) -> FloatArray:
    """(N, 6, K * E): the wrench [moment / height ; force] about ``com`` (N, 3) of a unit force along
    each edge (E, 3) at each point (N, K, 3), column k * E + e."""
    lever = (points - com[:, None, :]) / height  # (N, K, 3)
    n, k = points.shape[:2]
    e = len(edges)
    force = np.broadcast_to(edges[None, None], (n, k, e, 3))
    lx, ly, lz = (lever[:, :, None, i] for i in range(3))
    fx, fy, fz = edges[:, 0], edges[:, 1], edges[:, 2]
    moment = np.stack([ly * fz - lz * fy, lz * fx - lx * fz, lx * fy - ly * fx], axis=-1)  # (N, K, E, 3)
    out = np.concatenate([moment, force], axis=3)  # (N, K, E, 6)
    return np.ascontiguousarray(out.reshape(n, k * e, 6).transpose(0, 2, 1))


def forces_on(
    a: FloatArray, w: FloatArray, free: NDArray[np.bool_], eps: float = REGULARIZATION
) -> FloatArray:
    """The minimizer of |a b - w|^2 + eps |b|^2 with b = 0 off the edges ``free`` (N, E) and no sign
    constraint on them: the NNLS solution's smooth piece where its free edges stay free (its
    derivatives are the solution's own)."""
    masked = a * free[:, None, :]
    gram = np.einsum("nre,nse->nrs", masked, a) + eps * np.eye(a.shape[1])
    y = np.linalg.solve(gram, w[:, :, None])[:, :, 0]
    return np.asarray(np.einsum("nre,nr->ne", masked, y))


def solve_contact_forces(
    a: FloatArray, w: FloatArray, usable: NDArray[np.bool_], eps: float = REGULARIZATION
) -> tuple[FloatArray, int]:
    """b (N, E) >= 0 minimizing |a b - w|^2 + eps |b|^2 per node, with b = 0 where not ``usable``
    (N, E): a (N, 6, E), w (N, 6). Also how many nodes fell back to Lawson-Hanson."""
    n, _, e = a.shape
    b = np.zeros((n, e))
    if n == 0 or e == 0:
        return b, 0
    at_w = np.einsum("nre,nr->ne", a, w)
    free = usable & (at_w > 0.0)  # the edges the wrench pulls on at b = 0
    pending = np.flatnonzero(usable.any(axis=1))
    for _ in range(MAX_STEPS):
        if not len(pending):
            break
        ap, fp = a[pending], free[pending]
        bp = forces_on(ap, w[pending], fp, eps)  # b_F = A_F^T (A_F A_F^T + eps)^-1 w, 0 elsewhere
        mu = np.einsum("nre,nr->ne", ap, np.einsum("nre,ne->nr", ap, bp) - w[pending]) + eps * bp
        mu[fp] = 0.0
        new = usable[pending] & (bp - mu > 0.0)
        b[pending] = bp
        settled = np.all(new == fp, axis=1)
        free[pending] = new
        pending = pending[~settled]
    fallbacks = len(pending)
    root = np.sqrt(eps)
    for i in pending:
        cols = np.flatnonzero(usable[i])
        stacked = np.concatenate([a[i][:, cols], root * np.eye(len(cols))])
        b[i] = 0.0
        b[i, cols] = nnls(stacked, np.concatenate([w[i], np.zeros(len(cols))]))[0]
    return np.maximum(b, 0.0), fallbacks
