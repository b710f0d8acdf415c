"""The robust gradient with every lane's whole flight in one fused kernel (Pallas, Triton),
against the same gradient as XLA compiles it (`benchmarks.suite.robust_program`, lanes).

    python -m benchmarks.fused_robust --out DIR [--n 4096] [--block 128] [--cpu]

The robust gradient is the derivative of the mean squared distance of the ignition pitch from
82.5 deg over n dispersed, gusty flights, with respect to the carrier's pitch and the guide
chute's drag area. In the lane form each of the 2 n lanes (a flight and a direction) carries
its own primal and one tangent. Here XLA does what is cheap and done once a lane: the
dispersed scenario, its initial state and running metrics, and the Dryden gust table, each
with its tangent along the lane's direction (`jax.jvp`, vmapped). The kernel then runs the
1,200 steps of every lane (`advance`, observables and running metrics, as
`sim.integrate.integrate` takes them: contact gates, the sill's sub-steps, the gusts read
from the lane's table each step) with the tangent beside the primal, and XLA turns the final
running metrics into the ignition pitch, its tangent and the gradient. The scenario's fields
that do not differ between lanes are constants of the kernel; those that do are inputs.

Each row of DIR/rows.jsonl holds both gradients, their times (compile, then the median of
three runs) and their largest relative difference. On the CPU the kernel cannot run (its
arithmetic is checked op by op in tests/test_fused_robust.py, and its Triton lowering);
`--cpu` runs the command there anyway and records why the kernel did not.
"""
import json
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import airlaunch_jax as aj
from airlaunch_jax import montecarlo as mc
from airlaunch_jax.sim import integrate
from airlaunch_jax.sim.metrics import metrics_of_running
from airlaunch_jax.sim.observe import observe
from airlaunch_jax.sim.state import initial_state
from airlaunch_jax.sim.trajectory import _grid, for_flight, gust_table

from .fused_step import _timed, gpu_or_none, kernel_parser, record, rows_of, unpack
from .scalarise import rebuild, scalar, scalarise
from .suite import _set, _x0, robust_program

FIELDS = (("carrier", "pitch_deg"), ("chute", "drag_area_m2"))
TARGET_DEG = 82.5


def _floating(x):
    return jnp.issubdtype(jnp.asarray(x).dtype, jnp.floating)


def lanes(n, dtype):
    """(x0, make, steps, dt): make(x) builds the 2 n lanes of the robust gradient at design x
    (direction-major, as `design.value.lane_jvps`): (carry, d_carry, params, d_params, gusts,
    d_gusts), each batched first. carry = (state, running metrics, gust at the step's start);
    params = (the flight's scenario as the step sees it, the vehicle's initial position);
    gusts (lanes, steps + 1, 3). The d_ trees are the tangents along each lane's direction."""
    base, disp = aj.default_scenario(), aj.default_dispersions()
    dt_ = jnp.dtype(dtype)
    keys = jax.vmap(lambda i: mc.sample_key(0, i))(jnp.arange(n, dtype=jnp.int32))
    values = jax.vmap(lambda k: disp.sample(k, dt_))(keys)
    x0 = _x0(base, FIELDS, dt_)
    steps_a, steps_b = _grid(base.sim)
    steps = steps_a * steps_b

    def setup(x_, v, key):
        s = for_flight(_set(disp.apply(base, v), x_, FIELDS))
        st = initial_state(s)
        ip = st.vehicle.position_m
        g = gust_table(s, jax.random.fold_in(key, mc.TURBULENCE_SALT), steps)
        run = integrate.start_running(observe(st, ip, s))
        return (st, run, g[0]), (s, ip), g

    k = x0.shape[0]
    lane_values = jax.tree_util.tree_map(lambda a: jnp.concatenate([a] * k), values)
    lane_keys = jnp.concatenate([keys] * k)
    dirs = jnp.repeat(jnp.eye(k, dtype=dt_), n, axis=0)

    def make(x):
        primal, tangent = jax.vmap(lambda v, key, d: jax.jvp(lambda x_: setup(x_, v, key), (x,), (d,)))(
            lane_values, lane_keys, dirs)
        # every floating leaf in the program's dtype (with float64 enabled, the scenario's
        # Python floats would otherwise come as float64 into a float32 kernel)
        cast = lambda a: a.astype(dt_) if _floating(a) else a
        return jax.tree_util.tree_map(cast, (*primal[:1], *tangent[:1], primal[1], tangent[1], primal[2], tangent[2]))
    return x0, make, steps, float(base.sim.dt_s)


