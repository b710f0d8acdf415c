"""What we do not know, apart from what scatters: an epistemic distribution over scenario fields.

A `Dispersions` says how a field scatters from flight to flight (aleatory: a weighed
vehicle's CG moves by a centimetre with its propellant load). An `Epistemic` says what we do
not know about fields that stay the same on every flight of one vehicle and one aircraft (the
paper's vehicle's CG, a coefficient of the air loads, the strength of the wake). A nested Monte
Carlo (`monte_carlo(..., epistemic=E, n_epistemic=K)`) draws K values from this one and, for
each, n flights from the aleatory one, so that it gives a success probability per draw: what
we do not know becomes a band on the probability, not a part of it (Helton and Davis, "Latin
hypercube sampling and the propagation of uncertainty in analyses of complex systems", Reliab.
Eng. Syst. Saf. 81, 2003; Oberkampf and Roy, Verification and Validation in Scientific
Computing, 2010, ch. 13).

The distribution is a Gaussian copula. Each path has a marginal (a `Normal`, `TruncatedNormal`
or `Uniform`), and its standard coordinate u = Phi^-1(F(x)) (`model.standard`) is normal with
mean `mean_u` and covariance `covariance_u` over all paths (block-diagonal; identity where the
marginals are independent). A calibration's posterior is one (`from_calibration`): its priors
are the marginals, the posterior's mean and covariance in standard coordinates the joint, so
its correlations are carried. With u ~ N(0, 1) a path's draws follow its marginal exactly.

Draw k of a run with seed s: z_p ~ N(0, 1) from the key fold_in(fold_in(fold_in(key(s),
EPISTEMIC_STREAM), k), crc32(p)) for each path p, u = mean_u + L z (L the lower Cholesky
factor of covariance_u, paths in sorted order), x_p = F_p^-1(Phi(u_p)). A draw depends on
(s, k) only; an independent path's draw on its own z only.

Where a path is in both, its flight-to-flight scatter is centred on the epistemic draw (its
aleatory distribution is moved by the draw less the distribution's centre, bounds and all:
`Dispersions`' `shifted`).

The file format (`load_epistemic`) is the dispersions format for the marginals, plus any
number of `[[joint]]` tables, each with the `paths` it correlates, their `mean_u` and
`covariance_u` in standard coordinates and a `source`:

    [vehicle.cg_from_nozzle_fraction]
    dist = "uniform"
    lo = 0.40
    hi = 0.50
    source = "the calibration's prior"

    [[joint]]
    paths = ["vehicle.cg_from_nozzle_fraction", "vehicle.pitch_gyration_m"]
    mean_u = [-0.18, 0.0]
    covariance_u = [[0.025, 0.0], [0.0, 1.0]]
    source = "posterior of airlaunch calibrate ..."
"""
import math
from dataclasses import dataclass
from importlib import resources

import jax
import jax.numpy as jnp
import numpy as np

from .dispersions import (DispersionError, Dispersions, Fixed, Normal, TruncatedNormal, Uniform, check_reach,
                          describe, dispersions_from_dict, dispersions_to_toml, path_salt, set_path)
from .standard import from_standard
from .validation import ScenarioError, validate
from ..io.toml_file import read_toml

# the stream of the epistemic draws: a value no sample index (int32, below 2**31) can take, so
# that fold_in(key(seed), EPISTEMIC_STREAM) never meets a sample's key fold_in(key(seed), i)
EPISTEMIC_STREAM = 0x80000000 | (path_salt("epistemic draws") & 0x7FFFFFFF)

REACH_U = 6.0      # a draw's reach in standard coordinates for the range checks: mean +- 6 std


class EpistemicError(DispersionError):
    """An epistemic distribution that is malformed, names an unknown field or leaves a range."""


def epistemic_key(seed, k):
    """The key of epistemic draw k of a run with this seed."""
    return jax.random.fold_in(jax.random.fold_in(jax.random.key(seed), EPISTEMIC_STREAM), k)


