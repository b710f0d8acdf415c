"""Exit and ignition events of the running reductions, on synthetic observables.

`start_running` and `update_running` see one `Observables` per step. The exit is the cradle's
forward end passing the sill (its carrier x falling through 0), the ignition the first pitch
peak after the exit (pitch rate falling through 0); both are located by linear interpolation
inside the step where the sign changes, and the ignition's pitch, altitude and separation
are interpolated with the same fraction. Here the observables are built by hand, so every
expected value is a one-line closed form; a last test checks, on real runs, that the event
times vary continuously with the carrier pitch.
"""
import dataclasses
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.sim.integrate import hermite_peak, parabola_minimum, start_running, update_running
from airlaunch_jax.sim.metrics import metrics
from airlaunch_jax.sim.observe import Observables

jax.config.update("jax_enable_x64", True)

STATE = {"position": jnp.zeros(3), "quaternion": jnp.array([1.0, 0.0, 0.0, 0.0])}
_update = jax.jit(update_running)


def obs(front, rate=0.1, pitch=0.2, altitude=9_000.0, separation=10.0, clearance=1.0, penetration=0.2,
        climb=0.0, separating=0.0):
    f = lambda x: jnp.asarray(x, dtype=jnp.float64)
    return Observables(pitch_raw_rad=f(pitch), pitch_rate_radps=f(rate), pallet_distance_m=f(0.0),
                       separation_m=f(separation), separation_rate_mps=f(separating),
                       ceiling_clearance_m=f(clearance), altitude_m=f(altitude), climb_rate_mps=f(climb),
                       cradle_front_x_m=f(front), penetration_ratio=f(penetration))


def run(times, samples, state=STATE):
    """Reductions after feeding samples[i] at times[i] (times[0] = 0 starts them)."""
    assert times[0] == 0.0
    r = start_running(samples[0])
    history = [r]
    for t, o in zip(times[1:], samples[1:]):
        r = _update(r, o, jnp.asarray(t, dtype=jnp.float64), state)
        history.append(r)
    return r, history


def lerp(a, b, frac):
    return a + frac * (b - a)


# ----------------------------------------------------------------------------------- exit

def test_exit_time_is_interpolated_inside_the_step():
    # uneven steps: the interpolation uses each step's own length
    times = [0.0, 0.01, 0.025, 0.032, 0.05]
    fronts = [0.5, 0.3, 0.1, -0.2, -0.6]
    r, history = run(times, [obs(x) for x in fronts])
    for h in history[:3]:                       # not yet out: no exit time
        assert not bool(h.exited) and np.isnan(float(h.exit_time_s))
    assert bool(history[3].exited)
    expected = 0.025 + (0.032 - 0.025) * 0.1 / (0.1 + 0.2)
    np.testing.assert_allclose(float(history[3].exit_time_s), expected, rtol=1e-14)
    np.testing.assert_allclose(float(r.exit_time_s), expected, rtol=1e-14)


def test_exit_on_a_sample_is_that_sample_time():
    r, _ = run([0.0, 0.01, 0.02, 0.03], [obs(x) for x in (0.2, 0.1, 0.0, -0.1)])
    assert float(r.exit_time_s) == pytest.approx(0.02, abs=1e-15)


def test_exit_is_recorded_once():
    """Rocking back over the sill and out again does not move the exit time."""
    times = [0.0, 0.01, 0.02, 0.03, 0.04]
    r, _ = run(times, [obs(x) for x in (0.2, -0.1, 0.3, -0.4, -0.8)])
    np.testing.assert_allclose(float(r.exit_time_s), 0.01 * 0.2 / 0.3, rtol=1e-14)
    assert bool(r.exited)


def test_no_exit_leaves_nan_and_no_ignition():
    times = np.arange(6) * 0.01
    rates = [0.3, 0.1, -0.2, 0.2, -0.1, -0.3]           # peaks, but the cradle never leaves
    r, _ = run(list(times), [obs(0.5 - 0.01 * i, rate=w) for i, w in enumerate(rates)])
    assert not bool(r.exited) and np.isnan(float(r.exit_time_s))
    assert not bool(r.ignited)
    m = metrics(SimpleNamespace(running=r))
    assert np.isnan(float(m.exit_time_s)) and not bool(m.ignition_found)
    assert bool(m.finite) and not bool(m.exit_found)     # a flag says it, not a silent NaN


def test_an_exit_is_flagged_found():
    r, _ = run([0.0, 0.01, 0.02], [obs(x) for x in (0.1, -0.1, -0.3)])
    m = metrics(SimpleNamespace(running=r))
    assert bool(m.exit_found) and np.isfinite(float(m.exit_time_s))


# ------------------------------------------------------------------------------- ignition