def flight_step(sill_substeps, dt, options=None):
    """step(carry, t, params, g1) -> carry: one step of one flight, as `integrate` takes it."""
    opts = options if options is not None else aj.Options(stages="loop")

    def step(carry, t, params, g1):
        state, run, g0 = carry
        s, ip = params
        state = integrate.advance(state, t, dt, ip, s, (g0, g1), None, opts, sill_substeps)
        return state, integrate.update_running(run, observe(state, ip, s), t + dt, state), g1
    return step


def lane_step(step, carry, params, vary):
    """f(t, carry, d_carry_f, varying, d_varying, g1, d_g1) -> (carry, d_carry_f): `step` and
    its forward-mode derivative. d_carry_f holds the tangents of the carry's floating leaves
    (flags and counters have none); `varying` the params' leaves that differ between lanes
    (the others are constants, from `params`' first lane)."""
    c_leaves, c_tree = jax.tree_util.tree_flatten(jax.tree_util.tree_map(lambda a: a[0], carry))
    is_f = [_floating(a) for a in c_leaves]
    p_leaves, p_tree = jax.tree_util.tree_flatten(params)
    fixed = [None if v else jnp.asarray(a[0]) for a, v in zip(p_leaves, vary)]

    def f(t, c_nf, cf, pv, g1):
        it_f, it_nf, it_p = iter(cf), iter(c_nf), iter(pv)
        c = jax.tree_util.tree_unflatten(c_tree, [next(it_f) if fl else next(it_nf) for fl in is_f])
        p = jax.tree_util.tree_unflatten(p_tree, [next(it_p) if v else x for v, x in zip(vary, fixed)])
        out = jax.tree_util.tree_leaves(step(c, t, p, g1))
        return [o for o, fl in zip(out, is_f) if fl], [o for o, fl in zip(out, is_f) if not fl]

    def fn(t, c, dcf, pv, dpv, g1, dg1):
        leaves = jax.tree_util.tree_leaves(c)
        cf = [a for a, fl in zip(leaves, is_f) if fl]
        c_nf = [a for a, fl in zip(leaves, is_f) if not fl]
        out_f, d_out, out_nf = jax.jvp(lambda a, b, g: f(t, c_nf, a, b, g), (cf, pv, g1), (dcf, dpv, dg1),
                                       has_aux=True)
        it_f, it_nf = iter(out_f), iter(out_nf)
        return jax.tree_util.tree_unflatten(c_tree, [next(it_f) if fl else next(it_nf) for fl in is_f]), d_out
    return fn


def varying(params, d_params):
    """For each leaf of the batched `params`: whether it or its tangent differs between lanes
    (a leaf set by the design is the same in every lane, but not its tangent: an input)."""
    differs = lambda a: bool(np.any(np.asarray(a) != np.asarray(a)[:1]))
    return [differs(a) or differs(d) for a, d in zip(jax.tree_util.tree_leaves(params),
                                                     jax.tree_util.tree_leaves(d_params))]


def split_params(params, d_params, vary):
    """(the varying leaves, their tangents), each a list of lane-batched arrays."""
    pick = lambda t: [a for a, v in zip(jax.tree_util.tree_leaves(t), vary) if v]
    return pick(params), pick(d_params)


def float_leaves(tree):
    return [a for a in jax.tree_util.tree_leaves(tree) if _floating(a)]


def gust_rows(gusts, d_gusts, dtype):
    """(rows, lanes): row 6 i + c the gust component c at step boundary i, 6 i + 3 + c its
    tangent, padded to a power of two."""
    return rows_of([jnp.concatenate([gusts, d_gusts], axis=-1)], dtype)        # (lanes, steps + 1, 6)


