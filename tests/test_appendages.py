"""The cradle's and the aft flare's planform in the air loads: closed-form sums and derivatives."""
import dataclasses

import jax
import jax.numpy as jnp
import pytest

import airlaunch_jax as aj
from airlaunch_jax.physics import vehicle_aero, vehicle_body

WITH = dict(cradle_crossflow_width_m=0.4, aft_flare_width_m=0.3, aft_flare_length_m=1.5)


NONE = dict(cradle_crossflow_width_m=0.0, aft_flare_width_m=0.0)


def test_no_appendage_leaves_the_body_strips_bit_for_bit():
    v = aj.Vehicle(**NONE)
    x, dx, width, _ = vehicle_aero.strip_geometry(v)
    r_aft = vehicle_body.local_radius(v, x - 0.5 * dx)
    r_fwd = vehicle_body.local_radius(v, x + 0.5 * dx)
    assert bool(jnp.all(width == r_aft + r_fwd))


@pytest.mark.parametrize("stations", [16, 37, 128])
def test_the_added_planform_is_each_width_times_its_span(stations):
    base = aj.Vehicle(body_stations=stations, **NONE)
    v = dataclasses.replace(base, **WITH)
    _, dx, w0, _ = vehicle_aero.strip_geometry(base)
    x, _, w1, _ = vehicle_aero.strip_geometry(v)
    added = float(jnp.sum((w1 - w0) * dx))
    expected = 0.4 * (v.cradle_fwd_m - v.cradle_aft_m) + 0.3 * 1.5
    assert abs(added - expected) < 1e-12 * expected
    # its first moment about the CG against the integral, to the strips' discretisation
    x0 = float(vehicle_body.nozzle_x(v))
    first = lambda a, b: 0.5 * ((x0 + b) ** 2 - (x0 + a) ** 2)
    exact = 0.4 * first(v.cradle_aft_m, v.cradle_fwd_m) + 0.3 * first(0.0, 1.5)
    assert abs(float(jnp.sum((w1 - w0) * dx * x)) - exact) < 0.5 * float(dx) * expected


def test_the_broadside_normal_force_grows_by_the_closed_form_per_metre_of_width():
    # at 90 deg in uniform flow each strip's crossflow drag is q eta C_dn b dx, so the force's
    # derivative with respect to the cradle's width is q eta C_dn (cradle span)
    rho, sound, speed = 0.41, 299.5, 100.0
    v = dataclasses.replace(aj.Vehicle(), **WITH)
    eta = float(vehicle_aero.crossflow_factor(v, aj.Aero()))
    cdn = float(vehicle_aero.crossflow_drag_coefficient(jnp.float64(speed / sound)))

    def normal_force(width):
        vw = dataclasses.replace(v, cradle_crossflow_width_m=width)
        x, dx, b, ds = vehicle_aero.strip_geometry(vw)
        w = jnp.zeros((x.size, 3)).at[:, 2].set(speed)
        f = vehicle_aero.strip_loads_body(w, rho, sound, b, dx, ds, eta, 0.4, 1.0)
        return -jnp.sum(f[:, 2])
    d = float(jax.grad(normal_force)(jnp.float64(0.4)))
    expected = 0.5 * rho * speed ** 2 * eta * cdn * (v.cradle_fwd_m - v.cradle_aft_m)
    assert abs(d - expected) < 1e-9 * expected


def test_a_flare_longer_than_the_vehicle_is_refused():
    s = aj.default_scenario()
    bad = dataclasses.replace(s, vehicle=dataclasses.replace(s.vehicle, length_m=8.0, cradle_fwd_m=7.0, nose_length_m=3.0,
                                                                    aft_flare_length_m=9.0))
    with pytest.raises(aj.ScenarioError, match=r"scenario.vehicle.aft_flare_length_m = 9.0 is outside the allowed "
                                               r"range \[0, 8\]"):
        aj.validate(bad)
