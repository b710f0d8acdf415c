"""`calibrate`: the posterior's mode by Levenberg-Marquardt, Laplace's covariance and identifiability.

The negative log posterior is |r(u)|^2 / 2 (`calibration.model`), a sum of squares, so the
mode is found by a least-squares method: optimistix's Levenberg-Marquardt (More, "The
Levenberg-Marquardt algorithm: implementation and theory", Lecture Notes in Mathematics 630,
1978). It uses the residuals' Jacobian, which forward mode gives exactly, and damps its
Gauss-Newton steps where the model is far from linear. A quasi-Newton minimiser (L-BFGS) would
see only the gradient JᵀR and rebuild the curvature that JᵀJ already holds.

At the mode, Laplace's approximation (Bishop, Pattern Recognition and Machine Learning, 2006,
sec. 4.4) takes the posterior in u as normal with covariance (J_dᵀ J_d + I)^-1: the
Gauss-Newton Hessian of the data's residuals plus the prior's unit Hessian in standard
coordinates. In the fields' own units the covariance follows by the transform's derivative (the
delta method); each marginal's mean and std are taken through the transform by quadrature.

Identifiability: each field's posterior-to-prior std ratio, and the eigen-decomposition of the
data's information J_dᵀ J_d in u. An eigenvalue lambda shrinks the prior's spread along its
direction by 1 / sqrt(1 + lambda): well above 1, the data pin that combination down; near 0,
the data cannot see it and the posterior there is the prior.

The simulation is compiled once (`model.value_and_jacobian`) and the solver reaches it through a
host callback whose derivative is the Jacobian computed beside the residuals, so the solver's
own loop is compiled without the flight inside it.
"""
import contextlib
import math
import time
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from ..crosscheck.mjcf import jax_float64
from ..model.dispersions import DispersionError, Dispersions, describe
from . import model as _m
from .experiments import check_experiments
from .priors import check_prior, from_standard, marginal_moments, to_standard
from .sampling import importance, weighted_moments


@dataclass(frozen=True)
class Calibration:
    """The result of `calibrate`: the mode, Laplace's posterior and what the data identify.

    values: {path: mode}; mean, std: {path: posterior mean and std}; covariance, correlation:
    (n, n) in the fields' units, in the order of `paths`; scenario: the base scenario at the
    mode; residuals: {experiment: {label: normalised residuals at the mode}}; converged, steps,
    history (each evaluation's cost and values); prior_std, std_ratio, identifiable: per path;
    information: (eigenvalues, eigenvectors in standard coordinates, columns), largest first;
    u, covariance_u: the mode and the covariance in standard coordinates; mean_u: the
    posterior's mean there (the mode under Laplace's approximation, the weighted mean of the
    draws under importance sampling), the centre of the covariance."""
    paths: tuple
    priors: Dispersions
    values: dict
    mean: dict
    std: dict
    covariance: np.ndarray
    correlation: np.ndarray
    scenario: object
    residuals: dict
    converged: bool
    steps: int
    history: list
    prior_std: dict
    std_ratio: dict
    identifiable: dict
    information: tuple
    u: np.ndarray
    covariance_u: np.ndarray
    cost: float
    seconds: float
    message: str = ""
    experiments: tuple = field(default=(), repr=False)
    method: str = "laplace"
    ess: float | None = None                 # importance sampling: the effective sample size
    draws_u: np.ndarray | None = field(default=None, repr=False)
    weights: np.ndarray | None = field(default=None, repr=False)
    mean_u: np.ndarray | None = None

    @property
    def centre_u(self):
        """The centre of `covariance_u` in standard coordinates (`mean_u`, else the mode)."""
        return self.u if self.mean_u is None else self.mean_u

    def table(self):
        """Markdown: each path's prior, its mode, posterior mean +- std and the std ratio."""
        rows = ["| field | prior | prior std | MAP | posterior mean +- std | posterior / prior std | "
                "identified |", "|---|---|---|---|---|---|---|"]
        for p in self.paths:
            rows.append(f"| {p} | {describe(self.priors.fields[p])} | {self.prior_std[p]:.4g} | "
                        f"{self.values[p]:.5g} | {self.mean[p]:.5g} +- {self.std[p]:.3g} | "
                        f"{self.std_ratio[p]:.3f} | {'yes' if self.identifiable[p] else 'no'} |")
        return "\n".join(rows)

    def information_table(self):
        """Markdown: the data's information directions in standard coordinates, strongest first."""
        lam, vec = self.information
        rows = ["| direction | eigenvalue | posterior / prior std along it | combination (standard coordinates) |",
                "|---|---|---|---|"]
        for k in range(lam.size):
            order = np.argsort(-np.abs(vec[:, k]))
            terms = " ".join(f"{vec[i, k]:+.2f} {self.paths[i]}" for i in order if abs(vec[i, k]) >= 0.05)
            rows.append(f"| {k + 1} | {lam[k]:.4g} | {1.0 / math.sqrt(1.0 + max(lam[k], 0.0)):.3f} | {terms} |")
        return "\n".join(rows)

    def samples(self, n, seed=0):
        """n draws from Laplace's posterior: {path: (n,) values} (through each prior's transform)."""
        us = self.sample_u(n, seed)
        dists = [self.priors.fields[p] for p in self.paths]
        return {p: np.asarray(from_standard(d, jnp.asarray(us[:, i]))) for i, (p, d) in enumerate(zip(self.paths, dists))}

    def sample_u(self, n, seed=0):
        """n draws in standard coordinates: Laplace's normal, or the weighted prior draws resampled."""
        rng = np.random.default_rng(seed)
        if self.weights is not None:
            return self.draws_u[rng.choice(self.weights.size, size=n, p=self.weights)]
        return rng.multivariate_normal(self.u, self.covariance_u, size=n, method="eigh")