def scalarised_lane(fn, carry, d_carry, pv, dpv, dtype, branches="any", loops=True):
    """f(t, c_vals, p_vals, g_vals) -> c_vals: `lane_step`'s fn element by element. c_vals:
    the carry's components then its floating tangents; p_vals the varying params and their
    tangents; g_vals (g1, d_g1), 6 components; every value a batch-shaped array of `dtype`."""
    one = lambda a: jnp.asarray(a[0])
    c0 = jax.tree_util.tree_map(one, carry)
    c_leaves, c_tree = jax.tree_util.tree_flatten(c0)
    c_kinds = [a.dtype if not _floating(a) else np.dtype(dtype) for a in c_leaves]
    tmpl = ([jnp.zeros(a.shape, k) for a, k in zip(c_leaves, c_kinds)],
            [jnp.zeros(one(a).shape, dtype) for a in float_leaves(d_carry)],
            [jnp.zeros(one(a).shape, dtype) for a in pv], [jnp.zeros(one(a).shape, dtype) for a in dpv],
            jnp.zeros(3, dtype), jnp.zeros(3, dtype))
    flat_in, in_tree = jax.tree_util.tree_flatten(tmpl)

    def flat_fn(t, *xs):
        cl, dcf, p, dp, g1, dg1 = jax.tree_util.tree_unflatten(in_tree, list(xs))
        c, d = fn(t, jax.tree_util.tree_unflatten(c_tree, cl), dcf, p, dp, g1, dg1)
        return jax.tree_util.tree_leaves(c) + list(d)
    closed = jax.make_jaxpr(flat_fn)(jnp.zeros((), dtype), *flat_in)
    shapes = [a.shape for a in flat_in]
    kinds = [a.dtype for a in flat_in]
    kind_of = [k for s, k in zip(shapes, kinds) for _ in range(int(np.prod(s)))]
    n_c = sum(int(np.prod(a.shape)) for a in tmpl[0]) + sum(int(np.prod(a.shape)) for a in tmpl[1])

    def as_kind(v, k):
        return v != 0 if k == bool else v.astype(k) if k != np.dtype(dtype) else v

    def step_vals(t, c_vals, p_vals, g_vals):
        vals = list(c_vals[:n_c]) + list(p_vals) + [g_vals[j] for j in range(3)] + [g_vals[3 + j] for j in range(3)]
        objs = rebuild([as_kind(v, k) for v, k in zip(vals, kind_of)], shapes)
        outs = scalarise(closed, scalar(t), *objs, branches=branches, loops=loops)
        shape = jnp.shape(c_vals[0])
        return tuple(jnp.broadcast_to(jnp.asarray(e).astype(dtype), shape) for o in outs for e in o.flat)
    return step_vals, n_c


def carry_rows(carry, d_carry, dtype):
    return rows_of(jax.tree_util.tree_leaves(carry) + float_leaves(d_carry), dtype)


