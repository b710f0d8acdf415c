"""A fused step cut into several kernels: what the kernel count buys back in Triton's compile.

    python -m benchmarks.fused_split --out DIR [--n 8192] [--chunks 1 2 4 8] [--tangent]

Triton's compile grows faster than the kernel's body: the free step (5,102 operations) compiled
in 35-42 s, the same step with its tangent (14,679) and the whole flight's step (21,653) not
in 240 s, the robust lane's step (79,745) not in 530 s (one H100 or H200, 2026-12-24/25,
benchmarks/RESULTS.md "The fused kernels on a GPU"). If the growth is steeper than linear, a
step cut into k kernels of a k-th of the body each compiles in less time than the whole, and
each step then costs k launches instead of one for the whole loop, with the values that cross a
cut stored to and read back from the GPU's memory.

How a step is cut (`split`): the step's kernel body (the jaxpr of the scalarised step on one
block of flights, `fused_step.scalarised_step`) is a straight line of equations on
block-shaped arrays, its loops and once-a-block branches each one equation. The line is cut in
k pieces of about the same number of operations (an equation with a body counts its body's),
each cut placed within a quarter of a piece of its target where the fewest values cross it.
Each piece becomes a Pallas kernel (`run_chunks`) that reads the step's inputs and the values
of earlier pieces it needs, one row each, and writes the values later pieces need; the last
writes the step's outputs. A scalar that crosses a cut is stored as a row of copies and read
back as their maximum. XLA's `fori_loop` runs the k kernels a step.

For each k the command records the compile, the median of three runs, the operations of the
largest piece, the rows that cross the cuts and the largest difference from XLA's states,
one row each in DIR/rows.jsonl (k = 1 is the whole step as one kernel a step). On the CPU,
tests/test_fused_split.py runs the pieces in Pallas' interpret mode against XLA's step.
"""
import math
import os

import jax
import jax.numpy as jnp
import numpy as np
from jax._src import core as jcore

from . import fused_step as fs


def weight(jaxpr):
    """Operations of a jaxpr: its equations, each with the operations of any body it holds."""
    return sum(map(_eqn_weight, jaxpr.eqns))


def _eqn_weight(eqn):
    return 1 + sum(weight(b) for b in _bodies(eqn))


def _bodies(eqn):
    out = []
    for p in eqn.params.values():
        for q in (p if isinstance(p, (tuple, list)) else [p]):
            j = getattr(q, "jaxpr", q)
            if isinstance(j, jcore.Jaxpr):
                out.append(j)
    return out


def _is_var(v):
    return not isinstance(v, jcore.Literal)


def cut_points(jaxpr, k, window=0.25):
    """k - 1 equation indices at which to cut `jaxpr` (each cut before that equation): about
    the same weight between cuts, each cut within `window` of a piece's weight from its target
    where the fewest values defined by earlier equations are still used after it."""
    eqns = jaxpr.eqns
    n = len(eqns)
    w = np.array([_eqn_weight(e) for e in eqns], dtype=float)
    cum = np.concatenate([[0.0], np.cumsum(w)])            # cum[p]: the weight before cut p
    defined, last = {}, {}
    for i, e in enumerate(eqns):
        for v in e.invars:
            if _is_var(v):
                last[v] = i
        for v in e.outvars:
            defined[v] = i
    for v in jaxpr.outvars:
        if _is_var(v):
            last[v] = n
    # live[p]: values defined before cut p (by an equation) and used at or after it
    live = np.zeros(n + 2)
    for v, d in defined.items():
        if v in last and last[v] > d:
            live[d + 1] += 1
            live[last[v] + 1] -= 1
    live = np.cumsum(live)[:n + 1]
    cuts, piece = [], cum[-1] / k
    for j in range(1, k):
        target = j * piece
        ok = [p for p in range(1, n) if abs(cum[p] - target) <= window * piece and (not cuts or p > cuts[-1])]
        if not ok:
            ok = [min(range(1, n), key=lambda p: abs(cum[p] - target))]
        cuts.append(min(ok, key=lambda p: (live[p], abs(cum[p] - target))))
    # an equation heavier than a piece (a loop kept a loop) leaves fewer pieces, none empty
    return sorted({p for p in cuts if 0 < p < n})


class Chunk:
    """One piece of a cut step: its equations, the values it reads (each from an input row or
    an earlier piece's row) and the values it writes (`outvars`, one row each)."""

    def __init__(self, eqns, reads, outvars):
        self.eqns, self.reads, self.outvars = eqns, reads, outvars

    @property
    def weight(self):
        return sum(map(_eqn_weight, self.eqns))


