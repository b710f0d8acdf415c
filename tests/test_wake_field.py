"""The fitted wake: the spline against closed forms, its smoothness across knots, the centre
plane and the box's edge, the fit against known data, the table loader's refusals, and the
wake as a PyTree in the scenario (jit, vmap, grad, two wakes in one process, TOML)."""
import dataclasses
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.io.scenario_toml import scenario_to_toml
from airlaunch_jax.physics import frames, wake
from airlaunch_jax.physics.wake_field import (FittedWake, air_velocity, bspline_weights, natural_spline_weights,
                                             node_coordinate, softplus, spatial_spline, spline_field, uniform_stretch)
from airlaunch_jax.wake.fit import (WakeTableError, fit_wake, load_fitted_wake, load_wake_table, save_fitted_wake,
                                    table_from_grid)

jax.config.update("jax_enable_x64", True)

BASE = aj.default_scenario()


def _linear_wake(pitches=(3.0, 5.0, 8.0)):
    """Coefficients sampled from fields linear in position (v odd in y): a cubic B-spline
    reproduces them exactly (de Boor, ch. IX)."""
    origin, spacing, n = np.array([-10.0, 0.0, -6.0]), np.array([2.0, 1.0, 1.5]), (12, 6, 9)
    X, Y, Z = np.meshgrid(*[origin[a] + spacing[a] * np.arange(n[a]) for a in range(3)], indexing="ij")
    coef = np.zeros((len(pitches), *n, 3))
    for k, p in enumerate(pitches):
        coef[k, ..., 0] = -1.0 + 0.01 * X + 0.02 * Z + 0.001 * p
        coef[k, ..., 1] = 0.03 * Y
        coef[k, ..., 2] = 0.1 - 0.005 * X + 0.002 * p * Z
    lo, hi = origin + 2.0 * spacing, origin + (np.array(n) - 3) * spacing
    lo[1] = 0.0
    return FittedWake(jnp.asarray(coef), jnp.asarray(pitches), jnp.asarray(origin), jnp.asarray(spacing),
                      uniform_stretch(jnp.asarray(spacing)), jnp.asarray(lo), jnp.asarray(hi), jnp.asarray(1.5),
                      name="linear")


def _exact(points, p):
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    return np.column_stack([-1.0 + 0.01 * x + 0.02 * z + 0.001 * p, 0.03 * y, 0.1 - 0.005 * x + 0.002 * p * z])


def test_the_spline_reproduces_linear_fields_on_both_sides_of_the_centre_plane():
    w = _linear_wake()
    rng = np.random.default_rng(1)
    pts = rng.uniform([-6.0, -3.5, -3.0], [12.0, 3.5, 4.5], (200, 3))
    f = jax.jit(spline_field)
    for p in (3.0, 4.2, 5.0, 7.9):
        got = np.asarray(f(w, jnp.asarray(pts), p))
        np.testing.assert_allclose(got, _exact(pts, p), atol=1e-12)


def test_natural_spline_weights_interpolate_and_reproduce_lines():
    nodes = jnp.asarray([2.0, 3.0, 4.0, 5.0, 6.5, 8.0])
    eye = np.eye(6)
    for j, a in enumerate(np.asarray(nodes)):
        np.testing.assert_allclose(np.asarray(natural_spline_weights(nodes, a)), eye[j], atol=1e-12)
    for a in (2.3, 4.99, 6.0, 7.7):
        wts = np.asarray(natural_spline_weights(nodes, a))
        assert wts.sum() == pytest.approx(1.0, abs=1e-12)
        assert wts @ (3.0 - 0.5 * np.asarray(nodes)) == pytest.approx(3.0 - 0.5 * a, abs=1e-12)
    # C1 at an interior node: the left and right slopes of a curved spline agree
    ys = jnp.asarray([0.0, 1.0, 0.5, 2.0, -1.0, 0.3])
    s = lambda a: natural_spline_weights(nodes, a) @ ys
    left, right = jax.grad(s)(5.0 - 1e-9), jax.grad(s)(5.0 + 1e-9)
    assert float(left) == pytest.approx(float(right), rel=1e-6)


def _fd_line(fn, x0, direction, h=1e-5):
    return (fn(x0 + h * direction) - fn(x0 - h * direction)) / (2 * h)


