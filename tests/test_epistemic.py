"""The epistemic distribution: its file, its refusals by name, its draws against closed forms
(marginals, the joint's covariance, Gaussian conditioning), determinism and the transforms."""
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.model.dispersions import Fixed, Normal, TruncatedNormal, Uniform, default_dispersions
from airlaunch_jax.model.epistemic import (EPISTEMIC_STREAM, Epistemic, EpistemicError, Joint, draw_epistemic,
                                           epistemic_from_dict, epistemic_key, epistemic_to_toml, from_calibration,
                                           load_epistemic)
from airlaunch_jax.montecarlo.program import sample_key

jax.config.update("jax_enable_x64", True)

BASE = aj.default_scenario()
CG, ETA, RG = "vehicle.cg_from_nozzle_fraction", "aero.crossflow_factor", "vehicle.pitch_gyration_m"


def _two():
    """CG uniform and the radius of gyration uniform, correlated -0.6 in standard coordinates."""
    cov = ((0.04, -0.6 * 0.2 * 0.9), (-0.6 * 0.2 * 0.9, 0.81))
    return Epistemic({CG: Uniform(0.40, 0.50), RG: Uniform(5.0, 7.0), ETA: TruncatedNormal(0.67, 0.035, 0.5, 0.85)},
                     {CG: "test"}, (Joint((CG, RG), (-0.2, 0.1), cov, "test joint"),))


def test_the_default_round_trips_through_its_file(tmp_path):
    e = aj.default_epistemic()
    text = epistemic_to_toml(e)
    path = tmp_path / "e.toml"
    path.write_text(text)
    back = load_epistemic(path, dispersions=default_dispersions())
    assert back.marginals == e.marginals and back.sources == e.sources
    assert np.array_equal(back.moments_u()[1], e.moments_u()[1])
    assert np.array_equal(back.moments_u()[0], e.moments_u()[0])
    # the joint is the calibration's posterior: CG's standard deviation about a fifth of the prior's
    mom = e.marginal_moments()
    assert 0.005 < mom[CG][1] < 0.008 and abs(mom[CG][0] - 0.4428) < 0.001


@pytest.mark.parametrize("data, words", [
    ({"vehicle": {"cg_from_nozzle_fraction": {"dist": "fixed", "value": 0.44}}}, ["vehicle.cg_from_nozzle_fraction", "Fixed"]),
    ({"vehicle": {"cg_from_nozle_fraction": {"dist": "uniform", "lo": 0.4, "hi": 0.5}}}, ["cg_from_nozle_fraction", "did you mean"]),
    ({"vehicle": {"cg_from_nozzle_fraction": {"dist": "uniform", "lo": 0.4, "hi": 0.5}},
      "joint": [{"paths": ["vehicle.mass_kg"], "mean_u": [0.0], "covariance_u": [[1.0]]}]}, ["vehicle.mass_kg", "no marginal"]),
    ({"vehicle": {"cg_from_nozzle_fraction": {"dist": "uniform", "lo": 0.4, "hi": 0.5},
                  "pitch_gyration_m": {"dist": "uniform", "lo": 5.0, "hi": 7.0}},
      "joint": [{"paths": ["vehicle.cg_from_nozzle_fraction", "vehicle.pitch_gyration_m"], "mean_u": [0.0, 0.0],
                 "covariance_u": [[1.0, 2.0], [2.0, 1.0]]}]}, ["covariance_u", "positive definite", "-1"]),
    ({"vehicle": {"cg_from_nozzle_fraction": {"dist": "uniform", "lo": 0.4, "hi": 0.5},
                  "pitch_gyration_m": {"dist": "uniform", "lo": 5.0, "hi": 7.0}},
      "joint": [{"paths": ["vehicle.cg_from_nozzle_fraction", "vehicle.pitch_gyration_m"], "mean_u": [0.0, 0.0],
                 "covariance_u": [[1.0, 0.5], [0.4, 1.0]]}]}, ["covariance_u", "not symmetric"]),
    ({"vehicle": {"cg_from_nozzle_fraction": {"dist": "uniform", "lo": 0.4, "hi": 0.5}},
      "joint": [{"paths": ["vehicle.cg_from_nozzle_fraction"], "mean_u": [0.0, 1.0], "covariance_u": [[1.0]]}]},
     ["mean_u", "1 finite numbers"]),
    ({"vehicle": {"cg_from_nozzle_fraction": {"dist": "uniform", "lo": 0.4, "hi": 0.5}},
      "joint": [{"paths": ["vehicle.cg_from_nozzle_fraction"], "mean_u": [0.0], "covariance_u": [[1.0]], "rho": 1}]},
     ["joint[0]", "rho"]),
])
def test_malformed_files_are_refused_by_name(data, words):
    """The dicts are what a TOML file parses to."""
    with pytest.raises(EpistemicError) as err:
        e = epistemic_from_dict(data)
        e.check(BASE)
    for w in words:
        assert w in str(err.value), (w, str(err.value))


