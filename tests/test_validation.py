"""Checks before tracing: each refusal names the field path, the bad value and the range."""
import dataclasses

import jax
import jax.numpy as jnp
import pytest

import airlaunch_jax as A
from airlaunch_jax import ScenarioError, default_scenario, validate
from airlaunch_jax.model.validation import stable_dt


def _replace(scenario, part, **changes):
    return dataclasses.replace(scenario, **{part: dataclasses.replace(getattr(scenario, part), **changes)})


def _meta(scenario, part, name):
    cls = type(getattr(scenario, part))
    return {f.name: f.metadata for f in dataclasses.fields(cls)}[name]


def _refusal(scenario):
    with pytest.raises(ScenarioError) as err:
        validate(scenario)
    return str(err.value)


def _assert_names_field_value_range(msg, part, name, value, meta):
    lo, hi = meta["range"]
    assert f"scenario.{part}.{name}" in msg
    assert repr(float(value)) in msg
    assert f"{lo:g}" in msg
    assert f"{hi:g}" in msg


def test_default_scenario_passes():
    assert validate(default_scenario()) is True


@pytest.mark.parametrize("part, name, value", [
    ("vehicle", "mass_kg", -1.0),
    ("chute", "drag_area_m2", -1.0),
    ("carrier", "pitch_deg", 25.0),
])
def test_out_of_range(part, name, value):
    s = default_scenario()
    meta = _meta(s, part, name)
    lo, hi = meta["range"]
    assert not lo <= value <= hi  # the case really is outside the declared range
    msg = _refusal(_replace(s, part, **{name: value}))
    _assert_names_field_value_range(msg, part, name, value, meta)


def test_open_lower_bound_is_refused():
    s = default_scenario()
    meta = _meta(s, "vehicle", "mass_kg")
    assert meta["lo_open"]
    lo, _ = meta["range"]
    msg = _refusal(_replace(s, "vehicle", mass_kg=float(lo)))
    _assert_names_field_value_range(msg, "vehicle", "mass_kg", lo, meta)
    assert f"({lo:g}," in msg


@pytest.mark.parametrize("part, name", [
    ("carrier", "speed_mps"),
    ("hold", "friction_coefficient"),
    ("aero", "wake_downwash"),
    ("chute", "riser_length_m"),
])
def test_nan_is_refused(part, name):
    s = default_scenario()
    meta = _meta(s, part, name)
    msg = _refusal(_replace(s, part, **{name: float("nan")}))
    _assert_names_field_value_range(msg, part, name, float("nan"), meta)


def test_infinity_is_refused():
    s = default_scenario()
    msg = _refusal(_replace(s, "hold", contact_damping_nspm=float("inf")))
    assert "scenario.hold.contact_damping_nspm" in msg
    assert "inf" in msg


def test_string_value_is_refused_with_field():
    msg = _refusal(_replace(default_scenario(), "carrier", pitch_deg="5"))
    assert "scenario.carrier.pitch_deg" in msg


def test_dt_too_large_for_contact_stiffness():
    s = default_scenario()
    dt = 0.02
    lo, hi = _meta(s, "sim", "dt_s")["range"]
    assert lo < dt <= hi                 # inside the field's own range ...
    bad = _replace(s, "sim", dt_s=dt)
    limit = stable_dt(bad)
    assert dt > limit                    # ... but beyond the stability limit
    msg = _refusal(bad)
    assert "scenario.sim.dt_s" in msg
    assert repr(dt) in msg
    assert f"{limit:.3g}" in msg


def test_stability_limit_without_chute_follows_sill_stiffness():
    # the rail on the stiff sill roller is the fastest mode of the defaults without a parachute
    s = dataclasses.replace(default_scenario(), chute=None)
    limit = stable_dt(s)
    assert validate(_replace(s, "sim", dt_s=0.5 * limit, output_interval_s=0.5 * limit)) is True
    stiffer = _replace(s, "hold", sill_stiffness_npm=4.0 * s.hold.sill_stiffness_npm)
    assert stable_dt(stiffer) == pytest.approx(0.5 * limit)
    softer_floor = _replace(s, "hold", floor_stiffness_npm2=0.5 * s.hold.floor_stiffness_npm2)
    assert stable_dt(softer_floor) == pytest.approx(limit)


