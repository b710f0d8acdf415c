"""Monte Carlo figures: the Wilson interval and dispersion ellipse they draw, and the files."""
import math
import os
import warnings

import numpy as np
import pytest

from airlaunch_jax.pictures.montecarlo import (FILENAMES, covariance_ellipse, plot_monte_carlo,
                                    sill_offsets, wilson_interval)

Z = 1.959963984540054


def _wilson_textbook(s, n, z=Z):
    """Wilson (1927) in its textbook form, p = s/n (a different algebra from the module's)."""
    p = s / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2.0 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n))
    return centre - half, centre + half


# ----------------------------------------------------------------------------- wilson

def test_wilson_zero_successes_closed_form():
    # s = 0: centre = half = z^2 / (2 (n + z^2)), so lo = 0 and hi = z^2 / (n + z^2)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0
    assert hi == pytest.approx(Z * Z / (10 + Z * Z), rel=1e-12)
    assert hi == pytest.approx(0.2775, abs=5e-5)           # published table value


def test_wilson_all_successes_closed_form():
    # s = n: lo = n / (n + z^2), hi = 1
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0
    assert lo == pytest.approx(10 / (10 + Z * Z), rel=1e-12)
    assert lo == pytest.approx(0.7225, abs=5e-5)


@pytest.mark.parametrize("s, n, table", [(5, 10, (0.2366, 0.7634)), (50, 100, (0.4038, 0.5962)),
                                         (3, 17, None), (99, 100, None)])
def test_wilson_matches_textbook_formula(s, n, table):
    lo, hi = wilson_interval(s, n)
    ref_lo, ref_hi = _wilson_textbook(s, n)
    assert lo == pytest.approx(ref_lo, rel=1e-12)
    assert hi == pytest.approx(ref_hi, rel=1e-12)
    if table is not None:
        assert (lo, hi) == pytest.approx(table, abs=5e-5)
    if 2 * s == n:   # symmetric about 1/2
        assert lo + hi == pytest.approx(1.0, rel=1e-12)


def test_wilson_other_z():
    z = 1.0
    lo, hi = wilson_interval(5, 10, z=z)
    assert (lo, hi) == pytest.approx(_wilson_textbook(5, 10, z), rel=1e-12)
    lo95, hi95 = wilson_interval(5, 10)
    assert lo > lo95 and hi < hi95


def test_wilson_vectorised_and_contains_p_hat():
    n = np.array([1, 2, 5, 10, 10, 37, 100, 1000, 1000])
    s = np.array([0, 1, 5, 3, 10, 20, 1, 0, 999])
    lo, hi = wilson_interval(s, n)
    assert lo.shape == hi.shape == (9,)
    p = s / n
    assert np.all(lo <= p) and np.all(p <= hi)
    assert np.all((0.0 <= lo) & (hi <= 1.0)) and np.all(lo < hi)
    assert np.all(lo[s == 0] == 0.0) and np.all(hi[s == n] == 1.0)
    for i in range(n.size):
        lo_i, hi_i = wilson_interval(int(s[i]), int(n[i]))
        assert lo_i == pytest.approx(lo[i], abs=1e-15) and hi_i == pytest.approx(hi[i], abs=1e-15)
    for i in np.flatnonzero((s > 0) & (s < n)):
        assert (lo[i], hi[i]) == pytest.approx(_wilson_textbook(s[i], n[i]), rel=1e-12)


def test_wilson_narrows_as_n_grows():
    n = np.array([10, 40, 160, 640, 2560, 10240])
    for frac in (0.0, 0.25, 0.5, 1.0):
        lo, hi = wilson_interval(frac * n, n)
        width = hi - lo
        assert np.all(np.diff(width) < 0)
    # at p = 1/2 the half-width approaches z sqrt(p (1 - p) / n)
    lo, hi = wilson_interval(5120, 10240)
    assert 0.5 * (hi - lo) == pytest.approx(Z * math.sqrt(0.25 / 10240), rel=1e-3)


def test_wilson_rejects_impossible_counts():
    with pytest.raises(ValueError):
        wilson_interval(11, 10)
    with pytest.raises(ValueError):
        wilson_interval(-1, 10)
    lo, hi = wilson_interval(0, 0)   # no data: the whole range
    assert (lo, hi) == (0.0, 1.0)