def fused_lanes(step_vals, n_c, n_p, c_rows, p_rows, g_rows, steps, dt, block=128, num_warps=4):
    """Every lane's `steps` steps in one Pallas kernel: each program takes `block` lanes, loads
    their constants once and their gusts step by step, and runs the whole loop."""
    from jax.experimental import pallas as pl
    import jax.experimental.pallas.triton as plt
    dtype = c_rows.dtype

    def kernel(c_ref, p_ref, g_ref, o_ref):
        p_vals = tuple(p_ref[r, :] for r in range(n_p))

        def body(i, c):
            g = tuple(g_ref[6 * (i + 1) + j, :] for j in range(6))
            return step_vals(i.astype(dtype) * dt, c, p_vals, g)
        c0 = tuple(c_ref[r, :] for r in range(n_c))
        out = jax.lax.fori_loop(0, steps, body, c0)
        for r in range(n_c):
            o_ref[r, :] = out[r]
        for r in range(n_c, c_rows.shape[0]):
            o_ref[r, :] = jnp.zeros((block,), dtype)

    spec = lambda rows: pl.BlockSpec((rows.shape[0], block), lambda i: (0, i))
    return pl.pallas_call(kernel, out_shape=jax.ShapeDtypeStruct(c_rows.shape, dtype),
                          grid=(c_rows.shape[1] // block,),
                          in_specs=[spec(c_rows), spec(p_rows), spec(g_rows)], out_specs=spec(c_rows),
                          compiler_params=plt.CompilerParams(num_warps=num_warps, num_stages=1))(c_rows, p_rows, g_rows)


def from_rows(rows, carry, d_carry):
    """The kernel's final rows as (carry, its floating leaves' tangents), batched first."""
    first = lambda t: jax.tree_util.tree_map(lambda a: a[0], t)
    return unpack(rows, (first(carry), float_leaves(first(d_carry))))


def gradient_of(carry, d_float, n, k):
    """(the robust gradient, the n flights' squared misses) from the lanes' final carry and
    tangents: the running metrics' ignition pitch and its tangent per lane, then the mean over
    the flights of d (pitch - 82.5)^2 per direction."""
    it = iter(d_float)
    d_carry = jax.tree_util.tree_map(
        lambda a: next(it) if _floating(a) else np.zeros(a.shape, jax.dtypes.float0), carry)

    def miss(run):
        return (metrics_of_running(run).ignition_pitch_deg - TARGET_DEG) ** 2
    val, d = jax.vmap(lambda r_, dr: jax.jvp(miss, (r_,), (dr,)))(carry[1], d_carry[1])
    return jnp.mean(d.reshape(k, n), axis=1), val[:n]


def xla_lanes(fn, carry, d_carry, pv, dpv, gusts, d_gusts, steps, dt):
    """The lanes' `steps` steps as XLA compiles them (`jax.vmap` of `lane_step`'s fn in a
    `fori_loop`): (final carry, its floating tangents)."""
    dtype = gusts.dtype

    def body(i, c):
        t = i.astype(dtype) * dt
        return jax.vmap(lambda c_, d_, p_, dp_, g_, dg_: fn(t, c_, d_, p_, dp_, g_, dg_))(
            c[0], c[1], pv, dpv, gusts[:, i + 1], d_gusts[:, i + 1])
    return jax.lax.fori_loop(0, steps, body, (carry, float_leaves(d_carry)))


def robust_gradient(n, dtype, block=128, num_warps=4, branches="any"):
    """(program(x) -> gradient, x0): the fused robust gradient at design x. The lanes are built
    once at x0 to find which scenario leaves differ between them (the kernel's inputs); the
    program builds them again from x, so that it times all the work that XLA's does."""
    x0, make, steps, dt = lanes(n, dtype)
    make = jax.jit(make)
    carry, d_carry, params, d_params, _, _ = make(x0)
    vary = varying(params, d_params)
    base = for_flight(aj.default_scenario())
    fn = lane_step(flight_step(base.sim.sill_substeps, dt), carry, params, vary)
    pv, dpv = split_params(params, d_params, vary)
    step_vals, n_c = scalarised_lane(fn, carry, d_carry, pv, dpv, dtype, branches)
    n_p = sum(int(np.prod(a.shape[1:])) for a in pv + dpv)

    def program(x):
        carry, d_carry, params, d_params, gusts, d_gusts = make(x)
        pv, dpv = split_params(params, d_params, vary)
        out = fused_lanes(step_vals, n_c, n_p, carry_rows(carry, d_carry, dtype), rows_of(pv + dpv, dtype),
                          gust_rows(gusts, d_gusts, dtype), steps, dt, block, num_warps)
        return gradient_of(*from_rows(out, carry, d_carry), n, x.shape[0])[0]
    return program, x0


def parser():
    """The command line of `python -m benchmarks.fused_robust`."""
    ap = kernel_parser(__doc__, [4096])
    ap.add_argument("--dtype", choices=["float32", "float64"], default="float32")
    return ap


def main(argv=None):
    a = parser().parse_args(argv)
    dev = gpu_or_none("fused_robust", a, "tests/test_fused_robust.py checks its arithmetic on the CPU")
    if dev is None:
        return 1
    os.makedirs(a.out, exist_ok=True)
    for n in a.n:
        jac, x = robust_program(n, a.dtype, "lanes")
        want, xc, xr = _timed(jac, x, lock=a.timing_lock)
        row = dict(what="fused-robust", device=str(dev.device_kind), n=n, dtype=a.dtype, block=a.block,
                   num_warps=a.num_warps, xla_compile_s=round(xc, 2), xla_run_s=round(xr, 4),
                   xla_gradient=[float(v) for v in want])
        print(f"[fused_robust] XLA's lane form: {json.dumps(row)}; now the kernel", flush=True)
        def kernel():
            t0 = time.perf_counter()
            program, x0 = robust_gradient(n, a.dtype, a.block, a.num_warps)
            built = time.perf_counter() - t0
            print(f"[fused_robust] lane step scalarised in {built:.1f} s; now the kernel's compile", flush=True)
            got, fc, fr = _timed(program, x0, lock=a.timing_lock)
            got, ref = np.asarray(got), np.asarray(want)
            rel = float(np.max(np.abs(got - ref) / np.maximum(np.abs(ref), 1e-12)))
            return dict(build_s=round(built, 2), compile_s=round(fc, 2), run_s=round(fr, 4), gradient=[float(v) for v in got],
                        speedup=round(xr / fr, 2), max_relative_difference=rel,
                        note=f"{n} samples: XLA lanes {row['xla_run_s']} s, fused {round(fr, 4)} s "
                             f"({round(xr / fr, 2)}x), gradients agree to {rel:.1e}")
        record(row, a.out, kernel)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
