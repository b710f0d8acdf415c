"""The default dtype, float32 (what a GPU runs), against float64 on the baseline.

x64 is switched on for the whole test process, so the float32 run happens in one subprocess
with JAX_ENABLE_X64=0, started first and left to run while this process computes the same
things in float64. Both execute the same source (`_COMPUTE`): the forward-mode Jacobian
(`jax.jacfwd`) of the ignition pitch and the exit time with respect to the carrier pitch and
the parachute's drag area, whose primal pass gives the baseline's metrics; the float32 side also
runs plain `simulate` on the default scenario, the program a user gets. (The float64 side skips
that second compile: its primal metrics are the same run.)

Tolerances. Measured float32 - float64 differences (CPU, this baseline) are rounding-sized: at
most 3e-4 deg on the angles, 7e-5 deg/s on the rates, 3e-6 s on the times, 3.5e-4 m on altitude
and separation (one float32 ulp of 9.8 km is 1e-3 m) and 2e-7 m on the ceiling clearance.
The bounds below sit about 100 times above that and well inside what the metrics are read
to: 0.02 deg, 0.05 deg/s, 2 ms (a fifth of a step), 5 cm and 1 mm. The Jacobian agrees to
8e-4 relative here (ignition pitch against carrier pitch) and within 4e-3 at points 1e-5 to
2e-3 deg away, a rounding scatter that the 1 % bound on the derivatives covers about twice.
It once scattered by 3 %, while the skid tip's branch was chosen by comparing two depths that
float32 cannot tell apart (tests/test_sill_contact.py). A float32 defect of the usual kinds
(a position of tens of metres losing the millimetres the contacts live on, a sum over the
1200 steps drifting, a cancellation in the canopy's added-mass terms) moves these by far more.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from airlaunch_jax.sim.metrics import NAMES

jax.config.update("jax_enable_x64", True)

REPO = Path(__file__).resolve().parents[1]

_COMPUTE = r'''
import dataclasses
import jax
import jax.numpy as jnp
import airlaunch_jax as aj
from airlaunch_jax.sim.metrics import NAMES

BASE = aj.default_scenario()

def _with(params):
    return dataclasses.replace(
        BASE, carrier=dataclasses.replace(BASE.carrier, pitch_deg=params[0]),
        chute=dataclasses.replace(BASE.chute, drag_area_m2=params[1]))

def _events(params):
    traj = aj.simulate(_with(params))
    m = aj.metrics(traj)
    aux = (jnp.stack([getattr(m, n) for n in NAMES]), m.ignition_found, m.finite, traj.vehicle_position_m[-1, 0])
    return jnp.stack([m.ignition_pitch_deg, m.exit_time_s]), aux

def compute(plain=True):
    p0 = jnp.asarray([BASE.carrier.pitch_deg, BASE.chute.drag_area_m2], dtype=jnp.result_type(float))
    jac, (vec, found, finite, state_dtype) = jax.jit(jax.jacfwd(_events, has_aux=True))(p0)
    out = {
        "x64": bool(jax.config.jax_enable_x64),
        "state_dtype": str(state_dtype.dtype), "metric_dtype": str(vec.dtype), "jac_dtype": str(jac.dtype),
        "finite": bool(finite), "ignition_found": bool(found),
        "metrics_at_p0": [float(x) for x in vec],
        "jacobian": [[float(x) for x in row] for row in jac],
    }
    if plain:     # what a user runs: simulate's own compiled program
        traj = aj.simulate(BASE)
        m = aj.metrics(traj)
        out["plain_state_dtype"] = str(traj.vehicle_position_m.dtype)
        out["plain_found"] = bool(m.finite) and bool(m.ignition_found)
        out["metrics"] = {n: float(getattr(m, n)) for n in NAMES}
        # the Monte Carlo's form of the step, the four RK4 stages in line (what a GPU compiles)
        from airlaunch_jax.sim.metrics import metrics_of_running
        from airlaunch_jax.sim.trajectory import default_key, run_to_end
        unrolled = aj.Options(stages="unrolled")
        mu = metrics_of_running(jax.jit(lambda s: run_to_end(s, default_key(), options=unrolled))(BASE))
        out["unrolled_metrics"] = {n: float(getattr(mu, n)) for n in NAMES}
    return out
'''

_SUBPROCESS = _COMPUTE + r'''
import json
print(json.dumps(compute()))
'''

TOL = {
    "exit_time_s": 2e-3,
    "max_pitch_deg": 0.02,
    "max_pitch_rate_dps": 0.05,
    "ignition_time_s": 2e-3,
    "ignition_pitch_deg": 0.02,
    "ignition_pitch_rate_dps": 0.05,
    "ignition_altitude_m": 0.05,
    "ignition_separation_m": 0.05,
    "min_ceiling_clearance_m": 1e-3,
}
JAC_RTOL = 0.01
JAC_ROWS = ("ignition_pitch_deg", "exit_time_s")
JAC_COLS = ("carrier_pitch", "drag_area")


@pytest.fixture(scope="module")
def runs():
    env = {**os.environ, "JAX_ENABLE_X64": "0"}
    proc = subprocess.Popen([sys.executable, "-c", _SUBPROCESS], env=env, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        namespace = {}
        exec(compile(_COMPUTE, "<float64 run>", "exec"), namespace)
        f64 = namespace["compute"](plain=False)
        out, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err[-4000:]
    f32 = json.loads(out.strip().splitlines()[-1])
    return f32, f64


def test_runs_are_in_the_intended_precision(runs):
    f32, f64 = runs
    assert not f32["x64"] and f64["x64"]
    dtypes = lambda r: {r[k] for k in r if k.endswith("dtype")}
    assert dtypes(f32) == {"float32"} and dtypes(f64) == {"float64"}
    assert f32["plain_found"]
    for r in runs:
        assert r["finite"] and r["ignition_found"]


def test_tolerances_cover_every_metric():
    assert set(TOL) == set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_float32_metrics_match_float64(runs, name):
    """float32 `simulate` (and the Jacobian's primal pass, and the flight with the RK4 stages
    unrolled, as the Monte Carlo runs it) against float64; the float64 values
    come from the Jacobian's primal pass, which is `simulate` too (one compile fewer here)."""
    f32, f64 = runs
    i = NAMES.index(name)
    b = f64["metrics_at_p0"][i]
    for a in (f32["metrics"][name], f32["metrics_at_p0"][i], f32["unrolled_metrics"][name]):
        assert np.isfinite(a), (name, a)
        assert abs(a - b) <= TOL[name], (name, a, b, a - b)


@pytest.mark.parametrize("col", range(2), ids=JAC_COLS)
@pytest.mark.parametrize("row", range(2), ids=JAC_ROWS)
def test_float32_forward_mode_gradient_matches_float64(runs, row, col):
    f32, f64 = runs
    a, b = f32["jacobian"][row][col], f64["jacobian"][row][col]
    assert np.isfinite(a) and abs(b) > 1e-3, (a, b)
    assert abs(a - b) <= JAC_RTOL * abs(b), (JAC_ROWS[row], JAC_COLS[col], a, b)