# ----------------------------------------------------------------------------- ellipse

def _angle_diff(a, b):
    """Difference of two axis directions, modulo pi, in [-pi/2, pi/2)."""
    return (a - b + math.pi / 2) % math.pi - math.pi / 2


def test_covariance_ellipse_of_gaussian_sample():
    sd_major, sd_minor, theta = 3.0, 1.0, math.radians(30.0)
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    cov = rot @ np.diag([sd_major ** 2, sd_minor ** 2]) @ rot.T
    mean = np.array([10.0, -5.0])
    n = 20_000
    pts = np.random.default_rng(12345).multivariate_normal(mean, cov, size=n)
    center, semi, angle = covariance_ellipse(pts, 2.0)
    # sampling errors: mean sd/sqrt(n) = 0.02 m; relative sd of a sample sd 1/sqrt(2n) = 0.5 %;
    # principal angle sqrt(l1 l2 / n) / (l1 - l2) = 2.7e-3 rad. Tolerances are 5-7 of those.
    assert np.allclose(center, mean, atol=5 * sd_major / math.sqrt(n))
    assert semi[0] == pytest.approx(2.0 * sd_major, rel=0.03)
    assert semi[1] == pytest.approx(2.0 * sd_minor, rel=0.03)
    assert abs(_angle_diff(angle, theta)) < 0.02
    assert -math.pi / 2 < angle <= math.pi / 2
    _, semi3, angle3 = covariance_ellipse(pts, 3.0)
    assert np.allclose(semi3, 1.5 * semi, rtol=1e-12) and angle3 == angle


@pytest.mark.parametrize("a, b, rot_deg, expected_deg", [(5.0, 2.0, 0.0, 0.0), (2.0, 5.0, 0.0, 90.0),
                                                         (5.0, 2.0, 40.0, 40.0),
                                                         (5.0, 2.0, 120.0, -60.0)])
def test_covariance_ellipse_of_points_on_an_ellipse(a, b, rot_deg, expected_deg):
    # N equally spaced points on x = a cos t, y = b sin t have mean cos^2 = mean sin^2 = 1/2 and
    # mean cos sin = 0, so the ddof=1 covariance is diag(a^2, b^2) N / (2 (N - 1)):
    # k = sqrt(2 (N - 1) / N) gives back the semi-axes a and b exactly.
    n = 360
    t = 2.0 * math.pi * np.arange(n) / n
    local = np.stack([a * np.cos(t), b * np.sin(t)], axis=1)
    r = math.radians(rot_deg)
    rot = np.array([[math.cos(r), -math.sin(r)], [math.sin(r), math.cos(r)]])
    offset = np.array([40.0, 15.0])
    pts = local @ rot.T + offset
    center, semi, angle = covariance_ellipse(pts, math.sqrt(2.0 * (n - 1) / n))
    assert np.allclose(center, offset, atol=1e-12)
    assert np.allclose(semi, [max(a, b), min(a, b)], rtol=1e-10)
    assert abs(_angle_diff(angle, math.radians(expected_deg))) < 1e-9
    assert -math.pi / 2 < angle <= math.pi / 2


def test_covariance_ellipse_ignores_nan_rows_and_needs_two_points():
    pts = np.random.default_rng(1).normal(size=(50, 2)) * [2.0, 0.5]
    with_nan = np.vstack([pts, [[np.nan, 1.0], [2.0, np.inf]]])
    c1, s1, a1 = covariance_ellipse(pts, 1.0)
    c2, s2, a2 = covariance_ellipse(with_nan, 1.0)
    assert np.array_equal(c1, c2) and np.array_equal(s1, s2) and a1 == a2
    with pytest.raises(ValueError):
        covariance_ellipse(np.array([[1.0, 2.0], [np.nan, 0.0]]), 1.0)
    with pytest.raises(ValueError):
        covariance_ellipse(np.zeros((5, 3)), 1.0)


def test_sill_offsets_right_triangle():
    behind, below, clamped = sill_offsets(np.array([5.0, 13.0, 2.0, np.nan]),
                                          np.array([9997.0, 9988.0, 9990.0, 9990.0]), 10_000.0)
    assert np.allclose(behind[:3], [4.0, 5.0, 0.0]) and np.isnan(behind[3])
    assert np.allclose(below, [3.0, 12.0, 10.0, 10.0])
    assert clamped.tolist() == [False, False, True, False]


