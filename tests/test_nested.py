"""The nested Monte Carlo: a draw is the plain run centred on it, bitwise; chunk size and resume
do not change the table; refusals by name; the band's statistics against closed forms; and a
held-back known answer, the success of every sample and each draw's probability from
bisection on the one dispersed input.

Determinism runs use a 0.5 s span, as tests/test_montecarlo.py; the known answer flies 12 s."""
import dataclasses
import json
import math
import os
from math import comb

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.design.optimise import dispersions_about
from airlaunch_jax.model.dispersions import Normal, TruncatedNormal, Uniform, default_dispersions, set_path
from airlaunch_jax.model.epistemic import Epistemic, EpistemicError
from airlaunch_jax.montecarlo import MonteCarloError, load_result, monte_carlo, write_report
from airlaunch_jax.montecarlo.nested import band_of_counts, fix_epistemic, quantile_interval, value_of_knowing
from airlaunch_jax.montecarlo.program import batch_options
from airlaunch_jax.sim.metrics import metrics_of_running
from airlaunch_jax.sim.trajectory import run_to_end

jax.config.update("jax_enable_x64", True)

BASE = aj.default_scenario()
SHORT = dataclasses.replace(BASE, sim=dataclasses.replace(BASE.sim, duration_s=0.5))
DISP = default_dispersions()
CG, ETA = "vehicle.cg_from_nozzle_fraction", "aero.crossflow_factor"
EPI = Epistemic({CG: Uniform(0.43, 0.455), ETA: TruncatedNormal(0.6714, 0.035, 0.5, 0.85),
                 "hold.friction_coefficient": Uniform(0.012, 0.028)})


def _columns(r):
    out = {"index": r.index, "draw": r.draw}
    out.update({f"input.{k}": v for k, v in r.inputs.items()})
    out.update({f"epistemic.{k}": v for k, v in r.epistemic.items()})
    out.update({f"metric.{k}": v for k, v in r.metrics_dict().items()})
    return out


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(np.asarray(a[k]), np.asarray(b[k]), equal_nan=True), k


@pytest.fixture(scope="module")
def nested():
    return monte_carlo(SHORT, DISP, 40, seed=3, epistemic=EPI, n_epistemic=4, chunk_size=32, block_size=8,
                       progress=False)


def test_a_draw_is_the_plain_run_centred_on_it_bitwise(nested):
    assert nested.n == 160 and nested.n_epistemic == 4
    assert np.array_equal(nested.draw, np.repeat(np.arange(4), 40))
    theta = nested.draw_values()
    for k in (0, 3):
        s = SHORT
        for p, v in theta.items():
            s = set_path(s, p, float(v[k]))
        d = dispersions_about(DISP, {p: float(v[k]) for p, v in theta.items() if p in DISP.fields})
        plain = monte_carlo(s, d, 40, seed=3, chunk_size=32, block_size=8, progress=False)
        rows = slice(40 * k, 40 * (k + 1))
        for name, v in plain.metrics_dict().items():
            assert np.array_equal(np.asarray(v), np.asarray(nested.metrics_dict()[name])[rows], equal_nan=True), name
        for p, v in plain.inputs.items():
            assert np.array_equal(np.asarray(v), np.asarray(nested.inputs[p])[rows]), p
    # an epistemic-only path is its draw in every row of the draw; one in both scatters about it
    assert np.all(np.asarray(nested.inputs[ETA]) == np.asarray(nested.epistemic[ETA]))
    off = np.asarray(nested.inputs[CG]) - np.asarray(nested.epistemic[CG])
    assert 0.0 < np.std(off) < 0.002
    # common random numbers: sample i's aleatory offset is the same in every draw (to rounding)
    assert np.allclose(off[:40], off[120:160], rtol=0, atol=1e-15)


