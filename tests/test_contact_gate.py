"""Skipping contact that cannot act: the gate's bound, and the results it must not change.

`contact.contact_gate` says, from one state, which contact groups can exert a force anywhere
within a step; `sim.integrate.step` skips the others. The gate is only a speed-up if every
skipped group is exactly zero: checked here at random states and at states moved as far as
a step can move them, and on whole flights against the ungated integrator (float64).
"""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as al
from airlaunch_jax import Options, OptionsError
from airlaunch_jax.physics import contact
from airlaunch_jax.physics.rotation import (quat_from_axis_angle, quat_multiply, quat_normalize,
                                            quat_to_matrix, rotate)
from airlaunch_jax.sim import integrate as integ
from airlaunch_jax.sim.metrics import NAMES, metrics_of_running
from airlaunch_jax.sim.state import initial_state
from airlaunch_jax.sim.trajectory import run_to_end, sqrt_segments

S = al.default_scenario()
V, H = S.vehicle, S.hold


def _random_states(n, seed):
    """Vehicle states scattered over and around the hold: positions from 12 m aft of the sill
    to the front of the hold and 6 m below the floor to 6 m above it, any attitude, speeds up
    to 40 m/s and rates up to 2 rad/s."""
    rng = np.random.default_rng(seed)
    pos = np.stack([rng.uniform(-12, 30, n), rng.uniform(-4, 4, n), rng.uniform(-6, 6, n)], axis=1)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    vel = rng.normal(size=(n, 3)) * 15.0
    omega = rng.normal(size=(n, 3)) * 0.8
    return pos, q, vel, omega


def _groups(pos, q, vel, omega_b):
    rot = quat_to_matrix(q)
    w = rotate(rot, omega_b)
    return (contact.cradle_contact(pos, rot, vel, w, V, H), contact.skin_contact(pos, rot, vel, w, V, H))


@jax.jit
def _gate_and_moved(pos, q, vel, omega_b, frac, dt):
    """The gate at a state, and both groups' loads at the state moved rigidly by frac * dt
    along its velocity and rotation (as far as a step can carry it for frac = 1)."""
    rot = quat_to_matrix(q)
    w = rotate(rot, omega_b)
    gate = contact.contact_gate(pos, rot, vel, w, V, H, dt)
    turn = jnp.linalg.norm(omega_b) * frac * dt
    q2 = quat_normalize(quat_multiply(q, quat_from_axis_angle(omega_b / jnp.linalg.norm(omega_b), turn)))
    return gate, _groups(pos + frac * dt * vel, q2, vel, omega_b)


def test_a_closed_gate_means_exactly_zero_contact_over_the_step():
    pos, q, vel, omega = _random_states(4000, 1)
    frac = np.random.default_rng(2).uniform(0.0, 1.0, 4000)
    gate, ((fc, mc), (fs, ms)) = jax.vmap(_gate_and_moved, in_axes=(0, 0, 0, 0, 0, None))(
        pos, q, vel, omega, frac, S.sim.dt_s)
    cradle, skin = np.asarray(gate.cradle), np.asarray(gate.skin)
    # the test has teeth: some states of each kind are closed, some touch
    assert 0.05 < cradle.mean() < 0.95 and 0.05 < skin.mean() < 0.95
    c_loads = np.abs(np.concatenate([fc, mc], axis=1)).max(axis=1)
    s_loads = np.abs(np.concatenate([fs, ms], axis=1)).max(axis=1)
    assert np.all(c_loads[~cradle] == 0.0)
    assert np.all(s_loads[~skin] == 0.0)
    assert np.any(c_loads[cradle] > 0.0) and np.any(s_loads[skin] > 0.0)


def test_gate_on_the_floor_and_off_far_behind():
    state0 = initial_state(S)
    vs = state0.vehicle
    rot = quat_to_matrix(vs.quaternion)
    g = contact.contact_gate(vs.position_m, rot, vs.velocity_mps, jnp.zeros(3), V, H, S.sim.dt_s)
    assert bool(g.cradle)
    assert not bool(g.skin)       # 1.5 m under the ceiling, 1.6 m from each wall at rest
    far = vs.position_m + jnp.array([-60.0, 0.0, -40.0])
    g = contact.contact_gate(far, rot, jnp.array([-20.0, 0.0, -20.0]), jnp.zeros(3), V, H, S.sim.dt_s)
    assert not bool(g.cradle) and not bool(g.skin)


def _run_ungated(scenario, monkeypatch):
    """run_to_end with every contact group evaluated at every stage (the gate forced open)."""
    monkeypatch.setattr(integ.contact, "contact_gate",
                        lambda *a, **k: contact.Gate(jnp.array(True), jnp.array(True)))
    return jax.jit(lambda s: run_to_end(s, jax.random.key(0)))(scenario)