def test_draws_that_leave_a_range_are_refused_with_the_aleatory_scatter_added():
    # a normal marginal of the CG whose 6-std reach leaves [0.2, 0.8]
    with pytest.raises(EpistemicError, match=r"vehicle.cg_from_nozzle_fraction.*outside the allowed range \[0.2, 0.8\]"):
        Epistemic({CG: Normal(0.45, 0.06)}).check(BASE)
    # inside on its own, outside with a wide aleatory scatter about each draw
    e = Epistemic({"hold.friction_coefficient": Uniform(0.0, 0.02)})
    e.check(BASE)
    d = aj.Dispersions({"hold.friction_coefficient": Uniform(0.01, 0.03)})
    with pytest.raises(EpistemicError, match=r"hold.friction_coefficient.*aleatory uniform\[0.01, 0.03\].*\[-0.01"):
        e.check(BASE, d)
    with pytest.raises(EpistemicError, match="static|only float fields"):
        Epistemic({"vehicle.body_stations": Uniform(8.0, 16.0)}).check(BASE)


def test_independent_marginals_are_drawn_exactly():
    e = Epistemic({CG: Uniform(0.40, 0.50), ETA: TruncatedNormal(0.67, 0.035, 0.6, 0.8)})
    x = e.draws(3, 40_000, jnp.float64)
    n = 40_000
    # uniform: mean (a + b) / 2, std (b - a) / sqrt 12, each within 4 standard errors
    assert abs(x[CG].mean() - 0.45) < 4 * (0.1 / math.sqrt(12)) / math.sqrt(n)
    assert abs(x[CG].std() - 0.1 / math.sqrt(12)) < 4 * 0.1 / math.sqrt(12) / math.sqrt(2 * n)
    tn = e.marginals[ETA]
    assert x[ETA].min() >= 0.6 and x[ETA].max() <= 0.8
    assert abs(x[ETA].std() - tn.spread()) < 4 * tn.spread() / math.sqrt(2 * n)
    a, b = (tn.lo - tn.mean) / tn.std, (tn.hi - tn.mean) / tn.std
    pdf = lambda z: math.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)
    cdf = lambda z: 0.5 * (1 + math.erf(z / math.sqrt(2)))
    mean = tn.mean + tn.std * (pdf(a) - pdf(b)) / (cdf(b) - cdf(a))    # the truncated normal's mean
    assert abs(x[ETA].mean() - mean) < 4 * tn.spread() / math.sqrt(n)


def test_the_joint_covariance_is_drawn():
    e = _two()
    n = 40_000
    x = e.draws(1, n, jnp.float64)
    u = np.stack([e.to_standard(CG, x[CG]), e.to_standard(RG, x[RG])], axis=1)
    c = np.cov(u.T)
    assert abs(u[:, 0].mean() + 0.2) < 4 * 0.2 / math.sqrt(n)
    assert abs(u[:, 1].mean() - 0.1) < 4 * 0.9 / math.sqrt(n)
    assert abs(c[0, 0] - 0.04) < 4 * 0.04 * math.sqrt(2 / n)
    rho = c[0, 1] / math.sqrt(c[0, 0] * c[1, 1])
    assert abs(rho + 0.6) < 4 * (1 - 0.36) / math.sqrt(n)
    # the independent path is untouched by the joint: the same draws as alone (to rounding:
    # another program)
    alone = Epistemic({ETA: e.marginals[ETA]}).draws(1, 200, jnp.float64)
    assert np.allclose(alone[ETA], x[ETA][:200], rtol=1e-13, atol=0)