def test_gradient_is_finite_and_continuous_across_knots_the_centre_plane_and_the_box_edge():
    w = _linear_wake()
    # make it curved, so that a kink would show: add a bump to u's coefficients
    coef = np.array(w.coefficients)
    coef[..., 4:8, 1:4, 3:6, 0] += 0.3
    w = dataclasses.replace(w, coefficients=jnp.asarray(coef))
    carrier = BASE.carrier
    extra = jnp.zeros((1, 3))
    u = lambda pt: air_velocity(w, pt[None, :], carrier, extra)[0, 0]
    u = jax.jit(u)
    du = jax.jit(jax.grad(u))
    lo, hi = np.asarray(w.box_lo_m), np.asarray(w.box_hi_m)
    crossings = [np.array([lo[0], 0.3, 0.2]),                    # the box's aft face (blend starts)
                 np.array([lo[0] + 1.5, 0.3, 0.2]),              # the blend band's inner edge
                 np.array([-4.0, 0.3, 0.2]),                     # a knot line in x
                 np.array([1.0, 0.0, 0.2]),                      # the centre plane
                 np.array([1.0, 0.3, hi[2]])]                    # the top face
    dirs = [np.eye(3)[0], np.eye(3)[0], np.eye(3)[0], np.eye(3)[1], np.eye(3)[2]]
    for x0, d in zip(crossings, dirs):
        g_minus = np.asarray(du(jnp.asarray(x0 - 1e-7 * d)))
        g_plus = np.asarray(du(jnp.asarray(x0 + 1e-7 * d)))
        assert np.all(np.isfinite(g_minus)) and np.all(np.isfinite(g_plus))
        np.testing.assert_allclose(g_minus, g_plus, atol=1e-5 * (1 + np.abs(g_plus).max()))
        fd = float(_fd_line(u, jnp.asarray(x0 + 0.01 * d), jnp.asarray(d)))
        assert float(du(jnp.asarray(x0 + 0.01 * d)) @ d) == pytest.approx(fd, rel=1e-5, abs=1e-7)


def test_outside_the_box_the_wake_is_free_stream_plus_downwash():
    w = _linear_wake()
    pts = jnp.asarray([[-40.0, 0.0, -30.0], [0.0, 20.0, 0.0], [30.0, 1.0, 1.0]])
    extra = jnp.asarray(np.random.default_rng(0).normal(0, 3, (3, 3)))
    got = air_velocity(w, pts, BASE.carrier, extra)
    np.testing.assert_allclose(np.asarray(got), np.asarray(frames.free_stream(BASE.carrier)[None] + extra),
                               atol=1e-12)


def _curved_wake():
    w = _linear_wake()
    coef = np.array(w.coefficients)
    coef += 0.05 * np.random.default_rng(4).normal(size=coef.shape)
    coef[:, :, 0, :, 1] = 0.0                                   # v odd in y: zero on the centre plane
    return dataclasses.replace(w, coefficients=jnp.asarray(coef))


def test_softplus_is_logaddexp_without_overflow_and_its_slope_is_the_logistic():
    u = jnp.concatenate([jnp.linspace(-40.0, 40.0, 2001), jnp.asarray([-1e3, -700.0, 0.0, 700.0, 1e3])])
    np.testing.assert_allclose(np.asarray(softplus(u)), np.asarray(jnp.logaddexp(0.0, u)), rtol=1e-15, atol=1e-300)
    slope = jax.vmap(jax.grad(softplus))(u)
    np.testing.assert_allclose(np.asarray(slope), np.asarray(jax.nn.sigmoid(u)), rtol=1e-14, atol=1e-300)
    curv = jax.vmap(jax.grad(jax.grad(softplus)))(u)
    np.testing.assert_allclose(np.asarray(curv), np.asarray(jax.nn.sigmoid(u) * jax.nn.sigmoid(-u)), rtol=1e-10,
                               atol=1e-300)
    assert float(jax.grad(softplus)(0.0)) == 0.5 and float(jax.grad(jax.grad(softplus))(0.0)) == 0.25
    assert np.all(np.isfinite(np.asarray(slope))) and np.all(np.isfinite(np.asarray(curv)))