@pytest.fixture(scope="module")
def short():
    """7 s of the default flight: the hold, the tip-off and the first second clear of it."""
    return dataclasses.replace(S, sim=dataclasses.replace(S.sim, duration_s=7.0))


def test_gated_flight_equals_the_ungated_one(short, monkeypatch):
    gated = metrics_of_running(jax.jit(lambda s: run_to_end(s, jax.random.key(0)))(short))
    ungated = metrics_of_running(_run_ungated(short, monkeypatch))
    for name in NAMES:
        a, b = float(getattr(gated, name)), float(getattr(ungated, name))
        if np.isnan(b):
            assert np.isnan(a), name
        else:
            assert abs(a - b) <= 1e-9 * max(1.0, abs(b)), (name, a, b)


def test_ceiling_strike_is_still_felt(monkeypatch):
    """A vehicle thrown up at the ceiling: the skin group opens, and the flight equals the
    ungated one (the ceiling and the gate both do their work)."""
    s = dataclasses.replace(S, hold=dataclasses.replace(S.hold, ceiling_height_m=2.7),
                            sim=dataclasses.replace(S.sim, duration_s=6.0))
    run = jax.jit(lambda sc: run_to_end(sc, jax.random.key(0)))(s)
    assert float(run.min_ceiling_clearance_m) < 0.0      # it does strike
    ungated = _run_ungated(s, monkeypatch)
    for name in ("exit_time_s", "max_pitch_rad", "min_ceiling_clearance_m", "separation_m"):
        a, b = float(getattr(run, name)), float(getattr(ungated, name))
        assert abs(a - b) <= 1e-9 * max(1.0, abs(b)), (name, a, b)