def _exit_then(rates, pitches, altitudes, separations, dt=0.01, climbs=None, separating=None):
    """Cradle out in the first step (front 0.1 -> -0.1), then the given rate history."""
    n = len(rates)
    fronts = [0.1] + [-0.1 * i for i in range(1, n)]
    climbs = [0.0] * n if climbs is None else climbs
    separating = [0.0] * n if separating is None else separating
    samples = [obs(x, rate=w, pitch=p, altitude=a, separation=s, climb=c, separating=v)
               for x, w, p, a, s, c, v in zip(fronts, rates, pitches, altitudes, separations, climbs, separating)]
    return run(list(np.arange(n) * dt), samples)


def _peak(p0, p1, w0, w1, h=0.01):
    s, v, _ = hermite_peak(jnp.float64(p0), jnp.float64(p1), jnp.float64(w0), jnp.float64(w1), jnp.float64(h))
    return float(s), float(v)


@pytest.mark.parametrize("seed", range(5))
def test_hermite_peak_is_exact_for_a_cubic(seed):
    """theta(t) = a + b t + c t^2 + d t^3 peaks inside [0, h]: its cubic Hermite interpolant is
    itself, so the peak's time and value come out to rounding (the root of b + 2ct + 3dt^2)."""
    rng = np.random.default_rng(seed)
    h, t_star = 0.01, rng.uniform(0.1, 0.9) * 0.01
    c = -rng.uniform(5.0, 50.0)                       # curvature at the peak (rad/s^2 / 2)
    d = rng.uniform(-300.0, 300.0)
    b = -(2 * c * t_star + 3 * d * t_star ** 2)         # theta'(t_star) = 0
    a = rng.uniform(-1.0, 1.0)
    theta = lambda x: a + b * x + c * x * x + d * x ** 3
    rate = lambda x: b + 2 * c * x + 3 * d * x * x
    assert rate(0.0) > 0.0 > rate(h)
    s, v = _peak(theta(0.0), theta(h), rate(0.0), rate(h), h)
    np.testing.assert_allclose(s * h, t_star, rtol=0, atol=1e-12)
    np.testing.assert_allclose(v, theta(t_star), rtol=0, atol=1e-13)
    line = rate(0.0) / (rate(0.0) - rate(h))           # the straight line's estimate is off by h^2
    assert abs(line * h - t_star) > 1e3 * abs(s * h - t_star) or abs(d) < 1.0


def test_parabola_minimum_is_exact_for_a_parabola():
    for t_star, curv, low in ((0.3, 2.0, -0.02), (-0.45, 50.0, 1.3), (0.0, 1e-3, 0.5)):
        f = [curv * (x - t_star) ** 2 + low for x in (-1.0, 0.0, 1.0)]
        np.testing.assert_allclose(float(parabola_minimum(*map(jnp.float64, f))), low, rtol=0, atol=1e-14)
    assert float(parabola_minimum(jnp.float64(0.2), jnp.float64(0.2), jnp.float64(0.2))) == 0.2   # flat


def test_ignition_is_first_peak_after_exit_located_on_the_cubic():
    """A pitch history that is a cubic in time, sampled with its rate: the ignition is its peak,
    to rounding; altitude and separation, cubics too, are read at the same instant on their own
    cubic Hermite interpolants, to rounding (the straight line between the step's ends would be
    off by an eighth of their curvature times the step squared, millimetres here)."""
    dt, t_star, c, d = 0.01, 0.0337, -20.0, 150.0
    b = -(2 * c * t_star + 3 * d * t_star ** 2)
    times = np.arange(7) * dt
    theta = 0.2 + b * times + c * times ** 2 + d * times ** 3
    rates = b + 2 * c * times + 3 * d * times ** 2
    alt = lambda x: 9000.0 - 400.0 * x - 40.0 * x ** 2 + 90.0 * x ** 3
    sep = lambda x: 5.0 + 300.0 * x + 60.0 * x ** 2 - 70.0 * x ** 3
    r, history = _exit_then(list(rates), list(theta), list(alt(times)), list(sep(times)),
                            climbs=list(-400.0 - 80.0 * times + 270.0 * times ** 2),
                            separating=list(300.0 + 120.0 * times - 210.0 * times ** 2))
    np.testing.assert_allclose(float(r.exit_time_s), 0.005, rtol=1e-12)
    assert not bool(history[3].ignited) and bool(history[4].ignited)
    np.testing.assert_allclose(float(r.ignition_time_s), t_star, rtol=0, atol=1e-12)
    np.testing.assert_allclose(float(r.ignition_pitch_rad), 0.2 + b * t_star + c * t_star ** 2 + d * t_star ** 3,
                               rtol=0, atol=1e-13)
    np.testing.assert_allclose(float(r.ignition_altitude_m), alt(t_star), rtol=0, atol=1e-10)
    np.testing.assert_allclose(float(r.ignition_separation_m), sep(t_star), rtol=0, atol=1e-12)
    s = t_star / dt - 3.0                                # the straight line between the ends
    for f, got in ((alt, r.ignition_altitude_m), (sep, r.ignition_separation_m)):
        line = f(0.03) + s * (f(0.04) - f(0.03))
        assert abs(line - f(t_star)) > 1e-4 > 1e3 * abs(float(got) - f(t_star))
    assert abs(float(r.ignition_pitch_rate_radps)) < 1e-12       # the cubic's rate at its peak
    m = metrics(SimpleNamespace(running=r))
    assert bool(m.ignition_found)
    np.testing.assert_allclose(float(m.ignition_time_s), t_star, rtol=0, atol=1e-12)
    np.testing.assert_allclose(float(m.max_pitch_deg), float(m.ignition_pitch_deg), rtol=1e-14)


