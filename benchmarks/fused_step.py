"""The free-flight RK4 step fused into one GPU kernel (Pallas, Triton backend), against the
same steps as XLA compiles them: what a fused step can buy the robust gradient.

    python -m benchmarks.fused_step --out DIR [--n 4096 8192] [--steps 1200] [--block 128]

The robust gradient is bound by its kernels: about 150 a step off the floor, each a launch of
2-4 us on a GPU (benchmarks/RESULTS.md). Here the whole loop of `--steps` steps runs inside one
kernel, each program of the grid carrying `--block` flights in registers. The step is
`sim.integrate.step` of the default scenario with the contact groups gated off (the vehicle
clear of the hold: rigid body, parachute and riser, air loads) and the stages in line,
evaluated element by element (`benchmarks.scalarise`), so that every array in the kernel is
one of the block's; with `--tangent` each flight also carries a forward-mode tangent, as a lane
of the robust gradient's lane form does. `--full` takes the whole flight's step instead
(`full_flight`: contact gates, the sill's sub-steps and the running metrics, from t = 0; calm
air, no tangent yet), its loops kept loops and each branch taken once a block
(`scalarise(..., branches="any", loops=True)`). It measures the route, not a product.

For each batch size N: XLA's program (`jax.vmap` of the step in a `fori_loop`) and the fused
kernel, each compiled, then run three times (the median kept), and the largest difference
between their final states relative to each component's scale; one row each in DIR/rows.jsonl
(`benchmarks.gpu_round` runs it among its last steps). On a machine without a GPU the
command says so and stops. On the CPU, `eager_flight` runs the kernel's arithmetic op by op
(Pallas' interpret mode compiles the kernel with XLA's CPU compiler, which runs out of memory
on it), and tests/test_fused_step.py checks it against XLA's step and that the kernel lowers
for Triton.
"""
import argparse
import contextlib
import fcntl
import json
import math
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import airlaunch_jax as aj
from airlaunch_jax.physics.contact import Gate
from airlaunch_jax.sim import integrate
from airlaunch_jax.sim.trajectory import for_flight

from .scalarise import rebuild, scalar, scalarise

T0_S = 6.0          # the clock of the first step: after exit, the vehicle clear of the hold


def _setup(scenario):
    """(scenario as a flight sees it, its step, its initial state): the default if None."""
    s = for_flight(scenario if scenario is not None else aj.default_scenario())
    return s, float(s.sim.dt_s), aj.initial_state(s)


def free_flight(scenario=None, dt=None):
    """(step(state, t) -> state, initial state, dt): the free-flight step of `scenario` (default
    scenario if None), the stages in line, the contact groups gated off, calm air."""
    s, dt_s, st = _setup(scenario)
    dt = dt_s if dt is None else float(dt)
    ip = st.vehicle.position_m
    opts = aj.Options(stages="unrolled")

    def step(state, t):
        z = jnp.zeros(3, dtype=state.vehicle.position_m.dtype)
        return integrate.step(state, t, dt, ip, s, (z, z), contact_gate=Gate(False, False), options=opts)[0]
    return step, st, dt


def full_flight(scenario=None, stages="loop"):
    """(step((state, running), t) -> (state, running), template, dt): one step of the flight as
    `sim.integrate.integrate` takes it, calm air: `advance` (the contact gates and the sill's
    sub-steps, each member's own), then the observables and the running metrics. From t = 0,
    the vehicle on the floor. `stages`: the RK4 stages as a loop (in the kernel, one copy of
    the equations of motion per contact branch) or in line."""
    from airlaunch_jax.sim.observe import observe
    s, dt, st = _setup(scenario)
    ip = st.vehicle.position_m
    opts = aj.Options(stages=stages)
    run0 = integrate.start_running(observe(st, ip, s))

    def step(carry, t):
        state, run = carry
        z = jnp.zeros(3, dtype=state.vehicle.position_m.dtype)
        state = integrate.advance(state, t, dt, ip, s, (z, z), None, opts, s.sim.sill_substeps)
        return state, integrate.update_running(run, observe(state, ip, s), t + dt, state)
    return step, (st, run0), dt


