"""Fuzzing the scenario: random scenarios whose every float field lies inside its stated range,
each refused by name or flown to a finite, flagged, physical extraction.

    python -m benchmarks.fuzz --n 10000 --seed 0 --out results/fuzz.md [--sampler moves|uniform]

A draw moves each float field of the default scenario with probability `p_move` by up to
+-`spread` of its default (clipped to its range) and with probability `p_anywhere` draws it
anywhere in its range (log-uniform where the range spans more than two decades and starts
above zero); the "uniform" sampler (held back for checking: another sampler, another seed)
draws each field with probability `p_uniform` anywhere in its range and leaves the others at
their defaults. Each draw is validated as a user's scenario
would be; the accepted ones run together through the Monte Carlo's per-sample program
(`montecarlo.run_sample`, vmapped in blocks), so a few hundred cost one compilation.

Counted: refused, by the field each refusal names; accepted; finite; flagged (no exit, no
ignition peak, contact failed); and defects:
- an exception other than `ScenarioError` while validating;
- a refusal that names no field;
- a finite run with a NaN metric that no flag explains (exit time without `exit_found`, the
  ceiling clearance without `contact_held` False, any other metric at all);
- a penetration beyond its limit without the flag: every finite run is flown again with its
  samples saved (`simulate`), the overlap with each surface is measured at every sample
  (`physics.penetration`), and a sample beyond its limit in a run whose `contact_held` is
  True is a defect (the flag itself is reduced over every step inside the scan);
- a finite run whose forward-mode gradient of any finite metric with respect to carrier pitch
  and drag area is not finite (on the first `n_grad` finite runs).
"""
import argparse
import collections
import dataclasses
import math
import re
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import airlaunch_jax as aj
from airlaunch_jax.model.dispersions import Dispersions, get_path, set_path
from airlaunch_jax.montecarlo.program import BATCH_AXIS, TURBULENCE_SALT, run_sample
from airlaunch_jax.physics import penetration
from airlaunch_jax.physics.rotation import quat_to_matrix
from airlaunch_jax.sim.metrics import NAMES

PARTS = ("carrier", "hold", "vehicle", "aero", "chute", "turbulence")
GRAD_PATHS = ("carrier.pitch_deg", "chute.drag_area_m2")


def float_fields(scenario):
    """[(path, default, lo, hi, lo_open)] of every ranged float field (not static, not the wake)."""
    out = []
    for part in PARTS:
        obj = getattr(scenario, part)
        for f in dataclasses.fields(obj):
            meta = f.metadata
            if meta.get("static") or "range" not in meta or meta["range"][0] is None:
                continue
            value = getattr(obj, f.name)
            if not isinstance(value, float):
                continue
            out.append((f"{part}.{f.name}", value, float(meta["range"][0]), float(meta["range"][1]),
                        bool(meta.get("lo_open"))))
    return out


def _anywhere(rng, lo, hi, lo_open):
    if lo > 0 and hi / lo > 100.0:
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    x = float(rng.uniform(lo, hi))
    return x if not (lo_open and x <= lo) else 0.5 * (lo + hi)


def draw(rng, fields, sampler="moves", p_move=0.40, p_anywhere=0.15, spread=0.30, p_uniform=0.10):
    """{path: value} of one fuzzed scenario's moved fields."""
    values = {}
    for path, default, lo, hi, lo_open in fields:
        u = rng.uniform()
        if sampler == "uniform":
            if u < p_uniform:
                values[path] = _anywhere(rng, lo, hi, lo_open)
            continue
        if u < p_anywhere:
            values[path] = _anywhere(rng, lo, hi, lo_open)
        elif u < p_anywhere + p_move:
            x = default * (1.0 + rng.uniform(-spread, spread)) if default != 0 else rng.uniform(lo, hi) * spread
            x = min(max(x, lo), hi)
            values[path] = x if not (lo_open and x <= lo) else default
    return values


