"""The speed suite's accuracy check (benchmarks/suite.py) can fail: planted errors just over
each kind of tolerance fail it, just under pass. (The suite itself is run by hand: timings
belong in benchmarks, not in tests.)"""
import math

import pytest

from airlaunch_jax.sim.metrics import NAMES
from benchmarks import suite

REF = {"exit_time_s": 5.39, "max_pitch_deg": 127.0, "max_pitch_rate_dps": 27.8, "ignition_time_s": 11.8,
       "ignition_pitch_deg": 127.0, "ignition_pitch_rate_dps": 0.0, "ignition_altitude_m": 9806.0,
       "ignition_separation_m": 250.7, "min_ceiling_clearance_m": 1.32}


def _worst(changes):
    run = dict(REF, **changes)
    return suite.compare([run], [REF], ["default"])[0]


def test_every_metric_has_a_reference_value():
    assert set(REF) == set(NAMES)


@pytest.mark.parametrize("name, under, over", [
    ("max_pitch_deg", 0.19, 0.21),                     # 0.2 deg on angles
    ("exit_time_s", 0.0099 * 5.39, 0.0101 * 5.39),     # 1 % on the others
    ("ignition_altitude_m", 1.9, 2.1),                 # absolute: 1 % of 10 km could not fail
    ("ignition_separation_m", 2.4, 2.6),
    ("ignition_pitch_rate_dps", 0.27, 0.29),           # absolute: zero at a found peak
    ("min_ceiling_clearance_m", 0.012, 0.014),
])
def test_planted_errors_pass_under_and_fail_over_the_tolerance(name, under, over):
    assert _worst({name: REF[name] + under}) < 1.0
    assert _worst({name: REF[name] - over}) > 1.0


def test_nan_in_one_run_fails_and_in_both_passes():
    assert math.isinf(_worst({"exit_time_s": float("nan")}))
    ref = dict(REF, exit_time_s=float("nan"))
    assert suite.compare([dict(ref)], [ref], ["x"])[0] == 0.0
