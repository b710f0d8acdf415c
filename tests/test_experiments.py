"""Observations in: experiments from TOML and CSV, and every malformed input refused by name."""
import dataclasses

import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.calibration.experiments import (CHANNELS, Experiment, ExperimentError, Series, Statement,
                                                   check_experiments, load_experiments)

SHORT = dataclasses.replace(aj.default_scenario(), sim=aj.Sim(duration_s=3.0))


def _write(tmp_path, text, csv=None):
    if csv is not None:
        (tmp_path / "s.csv").write_text(csv)
    p = tmp_path / "e.toml"
    p.write_text(text)
    return p


GOOD = """
[[experiment]]
name = "drop-1"
source = "synthetic"
scenario = { carrier.pitch_deg = 4.0 }
[[experiment.series]]
channel = "pitch_deg"
csv = "s.csv"
std = 0.5
[[experiment.series]]
channel = "pallet_distance_m"
times_s = [0.5, 1.0, 1.5]
values = [0.1, 0.4, 0.9]
std = [0.01, 0.02, 0.03]
[[experiment.statement]]
metric = "ignition_pitch_deg"
lo = 75.0
hi = 90.0
edge = 1.0
[[experiment.statement]]
metric = "exit_time_s"
value = 2.5
std = 0.1
"""


def test_a_file_with_csv_and_inline_series_and_both_kinds_of_statement_loads(tmp_path):
    p = _write(tmp_path, GOOD, "t_s,value\n0.0,5.0\n0.04,5.1\n# a comment\n0.08,5.3\n")
    (e,) = load_experiments(p, SHORT)
    assert e.name == "drop-1" and e.overrides == {"carrier.pitch_deg": 4.0}
    pitch, pallet = e.series
    np.testing.assert_array_equal(pitch.times_s, [0.0, 0.04, 0.08])
    np.testing.assert_array_equal(pitch.values, [5.0, 5.1, 5.3])
    np.testing.assert_array_equal(pitch.std, [0.5, 0.5, 0.5])
    np.testing.assert_array_equal(pallet.std, [0.01, 0.02, 0.03])
    assert e.statements[0].is_interval and not e.statements[1].is_interval
    assert e.count() == 3 + 3 + 2
    assert e.scenario(SHORT).carrier.pitch_deg == 4.0


def test_a_std_column_in_the_file_gives_each_points_noise(tmp_path):
    text = GOOD.replace('csv = "s.csv"\nstd = 0.5', 'csv = "s.csv"')
    p = _write(tmp_path, text, "t_s,value,std\n0.0,5.0,0.2\n0.04,5.1,0.3\n")
    (e,) = load_experiments(p, SHORT)
    np.testing.assert_array_equal(e.series[0].std, [0.2, 0.3])


@pytest.mark.parametrize("edit, csv, words", [
    (('channel = "pitch_deg"', 'channel = "pitch_angle"'), None, "unknown channel 'pitch_angle'"),
    (('metric = "exit_time_s"', 'metric = "exit_s"'), None, "unknown metric 'exit_s'"),
    (("value = 2.5\nstd = 0.1", "value = 2.5\nstd = 0.0"), None, "std = 0.0: must be > 0"),
    (("std = [0.01, 0.02, 0.03]", "std = [0.01, -0.02, 0.03]"), None, "std[1] = -0.02: must be > 0"),
    (("times_s = [0.5, 1.0, 1.5]", "times_s = [0.5, 1.5, 1.0]"), None, "times_s[2] = 1.0 does not increase"),
    (("times_s = [0.5, 1.0, 1.5]", "times_s = [0.5, 1.0, 4.5]"), None, "time 4.5 s is outside the simulated span"),
    (("values = [0.1, 0.4, 0.9]", "values = [0.1, nan, 0.9]"), None, "values[1] = nan: expected a finite number"),
    (("carrier.pitch_deg = 4.0", "carrier.pitch = 4.0"), None, "unknown field 'pitch'"),
    (("carrier.pitch_deg = 4.0", "vehicle.body_stations = 8"), None, "only float fields"),
    (("carrier.pitch_deg = 4.0", "carrier.pitch_deg = 40.0"), None, "carrier.pitch_deg = 40.0 is outside"),
    (("lo = 75.0\nhi = 90.0", "lo = 95.0\nhi = 90.0"), None, "lo = 95.0 must be below hi = 90.0"),
    (("edge = 1.0", "edge = 1.0\nstd = 1.0"), None, "either value and std, or lo, hi and edge"),
    (('std = 0.5\n', 'std = 0.5\nunits = "deg"\n'), None, "unexpected key(s) units"),
], ids=["channel", "metric", "statement std", "series std", "times order", "span", "nan", "override name",
        "static override", "override range", "interval", "statement kind", "series key"])