@contextlib.contextmanager
def float64_everywhere():
    """Double precision for the calibration, in every thread: the solver calls the model back from
    a thread of its own, where a thread-local `jax.enable_x64` context does not reach, so the
    global setting is switched on for the call and restored after it."""
    before = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    try:
        with jax_float64():
            yield
    finally:
        jax.config.update("jax_enable_x64", before)


class _Host:
    """The compiled residuals and Jacobian, called from the solver; keeps the last point's
    (r, J), shows progress and records the history."""

    def __init__(self, layout, base, data, progress):
        self.layout, self.base, self.data, self.progress = layout, base, data, progress
        self.last = None
        self.history = []

    def __call__(self, u):
        u = np.asarray(u, dtype=np.float64)
        if self.last is not None and np.array_equal(self.last[0], u):
            return self.last[1], self.last[2]
        with jax_float64():
            r, J = _m.value_and_jacobian(jnp.asarray(u), self.base, self.data, self.layout)
            r, J = np.asarray(r), np.asarray(J)
            values = {p: float(from_standard(d, jnp.float64(u[i])))
                      for i, (p, d) in enumerate(zip(self.layout.paths, self.layout.priors))}
        self.last = (u.copy(), r, J)
        cost = 0.5 * float(r @ r)
        self.history.append({"cost": cost, "values": values})
        if self.progress:
            shown = ", ".join(f"{p} = {v:.6g}" for p, v in values.items())
            line = f"  evaluation {len(self.history):3d}: -log posterior {cost:.6g}  ({shown})"
            (self.progress if callable(self.progress) else lambda s: print(s, flush=True))(line)
        return r, J


def _solve(host, u0, m, max_steps, rtol, atol):
    import optimistix as optx

    n = u0.size
    shape_r = jax.ShapeDtypeStruct((m,), jnp.float64)
    shape_j = jax.ShapeDtypeStruct((m, n), jnp.float64)

    @jax.custom_jvp
    def f(u):
        return jax.pure_callback(lambda v: host(v)[0], shape_r, u, vmap_method="sequential")

    @f.defjvp
    def f_jvp(primals, tangents):
        (u,), (t,) = primals, tangents
        r, J = jax.pure_callback(host, (shape_r, shape_j), u, vmap_method="sequential")
        return r, J @ t

    solver = optx.LevenbergMarquardt(rtol=rtol, atol=atol)
    sol = optx.least_squares(lambda u, _: f(u), solver, jnp.asarray(u0), max_steps=max_steps, throw=False)
    ok = sol.result == optx.RESULTS.successful
    message = optx.RESULTS[sol.result] or "converged"
    return np.asarray(sol.value), bool(ok), int(sol.stats["num_steps"]), message


METHODS = ("laplace", "importance")


