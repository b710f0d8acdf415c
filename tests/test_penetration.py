"""The overlap with each surface against closed-form geometry, its limits against the geometry
they are built from, the validator's refusal of a floor or sill too soft to carry the vehicle,
and the flag a run through a surface raises: clearance NaN, the Monte Carlo criterion failed,
the optimiser's loss at its ceiling."""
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


def test_limits_are_half_the_depth_where_each_contacts_geometry_ends():
    geometric = np.array([V.cradle_height_m, H.sill_radius_m, R, R])
    want = penetration.PASS_THROUGH_FRACTION * geometric + penetration.PASS_THROUGH_WIDTHS * H.contact_smoothing_m
    np.testing.assert_allclose(np.asarray(penetration.limits(V, H)), want, rtol=1e-12)


def test_the_validator_refuses_a_floor_or_sill_too_soft_to_carry_the_vehicle():
    """At rest the end of a rail nearer an off-centre CG sinks W (1 + 6e/L) / (k' L) (e <= L/6)
    or 2 W / (3 k' (L/2 - e)) (beyond): the floor's stiffness is refused just below the value
    that puts it at the pass-through depth, accepted just above; the same for the sill, W / k."""
    w = 0.5 * V.mass_kg * G0_MPS2
    limit = np.asarray(penetration.limits(V, H))
    for cg in (0.42, 0.46):          # e inside and outside the kern (L/6)
        v = dataclasses.replace(V, cg_from_nozzle_fraction=cg)
        rail = v.cradle_fwd_m - v.cradle_aft_m
        e = abs(cg * v.length_m - 0.5 * (v.cradle_aft_m + v.cradle_fwd_m))
        per_k = (1 + 6 * e / rail) / rail if e <= rail / 6 else 2 / (3 * (rail / 2 - e))
        need = w * per_k / limit[0]
        for factor, ok in ((1.01, True), (0.99, False)):
            s = dataclasses.replace(S, vehicle=v, hold=dataclasses.replace(H, floor_stiffness_npm2=need * factor))
            if ok:
                aj.validate(s)
            else:
                with pytest.raises(aj.ScenarioError, match=r"hold\.floor_stiffness_npm2 = .*pass-through"):
                    aj.validate(s)
    need = w / limit[1]
    aj.validate(dataclasses.replace(S, hold=dataclasses.replace(H, sill_stiffness_npm=1.01 * need)))
    with pytest.raises(aj.ScenarioError, match=r"hold\.sill_stiffness_npm = .*allowed range \[2\.9"):
        aj.validate(dataclasses.replace(S, hold=dataclasses.replace(H, sill_stiffness_npm=0.99 * need)))


def _flight(scenario):
    short = dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, duration_s=7.0))
    r = jax.jit(lambda s: run_to_end(s, jax.random.key(0)))(short)
    return r, metrics_of_running(r)


@pytest.fixture(scope="module")
def flights():
    """The default flight; one on a floor too soft for it (k' = 3e4 N/m^2: 0.38 m at rest, past
    the 0.2 m limit; the validator refuses it); one in a hold 1.4 m narrower than the vehicle
    (0.7 m into each wall at the start, past the 0.55 m limit)."""
    soft = dataclasses.replace(S, hold=dataclasses.replace(H, floor_stiffness_npm2=3.0e4))
    narrow = dataclasses.replace(S, hold=dataclasses.replace(H, width_m=2.0 * R - 1.4))
    return _flight(S), _flight(soft), _flight(narrow)


def test_the_default_flight_holds_its_contacts(flights):
    (r, m), _, _ = flights
    assert bool(m.finite) and bool(m.contact_held)
    assert 0.01 < float(r.max_penetration_ratio) < 0.1       # it rests on the floor, well inside its limit
    assert np.isfinite(float(m.min_ceiling_clearance_m))


@pytest.mark.parametrize("which", [1, 2], ids=["soft floor", "narrow hold"])
def test_a_flight_through_a_surface_is_flagged_and_reports_no_clearance(flights, which):
    r, m = flights[which]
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
    _, (_, m), _ = flights
    g = jax.grad(lambda c: SuccessCriteria().margin(dataclasses.replace(m, min_ceiling_clearance_m=c)))(
        jnp.asarray(jnp.nan))
    assert float(g) == 0.0
