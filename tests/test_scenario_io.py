"""Scenario TOML files: exact round trips, the shipped default file and the errors."""
import dataclasses
import importlib.resources
import math
import tomllib

import pytest

import airlaunch_jax as A
from airlaunch_jax import ChuteModel, ScenarioError, default_scenario, load_scenario, save_scenario
from airlaunch_jax.io.scenario_toml import scenario_to_toml


def _replace(scenario, part, **changes):
    return dataclasses.replace(scenario, **{part: dataclasses.replace(getattr(scenario, part), **changes)})


def _round_trip(scenario, tmp_path):
    path = tmp_path / "scenario.toml"
    save_scenario(scenario, path)
    return load_scenario(path)


def _write(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_round_trip_default(tmp_path):
    original = default_scenario()
    loaded = _round_trip(original, tmp_path)
    assert loaded == original


def test_round_trip_awkward_floats(tmp_path):
    s = default_scenario()
    s = _replace(s, "carrier", pitch_deg=0.1 + 0.2, speed_mps=210.0 + 1.0 / 3.0,
                 altitude_m=math.pi * 1000.0)
    s = _replace(s, "hold", friction_coefficient=1.0 / 30.0, contact_smoothing_m=1.0 / 7.0 * 1e-2,
                 contact_stiffness_npm=6.0e6 + 1e-3)
    s = _replace(s, "vehicle", mass_kg=32_700.0 + 1.0 / 3.0, yaw_deg=-1.0 / 3.0, body_stations=17)
    s = _replace(s, "chute", drag_area_m2=2.0 / 3.0, model=ChuteModel.SIMPLE)
    s = _replace(s, "sim", duration_s=0.1 + 0.7)
    # the awkward values really are not short decimals
    assert s.carrier.pitch_deg != 0.3
    loaded = _round_trip(s, tmp_path)
    assert loaded == s
    assert loaded.chute.model is ChuteModel.SIMPLE
    assert loaded.vehicle.body_stations == s.vehicle.body_stations
    assert isinstance(loaded.vehicle.body_stations, int)


@pytest.mark.parametrize("disabled", [("chute",), ("aero",), ("aero", "chute")])
def test_round_trip_disabled_parts(tmp_path, disabled):
    s = _replace(default_scenario(), "carrier", pitch_deg=1.0 / 3.0)
    s = dataclasses.replace(s, **{name: None for name in disabled})
    text = scenario_to_toml(s)
    for name in disabled:
        assert f"[{name}]\nenabled = false\n" in text
    loaded = _round_trip(s, tmp_path)
    assert loaded == s
    for name in disabled:
        assert getattr(loaded, name) is None


def test_file_is_toml_with_one_table_per_part(tmp_path):
    s = default_scenario()
    path = tmp_path / "scenario.toml"
    save_scenario(s, path)
    text = path.read_text(encoding="utf-8")
    assert text.startswith("#")
    data = tomllib.loads(text)
    assert list(data) == [f.name for f in dataclasses.fields(A.Scenario)]
    for part in data:
        if getattr(s, part) is None:               # an option off by default
            assert data[part] == {"enabled": False}
            continue
        names = [f.name for f in dataclasses.fields(getattr(s, part))]
        assert [k for k in data[part] if k != "enabled"] == names
    assert data["chute"]["model"] == s.chute.model.value
    assert data["vehicle"]["body_stations"] == s.vehicle.body_stations
    assert isinstance(data["vehicle"]["body_stations"], int)
    assert isinstance(data["carrier"]["altitude_m"], float)


def test_shipped_default_file_matches_default_scenario():
    path = importlib.resources.files("airlaunch_jax") / "data" / "default_scenario.toml"
    with importlib.resources.as_file(path) as p:
        assert load_scenario(p) == default_scenario()


def test_missing_tables_and_keys_take_defaults(tmp_path):
    path = _write(tmp_path, "[carrier]\npitch_deg = 7.5\n\n[chute]\nmodel = \"simple\"\n")
    loaded = load_scenario(path)
    d = default_scenario()
    expected = _replace(_replace(d, "carrier", pitch_deg=7.5), "chute", model=ChuteModel.SIMPLE)
    assert loaded == expected
    assert load_scenario(_write(tmp_path, "")) == d


def test_ints_accepted_for_float_fields(tmp_path):
    loaded = load_scenario(_write(tmp_path, "[carrier]\naltitude_m = 9000\n"))
    assert isinstance(loaded.carrier.altitude_m, float)
    assert loaded.carrier.altitude_m == 9000.0


def test_enabled_false_gives_none(tmp_path):
    loaded = load_scenario(_write(tmp_path, "[aero]\nenabled = false\n"))
    assert loaded.aero is None
    assert loaded.chute == default_scenario().chute


def test_unknown_key(tmp_path):
    path = _write(tmp_path, "[chute]\ndrag_aera_m2 = 3.0\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert "chute.drag_aera_m2" in msg
    assert "unknown key" in msg
    assert "drag_area_m2" in msg.split("drag_aera_m2", 1)[1]  # the allowed keys are listed


def test_enabled_not_allowed_on_required_part(tmp_path):
    with pytest.raises(ScenarioError) as err:
        load_scenario(_write(tmp_path, "[carrier]\nenabled = false\n"))
    assert "carrier.enabled" in str(err.value)


def test_unknown_table(tmp_path):
    path = _write(tmp_path, "[parachute]\ndrag_area_m2 = 3.0\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert "parachute" in msg
    assert "unknown table" in msg


def test_wrong_type(tmp_path):
    path = _write(tmp_path, "[vehicle]\nmass_kg = \"heavy\"\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert "vehicle.mass_kg" in msg
    assert "heavy" in msg


@pytest.mark.parametrize("text, key", [
    ("[vehicle]\nbody_stations = 6.5\n", "vehicle.body_stations"),
    ("[carrier]\npitch_deg = true\n", "carrier.pitch_deg"),
    ("[chute]\nenabled = \"no\"\n", "chute.enabled"),
    ("[hold]\nwidth_m = [5.0]\n", "hold.width_m"),
    ("carrier = 3.0\n", "carrier"),
])
def test_other_wrong_types(tmp_path, text, key):
    with pytest.raises(ScenarioError) as err:
        load_scenario(_write(tmp_path, text))
    assert key in str(err.value)


def test_unknown_enum_value(tmp_path):
    path = _write(tmp_path, "[chute]\nmodel = \"kirchoff\"\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert "chute.model" in msg
    assert "kirchoff" in msg
    for member in ChuteModel:
        assert member.value in msg


def test_out_of_range_value_is_refused_with_field_and_range(tmp_path):
    meta = {f.name: f.metadata for f in dataclasses.fields(A.Carrier)}["pitch_deg"]
    lo, hi = meta["range"]
    bad = hi + 5.0
    path = _write(tmp_path, f"[carrier]\npitch_deg = {bad!r}\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert "carrier.pitch_deg" in msg
    assert repr(bad) in msg
    assert f"{lo:g}" in msg and f"{hi:g}" in msg


def test_invalid_toml_is_a_scenario_error(tmp_path):
    path = _write(tmp_path, "[carrier\npitch_deg = 5.0\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert str(path) in str(err.value)
