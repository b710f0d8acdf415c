"""Dispersions: the shipped file, the refusals (each naming the key), the samplers' statistics."""
import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.model.dispersions import (DispersionError, Dispersions, Fixed, Normal, TruncatedNormal,
                                       Uniform, default_dispersions, dispersions_from_dict,
                                       dispersions_to_toml, load_dispersions)

BASE = aj.default_scenario()


def _write(tmp_path, text):
    p = tmp_path / "d.toml"
    p.write_text(text)
    return p


def test_default_dispersions_load_and_every_entry_has_a_source():
    d = default_dispersions()
    assert len(d.fields) >= 10
    for path in d.paths:
        src = d.sources.get(path, "")
        assert len(src) > 10, path
    # the fields the issue names are all dispersed
    for path in ("vehicle.mass_kg", "chute.drag_area_m2", "carrier.pitch_deg", "hold.friction_coefficient",
                 "vehicle.cg_from_nozzle_fraction", "hold.release_delay_s", "chute.fill_constant",
                 "chute.riser_rated_strain", "carrier.speed_mps", "carrier.altitude_m",
                 "turbulence.intensity_mps"):
        assert path in d.fields, path
    # turbulence: off in the default scenario, on in the default dispersions
    assert BASE.turbulence.intensity_mps == 0.0
    assert d.fields["turbulence.intensity_mps"].support()[0] > 0.0


def test_toml_round_trip(tmp_path):
    d = default_dispersions()
    p = _write(tmp_path, dispersions_to_toml(d))
    back = load_dispersions(p)
    assert back.fields == d.fields and back.sources == d.sources


@pytest.mark.parametrize("text, words", [
    ('[vehicle.mass_kgg]\ndist = "fixed"\nvalue = 1.0\n', ["vehicle.mass_kgg", "did you mean 'mass_kg'"]),
    ('[vehicel.mass_kg]\ndist = "fixed"\nvalue = 1.0\n', ["vehicel.mass_kg", "unknown part"]),
    ('[vehicle.body_stations]\ndist = "fixed"\nvalue = 8.0\n', ["vehicle.body_stations", "only float fields"]),
    ('[sim.dt_s]\ndist = "fixed"\nvalue = 0.01\n', ["sim.dt_s", "only float fields"]),
    ('[vehicle.mass_kg]\ndist = "gaussian"\nmean = 1.0\n', ["vehicle.mass_kg.dist", "'gaussian'", "normal"]),
    ('[vehicle.mass_kg]\ndist = "normal"\nmean = 32700.0\n', ["vehicle.mass_kg", "needs std"]),
    ('[vehicle.mass_kg]\ndist = "normal"\nmean = 32700.0\nstd = 10.0\nlo = 1.0\n',
     ["vehicle.mass_kg", "unexpected key(s) lo"]),
    ('[vehicle.mass_kg]\ndist = "normal"\nmean = "heavy"\nstd = 10.0\n', ["vehicle.mass_kg.mean", "finite number"]),
    ('[vehicle.mass_kg]\ndist = "normal"\nmean = 32700.0\nstd = -1.0\n', ["vehicle.mass_kg", "std = -1.0"]),
    ('[vehicle.mass_kg]\ndist = "uniform"\nlo = 5.0\nhi = 5.0\n', ["vehicle.mass_kg", "below hi"]),
    ('[vehicle]\nmass_kg = 3.0\n', ["vehicle.mass_kg", "expected a table"]),
    ('[vehicle.mass_kg\n', ["not valid TOML"]),
])
def test_malformed_files_are_refused_naming_the_key(tmp_path, text, words):
    with pytest.raises(DispersionError) as e:
        load_dispersions(_write(tmp_path, text))
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_a_normal_that_leaves_the_range_is_refused_with_truncation_suggested(tmp_path):
    p = _write(tmp_path, '[hold.friction_coefficient]\ndist = "normal"\nmean = 0.02\nstd = 0.01\n')
    with pytest.raises(DispersionError) as e:
        load_dispersions(p)
    msg = str(e.value)
    assert "hold.friction_coefficient" in msg and "[0, 1]" in msg and "TruncatedNormal" in msg
    # the same spread truncated at the range's edge is accepted
    ok = _write(tmp_path, '[hold.friction_coefficient]\ndist = "truncated_normal"\nmean = 0.02\n'
                          'std = 0.01\nlo = 0.0\nhi = 0.05\n')
    assert isinstance(load_dispersions(ok).fields["hold.friction_coefficient"], TruncatedNormal)