def test_the_spline_sum_equals_the_tensor_contraction_for_every_set_and_for_each_points_own_set():
    w = _curved_wake()
    rng = np.random.default_rng(6)
    pts = jnp.asarray(rng.uniform([-8.0, -3.5, -3.0], [12.0, 3.5, 4.5], (300, 3)))
    # the contraction written with the basis alone, independent of spatial_spline's indexing
    coef = np.asarray(w.coefficients)
    t = np.asarray(node_coordinate(jnp.abs(pts) * jnp.asarray([0.0, 1.0, 0.0]) + pts * jnp.asarray([1.0, 0.0, 1.0]),
                                   w.origin_m, w.spacing_m, w.stretch))
    ref = np.zeros((coef.shape[0], pts.shape[0], 3))
    nx, ny, nz = coef.shape[1:4]
    for n in range(pts.shape[0]):
        # the cell, clamped so that its four nodes exist (beyond the grid the last cubic continues)
        i = np.clip(np.floor(t[n]), [1, 0, 1], [nx - 3, ny - 3, nz - 3]).astype(int)
        wts = [np.asarray(bspline_weights(jnp.asarray(t[n, a] - i[a]))) for a in range(3)]
        for a in range(4):
            for b in range(4):
                jy = i[1] - 1 + b
                par = np.array([1.0, np.sign(jy) * np.sign(float(pts[n, 1]) or 1.0), 1.0])
                for c in range(4):
                    ref[:, n] += coef[:, i[0] - 1 + a, abs(jy), i[2] - 1 + c] * par * wts[0][a] * wts[1][b] * wts[2][c]
    got = np.asarray(spatial_spline(w.coefficients, pts, w.origin_m, w.spacing_m, w.stretch))
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-13)
    sets = jnp.asarray(rng.integers(0, coef.shape[0], pts.shape[0]), jnp.int32)
    own = np.asarray(spatial_spline(w.coefficients, pts, w.origin_m, w.spacing_m, w.stretch, sets=sets))
    np.testing.assert_allclose(own, ref[np.asarray(sets), np.arange(pts.shape[0])], rtol=1e-12, atol=1e-13)


def _analytic_table(pitches=(3.0, 5.0, 8.0)):
    """The analytic wake's shielding field sampled on a grid: data with a known answer."""
    x, y, z = np.arange(-12.0, 14.0, 1.0), np.arange(0.0, 5.0, 0.5), np.arange(-5.0, 6.0, 0.75)
    X, Y, Z = np.meshgrid(x, y, z, indexing="ij")
    pts = jnp.asarray(np.column_stack([X.ravel(), Y.ravel(), Z.ravel()]))
    fields = []
    for p in pitches:
        c = dataclasses.replace(BASE.carrier, pitch_deg=p)
        f = wake.shield_factor(pts, BASE.hold, BASE.aero)[:, None] * frames.free_stream(c)[None] / c.speed_mps
        fields.append(np.asarray(f).reshape(X.shape + (3,)))
    fields = np.array(fields)
    return table_from_grid(x, y, z, np.array(pitches), fields[..., 0], fields[..., 1], fields[..., 2])


@pytest.fixture(scope="module")
def fitted():
    return fit_wake(_analytic_table(), spacing_m=(1.5, 1.0, 1.0), max_steps=40, patience=10, progress=False)


def test_fit_to_known_data_is_within_two_percent_of_the_free_stream(fitted):
    w, report = fitted
    assert report.validation_rms < 0.02 and report.train_rms < 0.02
    assert report.n_validation > 0.15 * (report.n_train + report.n_validation)
    assert set(report.validation_rms_by_pitch) == {3.0, 5.0, 8.0}
    # between the tabulated angles: the analytic field at 6.5 deg, never shown to the fit
    x = np.random.default_rng(2).uniform([-8.0, -3.0, -3.0], [10.0, 3.0, 3.0], (400, 3))
    c = dataclasses.replace(BASE.carrier, pitch_deg=6.5)
    exact = wake.shield_factor(jnp.asarray(x), BASE.hold, BASE.aero)[:, None] * frames.free_stream(c)[None] / c.speed_mps
    err = np.asarray(spline_field(w, jnp.asarray(x), 6.5)) - np.asarray(exact)
    assert np.sqrt(np.mean(np.sum(err * err, -1))) < 0.02