def test_bad_input_is_refused_by_name(tmp_path, edit, csv, words):
    old, new = edit
    assert old in GOOD
    p = _write(tmp_path, GOOD.replace(old, new, 1), csv or "t_s,value\n0.0,5.0\n0.04,5.1\n")
    with pytest.raises(ExperimentError) as info:
        load_experiments(p, SHORT)
    assert words in str(info.value)
    assert "drop-1" in str(info.value) or "pitch_angle" in str(info.value) or "exit_s" in str(info.value)


@pytest.mark.parametrize("csv, words", [
    ("time,value\n0.0,5.0\n", "the header row must be 't_s,value'"),
    ("t_s,value\n0.0,five\n", "could not convert"),
    ("t_s,value\n0.0,5.0\n0.04,nan\n", "values[1] = nan"),
])
def test_a_bad_csv_is_refused_by_name(tmp_path, csv, words):
    p = _write(tmp_path, GOOD, csv)
    with pytest.raises(ExperimentError) as info:
        load_experiments(p, SHORT)
    assert words in str(info.value) and "series 1" in str(info.value)


def test_an_experiment_that_fixes_a_calibrated_path_or_observes_nothing_is_refused():
    s = Series("pitch_deg", [0.0, 1.0], [5.0, 5.0], 0.5)
    e = Experiment("a", {"chute.drag_area_m2": 3.0}, (s,))
    with pytest.raises(ExperimentError, match="chute.drag_area_m2 = 3.0: the path is calibrated"):
        check_experiments([e], SHORT, calibrated=("chute.drag_area_m2",))
    with pytest.raises(ExperimentError, match="observes nothing"):
        Experiment("b")
    with pytest.raises(ExperimentError, match="the name is used twice"):
        check_experiments([Experiment("a", {}, (s,)), Experiment("a", {}, (s,))], SHORT)


def test_every_channel_is_a_scalar_channel_of_a_trajectory():
    fields = {f.name for f in dataclasses.fields(aj.Trajectory)}
    assert set(CHANNELS) <= fields
    with pytest.raises(ExperimentError, match="unknown channel 'vehicle_position_m'"):
        Series("vehicle_position_m", [0.0], [1.0], 1.0)
    assert Statement("max_pitch_deg", value=80.0, std=2.0).describe() == "max_pitch_deg = 80 +- 2"


def test_the_shipped_paper_experiments_and_priors_load():
    from importlib import resources
    from airlaunch_jax.model.dispersions import load_dispersions
    root = resources.files("airlaunch_jax") / "data"
    (e,) = load_experiments(root / "paper_experiments.toml")
    (s,) = e.statements
    assert (s.metric, s.lo, s.hi) == ("ignition_pitch_deg", 75.0, 90.0)
    priors = load_dispersions(root / "paper_priors.toml")
    assert "vehicle.cg_from_nozzle_fraction" in priors.paths and all(priors.sources[p] for p in priors.paths)


def test_the_command_refuses_a_bad_experiments_file_by_name(tmp_path, capsys):
    from airlaunch_jax.cli import main
    p = _write(tmp_path, GOOD.replace('channel = "pitch_deg"', 'channel = "pitch_angle"'), "t_s,value\n0.0,5.0\n")
    priors = tmp_path / "p.toml"
    priors.write_text('[chute.drag_area_m2]\ndist = "uniform"\nlo = 1.0\nhi = 6.0\n')
    assert main(["calibrate", str(p), "--priors", str(priors), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "unknown channel 'pitch_angle'" in err and "drop-1" in err
    assert not (tmp_path / "out").exists()