@dataclass(frozen=True)
class Joint:
    """Correlated standard coordinates of some paths: their mean and covariance, and its source."""
    paths: tuple
    mean_u: tuple
    covariance_u: tuple
    source: str = ""


@dataclass(frozen=True)
class Epistemic:
    """Marginals by path (`Dispersions` types, no `Fixed`), their sources, and `Joint`s."""
    marginals: dict
    sources: dict
    joints: tuple

    def __init__(self, marginals, sources=None, joints=()):
        object.__setattr__(self, "marginals", dict(sorted(marginals.items())))
        object.__setattr__(self, "sources", dict(sources or {}))
        object.__setattr__(self, "joints", tuple(joints))
        if not self.marginals:
            raise EpistemicError("epistemic: expected at least one path")
        for path, dist in self.marginals.items():
            if isinstance(dist, Fixed) or not isinstance(dist, (Normal, TruncatedNormal, Uniform)):
                raise EpistemicError(f"{path}: expected a Normal, TruncatedNormal or Uniform marginal, got "
                                     f"{type(dist).__name__} (a known value belongs in the scenario)")
            dist._check(path)
        seen = set()
        for j, joint in enumerate(self.joints):
            where = f"joint[{j}]"
            if not isinstance(joint, Joint):
                raise EpistemicError(f"{where}: expected a Joint, got {type(joint).__name__}")
            paths = tuple(joint.paths)
            if len(paths) < 1 or len(set(paths)) != len(paths):
                raise EpistemicError(f"{where}.paths = {list(paths)!r}: expected distinct paths")
            for p in paths:
                if p not in self.marginals:
                    raise EpistemicError(f"{where}.paths: '{p}' has no marginal table [{p}]")
                if p in seen:
                    raise EpistemicError(f"{where}.paths: '{p}' is in two joint tables")
                seen.add(p)
            m = np.asarray(joint.mean_u, float)
            c = np.asarray(joint.covariance_u, float)
            if m.shape != (len(paths),) or not np.all(np.isfinite(m)):
                raise EpistemicError(f"{where}.mean_u: expected {len(paths)} finite numbers, got {joint.mean_u!r}")
            if c.shape != (len(paths), len(paths)) or not np.all(np.isfinite(c)):
                raise EpistemicError(f"{where}.covariance_u: expected a finite {len(paths)} x {len(paths)} matrix")
            if np.max(np.abs(c - c.T)) > 1e-9 * max(1.0, np.max(np.abs(c))):
                raise EpistemicError(f"{where}.covariance_u: not symmetric (largest asymmetry "
                                     f"{np.max(np.abs(c - c.T)):.3g})")
            lam = np.linalg.eigvalsh(c)
            if lam[0] <= 0.0:
                raise EpistemicError(f"{where}.covariance_u: not positive definite (smallest eigenvalue "
                                     f"{lam[0]:.3g})")

    def __hash__(self):
        return hash((tuple(self.marginals.items()), self.joints))

    @property
    def paths(self):
        return tuple(self.marginals)

    def moments_u(self):
        """(mean (P,), covariance (P, P)) of the standard coordinates, paths in `paths` order."""
        P = len(self.paths)
        index = {p: i for i, p in enumerate(self.paths)}
        mean, cov = np.zeros(P), np.eye(P)
        for joint in self.joints:
            ix = [index[p] for p in joint.paths]
            mean[ix] = joint.mean_u
            cov[np.ix_(ix, ix)] = np.asarray(joint.covariance_u, float)
        return mean, cov

    @property
    def structure(self):
        """((path, marginal type), ...): what a program drawing from this depends on; the
        numbers (`numbers`) are its arguments."""
        return tuple((p, type(d)) for p, d in self.marginals.items())

    def numbers(self, dtype=jnp.float32):
        """The arrays a draw is made from: each marginal's numbers, the mean of u and the
        lower Cholesky factor of its covariance."""
        mean, cov = self.moments_u()
        return {"marginals": {p: tuple(jnp.asarray(v, dtype) for v in d.numbers()) for p, d in self.marginals.items()},
                "mean_u": jnp.asarray(mean, dtype), "chol_u": jnp.asarray(np.linalg.cholesky(cov), dtype)}

    def sample(self, key, dtype=jnp.float32):
        """{path: value} of one draw's key (traceable; vmap over keys)."""
        return draw_epistemic(self.structure, self.numbers(dtype), key, dtype)

    def draws(self, seed, k, dtype=None):
        """{path: (k,) values} of draws 0..k-1 of a run with this seed (host arrays; dtype:
        default the Monte Carlo's, float64 with jax_enable_x64, else float32)."""
        dtype = (jnp.float64 if jax.config.jax_enable_x64 else jnp.float32) if dtype is None else dtype
        structure, numbers = self.structure, self.numbers(dtype)
        out = jax.jit(jax.vmap(lambda i: draw_epistemic(structure, numbers, epistemic_key(seed, i), dtype)))(
            jnp.arange(k))
        return {p: np.asarray(v) for p, v in out.items()}

    def to_standard(self, path, values):
        """Standard coordinates of values of one path (host floats, vectorised; the inverse
        of the draws' transform, `model.standard.to_standard` for many values at once)."""
        from jax.scipy.special import ndtr, ndtri
        from ..crosscheck.mjcf import jax_float64
        d = self.marginals[path]
        x = np.asarray(values, float).ravel()
        if isinstance(d, Normal):
            return (x - d.mean) / d.std
        lo, hi = d.support()
        if np.any((x <= lo) | (x >= hi)):
            bad = x[(x <= lo) | (x >= hi)][0]
            raise EpistemicError(f"{path}: {bad!r} lies outside the marginal's support ({lo:g}, {hi:g})")
        with jax_float64():
            if isinstance(d, Uniform):
                p = (x - d.lo) / (d.hi - d.lo)
            else:
                a, b = ndtr((d.lo - d.mean) / d.std), ndtr((d.hi - d.mean) / d.std)
                p = (ndtr((x - d.mean) / d.std) - a) / (b - a)
            return np.asarray(ndtri(jnp.asarray(p, jnp.float64)), float)

    def support(self, path):
        """(lo, hi) a draw of the path can reach: its marginal's support, or for a normal
        marginal its value at mean_u +- REACH_U standard deviations of u."""
        d = self.marginals[path]
        if not isinstance(d, Normal):
            return d.support()
        mean, cov = self.moments_u()
        i = self.paths.index(path)
        s = math.sqrt(cov[i, i])
        return (d.mean + d.std * (mean[i] - REACH_U * s), d.mean + d.std * (mean[i] + REACH_U * s))

    def marginal_moments(self):
        """{path: (mean, std)} of each path's draws (through its marginal's transform)."""
        from ..calibration.priors import marginal_moments
        from ..crosscheck.mjcf import jax_float64
        mean, cov = self.moments_u()
        with jax_float64():
            return {p: marginal_moments(d, mean[i], math.sqrt(cov[i, i]))
                    for i, (p, d) in enumerate(self.marginals.items())}

    def check(self, scenario, dispersions=None):
        """Refuse paths the scenario lacks or cannot vary, and draws (with a path's aleatory
        scatter about them, where it has one) that leave a field's physical range or break
        the scenario's validation, each by name."""
        validate(scenario)
        for path in self.paths:
            s_lo, s_hi = self.support(path)
            what = f"{describe(self.marginals[path])} drawn"
            if dispersions is not None and path in dispersions.fields:
                d = dispersions.fields[path]
                a_lo, a_hi = d.support()
                c = d.location()
                s_lo, s_hi = s_lo + (a_lo - c), s_hi + (a_hi - c)
                what += f", with the aleatory {describe(d)} about each draw,"
            try:
                check_reach(scenario, path, s_lo, s_hi, what, "",
                            "; narrow the marginal or bound it inside the range", EpistemicError)
            except EpistemicError:
                raise
            except DispersionError as e:       # an unknown or static path, from _field_meta
                raise EpistemicError(str(e)) from None

    def fixed(self, path, value):
        """(the epistemic distribution of the other paths given path = value, u of the value):
        Gaussian conditioning of the standard coordinates (the correlated paths move with it).
        None for the first when no path is left."""
        if path not in self.marginals:
            raise EpistemicError(f"{path}: not among the epistemic paths {', '.join(self.paths)}")
        u_j = float(self.to_standard(path, value)[0])
        mean, cov = self.moments_u()
        j = self.paths.index(path)
        rest = [i for i in range(len(self.paths)) if i != j]
        if not rest:
            return None, u_j
        c_oj = cov[rest, j]
        m = mean[rest] + c_oj / cov[j, j] * (u_j - mean[j])
        c = cov[np.ix_(rest, rest)] - np.outer(c_oj, c_oj) / cov[j, j]
        c = 0.5 * (c + c.T)
        others = [self.paths[i] for i in rest]
        # one joint over every remaining path: conditioning may correlate what was apart only
        # through this path; where it was apart the block stays as it was
        return Epistemic({p: self.marginals[p] for p in others}, {p: self.sources.get(p, "") for p in others},
                         (Joint(tuple(others), tuple(m.tolist()), tuple(map(tuple, c.tolist())),
                                f"conditioned on {path} = {value:g}"),)), u_j