def test_ignition_is_recorded_once():
    """A second peak later on does not move the ignition."""
    rates = [0.5, 0.2, -0.2, 0.3, -0.1, -0.2]
    pitches = [0.1, 0.12, 0.125, 0.13, 0.14, 0.13]
    r, _ = _exit_then(rates, pitches, [9000.0] * 6, [5.0] * 6)
    s, v = _peak(0.12, 0.125, 0.2, -0.2)
    np.testing.assert_allclose(float(r.ignition_time_s), 0.01 + 0.01 * s, rtol=1e-14)
    np.testing.assert_allclose(float(r.ignition_pitch_rad), v, rtol=1e-14)


def test_peak_before_exit_is_ignored():
    """The pitch rate peaks while the cradle is still in the hold (the vehicle tipping on the
    sill); the ignition is the next peak after the exit."""
    times = list(np.arange(8) * 0.01)
    fronts = [0.4, 0.3, 0.2, 0.1, -0.1, -0.2, -0.3, -0.4]
    rates = [0.2, 0.1, -0.1, 0.05, 0.3, 0.2, -0.1, -0.2]
    pitches = [0.1, 0.11, 0.105, 0.106, 0.11, 0.12, 0.118, 0.11]
    r, history = run(times, [obs(x, rate=w, pitch=p) for x, w, p in zip(fronts, rates, pitches)])
    assert not any(bool(h.ignited) for h in history[:6])   # the first sign change: t = 0.01-0.02
    np.testing.assert_allclose(float(r.exit_time_s), 0.035, rtol=1e-12)
    s, v = _peak(0.12, 0.118, 0.2, -0.1)
    np.testing.assert_allclose(float(r.ignition_time_s), 0.05 + 0.01 * s, rtol=1e-14)
    np.testing.assert_allclose(float(r.ignition_pitch_rad), v, rtol=1e-14)


def test_rate_falling_at_exit_waits_for_the_next_peak():
    """Exit while the pitch rate is already negative: the ignition is the next + to - change."""
    rates = [-0.1, -0.2, -0.1, 0.2, 0.1, -0.3]
    r, history = _exit_then(rates, [0.1] * 6, [9000.0] * 6, [5.0] * 6)
    assert not bool(history[3].ignited)
    s, _ = _peak(0.1, 0.1, 0.1, -0.3)
    np.testing.assert_allclose(float(r.ignition_time_s), 0.04 + 0.01 * s, rtol=1e-14)


def test_ignition_pitch_uses_the_unwrapped_pitch():
    """A peak beyond 180 deg: the raw pitch wraps to -pi, the interpolated one does not."""
    rates = [0.5, 0.4, 0.3, -0.1]
    raw = [3.0, 3.1, 3.13, 3.16 - 2.0 * np.pi]
    r, _ = _exit_then(rates, raw, [9000.0] * 4, [5.0] * 4)
    _, v = _peak(3.13, 3.16, 0.3, -0.1)
    np.testing.assert_allclose(float(r.ignition_pitch_rad), v, rtol=1e-12)
    assert v > 3.16 - 1e-9
    np.testing.assert_allclose(float(r.max_pitch_rad), v, rtol=1e-12)