def test_a_uniform_past_an_open_bound_is_refused():
    d = Dispersions({"chute.drag_area_m2": Uniform(0.0, 4.0)})   # drag area range is (0, 50]
    with pytest.raises(DispersionError, match=r"chute.drag_area_m2.*\(0, 50\]"):
        d.check(BASE)


def test_a_spread_that_breaks_the_time_step_bound_is_refused():
    # a riser 40x stiffer than rated makes the canopy-on-riser mode too fast for dt = 10 ms
    d = Dispersions({"chute.riser_rated_strain": Uniform(0.005 + 0.01, 0.25)})
    with pytest.raises(DispersionError, match="chute.riser_rated_strain.*at 0.015"):
        d.check(BASE)


def test_a_switched_off_part_cannot_be_dispersed():
    d = Dispersions({"chute.drag_area_m2": Uniform(2.0, 4.0)})
    with pytest.raises(DispersionError, match="chute.drag_area_m2.*switched off"):
        d.check(dataclasses.replace(BASE, chute=None))


def test_python_objects_are_checked_on_construction():
    with pytest.raises(DispersionError, match="vehicle.mass_kg: expected Normal"):
        Dispersions({"vehicle.mass_kg": (32700.0, 300.0)})
    with pytest.raises(DispersionError, match="lo = 3.0 must be below hi = 2.0"):
        Dispersions({"chute.drag_area_m2": TruncatedNormal(2.5, 1.0, 3.0, 2.0)})


N = 40_000


def _draws(dist):
    d = Dispersions({"vehicle.mass_kg": dist})
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.key(7), i))(jnp.arange(N))
    return np.asarray(jax.vmap(lambda k: d.sample(k, jnp.float64)["vehicle.mass_kg"])(keys))


def test_samplers_have_their_distributions_moments():
    se = lambda std: 5.0 * std / math.sqrt(N)        # 5 standard errors of the mean
    x = _draws(Normal(32700.0, 300.0))
    assert abs(x.mean() - 32700.0) < se(300.0)
    assert abs(x.std() / 300.0 - 1.0) < 5.0 / math.sqrt(2 * N)
    u = _draws(Uniform(30000.0, 34000.0))
    assert u.min() >= 30000.0 and u.max() <= 34000.0
    assert abs(u.mean() - 32000.0) < se(4000.0 / math.sqrt(12.0))
    assert abs(u.std() / (4000.0 / math.sqrt(12.0)) - 1.0) < 0.02
    tn = TruncatedNormal(32700.0, 300.0, 32500.0, 33500.0)
    t = _draws(tn)
    assert t.min() >= 32500.0 and t.max() <= 33500.0
    assert abs(t.std() / tn.spread() - 1.0) < 0.02    # spread() is the truncated normal's std
    # its mean from the closed form: mean + std (phi(a) - phi(b)) / (Phi(b) - Phi(a))
    a, b = (32500.0 - 32700.0) / 300.0, (33500.0 - 32700.0) / 300.0
    phi = lambda z: math.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)
    cdf = lambda z: 0.5 * (1 + math.erf(z / math.sqrt(2)))
    mean = 32700.0 + 300.0 * (phi(a) - phi(b)) / (cdf(b) - cdf(a))
    assert abs(t.mean() - mean) < se(tn.spread())
    assert np.all(_draws(Fixed(32000.0)) == 32000.0)


def test_a_fields_draw_does_not_depend_on_the_other_fields():
    key = jax.random.key(3)
    one = Dispersions({"vehicle.mass_kg": Normal(32700.0, 300.0)}).sample(key, jnp.float64)
    many = Dispersions({"chute.drag_area_m2": Uniform(2.0, 4.0), "vehicle.mass_kg": Normal(32700.0, 300.0),
                        "carrier.pitch_deg": Normal(5.0, 0.2)}).sample(key, jnp.float64)
    assert float(one["vehicle.mass_kg"]) == float(many["vehicle.mass_kg"])
    assert float(many["chute.drag_area_m2"]) != float(many["carrier.pitch_deg"])


def test_apply_sets_the_fields():
    d = dispersions_from_dict({"vehicle": {"mass_kg": {"dist": "fixed", "value": 30000.0}},
                               "chute": {"drag_area_m2": {"dist": "fixed", "value": 2.5}}})
    s = d.apply(BASE, {"vehicle.mass_kg": 30000.0, "chute.drag_area_m2": 2.5})
    assert s.vehicle.mass_kg == 30000.0 and s.chute.drag_area_m2 == 2.5
    assert s.carrier == BASE.carrier and s.vehicle.length_m == BASE.vehicle.length_m