def draw_epistemic(structure, numbers, key, dtype=jnp.float32):
    """{path: value} of one epistemic draw: the marginals' `structure` (`Epistemic.structure`)
    with its `numbers` (`Epistemic.numbers`), traceable; see the module docstring."""
    z = jnp.stack([jax.random.normal(jax.random.fold_in(key, path_salt(p)), (), dtype) for p, _ in structure])
    u = numbers["mean_u"] + numbers["chol_u"] @ z
    return {p: _from_standard_numbers(cls, numbers["marginals"][p], u[i]) for i, (p, cls) in enumerate(structure)}


def _from_standard_numbers(cls, nums, u):
    """`model.standard.from_standard` of a marginal given by its class and (traced) numbers."""
    if cls is Normal:
        return from_standard(Normal(*nums), u)
    if cls is Uniform:
        return from_standard(Uniform(*nums), u)
    mean, std, a, b = nums     # TruncatedNormal's numbers carry its standardised bounds
    from jax.scipy.special import ndtr, ndtri
    pa, pb = ndtr(a), ndtr(b)
    p = pa + (pb - pa) * ndtr(u)
    # off the ends, where ndtri is infinite (a relative 1e-6: about float32's resolution near 1)
    p = jnp.clip(p, pa + 1e-6 * (pb - pa), pb - 1e-6 * (pb - pa))
    return mean + std * ndtri(p)


