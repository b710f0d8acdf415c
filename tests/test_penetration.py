"""The overlap with each surface against closed-form geometry, its limits against the static
deflections they are built from, and the flag a run through a surface raises: clearance NaN,
the Monte Carlo criterion failed, the optimiser's loss at its ceiling."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.design.optimise import Objective, loss
from airlaunch_jax.montecarlo.criteria import SuccessCriteria
from airlaunch_jax.physics import penetration, vehicle_body
from airlaunch_jax.physics.atmosphere import G0_MPS2
from airlaunch_jax.physics.contact import sill_drop
from airlaunch_jax.sim.metrics import metrics_of_running
from airlaunch_jax.sim.trajectory import run_to_end

S = aj.default_scenario()
V, H = S.vehicle, S.hold
R = float(vehicle_body.radius(V))
Z_RAIL = -(R + V.cradle_height_m)          # rail bottom below the axis
LEVEL = jnp.eye(3, dtype=jnp.float64)      # body axes along carrier axes: nose forward, level


def _depths(x, y, z):
    return np.asarray(penetration.depths(jnp.array([x, y, z], jnp.float64), LEVEL, V, H))


def test_floor_depth_is_the_rails_drop_below_the_floor():
    for sink in (0.0, 0.004, 0.05, 0.3):
        d = _depths(10.0, 0.0, -Z_RAIL - sink)
        np.testing.assert_allclose(d[0], sink, rtol=0, atol=1e-12)
    # the same rails aft of the sill, where there is no floor, overlap nothing
    x_fwd = float(vehicle_body.nozzle_x(V)) + V.cradle_fwd_m
    assert _depths(-x_fwd - 1.0, 0.0, -Z_RAIL - 0.3)[0] < 0.0


def test_sill_depth_is_the_radius_less_the_distance_from_its_axis():
    """Rails level across the sill's axis (x = 0, z = -R_s - drop): the deepest point is
    straight above the axis, at depth -(z_rail + drop)."""
    drop = float(sill_drop(V, H))
    x_mid = -0.5 * (float(vehicle_body.nozzle_x(V)) + V.cradle_aft_m + float(vehicle_body.nozzle_x(V))
                    + V.cradle_fwd_m)
    for sink in (0.0, 0.01, 0.5 * H.sill_radius_m):
        z_bottom = -drop - sink
        d = _depths(x_mid, 0.0, z_bottom - Z_RAIL)
        np.testing.assert_allclose(d[1], sink, rtol=0, atol=1e-12)


def test_ceiling_and_wall_depths_are_the_skins_reach_past_them():
    x = 0.5 * (H.ceiling_aft_x_m + H.floor_length_m)
    up = H.ceiling_height_m - R + 0.12
    np.testing.assert_allclose(_depths(x, 0.0, up)[2], 0.12, rtol=0, atol=1e-12)
    side = 0.5 * H.width_m - R + 0.07
    for y in (side, -side):
        np.testing.assert_allclose(_depths(x, y, 2.0)[3], 0.07, rtol=0, atol=1e-12)
    # aft of the ceiling's end the skin may rise above its height: nothing to overlap there
    assert _depths(H.ceiling_aft_x_m - 0.5 * V.length_m - 1.0, 0.0, up)[2] < 0.0


def test_limits_are_widths_plus_static_deflections_under_the_weight():
    w = V.mass_kg * G0_MPS2
    rail = V.cradle_fwd_m - V.cradle_aft_m
    static = np.array([w / (2 * rail * H.floor_stiffness_npm2), w / (2 * H.sill_stiffness_npm),
                       w / H.contact_stiffness_npm, w / H.contact_stiffness_npm])
    want = penetration.PASS_THROUGH_WIDTHS * H.contact_smoothing_m + penetration.PASS_THROUGH_LOADS * static
    np.testing.assert_allclose(np.asarray(penetration.limits(V, H)), want, rtol=1e-12)
    # the floor's static deflection is the sill's drop, which the contact model rests on
    np.testing.assert_allclose(static[0], float(sill_drop(V, H)), rtol=1e-12)


def _flight(scenario):
    short = dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, duration_s=7.0))
    r = jax.jit(lambda s: run_to_end(s, jax.random.key(0)))(short)
    return r, metrics_of_running(r)


@pytest.fixture(scope="module")
def flights():
    """The default flight, and one in a hold 1 m narrower than the vehicle (0.5 m into each
    wall at the start: no validated scenario, a contact that cannot hold)."""
    narrow = dataclasses.replace(S, hold=dataclasses.replace(H, width_m=2.0 * R - 1.0))
    return _flight(S), _flight(narrow)


def test_the_default_flight_holds_its_contacts(flights):
    (r, m), _ = flights
    assert bool(m.finite) and bool(m.contact_held)
    assert 0.05 < float(r.max_penetration_ratio) < 1.0       # it rests on the floor, well inside its limit
    assert np.isfinite(float(m.min_ceiling_clearance_m))


def test_a_flight_through_a_surface_is_flagged_and_reports_no_clearance(flights):
    _, (r, m) = flights
    assert bool(m.finite) and not bool(m.contact_held)
    assert float(r.max_penetration_ratio) > 1.0
    assert np.isnan(float(m.min_ceiling_clearance_m))          # not a clearance
    c = SuccessCriteria()
    as_numpy = {k: np.asarray(v)[None] for k, v in m.as_dict().items()}
    passes = c.passes(as_numpy)
    assert not passes["contact held"][0] and not c.success(as_numpy)[0]
    assert np.isfinite(float(c.margin(m))) and float(c.margin(m)) < 0.0
    assert float(loss(m, Objective())) == 100.0


def test_the_margin_reads_no_slope_from_a_flight_through_a_surface(flights):
    """The failed run's margin is a constant in its clearance: its gradient is finite, zero."""
    _, (_, m) = flights
    g = jax.grad(lambda c: SuccessCriteria().margin(dataclasses.replace(m, min_ceiling_clearance_m=c)))(
        jnp.asarray(jnp.nan))
    assert float(g) == 0.0