@pytest.mark.parametrize("field, factor", [("floor_damping_nspm2", 400.0), ("contact_damping_nspm", 1600.0),
                                           ("restraint_damping_nspm", 400.0), ("sill_damping_nspm", 300.0)])
def test_a_damper_too_stiff_for_the_step_is_refused_naming_it(field, factor):
    """The bound counts each spring-damper pair's damping: with c dt / m large an explicit step
    is unstable however soft the spring (the fuzzed scenarios that ran non-finite). The largest
    eigenvalue of an overdamped pair tends to c / m, so the bound falls as the damper grows."""
    s = default_scenario()
    heavy = _replace(s, "hold", **{field: factor * getattr(s.hold, field)})
    assert getattr(heavy.hold, field) <= _meta(s, "hold", field)["range"][1]   # inside its own range
    assert stable_dt(heavy) < s.sim.dt_s < stable_dt(s)
    msg = _refusal(heavy)
    assert "scenario.sim.dt_s" in msg and field in msg and f"{stable_dt(heavy):.3g}" in msg


def test_the_overdamped_rate_is_the_eigenvalue_of_the_pair():
    """`_rate` against the roots of x'' + gamma x' + omega^2 x = 0, computed by numpy."""
    import numpy as np
    from airlaunch_jax.model.validation import _rate
    for omega, gamma in ((10.0, 1.0), (10.0, 20.0), (10.0, 25.0), (3.0, 400.0), (0.0, 7.0)):
        roots = np.roots([1.0, gamma, omega ** 2])
        assert _rate(omega, gamma) == pytest.approx(np.max(np.abs(roots)), rel=1e-9)


def test_a_vehicle_taller_than_the_hold_is_refused():
    s = default_scenario()
    top = s.vehicle.diameter_m + s.vehicle.cradle_height_m
    msg = _refusal(_replace(s, "hold", ceiling_height_m=top - 0.04))
    assert "scenario.hold.ceiling_height_m" in msg and "would not fit under the ceiling" in msg
    assert validate(_replace(s, "hold", ceiling_height_m=top + 0.05)) is True


@pytest.mark.parametrize("part, changes", [("hold", dict(floor_length_m=2.2)), ("vehicle", dict(nozzle_to_sill_m=43.0))])
def test_a_vehicle_that_does_not_start_on_the_floor_is_refused(part, changes):
    s = default_scenario()
    msg = _refusal(_replace(s, part, **changes))
    assert "scenario.vehicle.nozzle_to_sill_m" in msg and "must start on the floor" in msg
    room = s.hold.floor_length_m + s.hold.ramp_length_m - s.vehicle.cradle_fwd_m
    assert validate(_replace(s, "vehicle", nozzle_to_sill_m=room - 0.01)) is True
    assert "outside the allowed range" in _refusal(_replace(s, "vehicle", nozzle_to_sill_m=room + 0.01))


def test_cradle_longer_than_vehicle_is_refused():
    s = default_scenario()
    msg = _refusal(_replace(s, "vehicle", cradle_fwd_m=s.vehicle.length_m + 1.0))
    assert "scenario.vehicle.cradle_fwd_m" in msg


def test_output_interval_below_dt_is_refused():
    s = default_scenario()
    msg = _refusal(_replace(s, "sim", output_interval_s=0.5 * s.sim.dt_s))
    assert "scenario.sim.output_interval_s" in msg


def test_simulate_refuses_before_tracing():
    # simulate validates first, so a bad scenario is refused without running anything
    with pytest.raises(ScenarioError) as err:
        A.simulate(_replace(default_scenario(), "vehicle", mass_kg=-1.0))
    assert "scenario.vehicle.mass_kg" in str(err.value)