def nested_values(structure, numbers, e_structure, e_numbers, seed, k, i, dtype):
    """(key, {path: value}, {path: epistemic draw}) of sample i of epistemic draw k: the
    epistemic draw k, the aleatory draw i centred on it where a path is in both, and the
    sample's key (that of sample i of a plain run: the flight-to-flight scatter and the gusts
    of sample i are the same for every draw, common random numbers)."""
    from ..montecarlo.program import draw_sample
    theta = draw_epistemic(e_structure, e_numbers, epistemic_key(seed, k), dtype)
    aleatory = dict(structure)
    shifted = dict(numbers)
    for p, v in theta.items():
        if p in aleatory:
            cls = aleatory[p]
            shifted[p] = cls.shifted(numbers[p], v - cls.centre(numbers[p]))
    key, values = draw_sample(structure, shifted, seed, i, dtype)
    values = dict(values)
    for p, v in theta.items():
        if p not in aleatory:
            values[p] = v
    return key, values, theta


def apply_values(scenario, values):
    for p, v in values.items():
        scenario = set_path(scenario, p, v)
    return scenario


# ---------------------------------------------------------------- files

def epistemic_from_dict(data, where="epistemic"):
    if not isinstance(data, dict):
        raise EpistemicError(f"{where}: expected tables [part.field] and [[joint]]")
    data = dict(data)
    joints_raw = data.pop("joint", [])
    if not isinstance(joints_raw, list):
        raise EpistemicError("joint: expected an array of tables [[joint]]")
    try:
        disp = dispersions_from_dict(data, where)
    except DispersionError as e:
        raise EpistemicError(str(e)) from None
    joints = []
    for j, t in enumerate(joints_raw):
        if not isinstance(t, dict):
            raise EpistemicError(f"joint[{j}]: expected a table")
        extra = set(t) - {"paths", "mean_u", "covariance_u", "source"}
        if extra:
            raise EpistemicError(f"joint[{j}]: unexpected key(s) {', '.join(sorted(extra))} (it takes paths, "
                                 "mean_u, covariance_u, source)")
        for key in ("paths", "mean_u", "covariance_u"):
            if key not in t:
                raise EpistemicError(f"joint[{j}]: needs {key}")
        if not isinstance(t["paths"], list) or not all(isinstance(p, str) for p in t["paths"]):
            raise EpistemicError(f"joint[{j}].paths = {t['paths']!r}: expected a list of 'part.field' strings")
        try:
            mean = tuple(float(v) for v in t["mean_u"])
            cov = tuple(tuple(float(v) for v in row) for row in t["covariance_u"])
        except (TypeError, ValueError):
            raise EpistemicError(f"joint[{j}]: mean_u and covariance_u must be numbers") from None
        joints.append(Joint(tuple(t["paths"]), mean, cov, str(t.get("source", ""))))
    return Epistemic(disp.fields, disp.sources, tuple(joints))