# ----------------------------------------------------------------------------- figures

def _synthetic(n, seed=0, nan_frac=0.1):
    rng = np.random.default_rng(seed)
    pitch = rng.normal(82.0, 5.0, n)
    clearance = rng.normal(0.6, 0.3, n)
    behind = rng.normal(40.0, 4.0, n)
    below = 15.0 + 0.5 * (behind - 40.0) + rng.normal(0.0, 2.0, n)
    metrics = dict(exit_time_s=rng.normal(3.0, 0.2, n), max_pitch_deg=pitch + 1.0,
                   max_pitch_rate_dps=rng.normal(45.0, 5.0, n),
                   ignition_time_s=rng.normal(6.5, 0.5, n), ignition_pitch_deg=pitch,
                   ignition_pitch_rate_dps=rng.normal(0.0, 0.5, n),
                   ignition_altitude_m=10_000.0 - below,
                   ignition_separation_m=np.hypot(behind, below),
                   min_ceiling_clearance_m=clearance)
    finite = rng.random(n) >= nan_frac
    for k in metrics:
        metrics[k] = np.where(finite, metrics[k], np.nan)
    metrics["finite"] = finite
    metrics["ignition_found"] = finite & (rng.random(n) > 0.05)
    success = metrics["ignition_found"] & (pitch > 75.0) & (pitch < 90.0) & (clearance > 0.2)
    inputs = {"vehicle.mass_kg": rng.normal(20_000.0, 800.0, n),
              "chute.drag_area_m2": rng.uniform(2.5, 3.5, n)}
    return metrics, success, inputs


def _check_pngs(paths, out_dir):
    assert [os.path.basename(p) for p in paths] == list(FILENAMES)
    for p in paths:
        assert os.path.dirname(os.path.abspath(p)) == os.path.abspath(out_dir)
        with open(p, "rb") as f:
            data = f.read()
        assert len(data) > 5000 and data[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_monte_carlo_writes_four_pngs(tmp_path):
    metrics, success, inputs = _synthetic(300)
    out = tmp_path / "new" / "dir"        # created by the call
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        paths = plot_monte_carlo(metrics, success, inputs, str(out), clearance_margin_m=0.2,
                                 carrier_altitude_m=10_000.0, title="synthetic")
    _check_pngs(paths, out)


def _all_failures_all_nan_metric_no_inputs():
    metrics, success, _ = _synthetic(40, seed=3, nan_frac=0.3)
    metrics["exit_time_s"] = np.full(40, np.nan)
    return metrics, np.zeros(40, bool), {}, np.full(40, 10_000.0)


def _single_sample():
    metrics, success, inputs = _synthetic(1, seed=4, nan_frac=0.0)
    return metrics, success, inputs, 10_000.0


def _nothing_finite():
    metrics, success, inputs = _synthetic(6, seed=5, nan_frac=1.0)
    return metrics, success, inputs, 10_000.0


@pytest.mark.parametrize("case", [_all_failures_all_nan_metric_no_inputs, _single_sample,
                                  _nothing_finite])
def test_plot_monte_carlo_edge_cases(tmp_path, case):
    metrics, success, inputs, alt = case()
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        paths = plot_monte_carlo(metrics, success, inputs, str(tmp_path), carrier_altitude_m=alt)
    _check_pngs(paths, tmp_path)


def test_plot_monte_carlo_rejects_bad_input(tmp_path):
    metrics, success, inputs = _synthetic(10)
    with pytest.raises(ValueError):
        plot_monte_carlo({k: v[:0] for k, v in metrics.items()}, success[:0], {}, str(tmp_path),
                         carrier_altitude_m=10_000.0)
    with pytest.raises(KeyError):
        plot_monte_carlo({k: v for k, v in metrics.items() if k != "exit_time_s"}, success,
                         inputs, str(tmp_path), carrier_altitude_m=10_000.0)
    with pytest.raises(ValueError):
        plot_monte_carlo(metrics, success[:5], inputs, str(tmp_path), carrier_altitude_m=10_000.0)
