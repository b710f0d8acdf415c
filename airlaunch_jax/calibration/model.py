"""The calibration's residuals: prior, series and statements of every experiment, in one program.

For standard coordinates u of the calibrated fields (`priors`), the residual vector is

    r(u) = [ u ;  (y_model(t_i) - y_i) / sigma_i  for each series point ;  statement residuals ]

so that |r|^2 / 2 is the negative log posterior up to a constant, for independent normal noise
(Tarantola, Inverse Problem Theory, SIAM 2005, ch. 3: least squares as the maximum of a
Gaussian posterior). A model channel is read at an observation's time by linear interpolation
between saved samples (`sim.output_interval_s` apart). Every experiment flies the same program,
vmapped over the experiments' overrides, so one compilation serves any number of them.

The program is split into what it is compiled for (the `Layout`: paths, priors, overridden
paths, each experiment's channels and kinds of statement) and its arguments (overrides,
observed times, values and stds), so new data of the same shape reuse it.
"""
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from ..model.dispersions import set_path
from ..sim.metrics import metrics_of_running
from ..sim.options import options_or_default
from ..sim.trajectory import _calm, _simulate, default_key
from .priors import from_standard

AXIS = "experiments"
# the residual of a flight that went non-finite: large, so a step into it is rejected
NONFINITE_RESIDUAL = 1.0e3


@dataclass(frozen=True)
class Layout:
    paths: tuple            # calibrated paths
    priors: tuple           # their prior distributions (hashable, static)
    over_paths: tuple       # paths some experiment overrides
    series: tuple           # per experiment: (channel, ...)
    statements: tuple       # per experiment: ((metric, is_interval), ...)
    calm: bool              # no gusts in any experiment


def split(experiments, base, paths, priors):
    """(Layout, data): the program's static structure and its array arguments."""
    over_paths = tuple(sorted({p for e in experiments for p in e.overrides}))
    from ..model.dispersions import get_path
    over = np.array([[e.overrides.get(p, float(get_path(base, p))) for p in over_paths]
                     for e in experiments], dtype=np.float64).reshape(len(experiments), len(over_paths))
    calm = all(_calm(e.scenario(base)) for e in experiments) and "turbulence.intensity_mps" not in paths
    layout = Layout(tuple(paths), tuple(priors), over_paths,
                    tuple(tuple(s.channel for s in e.series) for e in experiments),
                    tuple(tuple((s.metric, s.is_interval) for s in e.statements) for e in experiments),
                    bool(calm))
    data = {"overrides": over,
            "series": [[(s.times_s, s.values, s.std) for s in e.series] for e in experiments],
            "statements": [[np.array((s.lo, s.hi, s.edge) if s.is_interval else (s.value, s.std))
                            for s in e.statements] for e in experiments]}
    return layout, data


def values_of(layout, u):
    return [from_standard(d, u[i]) for i, d in enumerate(layout.priors)]


def with_values(scenario, paths, values):
    for p, x in zip(paths, values):
        scenario = set_path(scenario, p, x)
    return scenario


def fly(layout, base, u, overrides):
    """The Trajectory of every experiment (leading axis) at standard coordinates u."""
    calibrated = with_values(base, layout.paths, values_of(layout, u))
    opts = options_or_default(None)

    def one(ov):
        s = with_values(calibrated, layout.over_paths, [ov[j] for j in range(len(layout.over_paths))])
        return _simulate(s, default_key(), AXIS, layout.calm, opts)
    return jax.vmap(one, axis_name=AXIS)(overrides)


def experiment_residuals(layout, e, t_s, channel, mets, data):
    """The residuals of experiment e from its flight: t_s and channel(name) its saved samples
    (None without series), mets its Metrics."""
    out = []
    for k, name in enumerate(layout.series[e]):
        t, y, sd = data["series"][e][k]
        out.append((jnp.interp(t, t_s, channel(name)) - y) / sd)
    for k, (metric, interval) in enumerate(layout.statements[e]):
        v = getattr(mets, metric)
        nums = data["statements"][e][k]
        if interval:
            lo, hi, edge = nums[0], nums[1], nums[2]
            out.append(jnp.atleast_1d(jax.nn.softplus((lo - v) / edge) + jax.nn.softplus((v - hi) / edge)))
        else:
            out.append(jnp.atleast_1d((v - nums[0]) / nums[1]))
    return out


def clean(r):
    return jnp.where(jnp.isfinite(r), r, NONFINITE_RESIDUAL)


def residuals(layout, base, u, data):
    trajs = fly(layout, base, u, data["overrides"])
    mets = jax.vmap(metrics_of_running)(trajs.running)
    out = [u]
    for e in range(len(layout.series)):
        m_e = jax.tree_util.tree_map(lambda a: a[e], mets)
        out += experiment_residuals(layout, e, trajs.t_s[e], lambda name: getattr(trajs, name)[e], m_e, data)
    return clean(jnp.concatenate(out))


def _value_and_jacobian(u, base, data, layout):
    f = lambda v: residuals(layout, base, v, data)
    return f(u), jax.jacfwd(f)(u)


# jax's cache, keyed on the layout, the base scenario's structure and the data's shapes
value_and_jacobian = jax.jit(_value_and_jacobian, static_argnums=3)


def _predict(us, base, overrides, layout):
    """Trajectories at several standard coordinates (leading axis), for every experiment."""
    return jax.vmap(lambda u: fly(layout, base, u, overrides))(us)


predict = jax.jit(_predict, static_argnums=3)


def split_residuals(experiments, r):
    """{experiment: {label: residuals}} from the data part of r (the prior's part removed)."""
    out, i = {}, 0
    for e in experiments:
        parts = {}
        for s in e.series:
            parts[f"series {s.channel}"] = np.asarray(r[i:i + s.times_s.size])
            i += s.times_s.size
        for s in e.statements:
            parts[s.describe()] = np.asarray(r[i:i + 1])
            i += 1
        out[e.name] = parts
    return out
