"""Study figures are written, and the trend checker marks tables that hold and that fail."""
import dataclasses
import math

import numpy as np
import pytest

import airlaunch_jax as al
from airlaunch_jax.studies import paper as studies
from airlaunch_jax.pictures.plotting import plot_study, plot_trajectory
from airlaunch_jax.sim.metrics import NAMES


def _short(s, **carrier):
    s = dataclasses.replace(s, sim=dataclasses.replace(s.sim, duration_s=1.0))
    if carrier:
        s = dataclasses.replace(s, carrier=dataclasses.replace(s.carrier, **carrier))
    return s


@pytest.fixture(scope="module")
def short_runs():
    base = _short(al.default_scenario())
    steep = _short(al.default_scenario(), pitch_deg=8.0)
    return [("pitch 5 deg", base, al.simulate(base)), ("pitch 8 deg", steep, al.simulate(steep))]


def _is_png(path):
    data = path.read_bytes()
    return len(data) > 1000 and data[:8] == b"\x89PNG\r\n\x1a\n"


# the time panels in the order the figures draw them: (trajectory field, scale to the plot)
TIME_PANELS = (("pitch_deg", 1.0), ("pitch_rate_dps", 1.0), ("pallet_distance_m", 1.0),
               ("separation_m", 1.0), ("ceiling_clearance_m", 1.0))


def _xy(t, y):
    return np.column_stack([np.asarray(t, dtype=float), np.asarray(y, dtype=float)])


def test_plot_study_draws_each_case_on_every_panel(tmp_path, short_runs):
    path = tmp_path / "study.png"
    fig = plot_study("short study", [(label, traj) for label, _, traj in short_runs], path,
                     return_figure=True)
    assert _is_png(path)
    axes = fig.axes
    assert len(axes) == 6
    # the two cases differ, so a panel showing one case's data for the other fails below
    assert not np.allclose(np.asarray(short_runs[0][2].pitch_deg), np.asarray(short_runs[1][2].pitch_deg))
    for ax, (field, scale) in zip(axes, TIME_PANELS):
        for label, _, traj in short_runs:
            lines = [ln for ln in ax.get_lines() if ln.get_label() == label]
            assert len(lines) == 1, (field, label)
            np.testing.assert_array_equal(lines[0].get_xydata(),
                                          _xy(traj.t_s, np.asarray(getattr(traj, field)) * scale),
                                          err_msg=f"{field}, {label}")
    # each case's ignition point (the end of the span here: no peak in 1 s) on the pitch panel
    markers = [ln for ln in axes[0].get_lines() if ln.get_marker() in ("*", "X")]
    assert len(markers) == len(short_runs)
    for ln, (_, _, traj) in zip(markers, short_runs):
        m = al.metrics(traj)
        np.testing.assert_array_equal(ln.get_xydata(),
                                      [[float(m.ignition_time_s), float(m.ignition_pitch_deg)]])


def test_plot_trajectory_draws_the_run(tmp_path, short_runs):
    _, scenario, traj = short_runs[0]
    path = tmp_path / "run.png"
    fig = plot_trajectory(traj, scenario, path, return_figure=True)
    assert _is_png(path)
    panels = fig.axes[:8]          # 4 x 2 panels, then the colour bar's axes
    assert len(fig.axes) == 9
    # the time panels and the riser tension (kN): the run's line is each panel's first
    for ax, (field, scale) in zip(panels[:6], TIME_PANELS + (("riser_tension_n", 1.0e-3),)):
        np.testing.assert_array_equal(ax.get_lines()[0].get_xydata(),
                                      _xy(traj.t_s, np.asarray(getattr(traj, field)) * scale),
                                      err_msg=field)
    # both side views: the CG's and the canopy's paths in the carrier's x-z plane
    cg, chute = np.asarray(traj.vehicle_position_m), np.asarray(traj.chute_position_m)
    for ax in panels[6:]:
        by_label = {ln.get_label(): ln for ln in ax.get_lines()}
        assert {"vehicle CG", "canopy"} <= set(by_label), sorted(by_label)
        np.testing.assert_array_equal(by_label["vehicle CG"].get_xydata(), cg[:, [0, 2]])
        np.testing.assert_array_equal(by_label["canopy"].get_xydata(), chute[:, [0, 2]])
    other = tmp_path / "run_default_hold.png"
    fig = plot_trajectory(traj, None, other, return_figure=True)
    assert _is_png(other)
    np.testing.assert_array_equal(fig.axes[0].get_lines()[0].get_xydata(), _xy(traj.t_s, traj.pitch_deg))
    # the return value is the path unless the figure is asked for
    assert plot_trajectory(traj, None, other) == other