def test_not_a_scenario_is_refused():
    with pytest.raises(ScenarioError):
        validate(default_scenario().carrier)


def test_traced_field_passes_under_jit():
    s = default_scenario()
    seen = []

    @jax.jit
    def f(pitch_deg):
        scenario = _replace(s, "carrier", pitch_deg=pitch_deg)
        seen.append(validate(scenario))
        return scenario.carrier.pitch_deg * 2.0

    assert float(f(jnp.float32(s.carrier.pitch_deg))) == pytest.approx(2.0 * s.carrier.pitch_deg)
    # validate ran at trace time and reported that not every field could be checked
    assert seen == [False]


def test_traced_field_is_not_inspected():
    # a traced value cannot be checked, so even one outside the range passes through
    s = default_scenario()
    _, hi = _meta(s, "carrier", "pitch_deg")["range"]
    out = jax.jit(lambda p: validate(_replace(s, "carrier", pitch_deg=p)) or p)(jnp.float32(hi + 5.0))
    assert float(out) == pytest.approx(hi + 5.0)
    # the same value given concretely is refused
    with pytest.raises(ScenarioError):
        validate(_replace(s, "carrier", pitch_deg=hi + 5.0))


@pytest.mark.parametrize("changes, named", [(dict(cradle_fwd_m=1.2, cradle_aft_m=0.4), "cradle_fwd_m"),
                                            (dict(cradle_aft_m=9.0), "cradle_aft_m")])
def test_a_cg_outside_its_cradle_is_refused(changes, named):
    """A vehicle whose CG is not over its cradle tips over on the floor (the skin has no floor
    contact, so it would fall through it): refused, naming the cradle's end it lies beyond."""
    msg = _refusal(_replace(default_scenario(), "vehicle", **changes))
    assert f"scenario.vehicle.{named}" in msg and "needs its CG over it" in msg


def test_a_slender_body_on_wide_rails_is_bounded_by_its_roll():
    """Rolling on the two rails: its rate grows as the roll inertia shrinks (m r^2 / 2), and for a
    0.25 m body on rails 1.6 m apart it sets the step (a fuzzed scenario that ran non-finite)."""
    thin = _replace(default_scenario(), "vehicle", diameter_m=0.25)
    from airlaunch_jax.model.validation import stable_rates
    rates = stable_rates(thin)
    assert max(rates, key=rates.get) == "hold.floor_stiffness_npm2 and floor_damping_nspm2 (rolling on the rails)"
    msg = _refusal(thin)
    assert "scenario.sim.dt_s" in msg and "rolling on the rails" in msg


def test_the_canopys_air_load_decay_rates_bound_the_step():
    """First-order decays count too: the canopy's rotational damping about its axis (no added
    inertia there: fuzzed scenarios with 3-10 times the default ran non-finite), and the drag's
    decay of a speed perturbation, rho V CA / (m + a11), checked against its closed form."""
    import numpy as np
    from airlaunch_jax.model.validation import stable_rates
    from airlaunch_jax.physics import parachute
    from airlaunch_jax.physics.atmosphere import density
    s = default_scenario()
    msg = _refusal(_replace(s, "chute", rotational_damping=8.0))
    assert "scenario.sim.dt_s" in msg and "chute.rotational_damping" in msg
    rho, c = float(density(s.carrier.altitude_m)), s.chute
    a11 = float(parachute.added_masses(c, rho)[0][0])
    want = rho * s.carrier.speed_mps * c.drag_area_m2 / (c.mass_kg + a11)
    assert stable_rates(s)["chute.drag_area_m2 over chute.mass_kg (the drag's decay)"] == pytest.approx(want, rel=1e-12)
    assert np.isclose(stable_rates(_replace(s, "chute", rotational_damping=1.0))["chute.rotational_damping"],
                      2.0 * stable_rates(s)["chute.rotational_damping"], rtol=1e-12)