def load_epistemic(path, scenario=None, dispersions=None) -> Epistemic:
    """Read an epistemic distribution from TOML and check it against `scenario` (default: the
    default scenario) and the aleatory `dispersions` it nests with, if given."""
    from .scenario import default_scenario
    data, shown = read_toml(path, EpistemicError)
    try:
        e = epistemic_from_dict(data)
        e.check(default_scenario() if scenario is None else scenario, dispersions)
    except ScenarioError as err:
        raise EpistemicError(f"{err} (in {shown})") from None
    return e


def epistemic_to_toml(e: Epistemic) -> str:
    text = dispersions_to_toml(Dispersions(e.marginals, e.sources)).rstrip("\n") + "\n\n"
    for j in e.joints:
        text += "[[joint]]\n"
        text += "paths = [" + ", ".join(f'"{p}"' for p in j.paths) + "]\n"
        text += "mean_u = [" + ", ".join(repr(float(v)) for v in j.mean_u) + "]\n"
        text += "covariance_u = [\n" + "".join(
            "  [" + ", ".join(repr(float(v)) for v in row) + "],\n" for row in j.covariance_u) + "]\n"
        src = j.source.replace("\\", "\\\\").replace('"', '\\"')
        text += f'source = "{src}"\n\n'
    return text


def from_calibration(cal, source=None) -> Epistemic:
    """A calibration's posterior as an epistemic distribution: its priors as the marginals and
    its posterior mean and covariance in standard coordinates as one joint (Laplace's normal,
    or the normal with the importance draws' mean and covariance)."""
    src = source or f"posterior of airlaunch calibrate ({cal.method})"
    marg = {p: cal.priors.fields[p] for p in cal.paths}
    srcs = {p: f"the calibration's prior: {cal.priors.sources.get(p, '')}".strip() for p in cal.paths}
    return Epistemic(marg, srcs, (Joint(tuple(cal.paths), tuple(np.asarray(cal.centre_u, float).tolist()),
                                         tuple(map(tuple, np.asarray(cal.covariance_u, float).tolist())), src),))


def default_epistemic() -> Epistemic:
    """The shipped epistemic distribution (`airlaunch_jax/data/default_epistemic.toml`)."""
    from .dispersions import default_dispersions
    ref = resources.files("airlaunch_jax").joinpath("data/default_epistemic.toml")
    with resources.as_file(ref) as p:
        return load_epistemic(p, dispersions=default_dispersions())


__all__ = ["Epistemic", "EpistemicError", "Joint", "EPISTEMIC_STREAM", "epistemic_key", "draw_epistemic",
           "nested_values", "load_epistemic", "epistemic_to_toml", "epistemic_from_dict", "from_calibration",
           "default_epistemic", "apply_values"]