def test_metrics_without_a_peak_report_end_of_span_values():
    rates = [0.5, 0.4, 0.3, 0.2, 0.15]
    pitches = [0.1, 0.2, 0.3, 0.35, 0.4]
    altitudes = [9000.0, 8990.0, 8980.0, 8970.0, 8960.0]
    separations = [5.0, 6.0, 7.0, 8.0, 9.0]
    r, _ = _exit_then(rates, pitches, altitudes, separations)
    m = metrics(SimpleNamespace(running=r))
    assert not bool(m.ignition_found) and bool(m.finite)
    assert float(m.ignition_time_s) == pytest.approx(0.04, abs=1e-15)
    np.testing.assert_allclose(float(m.ignition_pitch_deg), np.rad2deg(0.4), rtol=1e-14)
    np.testing.assert_allclose(float(m.ignition_pitch_rate_dps), np.rad2deg(0.15), rtol=1e-14)
    assert float(m.ignition_altitude_m) == 8960.0
    assert float(m.ignition_separation_m) == 9.0
    np.testing.assert_allclose(float(m.max_pitch_deg), np.rad2deg(0.4), rtol=1e-14)
    np.testing.assert_allclose(float(m.max_pitch_rate_dps), np.rad2deg(0.5), rtol=1e-14)


def test_running_extremes_and_clearance():
    times = [0.0, 0.01, 0.02, 0.03]
    samples = [obs(0.3, rate=0.1, pitch=0.1, clearance=0.5), obs(0.2, rate=0.7, pitch=0.3, clearance=-0.02),
               obs(0.1, rate=0.2, pitch=0.25, clearance=0.1), obs(0.05, rate=0.1, pitch=0.2, clearance=0.3)]
    r, _ = run(times, samples)
    assert float(r.max_pitch_rad) == pytest.approx(0.3, abs=1e-15)     # the rate never falls through 0
    # the rate peaks at the second sample: the parabola through 0.1, 0.7, 0.2
    assert float(r.max_pitch_rate_radps) == pytest.approx(0.7 + 0.1 ** 2 / (8 * 1.1), abs=1e-15)
    # the clearance dips at the second sample: the parabola through 0.5, -0.02, 0.1
    assert float(r.min_ceiling_clearance_m) == pytest.approx(-0.02 - 0.4 ** 2 / (8 * 0.64), abs=1e-15)


def test_non_finite_state_is_flagged_and_metrics_are_nan():
    bad = {"position": jnp.array([0.0, jnp.nan, 0.0]), "quaternion": STATE["quaternion"]}
    r = start_running(obs(0.1))
    r = _update(r, obs(-0.1), jnp.asarray(0.01), STATE)
    assert bool(r.finite)
    r = _update(r, obs(-0.2), jnp.asarray(0.02), bad)
    r = _update(r, obs(-0.3), jnp.asarray(0.03), STATE)           # stays flagged
    m = metrics(SimpleNamespace(running=r))
    assert not bool(m.finite) and not bool(m.ignition_found)
    assert np.isnan(float(m.exit_time_s)) and np.isnan(float(m.ignition_time_s))


# ------------------------------------------------------------ real runs: continuity in pitch

BASE = aj.default_scenario()
H_DEG = 2e-4
CENTRES = (5.0, 6.0)


def _events(pitch_deg):
    s = dataclasses.replace(BASE, carrier=dataclasses.replace(BASE.carrier, pitch_deg=pitch_deg))
    m = aj.metrics(aj.simulate(s, axis_name="p"))
    return m.exit_time_s, m.ignition_time_s, m.ignition_found


@pytest.fixture(scope="module")
def events_near_pitches():
    pitches = np.array([[c - H_DEG, c, c + H_DEG] for c in CENTRES])
    exit_t, ign_t, found = jax.jit(jax.vmap(_events, axis_name="p"))(jnp.asarray(pitches.reshape(-1)))
    return (np.asarray(exit_t).reshape(pitches.shape), np.asarray(ign_t).reshape(pitches.shape),
            np.asarray(found).reshape(pitches.shape))


@pytest.mark.parametrize("which", ["exit", "ignition"])
def test_event_times_vary_continuously_with_carrier_pitch(events_near_pitches, which):
    """Three carrier pitches 2e-4 deg apart: the first difference of the event time is nonzero
    (a time snapped to the step grid would not move at all over so small a change: the exit
    moves ~0.1 ms, a hundredth of a step) and the second difference is tiny beside it (a jump
    anywhere in the interval would make it as large as the first). Measured at 5 and 6 deg:
    |second| / |first| < 1e-3 for both events, the first difference 5e-5 to 7e-5 s."""
    exit_t, ign_t, found = events_near_pitches
    assert found.all()
    t = exit_t if which == "exit" else ign_t
    for row in t:
        first = 0.5 * (row[2] - row[0])
        second = row[2] - 2.0 * row[1] + row[0]
        assert abs(first) > 1e-7, row                       # > 0.5 ms per degree
        assert abs(second) < 0.1 * abs(first), (row, first, second)
        # and the time moves the same way on both sides
        assert np.sign(row[1] - row[0]) == np.sign(row[2] - row[1])
