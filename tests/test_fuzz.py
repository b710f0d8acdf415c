"""Fuzzing: every scenario the validator accepts flies a finite, flagged extraction, and every
mutated input file is loaded or refused by name, never a traceback.

The scenario fuzzer is `benchmarks.fuzz` (its module docstring says what it draws and counts);
here 160 seeded draws, run together through the Monte Carlo's per-sample program (one
compilation), as a slow check (`python -m benchmarks.slow_checks`); `python -m benchmarks.fuzz
--n 10000` is the full count (results/fuzz.md).
"""
import os
import re
import shutil

import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.model.dispersions import DispersionError, load_dispersions
from airlaunch_jax.wake.fit import SHIPPED_FIT, WakeTableError, load_fitted_wake
from benchmarks import fuzz

DATA = os.path.join(os.path.dirname(aj.__file__), "data")


@pytest.mark.slow
def test_fuzzed_scenarios_are_refused_by_name_or_fly_finite_and_flagged():
    c = fuzz.fuzz(160, seed=11, block=64, n_grad=8)
    assert c["defects"] == [], c["defects"][:5]
    assert c["refused"] + c["accepted"] == 160 and c["accepted"] >= 5
    assert sum(c["refused_by"].values()) == c["refused"]          # every refusal named a field
    assert c["non_finite"] == 0, c
    assert c["gradients_checked"] == min(8, c["finite"])


def test_the_fuzzer_finds_what_it_is_for():
    """Planted defects must count: a refusal whose message names no field, and an exception
    that is not a `ScenarioError`, are each a defect; a refusal is told by the field it names."""
    s = aj.default_scenario()
    kind, named = fuzz.classify(s)
    assert kind == "accepted" and named is None
    bad = fuzz.classify(aj.Scenario(carrier=aj.Carrier(pitch_deg=25.0)))
    assert bad == ("refused", "carrier.pitch_deg")

    class NoField(aj.ScenarioError):
        pass

    original = aj.validate

    def planted(scenario):
        raise NoField("something is off")

    def crash(scenario):
        raise ZeroDivisionError("planted")
    try:
        aj.validate = planted
        assert fuzz.classify(s)[0] == "defect"
        aj.validate = crash
        assert fuzz.classify(s) == ("defect", "ZeroDivisionError: planted")
    finally:
        aj.validate = original


def _mutations(text, rng, n):
    """n mutated copies of a TOML text: a number replaced by garbage, NaN, a negative or a huge
    value, a string or a list; a line deleted or duplicated; a key renamed; the text cut short."""
    lines = text.split("\n")
    numeric = [i for i, l in enumerate(lines) if re.match(r"^\s*\w+\s*=\s*-?[0-9.]", l)]
    keyed = [i for i, l in enumerate(lines) if re.match(r"^\s*\w+\s*=", l)]
    out = []
    for _ in range(n):
        ls = list(lines)
        op = rng.integers(7)
        if op <= 2 and numeric:
            i = int(rng.choice(numeric))
            key = ls[i].split("=")[0]
            ls[i] = key + "= " + str(rng.choice(["nan", "-1.0", "1e30", '"fast"', "[1, 2]", "0", "inf"]))
        elif op == 3 and keyed:
            del ls[int(rng.choice(keyed))]
        elif op == 4 and keyed:
            i = int(rng.choice(keyed))
            ls.insert(i, ls[i])
        elif op == 5 and keyed:
            i = int(rng.choice(keyed))
            ls[i] = "x" + ls[i].lstrip()
        else:
            ls = ls[:int(rng.integers(1, len(ls)))]
        out.append("\n".join(ls))
    return out


@pytest.mark.parametrize("name", ["default_scenario.toml", "default_dispersions.toml"])
def test_mutated_input_files_are_loaded_or_refused_by_name(tmp_path, name):
    text = open(os.path.join(DATA, name)).read()
    rng = np.random.default_rng(5)
    loaded = refused = 0
    for k, mutated in enumerate(_mutations(text, rng, 60)):
        path = tmp_path / f"{k}.toml"
        path.write_text(mutated)
        try:
            if name == "default_scenario.toml":
                aj.load_scenario(str(path))
            else:
                load_dispersions(str(path))
            loaded += 1
        except (aj.ScenarioError, DispersionError) as e:
            refused += 1
            assert str(path) in str(e) or re.search(r"\w+\.\w+", str(e)), str(e)
    assert loaded + refused == 60 and refused >= 20


def test_mutated_wake_files_are_loaded_or_refused_by_name(tmp_path):
    rng = np.random.default_rng(9)
    with np.load(SHIPPED_FIT, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    refused = 0
    for k in range(24):
        mutated = dict(arrays)
        key = str(rng.choice(sorted(mutated)))
        op = k % 4
        if op == 0:
            del mutated[key]
        elif op == 1 and np.issubdtype(mutated[key].dtype, np.floating):
            a = mutated[key].copy()
            a.reshape(-1)[0] = np.nan
            mutated[key] = a
        elif op == 2:
            mutated[key] = np.zeros((2,) * max(1, mutated[key].ndim - 1))
        else:
            mutated[key] = np.array("garbage")
        path = tmp_path / f"{k}.npz"
        np.savez(path, **mutated)
        try:
            load_fitted_wake(str(path))
        except (WakeTableError, aj.ScenarioError) as e:
            refused += 1
            assert str(path) in str(e) or "wake" in str(e), str(e)
    assert refused >= 12
    cut = tmp_path / "cut.npz"
    shutil.copy(SHIPPED_FIT, cut)
    with open(cut, "r+b") as f:
        f.truncate(1000)
    with pytest.raises(WakeTableError):
        load_fitted_wake(str(cut))