def with_tangent(step):
    """step((state, tangent), t) -> (state, tangent): the step and its forward-mode derivative
    along the tangent (`jax.jvp`), as a lane of the robust gradient's lane form carries them."""
    def pair_step(pair, t):
        s, ds = pair
        return jax.jvp(lambda x: step(x, t), (s,), (ds,))
    return pair_step


def batch_of_states(state, n, seed=0, spread=0.01):
    """n states about `state`: every floating component scattered by `spread` of its own size
    (at least `spread`), the quaternions renormalised; flags and counters copied."""
    leaves, tree = jax.tree_util.tree_flatten(state)
    rng = np.random.default_rng(seed)
    out = []
    for x in leaves:
        x = np.asarray(x)
        if not np.issubdtype(x.dtype, np.floating):       # flags and counters: the same in every member
            out.append(np.broadcast_to(x, (n,) + x.shape).copy())
            continue
        scale = spread * np.maximum(np.abs(x), 1.0)
        y = x[None] + scale[None] * rng.standard_normal((n,) + x.shape)
        if x.shape == (4,):
            y = y / np.linalg.norm(y, axis=-1, keepdims=True)
        out.append(y.astype(x.dtype))
    return jax.tree_util.tree_unflatten(tree, out)


def xla_flight(step, states, n_steps, dt, t0=T0_S):
    """`n_steps` steps of every state in `states` (leaves batched first), as XLA compiles them."""
    def body(i, s):
        t = t0 + i.astype(jax.tree_util.tree_leaves(s)[0].dtype) * dt
        return jax.vmap(lambda x: step(x, t))(s)
    return jax.lax.fori_loop(0, n_steps, body, states)


def _layout(state):
    leaves, tree = jax.tree_util.tree_flatten(state)
    shapes = [np.shape(x) for x in leaves]
    return tree, shapes, sum(int(np.prod(s)) for s in shapes)


def pack(states):
    """Batched states -> (rows, N): one row per state component, padded to a power of two."""
    leaves = jax.tree_util.tree_leaves(states)
    return rows_of(leaves, jnp.result_type(*[x for x in leaves if jnp.issubdtype(x.dtype, jnp.floating)]))


def rows_of(leaves, dtype):
    """Batched leaves (batch first) -> (rows, N) of `dtype`: one row per component, in the
    leaves' order and each leaf's C order, padded with zero rows to a power of two."""
    n = leaves[0].shape[0]
    rows = jnp.concatenate([jnp.asarray(x).reshape(n, -1).astype(dtype) for x in leaves], axis=1).T
    pad = 2 ** math.ceil(math.log2(rows.shape[0])) - rows.shape[0]
    return jnp.concatenate([rows, jnp.zeros((pad, n), rows.dtype)], axis=0)


def unpack(rows, template):
    """`pack` undone: booleans and integers back in their own dtypes."""
    tree, shapes, _ = _layout(template)
    out, r = [], 0
    for shape, kind in zip(shapes, _kinds(template, rows.dtype)):
        k = int(np.prod(shape))
        x = rows[r:r + k].T.reshape((-1,) + shape)
        out.append(x != 0 if kind == bool else x.astype(kind))
        r += k
    return jax.tree_util.tree_unflatten(tree, out)


def _kinds(template, dtype):
    """Each leaf's dtype in the kernel: booleans and integers keep theirs (carried in the
    float rows as 0/1 and as exact small integers), floating leaves take `dtype`."""
    out = []
    for x in jax.tree_util.tree_leaves(template):
        d = jnp.asarray(x).dtype           # a traced template too: only its dtype is read
        out.append(np.dtype(bool) if d == bool else np.dtype(np.int32) if np.issubdtype(d, np.integer)
                   else np.dtype(dtype))
    return out