def test_chunk_size_and_resume_do_not_change_the_table(nested, tmp_path):
    big = monte_carlo(SHORT, DISP, 40, seed=3, epistemic=EPI, n_epistemic=4, chunk_size=160, block_size=8,
                      progress=False)
    _same(_columns(nested), _columns(big))
    out = str(tmp_path / "run")
    monte_carlo(SHORT, DISP, 40, seed=3, epistemic=EPI, n_epistemic=4, chunk_size=32, block_size=8, out=out,
                progress=False)
    # as if killed after two chunks: the later ones uncommitted
    with open(os.path.join(out, "progress.json"), "w") as f:
        json.dump({"chunks_done": [0, 1]}, f)
    assert load_result(out).n == 64
    resumed = monte_carlo(SHORT, DISP, 40, seed=3, epistemic=EPI, n_epistemic=4, chunk_size=32, block_size=8,
                          out=out, resume=True, progress=False)
    _same(_columns(nested), _columns(resumed))
    with pytest.raises(MonteCarloError, match="n_epistemic"):
        monte_carlo(SHORT, DISP, 40, seed=3, epistemic=EPI, n_epistemic=5, chunk_size=32, block_size=8, out=out,
                    resume=True, progress=False)
    with pytest.raises(MonteCarloError, match="epistemic_toml"):
        other = Epistemic({CG: Uniform(0.43, 0.456)})
        monte_carlo(SHORT, DISP, 40, seed=3, epistemic=other, n_epistemic=4, chunk_size=32, block_size=8,
                    out=out, resume=True, progress=False)


@pytest.mark.parametrize("kwargs, error, words", [
    ({"n_epistemic": 4}, MonteCarloError, ["n_epistemic = 4", "needs an epistemic"]),
    ({"epistemic": EPI, "n_epistemic": 0}, MonteCarloError, ["n_epistemic = 0"]),
    ({"epistemic": EPI}, MonteCarloError, ["n_epistemic = None"]),
    ({"epistemic": "cg", "n_epistemic": 2}, EpistemicError, ["expected an Epistemic"]),
    ({"epistemic": Epistemic({CG: Normal(0.45, 0.06)}), "n_epistemic": 2}, EpistemicError,
     ["vehicle.cg_from_nozzle_fraction", "[0.2, 0.8]"]),
])
def test_bad_nested_arguments_are_refused_before_tracing(kwargs, error, words):
    with pytest.raises(error) as e:
        monte_carlo(SHORT, DISP, 8, seed=0, progress=False, **kwargs)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_quantile_interval_covers_as_the_binomial_says():
    K, q = 100, 0.05
    x = np.arange(K, dtype=float)          # the ranks themselves
    lo, hi = quantile_interval(x, q)
    r, s = int(lo) + 1, int(hi) + 1        # 1-based ranks
    pmf = [comb(K, j) * q ** j * (1 - q) ** (K - j) for j in range(K + 1)]
    below = lambda m: sum(pmf[:m])         # P(B < m), B ~ binomial(K, q) draws under the quantile
    # [x_(r), x_(s)] covers the quantile when r <= B < s: at least 95 %
    assert below(s) - below(r) >= 0.95
    # equal tails of at most 2.5 %, each as tight as can be (brute force over the ranks)
    assert below(r) <= 0.025 and 1 - below(s) <= 0.025
    assert r == max(m for m in range(1, K + 1) if below(m) <= 0.025)
    assert s == min(m for m in range(1, K + 1) if 1 - below(m) <= 0.025)


def test_band_statistics_against_hand_counts():
    succ = np.array([0, 10, 50, 90, 100] * 4)
    b = band_of_counts(succ, np.full(20, 100))
    assert b.median == 0.5 and b.mean == pytest.approx(0.5, abs=1e-15)
    assert b.q05 == pytest.approx(np.quantile(succ / 100, 0.05), abs=1e-15) and b.at_least == b.q05
    assert np.all(b.lo <= b.p) and np.all(b.p <= b.hi)
    assert b.sampling_std == pytest.approx(math.sqrt(np.mean((succ / 100) * (1 - succ / 100) / 100)), rel=1e-12)
    assert "at least" in b.statement()


