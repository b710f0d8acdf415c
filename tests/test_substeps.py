"""Sub-steps while a rail's end is on the sill (`sim.integrate.advance`): a coarse step is the
plain RK4 step; a fine step is `sill_substeps` RK4 steps of dt / n (here 4) with the gusts
interpolated across them; the phase they cover holds every step in which the skid tip presses
on the sill; and the count is checked like a scenario field. Float64."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.physics import contact
from airlaunch_jax.sim import integrate as integ
from airlaunch_jax.sim.dynamics import vehicle_frame
from airlaunch_jax.sim.state import initial_state
from airlaunch_jax.sim.trajectory import for_flight

jax.config.update("jax_enable_x64", True)

BASE = aj.default_scenario()
BASE = dataclasses.replace(BASE, vehicle=dataclasses.replace(BASE.vehicle, cg_from_nozzle_fraction=0.45))
F = for_flight(BASE)
DT = BASE.sim.dt_s
N_STEPS = int(round(BASE.sim.duration_s / DT))
GUSTS = (jnp.array([0.3, -0.2, 0.5]), jnp.array([-0.4, 0.1, 0.2]))   # m/s, carrier axes


def _leaves(state):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(state)]


@pytest.fixture(scope="module")
def flight():
    """Every step's state and whether its step was sub-stepped, plus, per step, the sill's
    penetration and whether the rail's point nearest the sill lay on the skid tip."""
    s0 = initial_state(F)
    p0 = s0.vehicle.position_m

    def body(st, i):
        vs = st.vehicle
        rot, om = vehicle_frame(vs)
        fine = contact.rail_end_on_sill(vs.position_m, rot, vs.velocity_mps, om, F.vehicle, F.hold, DT)
        r = contact.rails(vs.position_m, rot, F.vehicle)
        sup = contact.sill_support(r, F.hold, contact.sill_drop(F.vehicle, F.hold), F.vehicle.rail_tip_radius_m)
        along = jnp.sum((sup.points - r.aft) * r.axis, axis=-1)
        on_tip = jnp.any((along > r.length) & (sup.penetration > 0.0))
        new = integ.advance(st, i * DT, DT, p0, F, substeps=BASE.sim.sill_substeps)
        return new, (st, fine, on_tip, jnp.max(sup.penetration))
    _, out = jax.jit(lambda s: jax.lax.scan(body, s, jnp.arange(N_STEPS)))(s0)
    states, fine, on_tip, pen = out
    return states, np.asarray(fine), np.asarray(on_tip), np.asarray(pen), p0


def _state_at(states, k):
    return jax.tree_util.tree_map(lambda x: x[k], states)


def test_the_fine_phase_is_one_run_that_holds_every_step_the_tip_presses(flight):
    _, fine, on_tip, pen, _ = flight
    assert on_tip.sum() >= 5                        # the tip does carry the rail over the sill here
    idx = np.flatnonzero(fine)
    assert np.array_equal(idx, np.arange(idx[0], idx[-1] + 1))   # one contiguous phase
    assert np.all(fine[on_tip])                     # every step the tip presses is resolved
    # and it is short: the roll over the floor and most of the sill phase stay coarse
    assert idx.size < 0.05 * N_STEPS
    assert np.sum(pen > 0.0) > 4 * idx.size


# one program each, shared by the tests: the sub-stepped step, and one plain RK4 step of any
# length and gusts
_advance = jax.jit(lambda s, t, p0: integ.advance(s, t, DT, p0, F, GUSTS, substeps=4))
_plain = jax.jit(lambda s, t, h, p0, g0, g1: integ.rk4_step(s, t, h, p0, F, (g0, g1)))


def test_a_coarse_step_is_the_plain_rk4_step(flight):
    """The same arithmetic in another program: equal to rounding (XLA fuses the loop's step
    apart from the plain one), where a step of dt / 4 would differ by 1e-6 and more."""
    states, fine, _, _, p0 = flight
    for k in (0, int(np.flatnonzero(fine)[0]) - 1, int(np.flatnonzero(fine)[-1]) + 1):
        assert not fine[k]
        st, t = _state_at(states, k), jnp.asarray(k * DT)
        for a, b in zip(_leaves(_advance(st, t, p0)), _leaves(_plain(st, t, DT, p0, *GUSTS))):
            np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14)


def test_a_fine_step_is_four_rk4_steps_of_a_quarter_step(flight):
    states, fine, _, _, p0 = flight
    n = 4
    k = int(np.flatnonzero(fine)[len(np.flatnonzero(fine)) // 2])
    st = _state_at(states, k)
    got = _advance(st, jnp.asarray(k * DT), p0)
    g0, g1 = GUSTS
    want = st
    for j in range(n):
        want = _plain(want, k * DT + j * DT / n, DT / n, p0, g0 + j / n * (g1 - g0), g0 + (j + 1) / n * (g1 - g0))
    for a, b in zip(_leaves(got), _leaves(want)):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13)
    # and it is not the coarse step: the sub-steps do change the state in this phase
    coarse = _plain(st, k * DT, DT, p0, g0, g1)
    assert max(float(np.max(np.abs(a - b))) for a, b in zip(_leaves(got), _leaves(coarse))) > 1e-9


@pytest.mark.parametrize("value", [4.0, True, 0, 65])
def test_the_count_is_a_whole_number_in_range(value):
    bad = dataclasses.replace(BASE, sim=dataclasses.replace(BASE.sim, sill_substeps=value))
    with pytest.raises(aj.ScenarioError, match="scenario.sim.sill_substeps"):
        aj.validate(bad)