_FIELD = re.compile(r"scenario\.(\w+\.\w+)")


def classify(scenario):
    """("accepted", None) or ("refused", field the message names) or ("defect", what happened)."""
    try:
        aj.validate(scenario)
    except aj.ScenarioError as e:
        m = _FIELD.search(str(e))
        return ("refused", m.group(1)) if m else ("defect", f"a refusal naming no field: {e}")
    except Exception as e:          # noqa: BLE001 -- what the fuzzer exists to find
        return "defect", f"{type(e).__name__}: {e}"
    return "accepted", None


def _program(paths):
    def one(x, key, base):
        values = {p: x[j] for j, p in enumerate(paths)}
        return run_sample(base, Dispersions({}), values, key, BATCH_AXIS)

    def grads(x, key, base):
        def metrics_of(g):
            v = x.at[jnp.asarray([paths.index(p) for p in GRAD_PATHS])].set(g)
            m = one(v, key, base)
            values = jnp.stack([getattr(m, n) for n in NAMES])
            return values, values
        g0 = x[jnp.asarray([paths.index(p) for p in GRAD_PATHS])]
        jac, values = jax.jacfwd(metrics_of, has_aux=True)(g0)
        return values, jac
    def sampled(x, key, base):
        """The largest overlap over its limit at the saved samples of the same flight."""
        s = Dispersions({}).apply(base, {p: x[j] for j, p in enumerate(paths)})
        tr = aj.simulate(s, jax.random.fold_in(key, TURBULENCE_SALT), axis_name=BATCH_AXIS)
        ratio = jax.vmap(lambda pos, q: penetration.worst_ratio(pos, quat_to_matrix(q), s.vehicle, s.hold))
        return jnp.max(ratio(tr.vehicle_position_m, tr.vehicle_quaternion))
    vm = lambda f: jax.jit(jax.vmap(f, in_axes=(0, None, None), axis_name=BATCH_AXIS))
    return vm(one), vm(grads), vm(sampled)


