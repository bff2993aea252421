"""The cost's quadrature: break points, nodes, weights and display cells, against hand computations."""

from __future__ import annotations

import numpy as np
import pytest

from optimo_rt.model.builtin import BUILTIN, waving
from optimo_rt.model.sampling import GAUSS_ORDER, feature_scale, piece_edges, scene_quadrature


def _key_times(scene) -> set[float]:  # type: ignore[no-untyped-def]
    out: set[float] = set()
    for j in scene.rig.joints:
        for c in j.channels:
            out |= {float(t) for t in c.keys[:, 0]}
    for h in scene.rig.ik_handles:
        for c in h.channels:
            out |= {float(t) for t in c.keys[:, 0]}
    return out


@pytest.mark.parametrize("name", sorted(BUILTIN))
def test_every_key_is_a_break_and_no_node_sits_on_one(name: str) -> None:
    scene = BUILTIN[name]()
    q = scene_quadrature(scene)
    inside = {t for t in _key_times(scene) if scene.min_frame < t < scene.max_frame}
    assert inside <= set(q.breaks.tolist())
    assert q.breaks[0] == scene.min_frame and q.breaks[-1] == scene.max_frame
    assert not np.isin(q.times, q.breaks).any()
    assert np.all(np.diff(q.times) > 0)
    # each interval between breaks holds whole pieces: its weights add up to its length
    for a, b in zip(q.breaks[:-1], q.breaks[1:], strict=True):
        on = (q.times > a) & (q.times < b)
        assert q.weights[on].sum() == pytest.approx(b - a, rel=1e-12)
        assert on.sum() % GAUSS_ORDER == 0


def test_polynomials_up_to_the_rule_s_degree_integrate_exactly() -> None:
    q = scene_quadrature(waving())
    lo, hi = q.breaks[0], q.breaks[-1]
    for degree in range(2 * GAUSS_ORDER):
        exact = (hi ** (degree + 1) - lo ** (degree + 1)) / (degree + 1)
        assert float(np.dot(q.weights, q.times**degree)) == pytest.approx(exact, rel=1e-10)


def test_refine_doubles_the_nodes() -> None:
    scene = waving()
    assert len(scene_quadrature(scene, refine=2).times) == 2 * len(scene_quadrature(scene).times)


def test_pieces_grade_towards_a_sharp_key() -> None:
    # one interval 0..12; at 0 a handle of 0.5 frame into a 12-frame gap bends over 6 * 0.25 / 12 = 0.125
    scale = feature_scale(np.array([0.5]), np.array([12.0]), 1.0 / 6.0)
    assert scale[0] == pytest.approx(0.125)
    edges = piece_edges(np.array([0.0, 12.0]), np.array([0.125, np.inf]), np.array([np.inf, np.inf]), 2.0)
    widths = np.diff(edges)
    np.testing.assert_allclose(widths[:5], [0.0625, 0.125, 0.25, 0.5, 1.0])
    assert widths.max() <= 2.0 + 1e-12 and edges[-1] == 12.0


def test_display_cells_keep_the_integral_and_show_a_spike() -> None:
    q = scene_quadrature(waving())
    ones = q.display(np.ones(len(q.times)))
    np.testing.assert_allclose(ones, 1.0)
    spike = np.zeros(len(q.times))
    k = len(q.times) // 2
    spike[k] = 1.0 / q.weights[k]  # integral 1, on one node between display samples
    shown = q.display(spike)
    cell = int(np.argmin(np.abs(q.display_times - q.times[k])))
    assert shown.argmax() == cell and shown[cell] > 0
    # cell widths (half-way to the neighbours, clipped to the range) times the means give the integral back
    edges = np.concatenate(
        [[q.breaks[0]], 0.5 * (q.display_times[1:] + q.display_times[:-1]), [q.breaks[-1]]]
    )
    assert float(np.dot(np.diff(edges), shown)) == pytest.approx(1.0, rel=1e-9)