def test_fixing_a_parameter_sets_it_and_conditions_the_rest():
    s, d, rest = fix_epistemic(BASE, DISP, EPI, CG, 0.44)
    assert s.vehicle.cg_from_nozzle_fraction == 0.44
    assert d.fields[CG].location() == pytest.approx(0.44, abs=1e-15)
    assert d.fields[CG].std == DISP.fields[CG].std
    assert CG not in rest.paths and set(rest.paths) == set(EPI.paths) - {CG}


@pytest.fixture(scope="module")
def known():
    """The held-back known answer: only the CG scatters (normal, std 0.003, no gusts) about an
    unknown CG, and the crossflow factor is unknown too; 3 draws x 96 flights of 12 s."""
    disp = aj.Dispersions({CG: Normal(0.4428, 0.003)})
    epi = Epistemic({CG: Uniform(0.436, 0.452), ETA: TruncatedNormal(0.6714, 0.035, 0.5, 0.85)})
    r = monte_carlo(BASE, disp, 96, seed=2, epistemic=epi, n_epistemic=3, chunk_size=96, block_size=32,
                    progress=False)
    return disp, epi, r


def _pitch(cg, eta):
    s = set_path(set_path(BASE, CG, cg), ETA, eta)
    return metrics_of_running(run_to_end(s, jax.random.key(0), options=batch_options())).ignition_pitch_deg


@pytest.mark.slow
def test_held_back_known_answer_by_bisection(known):
    disp, epi, r = known
    eta, theta = r.draw_values()[ETA], r.draw_values()[CG]
    pitch = jax.jit(jax.vmap(_pitch))
    # the window's edges in CG for each draw: bisection on the one dispersed input
    lo_cg, hi_cg = np.full((3, 2), 0.41), np.full((3, 2), 0.48)
    edges = np.array([75.0, 90.0])
    f_lo = np.asarray(pitch(jnp.asarray(lo_cg.ravel()), jnp.repeat(jnp.asarray(eta), 2))).reshape(3, 2) - edges
    f_hi = np.asarray(pitch(jnp.asarray(hi_cg.ravel()), jnp.repeat(jnp.asarray(eta), 2))).reshape(3, 2) - edges
    assert np.all(np.sign(f_lo) != np.sign(f_hi)), "the window's edges are not bracketed"
    for _ in range(34):
        mid = 0.5 * (lo_cg + hi_cg)
        f = np.asarray(pitch(jnp.asarray(mid.ravel()), jnp.repeat(jnp.asarray(eta), 2))).reshape(3, 2) - edges
        same = np.sign(f) == np.sign(f_lo)
        lo_cg, f_lo = np.where(same, mid, lo_cg), np.where(same, f, f_lo)
        hi_cg = np.where(same, hi_cg, mid)
    c = np.sort(0.5 * (lo_cg + hi_cg), axis=1)             # (draw, [low edge, high edge])
    cg = np.asarray(r.inputs[CG]).reshape(3, 96)
    ok = np.asarray(r.success).reshape(3, 96)
    inside = (cg > c[:, :1]) & (cg < c[:, 1:])
    # every sample: success exactly where its CG lies inside the draw's window (none is within
    # the bisection's 1e-12 of an edge)
    assert np.min(np.abs(cg[..., None] - c[:, None, :])) > 1e-10
    assert np.array_equal(ok, inside)
    # each draw's probability, in closed form from the edges, inside its Wilson interval
    phi = lambda z: 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))
    d = disp.fields[CG]
    exact = np.array([phi((c[k, 1] - theta[k]) / d.std) - phi((c[k, 0] - theta[k]) / d.std) for k in range(3)])
    b = band_of_counts(*r.draw_counts())
    assert np.all(b.lo <= exact) and np.all(exact <= b.hi), (exact, b.p, b.lo, b.hi)
    assert np.ptp(exact) > 0.02, "the draws should differ: the test would not see a draw mixed up"