def test_conditioning_against_the_closed_form():
    e = _two()
    value = 0.47
    rest, u_j = e.fixed(CG, value)
    assert abs(u_j - float(jax.scipy.special.ndtri(0.7))) < 1e-9
    mean, cov = rest.moments_u()
    i = rest.paths.index(RG)
    # bivariate normal: m2 + rho s2 / s1 (u1 - m1), s2^2 (1 - rho^2)
    assert abs(mean[i] - (0.1 + (-0.6 * 0.2 * 0.9) / 0.04 * (u_j + 0.2))) < 1e-12
    assert abs(cov[i, i] - 0.81 * (1 - 0.36)) < 1e-12
    j = rest.paths.index(ETA)
    assert mean[j] == 0.0 and cov[j, j] == 1.0 and cov[i, j] == 0.0
    with pytest.raises(EpistemicError, match="not among"):
        e.fixed("vehicle.mass_kg", 1.0)


def test_a_draw_depends_on_seed_and_index_only_and_is_not_a_sample_key():
    e = _two()
    a, b = e.draws(7, 5), e.draws(7, 12)
    for p in e.paths:
        assert np.array_equal(a[p], b[p][:5])
    assert not np.array_equal(e.draws(8, 5)[CG], a[CG])
    assert EPISTEMIC_STREAM >= 2 ** 31
    k = jax.random.key_data(epistemic_key(7, 0))
    for i in (0, 1, 2 ** 31 - 1):
        assert not np.array_equal(k, jax.random.key_data(sample_key(7, i)))


def test_jit_vmap_and_grad_of_a_draw():
    e = _two()
    structure = e.structure
    numbers = e.numbers(jnp.float64)
    key = epistemic_key(0, 3)
    plain = draw_epistemic(structure, numbers, key, jnp.float64)
    jitted = jax.jit(lambda nb: draw_epistemic(structure, nb, key, jnp.float64))(numbers)
    for p in e.paths:
        assert abs(float(plain[p]) - float(jitted[p])) <= 1e-14 * abs(float(plain[p]))
    many = jax.vmap(lambda k: draw_epistemic(structure, numbers, epistemic_key(0, k), jnp.float64))(jnp.arange(5))
    assert abs(float(many[CG][3]) - float(plain[CG])) <= 1e-14 * abs(float(plain[CG]))

    i = e.paths.index(CG)

    def cg_of_mean(m0):
        nb = dict(numbers, mean_u=numbers["mean_u"].at[i].set(m0))
        return draw_epistemic(structure, nb, key, jnp.float64)[CG]
    m0 = float(numbers["mean_u"][i])
    g = float(jax.grad(cg_of_mean)(m0))
    h = 1e-5
    fd = (float(cg_of_mean(m0 + h)) - float(cg_of_mean(m0 - h))) / (2 * h)
    assert g > 0 and abs(g - fd) < 1e-7 * max(1.0, abs(fd))


def test_a_calibration_becomes_an_epistemic_distribution():
    class Cal:
        paths = (CG, RG)
        priors = aj.Dispersions({CG: Uniform(0.4, 0.5), RG: Uniform(5.0, 7.0)}, {CG: "prior"})
        centre_u = np.array([-0.18, 0.02])
        covariance_u = np.array([[0.025, -0.01], [-0.01, 1.0]])
        method = "importance"
    e = from_calibration(Cal())
    mean, cov = e.moments_u()
    assert np.array_equal(mean, Cal.centre_u) and np.array_equal(cov, Cal.covariance_u)
    assert e.marginals[CG] == Uniform(0.4, 0.5) and "prior" in e.sources[CG]
    with pytest.raises(EpistemicError, match="Fixed"):
        Epistemic({CG: Fixed(0.44)})