def test_a_fitted_wake_rides_in_the_scenario_under_jit_vmap_and_grad(fitted, tmp_path):
    w, report = fitted
    path = str(tmp_path / "fit.npz")
    save_fitted_wake(w, path, report)
    loaded = load_fitted_wake(path, name="fit.npz")
    s_fit = dataclasses.replace(BASE, aero=dataclasses.replace(BASE.aero, wake=loaded))
    s_half = dataclasses.replace(BASE, aero=dataclasses.replace(
        BASE.aero, wake=dataclasses.replace(loaded, coefficients=0.5 * loaded.coefficients)))
    pts = jnp.asarray([[5.0, 0.5, 1.0], [-3.0, -1.0, -2.0]])
    f = jax.jit(wake.wake_velocity)
    a, b = np.asarray(f(s_fit, pts)), np.asarray(f(s_half, pts))
    assert not np.allclose(a, b)                       # two wakes in one process, two answers
    np.testing.assert_array_equal(np.asarray(f(s_fit, pts)), a)
    np.testing.assert_allclose(a, np.asarray(wake.wake_velocity(s_fit, pts)), rtol=1e-12)
    both = jax.tree_util.tree_map(lambda x, y: jnp.stack([x, y]), s_fit, s_half)
    vm = np.asarray(jax.vmap(wake.wake_velocity, in_axes=(0, None))(both, pts))
    np.testing.assert_allclose(vm, np.stack([a, b]), rtol=1e-12)
    # grad with respect to the coefficients against a finite difference on one of them
    g = jax.grad(lambda c: wake.wake_velocity(dataclasses.replace(s_fit, aero=dataclasses.replace(
        s_fit.aero, wake=dataclasses.replace(loaded, coefficients=c))), pts)[0, 0])(loaded.coefficients)
    j = np.unravel_index(np.argmax(np.abs(np.asarray(g))), g.shape)
    h = 1e-6
    bump = lambda s: dataclasses.replace(s_fit, aero=dataclasses.replace(s_fit.aero, wake=dataclasses.replace(
        loaded, coefficients=loaded.coefficients.at[j].add(s))))
    fd = (float(wake.wake_velocity(bump(h), pts)[0, 0]) - float(wake.wake_velocity(bump(-h), pts)[0, 0])) / (2 * h)
    assert float(g[j]) == pytest.approx(fd, rel=1e-6)
    # a scenario file names the fit; outside its angles the pitch is refused
    text = scenario_to_toml(s_fit)
    assert 'wake = "fit.npz"' in text
    scen = tmp_path / "s.toml"
    scen.write_text(text)
    again = aj.load_scenario(scen)
    np.testing.assert_allclose(np.asarray(again.aero.wake.coefficients), np.asarray(loaded.coefficients))
    with pytest.raises(aj.ScenarioError, match=r"carrier.pitch_deg = 9.0 is outside the allowed range \[3, 8\]"):
        aj.validate(dataclasses.replace(s_fit, carrier=dataclasses.replace(s_fit.carrier, pitch_deg=9.0)))
    scen.write_text(text.replace('wake = "fit.npz"', 'wake = "missing.npz"'))
    with pytest.raises(aj.ScenarioError, match="aero.wake: no fitted wake file 'missing.npz'"):
        aj.load_scenario(scen)


def _write(path, header, rows):
    with open(path, "w") as f:
        f.write("# a flow-field table\n" + ",".join(header) + "\n")
        for r in rows:
            f.write(",".join(str(v) for v in r) + "\n")
    return path


def _grid_rows(n=5, pitch=5.0):
    g = np.arange(n, dtype=float)
    return [[x, y, z, pitch, -0.99, 0.0, 0.08] for x in g for y in g for z in g]


HEADER = ["x_m", "y_m", "z_m", "pitch_deg", "u_over_v", "v_over_v", "w_over_v"]


@pytest.mark.parametrize("edit, words", [
    (lambda h, r: (h[:-1], [x[:-1] for x in r]), "missing column(s) w_over_v"),
    (lambda h, r: (h, r[:3] + [r[3][:4] + ["nan", 0.0, 0.1]] + r[4:]), "column u_over_v is not finite"),
    (lambda h, r: (h, r + [r[7]]), "duplicate point x_m=0, y_m=1, z_m=2 at pitch_deg=5"),
    (lambda h, r: (h, r[:40]), "pitch_deg=5 has 40 points; at least 64"),
    (lambda h, r: (h, [x[:1] + ["abc"] + x[2:] if i == 2 else x for i, x in enumerate(r)]),
     "data row 3, column y_m: expected a number, got 'abc'"),
    (lambda h, r: (h + ["x_m"], [x + [0.0] for x in r]), "column(s) x_m appear more than once"),
])
def test_broken_tables_are_refused_naming_the_problem(tmp_path, edit, words):
    header, rows = edit(list(HEADER), _grid_rows())
    path = _write(tmp_path / "t.csv", header, rows)
    with pytest.raises(WakeTableError) as e:
        load_wake_table(path)
    assert words in str(e.value)


