"""The default time step is converged: every metric within 0.2 deg (angles) or 1 % (others)
of a run at a quarter of the step."""
import dataclasses

import jax
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.sim.metrics import NAMES

jax.config.update("jax_enable_x64", True)


def _run(scenario, dt):
    s = dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, dt_s=dt))
    return aj.metrics(aj.simulate(s))


CASES = {
    "baseline": aj.default_scenario(),
    "no_parachute": dataclasses.replace(aj.default_scenario(), chute=None),
}


@pytest.mark.parametrize("case", list(CASES))
def test_quarter_step_changes_no_metric(case):
    scenario = CASES[case]
    dt = scenario.sim.dt_s
    coarse, fine = _run(scenario, dt), _run(scenario, dt / 4)
    assert bool(coarse.ignition_found) == bool(fine.ignition_found)
    for name in NAMES:
        a, b = float(getattr(coarse, name)), float(getattr(fine, name))
        if np.isnan(a) and np.isnan(b):       # e.g. no exit in the span: both agree
            continue
        if name.endswith("_deg") or name.endswith("_dps"):
            tol = 0.2                          # deg or deg/s
            assert abs(a - b) <= tol, (name, a, b)
        else:
            assert abs(a - b) <= 0.01 * abs(b), (name, a, b)