def scalarised_step(step, template, dtype, branches="select", loops=False):
    """step_rows(t, rows) -> rows: `step` evaluated element by element (`scalarise`) on a tuple
    of one batch-shaped array per state component (in `pack`'s order, all of `dtype`)."""
    tree, shapes, _ = _layout(template)
    kinds = _kinds(template, dtype)
    leaves = [jnp.zeros(s, k) for s, k in zip(shapes, kinds)]
    closed = jax.make_jaxpr(
        lambda t, *ls: jax.tree_util.tree_leaves(step(jax.tree_util.tree_unflatten(tree, list(ls)), t)))(
        jnp.zeros((), dtype), *leaves)

    def as_kind(v, kind):
        return v != 0 if kind == bool else v.astype(kind) if kind != np.dtype(dtype) else v

    kind_of = [k for shape, k in zip(shapes, kinds) for _ in range(int(np.prod(shape)))]

    def step_rows(t, vals):
        objs = rebuild([as_kind(v, k) for v, k in zip(vals, kind_of)], shapes)
        outs = scalarise(closed, scalar(t), *objs, branches=branches, loops=loops)
        shape = jnp.shape(vals[0])
        return tuple(jnp.broadcast_to(jnp.asarray(el).astype(dtype), shape) for o in outs for el in o.flat)
    return step_rows


def eager_flight(step, template, rows, n_steps, dt, t0=T0_S, branches="select"):
    """The fused kernel's arithmetic on the CPU: `scalarised_step` applied op by op (no
    compilation: XLA's CPU compiler runs out of memory on the straight-line step, about 19,000
    operations) to the packed states `rows`, `n_steps` times."""
    _, _, n_comp = _layout(template)
    step_rows = scalarised_step(step, template, rows.dtype, branches)
    vals = tuple(rows[r] for r in range(n_comp))
    for i in range(n_steps):
        vals = step_rows(jnp.asarray(t0 + i * dt, rows.dtype), vals)
    return jnp.concatenate([jnp.stack(vals), rows[n_comp:] * 0], axis=0)