def test_studies_vary_one_value_each():
    by_id = {sid: cases for sid, _, cases in studies.STUDIES}
    assert [s.carrier.pitch_deg for _, s in by_id["3.1"]] == [3.0, 5.0, 8.0]
    assert all(s.chute.drag_area_m2 == 3.0 for _, s in by_id["3.1"])
    assert [s.chute is None for _, s in by_id["3.2"]] == [False, True]
    assert [s.chute.drag_area_m2 for _, s in by_id["3.3"]] == [2.0, 3.0, 4.0]
    assert all(s.carrier.pitch_deg == 5.0 for _, s in by_id["3.2"] + by_id["3.3"])


def _case(**values):
    row = {name: 0.0 for name in NAMES}
    row.update(ignition_found=True, finite=True)
    row.update(values)
    return row


def _table_where_all_hold():
    return {
        "3.1": {
            studies.PITCH_3: _case(exit_time_s=7.0, min_ceiling_clearance_m=0.2, ignition_altitude_m=9800.0),
            studies.PITCH_5: _case(exit_time_s=6.0, min_ceiling_clearance_m=0.4, ignition_altitude_m=9850.0),
            studies.PITCH_8: _case(exit_time_s=5.0, min_ceiling_clearance_m=0.6, ignition_altitude_m=9900.0),
        },
        "3.2": {
            studies.WITH_CHUTE: _case(exit_time_s=6.0, min_ceiling_clearance_m=0.4,
                                      ignition_pitch_deg=85.0, max_pitch_rate_dps=20.0),
            studies.WITHOUT_CHUTE: _case(exit_time_s=8.0, min_ceiling_clearance_m=-0.1,
                                         ignition_found=False, ignition_pitch_deg=140.0,
                                         max_pitch_rate_dps=35.0),
        },
        "3.3": {
            studies.CA_2: _case(max_pitch_deg=110.0, max_pitch_rate_dps=26.0, exit_time_s=6.5,
                                min_ceiling_clearance_m=0.3),
            studies.CA_3: _case(max_pitch_deg=88.0, max_pitch_rate_dps=22.0, exit_time_s=6.0,
                                min_ceiling_clearance_m=0.4),
            studies.CA_4: _case(max_pitch_deg=75.0, max_pitch_rate_dps=19.0, exit_time_s=5.5,
                                min_ceiling_clearance_m=0.5),
        },
        studies.BASELINE_STUDY: {studies.BASELINE_CASE: _case(ignition_pitch_deg=85.0)},
    }


def test_trends_hold_on_a_table_that_follows_the_paper():
    rows = studies.evaluate_trends(_table_where_all_hold())
    assert len(rows) == 14
    assert all(r.holds for r in rows), [r.claim for r in rows if not r.holds]
    text = studies.trend_table_markdown(rows)
    assert text.count("**HOLDS**") == 14 and "DOES NOT HOLD" not in text