def fuzz(n, seed=0, sampler="moves", block=64, n_grad=0, progress=None):
    """Counts (a dict) of n fuzzed draws; see the module docstring."""
    base = aj.default_scenario()
    fields = float_fields(base)
    paths = [p for p, *_ in fields]
    rng = np.random.default_rng(seed)
    counts = collections.Counter()
    refused_by = collections.Counter()
    defects = []
    accepted = []
    for i in range(n):
        values = draw(rng, fields, sampler)
        s = base
        for p, v in values.items():
            s = set_path(s, p, v)
        kind, detail = classify(s)
        counts[kind] += 1
        if kind == "refused":
            refused_by[detail] += 1
        elif kind == "defect":
            defects.append(dict(draw=i, what=detail))
        else:
            accepted.append((i, np.array([float(get_path(s, p)) for p in paths])))
    one, grads, sampled = _program(paths)
    key = jax.random.key(seed)
    finite = flagged = passed_through = 0
    worst_held = 0.0
    grad_rows = []
    for lo in range(0, len(accepted), block):
        part = accepted[lo:lo + block]
        x = np.stack([a for _, a in part])
        pad = block - len(part)
        xb = jnp.asarray(np.concatenate([x, np.repeat(x[-1:], pad, 0)]) if pad else x)
        m = jax.tree_util.tree_map(lambda a: np.asarray(a)[:len(part)], one(xb, key, base))
        deepest = np.asarray(sampled(xb, key, base))[:len(part)]
        explained = {"exit_time_s": "exit_found", "min_ceiling_clearance_m": "contact_held"}
        for j, (i, _) in enumerate(part):
            if not m.finite[j]:
                continue
            finite += 1
            flagged += int(not m.exit_found[j] or not m.ignition_found[j] or not m.contact_held[j])
            passed_through += int(not m.contact_held[j])
            for name in NAMES:
                v = getattr(m, name)[j]
                if math.isnan(v) and not (name in explained and not getattr(m, explained[name])[j]):
                    defects.append(dict(draw=i, what=f"finite run with {name} = NaN and no flag"))
            if deepest[j] > 1.0 and m.contact_held[j]:
                defects.append(dict(draw=i, what=f"overlap {deepest[j]:.3g} x its limit at a sample, "
                                                  f"contact_held True"))
            worst_held = max(worst_held, float(deepest[j])) if m.contact_held[j] else worst_held
            if len(grad_rows) < n_grad:
                grad_rows.append(j + lo)
        if progress:
            progress(f"fuzz: {min(lo + block, len(accepted))} of {len(accepted)} accepted draws run")
    grad_checked = 0
    for lo in range(0, len(grad_rows), block):
        rows = grad_rows[lo:lo + block]
        x = np.stack([accepted[r][1] for r in rows])
        pad = block - len(rows)
        xb = jnp.asarray(np.concatenate([x, np.repeat(x[-1:], pad, 0)]) if pad else x)
        values, jac = (np.asarray(a)[:len(rows)] for a in grads(xb, key, base))
        grad_checked += len(rows)
        for r, vi, gi in zip(rows, values, jac):
            # a metric that is NaN by definition (the exit time of a vehicle still aboard) has no slope
            bad = [NAMES[k] for k in range(len(NAMES)) if np.isfinite(vi[k]) and not np.all(np.isfinite(gi[k]))]
            if bad:
                defects.append(dict(draw=accepted[r][0], what=f"non-finite d({', '.join(bad)})/d{GRAD_PATHS}"))
    return dict(n=n, seed=seed, sampler=sampler, refused=counts["refused"], accepted=counts["accepted"],
                finite=finite, non_finite=counts["accepted"] - finite, flagged=flagged,
                passed_through=passed_through, worst_held_ratio=worst_held,
                gradients_checked=grad_checked, refused_by=dict(refused_by.most_common()), defects=defects)


def report(c, seconds):
    share = c["non_finite"] / max(c["accepted"], 1)
    lines = [f"# Scenario fuzzing: {c['n']:,} draws ({c['sampler']} sampler, seed {c['seed']})", "",
             f"`python -m benchmarks.fuzz --n {c['n']} --seed {c['seed']} --sampler {c['sampler']}` "
             f"({seconds:.0f} s on {jax.devices()[0].device_kind or jax.default_backend()}, jax {jax.__version__})", "",
             "| count | value |", "|---|---:|",
             f"| refused by name | {c['refused']:,} |", f"| accepted | {c['accepted']:,} |",
             f"| finite | {c['finite']:,} |", f"| non-finite | {c['non_finite']:,} ({100 * share:.2f} % of accepted) |",
             f"| flagged (no exit, no ignition peak or contact failed) | {c['flagged']:,} |",
             f"| contact failed (`contact_held` False) | {c['passed_through']:,} |",
             f"| deepest overlap of a held run, over its limit | {c['worst_held_ratio']:.3f} |",
             f"| gradients checked (finite runs) | {c['gradients_checked']:,} |",
             f"| defects | {len(c['defects'])} |", "", "Refusals by the field named:", "",
             "| field | refusals |", "|---|---:|"]
    lines += [f"| {k} | {v:,} |" for k, v in c["refused_by"].items()]
    if c["defects"]:
        lines += ["", "Defects:", ""] + [f"- draw {d['draw']}: {d['what']}" for d in c["defects"][:50]]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sampler", choices=["moves", "uniform"], default="moves")
    ap.add_argument("--n-grad", type=int, default=500)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    c = fuzz(a.n, a.seed, a.sampler, n_grad=a.n_grad, progress=lambda line: print(line, file=sys.stderr, flush=True))
    text = report(c, time.perf_counter() - t0)
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text)
    return 1 if c["defects"] else 0


if __name__ == "__main__":
    sys.exit(main())