def test_batch_wide_gate_under_vmap_matches_single_runs(short):
    pitches = jnp.array([3.0, 5.0, 8.0])

    def one(p, axis_name):
        s = dataclasses.replace(short, carrier=dataclasses.replace(short.carrier, pitch_deg=p))
        return run_to_end(s, jax.random.key(0), axis_name=axis_name).max_pitch_rad

    named = jax.jit(jax.vmap(lambda p: one(p, "b"), axis_name="b"))(pitches)
    plain = jax.jit(jax.vmap(lambda p: one(p, None)))(pitches)
    single = [float(jax.jit(lambda p: one(p, None))(p)) for p in pitches]
    np.testing.assert_allclose(np.asarray(named), single, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(np.asarray(plain), single, rtol=1e-12, atol=0.0)


def test_step_is_public_and_its_tension_is_the_riser_tension():
    """Every transform compiled: run op by op, the model's hundreds of operations each dispatch
    alone, which took most of this test's time."""
    from airlaunch_jax.sim.dynamics import derivatives, riser_tension
    from airlaunch_jax.sim.trajectory import for_flight
    s = for_flight(S)
    x0 = initial_state(s)
    ip = x0.vehicle.position_m
    dt = s.sim.dt_s
    step_at = jax.jit(lambda x, t: al.step(x, t, dt, ip, s))       # one program for every call
    x1, info = step_at(x0, 0.0)
    x2, info2 = step_at(x1, dt)
    assert float(info2.tension_n) == pytest.approx(float(jax.jit(riser_tension)(x1, dt, s)), rel=1e-12)
    tension = jax.jit(lambda x, t: derivatives(x, t, ip, s)[1])(x1, dt)
    assert float(tension) == pytest.approx(float(info2.tension_n), rel=1e-12)
    assert bool(info.gate.cradle)
    # vmap over states and a derivative through a step
    xs = jax.tree_util.tree_map(lambda a: jnp.stack([a, a]), x0)
    out, _ = jax.jit(jax.vmap(lambda x: al.step(x, 0.0, dt, ip, s)))(xs)
    # to a femtometre: the lateral coordinate is rounding (1.7e-21 m here), and two programs fused
    # differently round it differently (1.3e-34 m apart, measured)
    np.testing.assert_allclose(np.asarray(out.vehicle.position_m[1]), np.asarray(x1.vehicle.position_m),
                               rtol=0.0, atol=1e-15)

    def moved(vx):
        v = x0.vehicle.velocity_mps.at[0].set(vx)
        return dataclasses.replace(x0, vehicle=dataclasses.replace(x0.vehicle, velocity_mps=v))
    # forward mode, compiled (reverse mode through every step of a flight: test_gradients)
    g = float(jax.jit(jax.jacfwd(lambda vx: al.step(moved(vx), 0.0, dt, ip, s)[0].vehicle.position_m[0]))(0.0))
    h = 1e-6        # well inside the 0.01 m/s creep speed over which rolling friction bends
    x_after = lambda vx: float(step_at(moved(vx), 0.0)[0].vehicle.position_m[0])
    fd = (x_after(h) - x_after(-h)) / (2 * h)
    assert 0.0 < g < dt                     # the damped restraint holds the cradle back
    assert g == pytest.approx(fd, rel=1e-6)


def _assert_same_flight(other, ref):
    """Every metric of two forms of one flight equal to rounding (float64), on a flight that
    has contact, exit and ignition."""
    assert bool(ref.finite) and np.isfinite(float(ref.exit_time_s))
    for n in NAMES:
        a, b = float(getattr(other, n)), float(getattr(ref, n))
        assert np.isclose(a, b, rtol=1e-9, atol=1e-9, equal_nan=True), (n, a, b)


def _flight(scenario, options=None):
    return metrics_of_running(jax.jit(lambda s: run_to_end(s, jax.random.key(0), options=options))(scenario))


@pytest.mark.parametrize("options", [Options(stages="unrolled"), Options(contact_branches="step"),
                                     Options(contact_branches="none"), Options(vector_form="sum"),
                                     Options(step_unroll=3)], ids=repr)
def test_every_program_option_gives_the_same_flight(short, options):
    """Against the defaults (the stage loop, a branch per contact group, stacked vectors, one
    step a loop iteration): the four RK4 stages in line; one contact branch a step, or none
    (every contact group at every step: the skipped parts are exactly zero); the small vectors
    summed from one-hot constants (each vector exact); three steps in line. Float64: only the
    order of the additions may differ."""
    _assert_same_flight(_flight(short, options), _flight(short))


def test_the_step_reads_its_options_not_a_global(short):
    """Two forms traced in one process, one after the other and back: each program is its own
    options' (the summed vectors and the unrolled stages change the compiled program's text)."""
    lower = lambda o: jax.jit(lambda s: run_to_end(s, jax.random.key(0), options=o)).lower(short).as_text()
    ref = lower(None)
    assert lower(Options(vector_form="sum")) != ref and lower(Options(stages="unrolled")) != ref
    assert lower(Options()) == ref


@pytest.mark.parametrize("form", ["stack", "sum"])
def test_vector_assembly_equals_numpy_stack_and_cross(form):
    """`rotation.stack` and `rotation.cross` in either form: exactly jnp.stack and jnp.cross."""
    from airlaunch_jax.physics import rotation
    rng = np.random.default_rng(3)
    a, b, c = (jnp.asarray(rng.normal(size=(5, 2))) for _ in range(3))
    with rotation.vector_form(form):
        for axis in (0, 1, -1):
            got, want = rotation.stack([a, b, c], axis), jnp.stack([a, b, c], axis=axis)
            assert got.shape == want.shape and bool(jnp.all(got == want)), axis
        u, v = jnp.asarray(rng.normal(size=(7, 3))), jnp.asarray(rng.normal(size=(3,)))
        assert bool(jnp.all(jax.jit(rotation.cross)(u, v) == jnp.cross(u, v)))
        assert rotation.stack([jnp.float32(1.0), jnp.float32(2.0)], 0).dtype == jnp.float32


def test_square_root_checkpointing_gives_the_same_flight(short):
    assert sqrt_segments(1200) == 30 and sqrt_segments(700) in (25, 28)
    a = jax.jit(lambda s: run_to_end(s, jax.random.key(0)))(short)
    b = jax.jit(lambda s: run_to_end(s, jax.random.key(0), segments="sqrt"))(short)
    np.testing.assert_allclose(float(b.max_pitch_rad), float(a.max_pitch_rad), rtol=1e-12)
    with pytest.raises(ValueError, match="must divide"):
        run_to_end(short, jax.random.key(0), segments=7 * 11 * 13)


@pytest.mark.parametrize("field, value", [("stages", "fast"), ("contact_branches", "all"),
                                          ("vector_form", "concat"), ("step_unroll", 0), ("step_unroll", True)])
def test_bad_options_are_refused_by_name_with_their_value(field, value):
    with pytest.raises(OptionsError, match=rf"Options\.{field} = {value!r}: allowed"):
        Options(**{field: value})
    with pytest.raises(OptionsError, match="options = 'fast'"):
        al.simulate(al.default_scenario(), options="fast")


def test_the_package_reads_no_program_option_from_the_environment():
    """Nothing in airlaunch_jax/ reads an AIRLAUNCH_ variable: the options are arguments."""
    import pathlib
    root = pathlib.Path(al.__file__).parent
    hits = [str(p) for p in root.rglob("*.py") if "AIRLAUNCH_" in p.read_text()]
    assert hits == []


def test_auto_stages_resolve_per_backend_and_program():
    o = Options()
    assert not o.unrolled() and not o.unrolled(batched_forward=False, backend="gpu")
    assert o.unrolled(batched_forward=True, backend="gpu") and not o.unrolled(batched_forward=True, backend="cpu")
    assert o.resolved(True, "gpu").stages == "unrolled" and o.resolved(True, "cpu").stages == "loop"
    assert Options(stages="unrolled").unrolled() and not Options(stages="loop").unrolled(True, "gpu")
    assert hash(Options()) == hash(Options()) and Options() != Options(step_unroll=2)
