"""The vehicle's mass properties as fields: measured radii of gyration, or the solid cylinder."""
import dataclasses
import math

import jax
import jax.numpy as jnp
import pytest

import airlaunch_jax as aj
from airlaunch_jax.physics import vehicle_body


def test_zero_radii_give_the_solid_cylinder_exactly():
    v = aj.Vehicle(roll_gyration_m=0.0, pitch_gyration_m=0.0)
    r, m, L = 0.5 * v.diameter_m, v.mass_kg, v.length_m
    i = vehicle_body.inertia_diag(v)
    assert float(i[0]) == 0.5 * m * r * r
    assert float(i[1]) == float(i[2]) == m * (3.0 * r * r + L * L) / 12.0


def test_measured_radii_give_m_k_squared_and_their_derivative():
    v = aj.Vehicle(roll_gyration_m=0.9, pitch_gyration_m=5.2)
    i = vehicle_body.inertia_diag(v)
    assert abs(float(i[0]) - v.mass_kg * 0.81) < 1e-9 * v.mass_kg
    assert abs(float(i[1]) - v.mass_kg * 5.2 ** 2) < 1e-9 * v.mass_kg
    d = jax.grad(lambda k: vehicle_body.inertia_diag(dataclasses.replace(v, pitch_gyration_m=k))[1])(jnp.float64(5.2))
    assert abs(float(d) - 2.0 * v.mass_kg * 5.2) < 1e-9 * v.mass_kg


def test_a_roll_inertia_above_the_sum_of_the_transverse_ones_is_refused():
    s = aj.default_scenario()
    k_pitch = 5.0
    ok = dataclasses.replace(s, vehicle=dataclasses.replace(s.vehicle, roll_gyration_m=math.sqrt(2.0) * k_pitch * 0.999,
                                                            pitch_gyration_m=k_pitch))
    aj.validate(ok)
    bad = dataclasses.replace(ok, vehicle=dataclasses.replace(ok.vehicle, roll_gyration_m=math.sqrt(2.0) * k_pitch * 1.01))
    with pytest.raises(aj.ScenarioError, match=r"scenario.vehicle.roll_gyration_m = 7.14\d* is outside the allowed "
                                               r"range \[0, 7.071\]"):
        aj.validate(bad)
    with pytest.raises(aj.ScenarioError, match="scenario.vehicle.pitch_gyration_m = -1.0 is outside"):
        aj.validate(dataclasses.replace(s, vehicle=dataclasses.replace(s.vehicle, pitch_gyration_m=-1.0)))