def split(closed, group_sizes, k):
    """Cut the step `closed` (a closed jaxpr whose inputs are block-shaped rows, in groups of
    `group_sizes` rows, one input array each) into k `Chunk`s. A read is (source, row, var):
    source g < len(groups) is input array g, len(groups) + j the output of piece j."""
    jaxpr = closed.jaxpr
    for v in jaxpr.invars:
        if v.aval.ndim != 1:
            raise ValueError(f"split: every input is a row of the block, got {v.aval}")
    consts = dict(zip(jaxpr.constvars, closed.consts))
    for v, c in consts.items():
        if np.ndim(c) != 0:
            raise ValueError(f"split: a kernel takes only scalar constants, got one of shape {np.shape(c)}")
    where = {}
    g_of = [g for g, size in enumerate(group_sizes) for _ in range(size)]
    r_of = [r for size in group_sizes for r in range(size)]
    for v, g, r in zip(jaxpr.invars, g_of, r_of):
        where[v] = (g, r)
    bounds = [0] + cut_points(jaxpr, k) + [len(jaxpr.eqns)]
    pieces = [jaxpr.eqns[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
    used_after = [None] * len(pieces)                     # vars used by pieces after j (or outputs)
    later = {v for v in jaxpr.outvars if _is_var(v)}
    for j in range(len(pieces) - 1, -1, -1):
        used_after[j] = set(later)
        for e in pieces[j]:
            later.update(v for v in e.invars if _is_var(v))
    chunks = []
    n_groups = len(group_sizes)
    for j, eqns in enumerate(pieces):
        own = {v for e in eqns for v in e.outvars}
        need = []
        for e in eqns:
            need += [v for v in e.invars if _is_var(v) and v not in own and v not in consts]
        if j == len(pieces) - 1:
            need += [v for v in jaxpr.outvars if _is_var(v) and v not in own]
        reads = [(where[v][0], where[v][1], v) for v in dict.fromkeys(need)]
        if j == len(pieces) - 1:
            outvars = list(jaxpr.outvars)
        else:
            outvars = [v for e in eqns for v in e.outvars if v in used_after[j]]
            for r, v in enumerate(outvars):
                where[v] = (n_groups + j, r)
        for v in outvars:
            if _is_var(v) and v.aval.ndim > 1:
                raise ValueError(f"split: a value crossing a cut has shape {v.aval.shape}")
        chunks.append(Chunk(eqns, reads, outvars))
    return chunks, consts


def _pow2(n):
    return 2 ** math.ceil(math.log2(max(n, 1)))


def _from_row(row, aval):
    if aval.ndim == 0:
        row = jnp.max(row)
    if aval.dtype == jnp.bool_:
        return row != 0
    return row.astype(aval.dtype)


def _eval(eqns, env):
    read = lambda v: v.val if isinstance(v, jcore.Literal) else env[v]
    for e in eqns:
        params = e.primitive.get_bind_params(e.params)
        subfuns = ()
        if isinstance(params, tuple):            # JAX before 0.5: (sub-functions, parameters)
            subfuns, params = params
        out = e.primitive.bind(*subfuns, *[read(v) for v in e.invars], **params)
        for v, x in zip(e.outvars, out if e.primitive.multiple_results else [out]):
            env[v] = x
    return read


def _piece(ch, consts, ins, dtype, block, rows):
    """The rows piece `ch` writes, from `ins` ({source: its array or kernel ref})."""
    env = dict(consts)
    for s, r, v in ch.reads:
        env[v] = _from_row(ins[s][r, :], v.aval)
    read = _eval(ch.eqns, env)
    out = [jnp.broadcast_to(jnp.asarray(read(v)).astype(dtype), (block,)) for v in ch.outvars]
    return out + [jnp.zeros((block,), dtype)] * (rows - len(out))


def run_chunks(chunks, consts, inputs, dtype, block, num_warps=4, interpret=False, out_rows=None, eager=False):
    """The pieces on `inputs` (arrays (rows, N), one per group), one Pallas kernel each, in
    order: the last piece's output array (its rows padded to `out_rows`, else a power of two).
    `eager`: each piece op by op on the whole batch, no kernel (its bookkeeping, checked on the
    CPU without compiling)."""
    from jax.experimental import pallas as pl
    import jax.experimental.pallas.triton as plt
    n = inputs[0].shape[1]
    arrays = list(inputs)
    for j, ch in enumerate(chunks):
        last = j == len(chunks) - 1
        srcs = sorted({s for s, _, _ in ch.reads})
        rows = out_rows if (last and out_rows) else _pow2(len(ch.outvars))
        if eager:
            arrays.append(jnp.stack(_piece(ch, consts, {s: arrays[s] for s in srcs}, dtype, n, rows)))
            continue

        def kernel(*refs, ch=ch, srcs=srcs, rows=rows):
            for r, x in enumerate(_piece(ch, consts, dict(zip(srcs, refs[:-1])), dtype, block, rows)):
                refs[-1][r, :] = x

        spec = lambda a: pl.BlockSpec((a.shape[0], block), lambda i: (0, i))
        args = [arrays[s] for s in srcs]
        params = {} if interpret else dict(compiler_params=plt.CompilerParams(num_warps=num_warps, num_stages=1))
        out = pl.pallas_call(kernel, out_shape=jax.ShapeDtypeStruct((rows, n), dtype), grid=(n // block,),
                             in_specs=[spec(a) for a in args], out_specs=pl.BlockSpec((rows, block), lambda i: (0, i)),
                             interpret=interpret, **params)(*args)
        arrays.append(out)
    return arrays[-1]


def step_chunks(step, template, dtype, block, k, branches="any", loops=False):
    """(chunks, consts): `step` of the packed state (`fused_step.pack`) scalarised and
    cut in k pieces; the inputs are a row of the clock and the state's rows. `loops`: keep the
    step's loops loops (each then one equation, not cut), else written out."""
    _, _, n_comp = fs._layout(template)
    step_rows = fs.scalarised_step(step, template, dtype, branches, loops=loops)
    row = jnp.zeros((block,), dtype)
    closed = jax.make_jaxpr(lambda t_row, *vals: step_rows(jnp.max(t_row), vals))(row, *[row] * n_comp)
    return split(closed, (1, n_comp), k)


def split_flight(chunks, consts, rows, n_steps, dt, block=128, t0=fs.T0_S, num_warps=4, interpret=False,
                 eager=False):
    """`n_steps` steps of the packed states `rows`, each step the pieces' kernels in order
    (`eager`: op by op, a Python loop)."""
    dtype = rows.dtype

    def body(i, r):
        t = jnp.full((1, r.shape[1]), t0 + jnp.asarray(i).astype(dtype) * dt, dtype)
        return run_chunks(chunks, consts, [t, r], dtype, block, num_warps, interpret, out_rows=r.shape[0],
                          eager=eager)
    if eager:
        for i in range(n_steps):
            rows = body(i, rows)
        return rows
    return jax.lax.fori_loop(0, n_steps, body, rows)


def crossing_rows(chunks):
    """Rows written by all pieces but the last: the values that cross the cuts, a step."""
    return sum(len(c.outvars) for c in chunks[:-1])


def parser():
    """The command line of `python -m benchmarks.fused_split`."""
    ap = fs.kernel_parser(__doc__, [8192])
    ap.add_argument("--steps", type=int, default=1200)
    ap.add_argument("--chunks", type=int, nargs="+", default=[8, 4, 2])
    ap.add_argument("--tangent", action="store_true", help="carry a forward-mode tangent in each lane")
    return ap


def main(argv=None):
    a = parser().parse_args(argv)
    dev = fs.gpu_or_none("fused_split", a, "tests/test_fused_split.py checks the pieces on the CPU in interpret mode")
    if dev is None:
        return 1
    os.makedirs(a.out, exist_ok=True)
    step, st, dt = fs.free_flight()
    if a.tangent:
        step, st = fs.with_tangent(step), (st, st)
    for n in a.n:
        states = jax.tree_util.tree_map(jnp.asarray, fs.batch_of_states(st, n))
        ref, xc, xr = fs._timed(lambda s: fs.pack(fs.xla_flight(step, s, a.steps, dt)), states, lock=a.timing_lock)
        packed = fs.pack(states)
        print(f"[fused_split] XLA: {xr:.4f} s ({xc:.1f} s compile)", flush=True)
        for k in a.chunks:
            chunks, consts = step_chunks(step, st, packed.dtype, a.block, k)
            row = dict(what="fused-split", device=str(dev.device_kind), n=n, steps=a.steps, block=a.block,
                       tangent=a.tangent, chunks=k, ops=sum(c.weight for c in chunks),
                       largest_chunk_ops=max(c.weight for c in chunks), crossing_rows=crossing_rows(chunks),
                       xla_compile_s=round(xc, 2), xla_run_s=round(xr, 4))

            def kernel():
                got, fc, fr = fs._timed(lambda r: split_flight(chunks, consts, r, a.steps, dt, a.block, fs.T0_S,
                                                               a.num_warps), packed, lock=a.timing_lock)
                rel = fs.relative_difference(ref, got, st)
                return dict(compile_s=round(fc, 2), run_s=round(fr, 4), us_per_step=round(1e6 * fr / a.steps, 2),
                            speedup=round(xr / fr, 2), max_relative_difference=rel,
                            note=f"{k} kernels a step (largest {row['largest_chunk_ops']} ops): compile {fc:.1f} s, "
                                 f"{round(xr / fr, 2)}x XLA's step, states agree to {rel:.1e}")
            fs.record(row, a.out, kernel)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
