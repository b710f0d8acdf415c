"""The canopy in the carrier's wake (`chute.in_wake`): its drag in the local flow. float64."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.physics import frames, parachute
from airlaunch_jax.physics.atmosphere import air_data
from airlaunch_jax.physics.rotation import quat_to_matrix, unrotate
from airlaunch_jax.sim.dynamics import derivatives
from airlaunch_jax.sim.metrics import NAMES
from airlaunch_jax.sim.state import BodyState, State, initial_state

jax.config.update("jax_enable_x64", True)

BASE = aj.default_scenario()


def _with(scenario, in_wake, **aero):
    return dataclasses.replace(scenario, chute=dataclasses.replace(scenario.chute, in_wake=in_wake),
                               aero=dataclasses.replace(scenario.aero, **aero))


@pytest.mark.parametrize("distance_m", [2.0, 4.0, 8.0])
def test_the_canopys_drag_falls_as_the_wakes_deficit_says(distance_m):
    """A fully open canopy held still behind the sill, on the hold's axis, where the analytic
    wake's speed ratio is f = 1 - (1 - f_hold) exp(-d / recovery) (thin shear layers, no
    downwash): its drag is f^2 times the free stream's, and along the same line. The drag is
    read from the canopy's acceleration (the riser slack, gravity the same in both runs)."""
    aero = dict(wake_downwash=0.0, shield_edge_m=0.01)
    off, on = _with(BASE, False, **aero), _with(BASE, True, **aero)
    state = initial_state(off)
    cs = state.chute
    u_inf = frames.free_stream(off.carrier)
    p = jnp.array([-distance_m, 0.0, 0.5 * off.hold.ceiling_height_m])
    v_air = unrotate(quat_to_matrix(cs.quaternion), -u_inf)          # at rest relative to the carrier
    state = State(state.vehicle, BodyState(p, cs.quaternion, v_air, jnp.zeros(3)))
    t = 10.0                                                           # long after filling
    k_off, tension_off = derivatives(state, t, state.vehicle.position_m, off)
    k_on, tension_on = derivatives(state, t, state.vehicle.position_m, on)
    assert float(tension_off) < 1e-9 and float(tension_on) < 1e-9       # slack riser
    c = off.chute
    rho = air_data(frames.altitude(p, off.carrier)).density_kgpm3
    m_lin = c.mass_kg + parachute.added_masses(c, rho)[0]
    drag_off = -0.5 * rho * c.drag_area_m2 * jnp.linalg.norm(v_air) * v_air
    drag_on = drag_off + m_lin * (k_on.chute.velocity_mps - k_off.chute.velocity_mps)
    f = 1.0 - (1.0 - off.aero.hold_shield_factor) * np.exp(-distance_m / off.aero.shield_recovery_m)
    np.testing.assert_allclose(np.asarray(drag_on), f * f * np.asarray(drag_off), rtol=1e-9,
                               atol=1e-9 * float(jnp.linalg.norm(drag_off)))


def _metrics(scenario):
    m = aj.metrics(aj.simulate(scenario))
    return np.array([float(getattr(m, k)) for k in NAMES])


def test_a_wake_without_deficit_gives_the_free_stream_flight():
    """With the hold unshielded and no downwash, the wake is the free stream: the canopy in it
    flies the flight of the canopy outside it, to float64 rounding."""
    flat = dict(hold_shield_factor=1.0, wake_downwash=0.0)
    a, b = _metrics(_with(BASE, False, **flat)), _metrics(_with(BASE, True, **flat))
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9)


def test_with_both_options_off_the_flight_is_the_default_bit_for_bit(tmp_path):
    """Switched off in a scenario file, the options of the paper's future work (the carrier's
    motion, the canopy in the wake, the riser with mass, propellant slosh) leave the default
    flight's every sample as it was."""
    path = tmp_path / "off.toml"
    aj.save_scenario(BASE, path)
    text = path.read_text()
    assert "[carrier_motion]\nenabled = false" in text and "in_wake = false" in text
    assert "riser_segments = 1" in text and "[slosh]\nenabled = false" in text
    loaded = aj.load_scenario(path)
    assert loaded.carrier_motion is None and loaded.chute.in_wake is False and loaded.chute.riser_segments == 1
    assert loaded.slosh is None
    a, b = aj.simulate(BASE), aj.simulate(loaded)
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_the_options_round_trip_through_a_scenario_file(tmp_path):
    moving = dataclasses.replace(_with(BASE, True), carrier_motion=dataclasses.replace(aj.CarrierMotion(),
                                                                                       cm_q_per_rad=-25.0))
    lined = dataclasses.replace(BASE, chute=dataclasses.replace(BASE.chute, riser_segments=4),
                                sim=dataclasses.replace(BASE.sim, dt_s=1e-3))
    sloshing = dataclasses.replace(BASE, slosh=aj.Slosh(tanks=3, fill_fraction=0.3, tank_spacing_fraction=0.3))
    for k, sc in enumerate((moving, lined, sloshing)):
        path = tmp_path / f"on{k}.toml"
        aj.save_scenario(sc, path)
        assert aj.load_scenario(path) == sc


@pytest.mark.parametrize("change,match", [
    (dict(in_wake=1), "scenario.chute.in_wake = 1"),
    (dict(in_wake=True, model=aj.ChuteModel.SIMPLE), "scenario.chute.in_wake = True needs scenario.chute.model"),
])
def test_bad_switches_are_refused_by_name(change, match):
    sc = dataclasses.replace(BASE, chute=dataclasses.replace(BASE.chute, **change))
    with pytest.raises(aj.ScenarioError, match=match):
        aj.validate(sc)


def test_the_wake_needs_the_air_loads():
    sc = dataclasses.replace(_with(BASE, True), aero=None)
    with pytest.raises(aj.ScenarioError, match="scenario.chute.in_wake = True needs scenario.aero"):
        aj.validate(sc)
