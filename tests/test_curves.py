from __future__ import annotations

import numpy as np
import pytest

from optimo_rt.errors import InputError
from optimo_rt.model.curves import (
    BROKEN,
    THETA_IN,
    Channel,
    auto_tangents,
    evaluate_keys,
    full_keys,
    validate_keys,
)
from optimo_rt.model.sampling import CurveBatch


def _keys() -> np.ndarray:
    return np.array(
        [
            [0.0, 0.0, 0.3, -2.0, 3.0],
            [10.0, 1.0, -0.2, -4.0, 2.5],
            [16.0, -0.5, 0.0, -1.0, 5.0],
            [30.0, 0.2, 0.4, -6.0, 1.0],
        ]
    )


def test_curve_passes_through_keys_and_holds_outside() -> None:
    keys = _keys()
    v, d1, d2 = evaluate_keys(keys, keys[:, 0])
    np.testing.assert_allclose(v, keys[:, 1], atol=1e-12)
    v, d1, d2 = evaluate_keys(keys, np.array([-5.0, -0.1, 30.5, 100.0]))
    np.testing.assert_array_equal(v, [0.0, 0.0, 0.2, 0.2])
    np.testing.assert_array_equal(d1, 0.0)
    np.testing.assert_array_equal(d2, 0.0)


def test_handles_set_the_slope_at_a_key() -> None:
    keys = _keys()
    _, d1, _ = evaluate_keys(keys, np.array([10.0, 16.0]))  # inner keys: slope of the segment they start
    np.testing.assert_allclose(d1, np.tan(keys[1:3, 2]), atol=1e-9)


def test_analytic_derivatives_match_finite_differences() -> None:
    keys = _keys()
    t = np.linspace(0.3, 29.7, 200)
    t = t[np.min(np.abs(t[:, None] - keys[None, :, 0]), axis=1) > 0.05]  # away from the kinks at keys
    h = 1e-4
    v, d1, d2 = evaluate_keys(keys, t)
    vp, d1p, _ = evaluate_keys(keys, t + h)
    vm, d1m, _ = evaluate_keys(keys, t - h)
    np.testing.assert_allclose(d1, (vp - vm) / (2 * h), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(d2, (d1p - d1m) / (2 * h), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(d2, (vp - 2 * v + vm) / (h * h), rtol=1e-2, atol=1e-3)


def test_time_inversion_is_exact_even_for_extreme_handles() -> None:
    # handles at 2% and 90% of the gap: x(s) is steep at one end and flat in the middle
    for tf, tb in ((0.02, -0.9), (0.9, -0.9), (0.9, -0.02)):
        keys = np.array([[0.0, 0.0, 0.0, -1.0, tf * 10], [10.0, 1.0, 0.0, tb * 10, 1.0]])
        t = np.linspace(0.0, 10.0, 401)[1:-1]
        v, d1, _ = evaluate_keys(keys, t)
        assert np.all(np.isfinite(v)) and np.all(np.isfinite(d1))
        assert np.all(np.diff(v) >= -1e-12)  # flat tangents, increasing values: monotone
        # velocity is the reciprocal of x'(s)/v'(s): check with a fine finite difference
        h = 1e-6
        fd = (evaluate_keys(keys, t + h)[0] - evaluate_keys(keys, t - h)[0]) / (2 * h)
        np.testing.assert_allclose(d1, fd, rtol=1e-4, atol=1e-6)


def test_batch_matches_per_channel_evaluation() -> None:
    a = full_keys(_keys())
    a[1, THETA_IN], a[1, BROKEN] = 0.5, 1.0  # a broken key: the batch reads its in angle too
    b = full_keys(auto_tangents([2.0, 7.0, 9.0], [0.5, -0.5, 0.1], "spline"))
    c = full_keys(auto_tangents([4.0], [0.7], "flat"))
    table = np.concatenate([a, b, c])
    offsets = np.array([0, 4, 7, 8])
    times = np.linspace(-2, 32, 137)
    value, d1, d2 = CurveBatch(table, offsets, times).evaluate(table)
    for i, k in enumerate((a, b, c)):
        ev = Channel(0.0, k).evaluate(times)
        np.testing.assert_allclose(value[i], ev[0], atol=1e-12)
        np.testing.assert_allclose(d1[i], ev[1], atol=1e-12)
        np.testing.assert_allclose(d2[i], ev[2], atol=1e-10)


def test_constant_channel() -> None:
    v, d1, d2 = Channel(0.7).evaluate(np.array([0.0, 5.0]))
    np.testing.assert_array_equal(d2, 0.0)
    np.testing.assert_array_equal(v, [0.7, 0.7])
    np.testing.assert_array_equal(d1, 0.0)


@pytest.mark.parametrize(
    ("row", "expected"),
    [
        ((1, [0.0, 0.0, 0.0, -1.0, 1.0]), "increase strictly"),
        ((1, [-5.0, 0.0, 0.0, -1.0, 1.0]), "increase strictly"),
        ((0, [0.0, float("nan"), 0.0, -1.0, 1.0]), "v is not a finite number"),
        ((0, [0.0, 0.0, 0.0, 1.0, 1.0]), "t_b must be negative"),
        ((0, [0.0, 0.0, 0.0, -1.0, 0.0]), "t_f must be positive"),
        ((0, [0.0, 0.0, 2.0, -1.0, 1.0]), "theta must lie inside"),
    ],
)
def test_validation_names_the_key(row: tuple[int, list[float]], expected: str) -> None:
    keys = np.array([[0.0, 0.0, 0.0, -1.0, 1.0], [10.0, 1.0, 0.0, -1.0, 1.0]])
    keys[row[0]] = row[1]
    with pytest.raises(InputError) as e:
        validate_keys(keys, "scene.json", "joints.rot_z.curve")
    assert expected in str(e.value)
    assert f"joints.rot_z.curve[{row[0]}]" in str(e.value)
    assert str(e.value).startswith("scene.json: ")


def test_auto_tangents() -> None:
    flat = auto_tangents([0, 6, 12], [0.0, 1.0, 0.0], "flat")
    np.testing.assert_array_equal(flat[:, 2], 0.0)
    np.testing.assert_allclose(flat[:, 3], [-2.0, -2.0, -2.0])
    np.testing.assert_allclose(flat[:, 4], [2.0, 2.0, 2.0])
    spline = auto_tangents([0, 6, 12], [0.0, 1.0, 2.0], "spline")
    assert spline[1, 2] == pytest.approx(np.arctan(1.0 / 6.0))
    validate_keys(spline, "x", "y")