def test_a_table_in_metres_per_second_and_folded_negative_y(tmp_path):
    rows = [[x, y, z, 4.0, -200.0, 3.0 * y, 10.0, 200.0] for x in range(5) for y in (-2, -1, 1, 2) for z in range(5)]
    path = _write(tmp_path / "t.csv", ["x_m", "y_m", "z_m", "pitch_deg", "u_mps", "v_mps", "w_mps",
                                       "free_stream_mps"], rows)
    with pytest.raises(WakeTableError, match="duplicate point"):      # y = -1 and y = 1 fold onto each other
        load_wake_table(path)
    rows = [[x, y, z, 4.0, -200.0, 3.0 * y, 10.0, 200.0] for x in range(5) for y in (-2, -1, 0, 3, 4) for z in range(5)]
    t = load_wake_table(_write(tmp_path / "u.csv", ["x_m", "y_m", "z_m", "pitch_deg", "u_mps", "v_mps", "w_mps",
                                                     "free_stream_mps"], rows))
    assert np.all(t.points_m[:, 1] >= 0) and np.allclose(t.velocity_over_v[:, 0], -1.0)
    assert np.allclose(t.velocity_over_v[:, 1], 3.0 * t.points_m[:, 1] / 200.0)   # v flips with y


def test_the_stretched_node_coordinate_is_monotone_smooth_and_odd_in_y():
    origin, h = jnp.asarray([-50.0, 0.0, -40.0]), jnp.asarray([3.0, 1.0, 2.5])
    stretch = jnp.asarray([[1.0, 0.5, 0.5], [-12.0, -3.0, -3.0], [27.0, 3.0, 6.5], [1.5, 0.5, 1.25]])
    x = jnp.stack([jnp.linspace(-50.0, 27.0, 2001), jnp.linspace(-8.0, 8.0, 2001), jnp.linspace(-40.0, 8.0, 2001)], -1)
    t = np.asarray(node_coordinate(x, origin, h, stretch))
    slope = np.diff(t, axis=0) / np.diff(np.asarray(x), axis=0)
    assert np.all(slope > 0)
    assert slope[0, 0] == pytest.approx(1 / 3.0, rel=1e-3) and slope[1500, 0] == pytest.approx(1.0, rel=1e-3)
    ty = np.asarray(node_coordinate(jnp.stack([x[:, 0], -x[:, 1], x[:, 2]], -1), origin, h, stretch))[:, 1]
    np.testing.assert_allclose(ty, -t[:, 1], atol=1e-12)


def test_the_shipped_cfd_fit_matches_its_dataset_and_loads_by_name(tmp_path):
    from airlaunch_jax.physics.wake_field import spatial_spline
    from airlaunch_jax.wake.fit import fitted_wake_meta, shipped_wake, table_from_dataset, SHIPPED_FIT
    w = shipped_wake()
    report = fitted_wake_meta(SHIPPED_FIT)["report"]
    assert report["validation_rms"] < 0.02
    data = os.path.join(os.path.dirname(SHIPPED_FIT), "wake_cfd.npz")
    t = table_from_dataset(data)
    rows = np.random.default_rng(5).choice(t.n, 4000, replace=False)       # any points, held out or not
    sets = jnp.asarray(np.searchsorted(np.asarray(w.pitch_deg), t.pitch_deg[rows]), jnp.int32)
    f = spatial_spline(w.coefficients, jnp.asarray(t.points_m[rows]), w.origin_m, w.spacing_m, w.stretch, sets=sets)
    err = np.asarray(f) - t.velocity_over_v[rows]
    assert np.sqrt(np.mean(np.sum(err * err, -1))) < 0.02
    scen = tmp_path / "s.toml"
    scen.write_text(scenario_to_toml(BASE).replace('wake = "analytic"', 'wake = "cfd"'))
    s = aj.load_scenario(scen)
    assert s.aero.wake.name == "cfd" and 'wake = "cfd"' in scenario_to_toml(s)
    inside = np.asarray(aj.wake_velocity(s, jnp.asarray([[10.0, 0.0, 1.5]])))[0]
    assert np.linalg.norm(inside) < 0.3 * float(s.carrier.speed_mps)          # the hold is shielded