def test_the_nested_report_writes_the_band_and_what_to_measure(known, tmp_path):
    disp, epi, r = known
    paths = write_report(r, BASE, disp, str(tmp_path), epistemic=epi, tolerances={ETA: 0.01})
    names = {os.path.basename(p) for p in paths}
    assert {"summary.md", "mc_pbox.png"} <= names
    text = open(paths[0]).read()
    assert "at least" in text and "aero.crossflow_factor" in text
    b = band_of_counts(*r.draw_counts())
    assert f"{b.median:.4f}" in text


def test_what_to_measure_next_finds_the_parameter_that_sets_the_answer():
    # synthetic draws: p set by one parameter, the other irrelevant
    K = 200

    class R:
        n_epistemic = K

        def __init__(self):
            rng = np.random.default_rng(0)
            self.theta = {CG: rng.uniform(0.43, 0.455, K), ETA: 0.6714 + 0.035 * rng.standard_normal(K)}
            self.theta[ETA] = np.clip(self.theta[ETA], 0.51, 0.84)
            p = np.clip((self.theta[CG] - 0.43) / 0.025, 0, 1)
            self.succ = np.round(p * 400).astype(int)

        def draw_counts(self):
            return self.succ, np.full(K, 400)

        def draw_values(self):
            return self.theta
    e = Epistemic({CG: Uniform(0.43, 0.455), ETA: TruncatedNormal(0.6714, 0.035, 0.5, 0.85)})
    rows = value_of_knowing(R(), e, tolerances={CG: 0.001})
    # 7 bins of a linear ramp: a seventh of the width is left, and 1 - 1/49 of the variance explained
    assert rows[0]["path"] == CG and rows[0]["narrower"] > 0.8 and rows[0]["variance_share"] > 0.95
    assert rows[1]["path"] == ETA and abs(rows[1]["variance_share"]) < 2 / math.sqrt(K)
    assert rows[1]["narrower"] < 0.1
    assert rows[0]["width_known"] <= rows[0]["width_tolerance"] <= rows[0]["width"]


def test_the_command_line_runs_a_nested_run_and_refuses_bad_options(tmp_path, capsys):
    from airlaunch_jax.cli import main
    from airlaunch_jax.io.scenario_toml import save_scenario
    from airlaunch_jax.model.epistemic import epistemic_to_toml
    scen, epi = str(tmp_path / "short.toml"), str(tmp_path / "e.toml")
    save_scenario(SHORT, scen)
    open(epi, "w").write(epistemic_to_toml(EPI))
    out = str(tmp_path / "run")
    assert main(["montecarlo", "--scenario", scen, "--epistemic", epi, "--draws", "4", "-n", "40", "--seed", "3",
                 "--chunk-size", "32", "--out", out, "--fix", "hold.friction_coefficient=0.02"]) == 0
    text = open(os.path.join(out, "summary.md")).read()
    assert "4 epistemic draws" in text and "at least" in text
    r = load_result(out)
    assert r.n == 160 and "hold.friction_coefficient" not in r.epistemic
    assert np.all(np.asarray(r.inputs["hold.friction_coefficient"]) != 0.0)
    assert os.path.exists(os.path.join(out, "mc_pbox.png"))
    assert main(["montecarlo", "--scenario", scen, "-n", "8", "--out", str(tmp_path / "x"),
                 "--fix", "vehicle.cg_from_nozzle_fraction=0.44"]) == 2
    assert "need --epistemic" in capsys.readouterr().err
    assert main(["montecarlo", "--scenario", scen, "--epistemic", epi, "-n", "8", "--out", str(tmp_path / "y"),
                 "--tolerance", "vehicle.mass_kg=10"]) == 2
    err = capsys.readouterr().err
    assert "vehicle.mass_kg" in err and "not among the epistemic paths" in err
