"""The derivative is the slope of the trend where the exit moves: a fine carrier-pitch scan at
CG 0.45 (where the skid tip's end once released the rail within a fortieth of a step, and the
maximum pitch came as a staircase whose treads were what forward mode returned, and where a
10 ms step with no sub-steps on the sill left a ripple of period one step), the least ceiling
clearance's derivative against the scan's secant, and the numerical knobs of that phase (the
tip's fade, the sub-step count) halved and doubled. The full map over the design
box is `python -m benchmarks.gradient_map` (results/gradient_map.md)."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.sim.metrics import metrics_of_running
from airlaunch_jax.sim.trajectory import run_to_end

jax.config.update("jax_enable_x64", True)

BASE = aj.default_scenario()
BASE = dataclasses.replace(BASE, vehicle=dataclasses.replace(BASE.vehicle, cg_from_nozzle_fraction=0.45),
                           chute=dataclasses.replace(BASE.chute, drag_area_m2=3.079))
STEP_DEG = 0.004
PITCHES = 4.06 + STEP_DEG * np.arange(9)


def _metrics(pitch, axis_name=None):
    s = dataclasses.replace(BASE, carrier=dataclasses.replace(BASE.carrier, pitch_deg=pitch))
    m = metrics_of_running(run_to_end(s, jax.random.key(0), axis_name=axis_name))
    return jnp.stack([m.max_pitch_deg, m.min_ceiling_clearance_m])


@pytest.fixture(scope="module")
def scan():
    return np.asarray(jax.jit(jax.vmap(lambda p: _metrics(p, "p"), axis_name="p"))(jnp.asarray(PITCHES)))


def test_max_pitch_falls_along_its_trend_without_steps(scan):
    """Neighbours 0.004 deg apart differ by the trend's step (-1.4 deg/deg: 0.0056 deg) give or
    take a tenth of it; the staircase's jumps were 0.03 deg, five trend steps."""
    y = scan[:, 0]
    trend = np.polyfit(PITCHES, y, 1)[0]
    assert -1.6 < trend < -1.2
    np.testing.assert_allclose(np.diff(y), trend * STEP_DEG, rtol=0, atol=0.25 * abs(trend) * STEP_DEG)


@pytest.fixture(scope="module")
def slopes():
    """Forward mode of both metrics at every scan point: one program."""
    return np.asarray(jax.jit(jax.vmap(jax.jacfwd(lambda p: _metrics(p, "p")), axis_name="p"))(jnp.asarray(PITCHES)))


def test_clearance_derivative_is_the_secant(scan, slopes):
    d = slopes[4, 1]
    secant = (scan[-1, 1] - scan[0, 1]) / (PITCHES[-1] - PITCHES[0])
    assert abs(secant) > 1e-3
    np.testing.assert_allclose(d, secant, rtol=0.02)


def test_max_pitch_derivative_is_the_trend_at_every_scan_point(scan, slopes):
    """Forward mode at the scan's points against the scan's least-squares slope: within 5 %
    (the secant over 0.032 deg), where a step of 10 ms with no sub-steps on the sill gave
    -1.62 to -1.11 against -1.39, up to 20 % off (results/gradient_map.md)."""
    trend = np.polyfit(PITCHES, scan[:, 0], 1)[0]
    np.testing.assert_allclose(slopes[:, 0], trend, rtol=0.05)


def _run(cases):
    """Every metric but the ignition pitch rate (zero at a peak) for each case, one batch."""
    from airlaunch_jax.sim.metrics import NAMES
    names = [n for n in NAMES if n != "ignition_pitch_rate_dps"]
    batch = jax.tree_util.tree_map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *cases)
    m = jax.jit(jax.vmap(lambda s: metrics_of_running(run_to_end(s, jax.random.key(0), axis_name="c")),
                         axis_name="c"))(batch)
    return names, np.stack([np.asarray(getattr(m, n)) for n in names], 1)


AT = dataclasses.replace(BASE, carrier=dataclasses.replace(BASE.carrier, pitch_deg=4.08))


@pytest.fixture(scope="module")
def noise():
    """The metrics at AT (row 0) and with the carrier pitch or the drag area moved by 1 %."""
    cases = [AT]
    for part, name in (("carrier", "pitch_deg"), ("chute", "drag_area_m2")):
        for f in (0.99, 1.01):
            obj = getattr(AT, part)
            cases.append(dataclasses.replace(AT, **{part: dataclasses.replace(obj, **{name: f * getattr(obj, name)})}))
    names, values = _run(cases)
    spread = np.ptp(values, axis=0)
    assert np.all(spread > 0)
    return names, values, spread


def test_the_tip_fade_width_moves_metrics_less_than_their_noise(monkeypatch, noise):
    """Where the fade acts (the scan's configuration, pitch 4.08 deg): halving or doubling
    `contact.TIP_FADE_M` moves every metric less than moving the carrier pitch or the drag area
    by 1 % does. (At the default CG the rail lifts clear before the tip's end: no effect.)"""
    from airlaunch_jax.physics import contact
    names, values, spread = noise
    moved = []
    for factor in (0.5, 2.0):
        monkeypatch.setattr(contact, "TIP_FADE_M", factor * 0.25)
        moved.append(_run([AT])[1][0])
    monkeypatch.undo()
    assert contact.TIP_FADE_M == 0.25
    shift = np.max(np.abs(np.array(moved) - values[0]), axis=0)
    assert np.all(shift < spread), dict(zip(names, zip(shift, spread)))


def test_the_sub_step_count_halved_and_doubled_moves_metrics_less_than_their_noise(noise):
    """`sim.sill_substeps` is a numerical knob: 2 or 8 sub-steps instead of 4 on the sill move
    every metric less than 1 % input changes do."""
    names, values, spread = noise
    assert AT.sim.sill_substeps == 4
    moved = [_run([dataclasses.replace(AT, sim=dataclasses.replace(AT.sim, sill_substeps=n))])[1][0] for n in (2, 8)]
    shift = np.max(np.abs(np.array(moved) - values[0]), axis=0)
    assert np.all(shift < spread), dict(zip(names, zip(shift, spread)))