def fused_flight(step, template, rows, n_steps, dt, block=128, t0=T0_S, num_warps=4, branches="any"):
    """`n_steps` steps of the packed states `rows` (`pack`) in one Pallas kernel (Triton): each
    program takes `block` flights and runs the whole loop on them."""
    from jax.experimental import pallas as pl
    import jax.experimental.pallas.triton as plt
    _, _, n_comp = _layout(template)
    dtype = rows.dtype
    step_rows = scalarised_step(step, template, dtype, branches, loops=True)

    def kernel(x_ref, o_ref):
        vals = tuple(x_ref[r, :] for r in range(n_comp))
        vals = jax.lax.fori_loop(0, n_steps, lambda i, v: step_rows(t0 + i.astype(dtype) * dt, v), vals)
        for r in range(n_comp):
            o_ref[r, :] = vals[r]
        for r in range(n_comp, rows.shape[0]):
            o_ref[r, :] = jnp.zeros((block,), dtype)

    spec = pl.BlockSpec((rows.shape[0], block), lambda i: (0, i))
    return pl.pallas_call(kernel, out_shape=jax.ShapeDtypeStruct(rows.shape, dtype), grid=(rows.shape[1] // block,),
                          in_specs=[spec], out_specs=spec,
                          compiler_params=plt.CompilerParams(num_warps=num_warps, num_stages=1))(rows)


def relative_difference(a, b, template):
    """Largest |a - b| over the batch and components, each component over its scale
    (max(|a|) over the batch, at least 1); NaN where both are NaN counts as equal, where one
    is, as infinitely different."""
    _, _, n_comp = _layout(template)
    a, b = np.asarray(a[:n_comp]), np.asarray(b[:n_comp])
    both = np.isnan(a) & np.isnan(b)
    scale = np.maximum(np.nanmax(np.where(both, 0.0, np.abs(a)), axis=1, keepdims=True), 1.0)
    d = np.where(both, 0.0, np.abs(a - b) / scale)
    return float(np.max(np.where(np.isnan(d), np.inf, d)))


@contextlib.contextmanager
def held(lock):
    """The timed runs of processes that share a GPU, one process at a time: an exclusive
    `flock` on the file `lock` (None: no lock). Compiles stay outside it, in parallel."""
    if lock is None:
        yield
        return
    with open(lock, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _timed(fn, *args, reps=3, lock=None):
    """(output, compile s, median run s): compiled outside `lock`, run under it."""
    t0 = time.perf_counter()
    c = jax.jit(fn).lower(*args).compile()
    comp = time.perf_counter() - t0
    with held(lock):
        jax.block_until_ready(c(*args))
        runs = []
        for _ in range(reps):
            t0 = time.perf_counter()
            out = jax.block_until_ready(c(*args))
            runs.append(time.perf_counter() - t0)
    return out, comp, float(np.median(runs))


def kernel_parser(doc, n_default):
    """The command line the fused-kernel commands share: the output folder, the batch sizes,
    the block, the warps, the timing lock, and a dry run on the CPU."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--n", type=int, nargs="+", default=n_default)
    ap.add_argument("--block", type=int, default=128)
    ap.add_argument("--num-warps", type=int, default=4)
    ap.add_argument("--timing-lock", default=None,
                    help="a file whose lock the timed runs hold (processes sharing one GPU, compiling in parallel)")
    ap.add_argument("--cpu", action="store_true",
                    help="run without a GPU too (a dry run of the command: the kernel's row records why it failed)")
    return ap


def gpu_or_none(name, a, checked_by):
    """The GPU to run on, or None (saying so) where there is none and `--cpu` is not given."""
    dev = jax.devices()[0]
    if dev.platform != "gpu" and not a.cpu:
        print(f"[{name}] no GPU here ({dev.platform}): the kernel runs on a GPU only; {checked_by}")
        return None
    return dev


def parser():
    """The command line of `python -m benchmarks.fused_step`."""
    ap = kernel_parser(__doc__, [4096, 8192])
    ap.add_argument("--steps", type=int, default=1200)
    ap.add_argument("--tangent", action="store_true", help="carry a forward-mode tangent in each lane")
    ap.add_argument("--full", action="store_true",
                    help="the whole flight's step from t = 0 (contact, sill sub-steps, running metrics)")
    return ap


def main(argv=None):
    ap = parser()
    a = ap.parse_args(argv)
    if a.full and a.tangent:
        ap.error("--full with --tangent: the running metrics' flags have no tangent here (not built yet)")
    dev = gpu_or_none("fused_step", a, "tests/test_fused_step.py checks its arithmetic on the CPU, op by op")
    if dev is None:
        return 1
    os.makedirs(a.out, exist_ok=True)
    step, st, dt = full_flight() if a.full else free_flight()
    t0 = 0.0 if a.full else T0_S
    if a.tangent:
        step, st = with_tangent(step), (st, st)
    for n in a.n:
        if a.full:            # the vehicle's state scattered, its running metrics as they start
            states = (batch_of_states(st[0], n), batch_of_states(st[1], n, spread=0.0))
        else:
            states = batch_of_states(st, n)
        states = jax.tree_util.tree_map(jnp.asarray, states)
        ref, xc, xr = _timed(lambda s: pack(xla_flight(step, s, a.steps, dt, t0)), states, lock=a.timing_lock)
        packed = pack(states)
        row = dict(what="fused-step", device=str(dev.device_kind), n=n, steps=a.steps, block=a.block,
                   num_warps=a.num_warps, tangent=a.tangent, full=a.full, xla_compile_s=round(xc, 2), xla_run_s=round(xr, 4),
                   xla_us_per_step=round(1e6 * xr / a.steps, 1))
        def kernel():
            got, fc, fr = _timed(lambda r: fused_flight(step, st, r, a.steps, dt, a.block, t0, a.num_warps),
                                 packed, lock=a.timing_lock)
            rel = relative_difference(ref, got, st)
            return dict(compile_s=round(fc, 2), run_s=round(fr, 4), fused_us_per_step=round(1e6 * fr / a.steps, 2),
                        speedup=round(xr / fr, 1), max_relative_difference=rel,
                        note=f"{n} flights: XLA {row['xla_run_s']} s ({row['xla_compile_s']} s compile), fused "
                             f"{round(xr / fr, 1)}x faster, states agree to {rel:.1e}")
        record(row, a.out, kernel)
    return 0


def record(row, out, kernel):
    """`row` (XLA's figures) with the kernel's (`kernel()`, a dict) or, where the kernel fails,
    the reason, so that XLA's figures are kept; printed and appended to OUT/rows.jsonl."""
    try:
        row.update(kernel())
    except Exception as e:
        row["error"] = f"fused kernel: {type(e).__name__}: {str(e)[:400]}"
    print(json.dumps(row), flush=True)
    with open(os.path.join(out, "rows.jsonl"), "a") as f:
        f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    raise SystemExit(main())