def test_trends_fail_where_the_table_contradicts_the_paper():
    table = _table_where_all_hold()
    # exit gets later with carrier pitch, the 5 deg case strikes the ceiling
    table["3.1"][studies.PITCH_8]["exit_time_s"] = 6.5
    table["3.1"][studies.PITCH_5]["min_ceiling_clearance_m"] = -0.1
    # with the parachute: no pitch peak, and the vehicle spins faster than without
    table["3.2"][studies.WITH_CHUTE].update(ignition_found=False, ignition_pitch_deg=95.0,
                                            max_pitch_rate_dps=40.0)
    # a non-finite run fails its comparisons; equal values are no strict ordering
    table["3.3"][studies.CA_4]["max_pitch_deg"] = math.nan
    table["3.3"][studies.CA_4]["exit_time_s"] = 6.0
    # baseline below the window
    table[studies.BASELINE_STUDY][studies.BASELINE_CASE].update(ignition_pitch_deg=60.0)
    rows = studies.evaluate_trends(table)
    failed = {(r.trend[0], r.claim.split(":")[0]) for r in rows if not r.holds}
    assert failed == {
        ("1", "faster separation"), ("1", "less ceiling risk"),
        ("2", "ignition attitude reached"), ("2", "pitch rate restrained"),
        ("3", "lower max pitch"), ("3", "faster separation"),
        ("B", "75 <= ignition_pitch_deg <= 90"),
    }
    # each sub-claim is its own row: the two parts of "ignition attitude reached" both fail
    assert sum(not r.holds and r.trend.startswith("2") and "attitude" in r.claim
               for r in rows) == 2
    held = {(r.trend[0], r.claim.split(":")[0]) for r in rows if r.holds}
    assert ("1", "better ignition altitude") in held and ("3", "lower max pitch rate") in held
    assert "DOES NOT HOLD" in studies.trend_table_markdown(rows)


def test_missing_cases_fail_rather_than_raise():
    rows = studies.evaluate_trends({})
    assert len(rows) == 14 and not any(r.holds for r in rows)


def test_metrics_csv_round_trip(tmp_path):
    values = _case(exit_time_s=5.5, ignition_pitch_deg=math.nan, ignition_found=False)
    path = tmp_path / "m.csv"
    studies.write_metrics_csv([{"study": "3.2", "case": studies.WITHOUT_CHUTE,
                                "carrier_pitch_deg": 5.0, "chute_drag_area_m2": "none", **values}], path)
    back = studies.read_metrics_csv(path)["3.2"][studies.WITHOUT_CHUTE]
    assert back["exit_time_s"] == 5.5 and math.isnan(back["ignition_pitch_deg"])
    assert back["ignition_found"] is False and back["finite"] is True


def _noise_table(spread):
    """The same layout as the metrics table, every metric spreading by `spread` everywhere."""
    return {study: {case: {name: spread for name in NAMES} for case in cases}
            for study, cases in _table_where_all_hold().items()}


def test_claims_that_hold_by_less_than_their_noise_are_marginal():
    table = _table_where_all_hold()
    # the ceiling clearance steps by 0.2 m between carrier pitches (3.1), exit by 1 s
    firm = studies.evaluate_trends(table, _noise_table(0.1))
    row = next(r for r in firm if r.trend.startswith("1") and "ceiling" in r.claim)
    assert row.holds and not row.marginal
    assert row.margin == pytest.approx(0.2) and row.noise == pytest.approx(0.1)
    shaky = studies.evaluate_trends(table, _noise_table(0.3))
    row = next(r for r in shaky if r.trend.startswith("1") and "ceiling" in r.claim)
    assert row.holds and row.marginal
    exit_row = next(r for r in shaky if r.trend.startswith("1") and "exit" in r.claim)
    assert exit_row.holds and not exit_row.marginal      # 1 s step against 0.3 s
    text = studies.trend_table_markdown(shaky)
    assert "HOLDS (marginal)" in text and "0.2 vs 0.3" in text


def test_perturbed_moves_each_noise_input_by_one_percent_either_way():
    base = al.default_scenario()
    cases = studies.perturbed(base)
    assert len(cases) == 2 * len(studies.NOISE_FIELDS)
    for i, (part, name) in enumerate(studies.NOISE_FIELDS):
        nominal = getattr(getattr(base, part), name)
        low, high = (getattr(getattr(c, part), name) for c in cases[2 * i:2 * i + 2])
        assert low == pytest.approx(nominal * 0.99) and high == pytest.approx(nominal * 1.01)
        # nothing else changed
        for c in cases[2 * i:2 * i + 2]:
            assert dataclasses.replace(c, **{part: getattr(base, part)}) == base