def calibrate(scenario, priors, experiments, *, max_steps=40, rtol=1e-6, atol=1e-6, start=None,
              progress=True, unidentifiable_ratio=0.9, method="laplace", n_draws=4096,
              seed=0) -> Calibration:
    """The posterior of the fields `priors` names, given the experiments, flown from `scenario`.

    priors: a `Dispersions` of Normal, Uniform or TruncatedNormal priors by path; experiments:
    a sequence of `Experiment`; start: {path: value} to start from (default: each prior's
    median); progress: True prints each evaluation, a callable receives its line, False is
    silent. A field whose posterior std is above `unidentifiable_ratio` of its prior's is flagged
    unidentifiable. Runs in float64 whatever the global setting.

    method: "laplace" (the posterior as a normal at the mode) or "importance" (n_draws prior
    draws weighted by the likelihood, `calibration.sampling`: for statements on intervals and
    other data under which the posterior is far from normal; the solver then starts from the
    best draw and the moments are the weighted draws').

    Refused before tracing, each by name: a path that is not a float field, a Fixed prior, a
    prior that leaves its field's range, a bad experiment (`check_experiments`), a start
    outside its prior's support."""
    if method not in METHODS:
        raise ValueError(f"method = {method!r}: expected one of {', '.join(METHODS)}")
    if method == "importance" and not (isinstance(n_draws, int) and n_draws >= 16):
        raise ValueError(f"n_draws = {n_draws!r}: expected a whole number >= 16")
    if not isinstance(priors, Dispersions):
        raise DispersionError(f"priors: expected a Dispersions, got {type(priors).__name__}")
    if not priors.fields:
        raise DispersionError("priors: none given; nothing to calibrate")
    for p, d in priors.fields.items():
        check_prior(p, d)
    priors.check(scenario)
    experiments = tuple(experiments)
    paths = priors.paths
    check_experiments(experiments, scenario, calibrated=paths)
    dists = [priors.fields[p] for p in paths]
    start = dict(start or {})
    unknown = set(start) - set(paths)
    if unknown:
        raise DispersionError(f"start: {sorted(unknown)[0]} is not a calibrated path")
    u0 = np.array([to_standard(d, start[p]) if p in start else 0.0 for p, d in zip(paths, dists)])
    t0 = time.perf_counter()
    with float64_everywhere():
        layout, data = _m.split(experiments, scenario, paths, dists)
        data = jax.tree_util.tree_map(lambda a: jnp.asarray(a, jnp.float64), data)
        host = _Host(layout, scenario, data, progress)
        drawn = None
        if method == "importance":
            say = (progress if callable(progress) else (lambda t: print(t, flush=True))) if progress else None
            drawn = importance(layout, scenario, data, n_draws, seed, progress=say)
            if not start:
                us, _, _, costs = drawn
                u0 = us[np.argmin(costs + 0.5 * np.sum(us * us, axis=1))]
        m = n_params = len(paths)
        m += sum(e.count() for e in experiments)
        u, converged, steps, message = _solve(host, u0, m, max_steps, rtol, atol)
        r, J = host(u)
        x_of = [jax.grad(lambda v, d=d: from_standard(d, v)) for d in dists]
        dxdu = np.array([float(g(jnp.float64(u[i]))) for i, g in enumerate(x_of)])
        values = {p: float(from_standard(d, jnp.float64(u[i]))) for i, (p, d) in enumerate(zip(paths, dists))}
    Jd = J[n_params:]
    info = Jd.T @ Jd
    cov_u = np.linalg.inv(info + np.eye(n_params))
    cov_u = 0.5 * (cov_u + cov_u.T)
    cov = dxdu[:, None] * cov_u * dxdu[None, :]
    sd = np.sqrt(np.diag(cov))
    corr = cov / np.outer(sd, sd) if np.all(sd > 0) else np.full_like(cov, np.nan)
    mean, std = {}, {}
    with jax_float64():
        for i, (p, d) in enumerate(zip(paths, dists)):
            mean[p], std[p] = marginal_moments(d, u[i], math.sqrt(cov_u[i, i]))
    ess = draws_u = weights = None
    mean_u = u
    if drawn is not None:
        draws_u, weights, ess, _ = drawn
        with jax_float64():
            m_x, sd, cov, cov_u = weighted_moments(dists, draws_u, weights)
        mean, std = dict(zip(paths, map(float, m_x))), dict(zip(paths, map(float, sd)))
        mean_u = weights @ draws_u
        corr = cov / np.outer(sd, sd) if np.all(sd > 0) else np.full_like(cov, np.nan)
    prior_std = priors.spreads()
    ratio = {p: std[p] / prior_std[p] for p in paths}
    lam, vec = np.linalg.eigh(info)
    order = np.argsort(-lam)
    from .model import with_values
    return Calibration(
        paths=paths, priors=priors, values=values, mean=mean, std=std, covariance=cov, correlation=corr,
        scenario=with_values(scenario, paths, [values[p] for p in paths]),
        residuals=_m.split_residuals(experiments, r[n_params:]), converged=converged, steps=steps,
        history=host.history, prior_std=prior_std, std_ratio=ratio,
        identifiable={p: ratio[p] < unidentifiable_ratio for p in paths},
        information=(lam[order], vec[:, order]), u=u, covariance_u=cov_u, cost=0.5 * float(r @ r),
        seconds=time.perf_counter() - t0, message=str(message), experiments=experiments, method=method,
        ess=ess, draws_u=draws_u, weights=weights, mean_u=np.asarray(mean_u, float))
