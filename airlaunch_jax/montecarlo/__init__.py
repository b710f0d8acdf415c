"""Monte Carlo over dispersions: success probability of an extraction, and what drives failure.

`monte_carlo(scenario, dispersions, n, seed)` runs n extractions, each with its inputs drawn
from `dispersions` and its own gust realisation. Sample i depends on (seed, i) only
(`dispersions.py` says how), so the per-sample results do not depend on the chunk size or
the number of devices.

The work goes in chunks. Each chunk is split evenly over every local device, and each
device runs the same jitted single-device program (`jit(vmap)` over blocks of samples) on
its slice, all at once: the same code on one CPU, one GPU or eight. (Not an SPMD program
partitioned by XLA: that one is fused differently and changes last bits, so a sample's
result would depend on the device count.) Several hosts: start every process with
`jax.distributed.initialize` (the CLI's --coordinator, --num-processes, --process-id);
process p computes chunks c with c % count == p, on its own local devices, into one
output folder on a file system that all hosts share; there is no communication between
them beyond the folder. With an output folder,
each finished chunk is written into NumPy columns in place (`table/<column>.npy`, one file
per column: NumPy's own format, columnar, readable without this package and without a new
dependency) and then committed by atomically replacing the process's progress file; a run
killed at any moment loses at most the chunk in flight, and `resume=True` finishes it with
the same table as an uninterrupted run. The host holds one chunk at a time, and the report's
statistics are streamed from the table in blocks (`summarise`), so the memory does not
grow with n.

Success is `SuccessCriteria.success`: ignition found, the run finite, ignition pitch in the
window, |pitch rate| at ignition under a limit, the minimum ceiling clearance above a
margin and the separation at ignition above a minimum. A sample that goes non-finite or
never reaches ignition is kept, flagged and counted as a failure.
"""
import functools
import json
import math
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from ..model.dispersions import (Dispersions, DispersionError, Fixed, describe, dispersions_to_toml,
                                 path_salt, sample_numbers)
from ..pictures.montecarlo import convergence_points, wilson_interval   # Wilson, JASA 22 (1927); no jax there
from ..io.scenario_toml import scenario_to_toml
from ..sim import integrate
from ..sim.metrics import NAMES, Metrics, metrics_of_running
from ..sim.trajectory import run_to_end
from ..physics.smooth import smooth_min
from ..model.validation import validate

FORMAT = "airlaunch_jax monte carlo table, version 1"
TURBULENCE_SALT = path_salt("turbulence realisation")
FLAGS = ("ignition_found", "finite")
FIGURE_SAMPLES = 200_000   # a larger run's figures and rank correlations use its first this many samples
READ_ROWS = 65_536         # rows per read when a summary streams a table from disk
QUANTILE_LEVELS = (0.01, 0.05, 0.5, 0.95, 0.99)
CONVERGENCE_POINTS = 4000  # log-spaced n at which the running success estimate is kept


class MonteCarloError(ValueError):
    """A Monte Carlo request that cannot be run as asked (bad n, chunk size or output folder)."""


# ---------------------------------------------------------------- success

@dataclass(frozen=True)
class SuccessCriteria:
    """What counts as a successful extraction (all must hold)."""
    pitch_min_deg: float = 75.0          # paper: ignition at 75-90 deg pitch
    pitch_max_deg: float = 90.0
    max_ignition_rate_dps: float = 5.0   # [est] at the pitch peak the rate is ~0; this catches
                                         # runs whose 'ignition' is the end of the span
    min_clearance_m: float = 0.1         # [est] vehicle-ceiling gap kept on the way out
    min_separation_m: float = 50.0       # [est] CG to sill at ignition: 2.5 vehicle lengths
    clearance_scale_m: float = 0.5       # [est] scale of the clearance term in the smooth margin

    def check(self):
        for name in ("pitch_min_deg", "pitch_max_deg", "max_ignition_rate_dps", "min_clearance_m",
                     "min_separation_m", "clearance_scale_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise MonteCarloError(f"criteria.{name} = {v!r}: expected a finite number")
        if not self.pitch_min_deg < self.pitch_max_deg:
            raise MonteCarloError(f"criteria.pitch_min_deg = {self.pitch_min_deg!r} must be below "
                                  f"criteria.pitch_max_deg = {self.pitch_max_deg!r}")
        for name in ("max_ignition_rate_dps", "clearance_scale_m", "min_separation_m"):
            if not getattr(self, name) > 0.0:
                raise MonteCarloError(f"criteria.{name} = {getattr(self, name)!r} must be > 0")

    def passes(self, m):
        """{criterion: bool array} for metrics given as a dict of NumPy arrays."""
        p = np.asarray(m["ignition_pitch_deg"])
        with np.errstate(invalid="ignore"):
            return {
                "finite": np.asarray(m["finite"], bool),
                "ignition found": np.asarray(m["ignition_found"], bool),
                "pitch in window": (p >= self.pitch_min_deg) & (p <= self.pitch_max_deg),
                "pitch rate at ignition": np.abs(np.asarray(m["ignition_pitch_rate_dps"]))
                <= self.max_ignition_rate_dps,
                "ceiling clearance": np.asarray(m["min_ceiling_clearance_m"]) >= self.min_clearance_m,
                "separation at ignition": np.asarray(m["ignition_separation_m"]) >= self.min_separation_m,
            }

    def success(self, m):
        out = None
        for ok in self.passes(m).values():
            out = ok if out is None else out & ok
        return out

    def margin(self, m):
        """Smooth success margin (jnp, differentiable): > 0 only where every threshold holds.

        Each criterion gives a term that is 0 at its threshold, positive inside and linear in
        the distance from it, so that far-off samples do not swamp the average gradient: the
        pitch 1 - |p - mid| / half, the rate 1 - |rate| / limit (|x| smoothed as
        sqrt(x^2 + 0.01^2)), the clearance (c - margin) / scale, the separation
        (s - min) / min. Their smooth minimum (exact where the two smallest differ by more
        than 0.05) is never above the true minimum."""
        mid = 0.5 * (self.pitch_min_deg + self.pitch_max_deg)
        half = 0.5 * (self.pitch_max_deg - self.pitch_min_deg)
        smooth_abs = lambda x: jnp.sqrt(x * x + 1.0e-4)
        terms = [1.0 - smooth_abs((m.ignition_pitch_deg - mid) / half),
                 1.0 - smooth_abs(m.ignition_pitch_rate_dps / self.max_ignition_rate_dps),
                 (m.min_ceiling_clearance_m - self.min_clearance_m) / self.clearance_scale_m,
                 (m.ignition_separation_m - self.min_separation_m) / self.min_separation_m]
        out = terms[0]
        for t in terms[1:]:
            out = smooth_min(out, t, 0.05)
        return out


# ---------------------------------------------------------------- one sample, batched

def sample_key(seed, i):
    """The key of sample i of a run with this seed."""
    return jax.random.fold_in(jax.random.key(seed), i)


def sample_inputs(dispersions, seed, i, dtype=jnp.float32):
    return dispersions.sample(sample_key(seed, i), dtype)


BATCH_AXIS = "samples"   # the name of the vmap axis over samples (batch-wide contact gates)


# How the Monte Carlo program compiles the four RK4 stages (AIRLAUNCH_MC_STAGES): "auto" (the
# default) writes them in line on an accelerator and keeps the step's own default
# (`sim.integrate.STAGES`, AIRLAUNCH_STAGES: the stage loop unless set) on the CPU; "unrolled"
# and "loop" fix it. Measured on one H100 (jax 0.11.2, benchmarks/RESULTS.md): 1e6 samples in
# blocks of 131,072 take 15.85 s unrolled against 17.92 s with the loop (1.13x), for a first
# call 12 s longer (47 against 35 s). On the 2-core CPU the unrolled program steps a block of
# 64 about 1.4x faster and compiles in about 1.5x the time (`benchmarks.gpu_profile --stages`):
# worth it for runs of some thousands of samples, not for short ones (the tests), so the CPU
# keeps the loop. The two forms agree to rounding, so a run's bits depend on the form: keep it
# fixed across runs that must match bitwise.
_MC_STAGES = os.environ.get("AIRLAUNCH_MC_STAGES", "auto")
if _MC_STAGES not in ("auto", "loop", "unrolled"):
    raise ValueError(f"AIRLAUNCH_MC_STAGES = {_MC_STAGES!r}: allowed 'auto', 'loop' or 'unrolled'")
MC_UNROLL_STAGES = {"auto": None, "loop": False, "unrolled": True}[_MC_STAGES]


def mc_unroll_stages():
    """The stage form the Monte Carlo program compiles: True (in line), False (the loop) or None
    (the step's own default). `MC_UNROLL_STAGES` where it is set; else True on an accelerator
    and None on the CPU. Asked when a program is built, so importing the package starts no
    backend."""
    if MC_UNROLL_STAGES is not None:
        return MC_UNROLL_STAGES
    return True if jax.default_backend() != "cpu" else None


def run_sample(base, dispersions, values, key, axis_name=None, unroll_stages=None):
    """Metrics of one sample: base scenario with `values` set, gusts from `key`; axis_name: the
    enclosing vmap axis, if any, and unroll_stages as in `sim.integrate.step`."""
    scenario = dispersions.apply(base, values)
    return metrics_of_running(run_to_end(scenario, jax.random.fold_in(key, TURBULENCE_SALT), axis_name=axis_name,
                                         unroll_stages=unroll_stages))


_BATCH = {}


def _batch_fn(dispersions, block):
    """The program one device runs on its share of a chunk: its indices in blocks of `block`
    samples, one `vmap` per block in a loop; called as fn(idx, seed, base, numbers, n_blocks)
    with numbers = `dispersions.numbers(dtype)`.

    Every device runs this same single-device program (`_run_chunk`), and every sample is
    computed by the same block inside it, whatever the chunk size or the number of devices,
    so its result is bitwise the same. (An SPMD program partitioned over the devices by XLA,
    `shard_map` or `pmap`, is fused differently from the one-device program and changes the
    last bits of some metrics.) Cached per (`dispersions.structure`, block,
    `mc_unroll_stages()`, `sim.integrate.compile_forms()`): the base scenario and the
    distributions' numbers are arguments, so a run with other values reuses the program."""
    unroll = mc_unroll_stages()
    structure = dispersions.structure
    cache_key = (structure, block, unroll) + integrate.compile_forms()
    if cache_key not in _BATCH:
        def one(i, seed, base, numbers):
            key = sample_key(seed, i)
            values = sample_numbers(structure, numbers, key, _float_dtype())
            # `apply` reads only the paths, which the structure fixes, not the numbers
            return values, run_sample(base, dispersions, values, key, BATCH_AXIS, unroll)
        vone = jax.vmap(one, in_axes=(0, None, None, None), axis_name=BATCH_AXIS)

        def local(idx, seed, base, numbers, n_blocks):
            # a loop over blocks whose trip count XLA cannot see: it is never unrolled or
            # removed (a one-trip loop would be, and its body compiled differently)
            blocks = idx.reshape(-1, block)
            shapes = jax.eval_shape(vone, blocks[0], seed, base, numbers)
            out0 = jax.tree_util.tree_map(lambda a: jnp.zeros((blocks.shape[0],) + a.shape, a.dtype), shapes)

            def body(j, out):
                res = vone(blocks[j], seed, base, numbers)
                return jax.tree_util.tree_map(lambda o, r: jax.lax.dynamic_update_index_in_dim(o, r, j, 0),
                                              out, res)
            out = jax.lax.fori_loop(0, n_blocks, body, out0)
            return jax.tree_util.tree_map(lambda x: x.reshape((-1,) + x.shape[2:]), out)
        _BATCH[cache_key] = jax.jit(local)
    return _BATCH[cache_key]


def _on_devices(devices, *args):
    """The chunk-invariant arguments placed on each device once, before the chunks run."""
    return [jax.device_put(args, d) for d in devices]


def _run_chunk(fn, devices, indices, placed, pool):
    """One chunk over the devices: device k takes the k-th equal slice of `indices`, with its
    copy of the other arguments (`_on_devices`). The calls are made from one thread per
    device, so that the first chunk compiles the program for every device at once; each call
    returns as soon as its work is queued, and the devices run in parallel. Returns (inputs,
    metrics) as NumPy, in index order."""
    per = indices.size // len(devices)

    def launch(k):
        return fn(jax.device_put(indices[k * per:(k + 1) * per], devices[k]), *placed[k])
    parts = list(pool.map(launch, range(len(devices))))
    return jax.tree_util.tree_map(lambda *xs: np.concatenate([np.asarray(x) for x in xs]), *parts)


def _float_dtype():
    return jnp.float64 if jax.config.jax_enable_x64 else jnp.float32


# Working set of the Monte Carlo program per sample, in words of its float type: XLA's
# temporary bytes (`memory_analysis`) were 43.3 kB per sample in float32 on an H100 (jax
# 0.11.2, blocks of 32,768 to 524,288; 92 kB on the CPU, whose fusion differs); 12,000 words
# is that plus a margin (an estimate).
BLOCK_WORDS_PER_SAMPLE = 12000
# Largest block on an accelerator: the largest measured. On an H100 (benchmarks/RESULTS.md)
# one block of 32,768 / 131,072 / 524,288 samples stepped at 6.3e7 / 8.0e7 / 8.4e7
# sample-steps/s; 1e6 samples in blocks of 500,000 took 18.9 s against 14.9 s in blocks of
# 524,288, so blocks are powers of two.
MAX_ACCELERATOR_BLOCK = 524288


def accelerator_block_size(bytes_limit, itemsize):
    """The largest power of two of samples whose working set fills at most half of a device's
    memory (`bytes_limit`), between 256 and `MAX_ACCELERATOR_BLOCK`."""
    fit = 0.5 * bytes_limit / (BLOCK_WORDS_PER_SAMPLE * itemsize)
    block = 256
    while block * 2 <= min(fit, MAX_ACCELERATOR_BLOCK):
        block *= 2
    return block


def default_block_size():
    """Samples one device computes at once: 64 on the CPU (its vector units are full long
    before that); on an accelerator `accelerator_block_size` of its memory (524,288 in float32
    on an H100 or H200). A GPU needs large blocks: at 8,192 samples each step's kernels are too
    small to hide their launch, and from 32,768 up a step's time still grows a little less
    than the block (see `MAX_ACCELERATOR_BLOCK`)."""
    dev = jax.devices()[0]
    try:
        limit = (dev.memory_stats() or {}).get("bytes_limit")
    except Exception:        # a backend without memory statistics
        limit = None
    if dev.platform == "cpu" or not limit:
        return 64
    return accelerator_block_size(limit, np.dtype(_float_dtype()).itemsize)


def default_chunk_size(block=None, n_devices=None):
    """Samples per chunk (one write to disk): 16 blocks per device on the CPU, where a chunk
    takes seconds; one block per device on an accelerator."""
    block = default_block_size() if block is None else block
    n_devices = len(jax.devices()) if n_devices is None else n_devices
    per_device = 16 if jax.devices()[0].platform == "cpu" else 1
    return block * per_device * n_devices


# ---------------------------------------------------------------- the result

@dataclass(frozen=True)
class MonteCarloResult:
    """Per-sample inputs, metrics and verdicts of a Monte Carlo run (NumPy arrays, index order)."""
    index: np.ndarray
    inputs: dict
    metrics: Metrics
    seed: int
    criteria: SuccessCriteria
    out: str | None = None

    @property
    def n(self):
        return int(self.index.shape[0])

    @functools.cached_property
    def passes(self):
        """{criterion: bool array}, computed on first use (a table on disk is not read before)."""
        return self.criteria.passes(self.metrics_dict())

    @functools.cached_property
    def success(self):
        """Bool array: every criterion met."""
        return self.criteria.success(self.metrics_dict())

    @property
    def success_probability(self):
        return float(np.mean(self.success)) if self.n else float("nan")

    @property
    def success_interval(self):
        lo, hi = wilson_interval(int(np.sum(self.success)), self.n)
        return float(lo), float(hi)

    def metrics_dict(self):
        return {name: np.asarray(getattr(self.metrics, name)) for name in NAMES + FLAGS}

    def quantiles(self, q=(0.01, 0.05, 0.5, 0.95, 0.99)):
        """{metric: array of quantiles over the finite samples} (NaN where none is finite)."""
        out = {}
        for name in NAMES:
            x = np.asarray(getattr(self.metrics, name), float)
            x = x[np.isfinite(x)]
            out[name] = np.quantile(x, q) if x.size else np.full(len(q), np.nan)
        return out


# ---------------------------------------------------------------- the output folder

def _columns(dispersions):
    return (["index"] + [f"input.{p}" for p in dispersions.paths] + [f"metric.{m}" for m in NAMES]
            + [f"flag.{f}" for f in FLAGS])


def _column_dtype(name, float_dtype):
    if name == "index":
        return np.int64
    if name.startswith("flag."):
        return np.bool_
    return np.dtype(float_dtype)


def _manifest(scenario, dispersions, n, seed, chunk_size, block):
    return {"format": FORMAT, "n": n, "seed": seed, "chunk_size": chunk_size, "block_size": block,
            "float_dtype": np.dtype(_float_dtype()).name,
            "scenario_toml": scenario_to_toml(scenario),
            "dispersions_toml": dispersions_to_toml(dispersions),
            "columns": _columns(dispersions)}


def _write_json_atomic(path, data):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _progress_path(out, process):
    """Process 0 (and a one-process run) commits its chunks in progress.json, process p > 0
    of a multi-host run in progress.<p>.json: no two processes write one file."""
    return os.path.join(out, "progress.json" if process == 0 else f"progress.{process}.json")


def _chunks_done(out):
    """Finished chunks of the run in `out`: the union over every process's progress file."""
    done = set()
    for name in os.listdir(out):
        if name.startswith("progress.") and name.endswith(".json"):
            with open(os.path.join(out, name)) as f:
                done.update(json.load(f)["chunks_done"])
    return done


class _ColumnFile:
    """One column of the table: a NumPy .npy file written in place by slices (plain file
    writes, not a memory map, so the host keeps no pages of the table resident)."""

    def __init__(self, path, dtype=None, n=None):
        if dtype is not None:           # create: header and a zero-filled body
            np.lib.format.open_memmap(path, mode="w+", dtype=dtype, shape=(n,)).flush()
        probe = np.load(path, mmap_mode="r")
        self.offset, self.dtype, self.n = probe.offset, probe.dtype, probe.shape[0]
        del probe
        self.path = path
        self.f = open(path, "r+b")

    def __setitem__(self, sl, values):
        self.f.seek(self.offset + sl.start * self.dtype.itemsize)
        self.f.write(np.ascontiguousarray(values, dtype=self.dtype).tobytes())

    def read(self, lo, hi):
        """Rows [lo, hi), by a plain read."""
        self.f.flush()
        self.f.seek(self.offset + lo * self.dtype.itemsize)
        return np.fromfile(self.f, dtype=self.dtype, count=hi - lo)

    def flush(self):
        self.f.flush()
        os.fsync(self.f.fileno())

    def close(self):
        self.f.close()


def _open_folder(out, manifest, resume):
    """Create or reopen the run's folder; returns (column memmaps, set of finished chunks)."""
    man_path = os.path.join(out, "manifest.json")
    table = os.path.join(out, "table")
    if os.path.exists(out) and not os.path.isdir(out):
        raise MonteCarloError(f"out = {out!r} is a file, not a folder")
    existing = os.listdir(out) if os.path.isdir(out) else []
    if os.path.exists(man_path):
        with open(man_path) as f:
            try:
                old = json.load(f)
            except json.JSONDecodeError:
                raise MonteCarloError(f"out = {out!r}: manifest.json is not valid JSON; "
                                      "not a Monte Carlo folder of this package") from None
        if old.get("format") != FORMAT:
            raise MonteCarloError(f"out = {out!r} holds files of another format "
                                  f"({old.get('format')!r}); choose an empty folder")
        if not resume:
            raise MonteCarloError(f"out = {out!r} already holds a Monte Carlo run (n = {old.get('n')}, "
                                  f"seed = {old.get('seed')}); pass resume to finish it, or choose "
                                  "an empty folder")
        for key in ("n", "seed", "chunk_size", "block_size", "float_dtype", "scenario_toml", "dispersions_toml",
                    "columns"):
            if old.get(key) != manifest[key]:
                shown = "differs" if key.endswith("toml") or key == "columns" else \
                    f"is {old.get(key)!r} there, {manifest[key]!r} here"
                raise MonteCarloError(f"out = {out!r}: cannot resume, the run's {key} {shown}")
        cols = {c: _ColumnFile(os.path.join(table, c + ".npy")) for c in manifest["columns"]}
        return cols, _chunks_done(out)
    if existing:
        raise MonteCarloError(f"out = {out!r} holds other files ({', '.join(sorted(existing)[:3])}"
                              f"{', ...' if len(existing) > 3 else ''}) and no Monte Carlo manifest; "
                              "choose an empty or new folder")
    if resume:
        raise MonteCarloError(f"out = {out!r}: nothing to resume (no manifest.json)")
    os.makedirs(table, exist_ok=True)
    cols = {c: _ColumnFile(os.path.join(table, c + ".npy"), _column_dtype(c, manifest["float_dtype"]),
                           manifest["n"]) for c in manifest["columns"]}
    for c in cols.values():
        c.flush()
    _write_json_atomic(os.path.join(out, "progress.json"), {"chunks_done": []})
    _write_json_atomic(man_path, manifest)
    return cols, set()


def _join_folder(out, manifest, timeout_s):
    """A process p > 0 of a multi-host run: wait for process 0 to set the folder up (its
    manifest is written last), then open it as a resume does."""
    deadline = time.monotonic() + timeout_s
    while not os.path.exists(os.path.join(out, "manifest.json")):
        if time.monotonic() > deadline:
            raise MonteCarloError(f"out = {out!r}: process 0 did not create the run within {timeout_s:g} s "
                                  "(is the folder on a file system that every host shares?)")
        time.sleep(0.2)
    return _open_folder(out, manifest, resume=True)


def load_result(out, criteria=None) -> MonteCarloResult:
    """The result of a finished (or partly finished: finished chunks only) run from its folder."""
    with open(os.path.join(out, "manifest.json")) as f:
        manifest = json.load(f)
    done = sorted(_chunks_done(out))
    cs, n = manifest["chunk_size"], manifest["n"]
    cols = {c: np.load(os.path.join(out, "table", c + ".npy"), mmap_mode="r")
            for c in manifest["columns"]}
    if len(done) == -(-n // cs):    # complete: the columns stay memory-mapped, read as they are used
        table = cols
    else:
        rows = np.concatenate([np.arange(c * cs, min(n, (c + 1) * cs)) for c in done]) if done else \
            np.zeros(0, int)
        table = {c: np.asarray(v[rows]) for c, v in cols.items()}
    return _result_from_table(table, manifest["seed"], criteria or SuccessCriteria(), out)


def _result_from_table(table, seed, criteria, out):
    values = {name: table[f"metric.{name}"] for name in NAMES}
    values.update({name: table[f"flag.{name}"] for name in FLAGS})
    inputs = {c[len("input."):]: v for c, v in table.items() if c.startswith("input.")}
    return MonteCarloResult(index=table["index"], inputs=inputs, metrics=Metrics(**values),
                            seed=seed, criteria=criteria, out=out)


# ---------------------------------------------------------------- bounded-memory summaries

def _sortable_keys(x):
    """Unsigned integers whose order is the float order of x (IEEE 754 sign-magnitude flipped)."""
    x = np.ascontiguousarray(x)
    u = x.view(np.uint32 if x.dtype.itemsize == 4 else np.uint64)
    top = u.dtype.type(1) << u.dtype.type(8 * x.dtype.itemsize - 1)
    return np.where(u & top, ~u, u | top)


def _float_of_key(key, dtype):
    key = np.asarray(key, np.uint32 if np.dtype(dtype).itemsize == 4 else np.uint64)
    top = key.dtype.type(1) << key.dtype.type(8 * key.dtype.itemsize - 1)
    return np.where(key & top, key & ~top, ~key).view(dtype)


def _order_statistics(blocks, ks, dtype):
    """The k-th smallest finite values (0-based ks) of a column seen through `blocks()`, a
    callable that yields its pieces afresh on each call: one bisection per bit over the
    values' sortable integer keys, each a pass over the blocks, so the memory is one block."""
    dtype = np.dtype(dtype)
    bits = 8 * dtype.itemsize
    ks = np.asarray(ks, np.int64)
    lo = np.zeros(ks.size, np.uint64)
    hi = np.full(ks.size, np.iinfo(np.uint32 if bits == 32 else np.uint64).max, np.uint64)
    for _ in range(bits):
        mid = lo + (hi - lo) // np.uint64(2)
        below = np.zeros(ks.size, np.int64)
        for x in blocks():
            x = np.asarray(x, dtype)
            keys = _sortable_keys(x[np.isfinite(x)]).astype(np.uint64)
            below += np.count_nonzero(keys[None, :] <= mid[:, None], axis=1)
        enough = below >= ks + 1
        hi = np.where(enough, mid, hi)
        lo = np.where(enough, lo, mid + np.uint64(1))
    return _float_of_key(lo.astype(np.uint32 if bits == 32 else np.uint64), dtype)


def streamed_quantiles(blocks, count_finite, q, dtype):
    """np.quantile (linear, over the finite values, in float64) of a column too large to hold:
    the two order statistics around each level by `_order_statistics`, then NumPy's own
    interpolation between them, so the result equals np.quantile of the whole column."""
    q = np.asarray(q, float)
    if count_finite == 0:
        return np.full(q.size, np.nan)
    h = (count_finite - 1) * q
    k0 = np.floor(h).astype(np.int64)
    k1 = np.minimum(k0 + 1, count_finite - 1)
    stats = _order_statistics(blocks, np.r_[k0, k1], dtype).astype(float)
    a, b = stats[: q.size], stats[q.size:]
    return np.array([np.quantile(np.array([a[j], b[j]]), h[j] - k0[j]) for j in range(q.size)])


@dataclass(frozen=True)
class RunSummary:
    """What a report says of a run, gathered in one bounded pass per statistic: counts of
    successes and failures by criterion, quantiles of each metric, the running success
    estimate at log-spaced n. The same for a table in memory or one of any size on disk."""
    n: int
    seed: int
    criteria: SuccessCriteria
    successes: int
    failing: dict                     # {criterion: samples failing it}
    non_finite: int
    quantile_levels: tuple
    quantiles: dict                   # {metric: array of quantiles over the finite samples}
    convergence_n: np.ndarray = field(repr=False)          # sample counts (1-based)
    convergence_successes: np.ndarray = field(repr=False)  # successes among the first n

    @property
    def success_probability(self):
        return self.successes / self.n if self.n else float("nan")

    @property
    def success_interval(self):
        lo, hi = wilson_interval(self.successes, self.n)
        return float(lo), float(hi)


def _summarise(blocks, n, seed, criteria, float_dtype, q=QUANTILE_LEVELS):
    """RunSummary of the rows that `blocks(columns)` yields (dicts of those columns, in index
    order, afresh on each call)."""
    at = convergence_points(n, CONVERGENCE_POINTS) if n else np.zeros(0, np.int64)
    cum_at = np.zeros(at.size, np.int64)
    successes, non_finite, seen = 0, 0, 0
    failing = None
    counts = {name: 0 for name in NAMES}
    names = [f"metric.{m}" for m in NAMES] + [f"flag.{f}" for f in FLAGS]
    for t in blocks(names):
        vals = {m: t[f"metric.{m}"] for m in NAMES}
        vals.update({f: t[f"flag.{f}"] for f in FLAGS})
        passes = criteria.passes(vals)
        ok = criteria.success(vals)
        if failing is None:
            failing = {name: 0 for name in passes}
        for name, p in passes.items():
            failing[name] += int(np.count_nonzero(~p))
        k = ok.size
        inside = (at >= seen) & (at < seen + k)
        cum_at[inside] = successes + np.cumsum(ok)[at[inside] - seen]
        successes += int(np.count_nonzero(ok))
        non_finite += int(np.count_nonzero(~np.asarray(vals["finite"], bool)))
        for m in NAMES:
            counts[m] += int(np.count_nonzero(np.isfinite(vals[m])))
        seen += k
    quantiles = {}
    for m in NAMES:
        col = lambda m=m: (t[f"metric.{m}"] for t in blocks([f"metric.{m}"]))
        quantiles[m] = streamed_quantiles(col, counts[m], q, float_dtype)
    return RunSummary(n=n, seed=seed, criteria=criteria, successes=successes, failing=failing or {},
                      non_finite=non_finite, quantile_levels=tuple(q), quantiles=quantiles,
                      convergence_n=at + 1, convergence_successes=cum_at)


def summarise(result: MonteCarloResult, rows_per_read=READ_ROWS) -> RunSummary:
    """RunSummary of a result. A run kept on disk (`result.out`) is read back in blocks of
    `rows_per_read` rows by plain file reads, never held whole: the memory this takes does
    not depend on n."""
    n = result.n
    if result.out is not None:
        table = _TableReader(result.out)
        ranges = table.finished_ranges()

        def blocks(names):
            for lo, hi in ranges:
                for a in range(lo, hi, rows_per_read):
                    b = min(hi, a + rows_per_read)
                    yield {c: table.read(c, a, b) for c in names}
        dtype = table.dtypes["metric." + NAMES[0]]
    else:
        cols = {f"metric.{m}": np.asarray(getattr(result.metrics, m)) for m in NAMES}
        cols.update({f"flag.{f}": np.asarray(getattr(result.metrics, f)) for f in FLAGS})

        def blocks(names):
            for a in range(0, n, rows_per_read):
                yield {c: cols[c][a:a + rows_per_read] for c in names}
        dtype = cols["metric." + NAMES[0]].dtype
    return _summarise(blocks, n, result.seed, result.criteria, dtype)


class _TableReader:
    """Reads rows of a run's columns from their .npy files by seek and read (no memory map,
    so that nothing of the table stays resident after a read)."""

    def __init__(self, out):
        with open(os.path.join(out, "manifest.json")) as f:
            self.manifest = json.load(f)
        self.done = sorted(_chunks_done(out))
        self.paths, self.offsets, self.dtypes = {}, {}, {}
        for c in self.manifest["columns"]:
            path = os.path.join(out, "table", c + ".npy")
            with open(path, "rb") as f:
                version = np.lib.format.read_magic(f)
                read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                        else np.lib.format.read_array_header_2_0)
                _, _, dtype = read(f)
                self.offsets[c], self.dtypes[c], self.paths[c] = f.tell(), np.dtype(dtype), path

    def finished_ranges(self):
        """Row ranges [lo, hi) of the finished chunks, merged, in order."""
        cs, n = self.manifest["chunk_size"], self.manifest["n"]
        out = []
        for c in self.done:
            lo, hi = c * cs, min(n, (c + 1) * cs)
            if out and out[-1][1] == lo:
                out[-1] = (out[-1][0], hi)
            else:
                out.append((lo, hi))
        return out

    def read(self, column, lo, hi):
        dtype = self.dtypes[column]
        return np.fromfile(self.paths[column], dtype=dtype, count=hi - lo,
                           offset=self.offsets[column] + lo * dtype.itemsize)


def load_head(out, rows=FIGURE_SAMPLES, criteria=None) -> MonteCarloResult:
    """The first `rows` finished samples of a run on disk, in memory. Samples are independent
    and identically distributed by index, so the head of a run is a random subsample of it:
    the figures and rank correlations of a large run use it."""
    table = _TableReader(out)
    parts = {c: [] for c in table.manifest["columns"]}
    left = int(rows)
    for lo, hi in table.finished_ranges():
        if left <= 0:
            break
        hi = min(hi, lo + left)
        for c in parts:
            parts[c].append(table.read(c, lo, hi))
        left -= hi - lo
    cols = {c: (np.concatenate(v) if v else np.zeros(0, table.dtypes[c])) for c, v in parts.items()}
    return _result_from_table(cols, table.manifest["seed"], criteria or SuccessCriteria(), None)


# ---------------------------------------------------------------- the run

def _progress_printer(progress):
    if callable(progress):
        return progress
    if not progress:
        return lambda line: None
    tty = sys.stderr.isatty()

    def show(line, final=False):
        sys.stderr.write(("\r" + line + ("\n" if final else "")) if tty else line + "\n")
        sys.stderr.flush()
    return show


def monte_carlo(scenario, dispersions: Dispersions, n: int, seed: int = 0, out=None,
                chunk_size=None, resume=False, criteria=None, progress=True,
                block_size=None, devices=None, processes=None, wait_s=600.0) -> MonteCarloResult:
    """Run n dispersed extractions of `scenario`; see the module docstring.

    out: folder for the per-sample table (written after each chunk); None keeps it in memory.
    chunk_size: samples per chunk, the unit of writing and resuming (None: `default_chunk_size`).
    block_size: samples one device computes at once (None: `default_block_size`, sized to its
    memory); per-sample results are bitwise independent of chunk size and device count for
    a given block size. resume: finish the run already in `out`. devices: the devices to
    shard over (default: all of `jax.local_devices()`).
    processes: (index, count) of this process in a multi-host run (default:
    `jax.process_index()`, `jax.process_count()`, as `jax.distributed.initialize` set them);
    process p computes the chunks c with c % count == p into the shared `out` folder, then
    waits for the others (up to `wait_s` seconds without any finishing a chunk).
    criteria: `SuccessCriteria` (default thresholds if None). progress: True prints a
    progress line per chunk to stderr, a callable receives each line, False is silent.
    """
    criteria = SuccessCriteria() if criteria is None else criteria
    criteria.check()
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise MonteCarloError(f"n = {n!r}: expected an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**32:
        raise MonteCarloError(f"seed = {seed!r}: expected an integer in [0, 2**32)")
    if not isinstance(dispersions, Dispersions):
        raise DispersionError(f"dispersions: expected a Dispersions, got {type(dispersions).__name__}")
    validate(scenario)
    dispersions.check(scenario)
    process, n_proc = (jax.process_index(), jax.process_count()) if processes is None else processes
    if not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in (process, n_proc)) \
            or not 0 <= process < n_proc:
        raise MonteCarloError(f"processes = {processes!r}: expected (index, count) with 0 <= index < count")
    if n_proc > 1 and out is None:
        raise MonteCarloError(f"a run over {n_proc} processes needs an out folder on a file system "
                              "that every host shares")
    devices = list(jax.local_devices() if devices is None else devices)
    n_dev = len(devices)
    if n_dev < 1:
        raise MonteCarloError("devices: expected at least one device")
    block = default_block_size() if block_size is None else block_size
    if isinstance(block, bool) or not isinstance(block, (int, np.integer)) or block < 1:
        raise MonteCarloError(f"block_size = {block!r}: expected an integer >= 1")
    if chunk_size is None:
        chunk_size = default_chunk_size(block, n_dev)
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise MonteCarloError(f"chunk_size = {chunk_size!r}: expected an integer >= 1")
    n, seed, block = int(n), int(seed), int(block)
    chunk_size = int(min(chunk_size, n))
    blocks_needed = -(-chunk_size // (n_dev * block))
    # each device's share has at least two block slots, so that no dimension of the loop's
    # buffers is 1 (XLA compiles such a loop differently); only blocks_needed are computed
    padded = max(blocks_needed, 2) * n_dev * block
    manifest = _manifest(scenario, dispersions, n, seed, chunk_size, block)
    columns = manifest["columns"]
    if out is not None:
        out = os.fspath(out)
        cols, done = _open_folder(out, manifest, resume) if process == 0 else _join_folder(out, manifest, wait_s)
        mine_path = _progress_path(out, process)
        recorded = set()          # what this process's own progress file holds already
        if os.path.exists(mine_path):
            with open(mine_path) as f:
                recorded = set(json.load(f)["chunks_done"])
    else:
        if resume:
            raise MonteCarloError("resume needs an out folder")
        cols = {c: np.zeros(n, _column_dtype(c, manifest["float_dtype"])) for c in columns}
        done = set()
    n_chunks = -(-n // chunk_size)
    fn = _batch_fn(dispersions, block)
    pool = ThreadPoolExecutor(max_workers=n_dev)
    placed = _on_devices(devices, np.asarray(seed, np.uint32), scenario, dispersions.numbers(_float_dtype()),
                         np.asarray(blocks_needed, np.int32))
    show = _progress_printer(progress)
    successes = 0
    counted = 0
    for c in sorted(done):       # the running estimate starts from the finished chunks, read one by one
        lo, hi = c * chunk_size, min(n, (c + 1) * chunk_size)
        vals = {m: cols[f"metric.{m}"].read(lo, hi) for m in NAMES}
        vals.update({f: cols[f"flag.{f}"].read(lo, hi) for f in FLAGS})
        successes += int(np.count_nonzero(criteria.success(vals)))
        counted += hi - lo
    t0, ran = time.perf_counter(), 0
    for c in range(n_chunks):
        if c in done or c % n_proc != process:
            continue
        lo, hi = c * chunk_size, min(n, (c + 1) * chunk_size)
        values, m = _run_chunk(fn, devices, np.arange(lo, lo + padded, dtype=np.int32), placed, pool)
        k = hi - lo
        chunk = {"index": np.arange(lo, hi, dtype=np.int64)}
        chunk.update({f"input.{p}": np.asarray(values[p])[:k] for p in dispersions.paths})
        chunk.update({f"metric.{name}": np.asarray(getattr(m, name))[:k] for name in NAMES})
        chunk.update({f"flag.{f}": np.asarray(getattr(m, f))[:k] for f in FLAGS})
        for col, v in chunk.items():
            cols[col][lo:hi] = v
        if out is not None:
            for col in columns:
                cols[col].flush()
            done.add(c)
            recorded.add(c)
            _write_json_atomic(mine_path, {"chunks_done": sorted(recorded)})
        else:
            done.add(c)
        vals = {name: chunk[f"metric.{name}"] for name in NAMES}
        vals.update({f: chunk[f"flag.{f}"] for f in FLAGS})
        successes += int(np.sum(criteria.success(vals)))
        counted += k
        ran += k
        elapsed = time.perf_counter() - t0
        rate = ran / elapsed
        p_lo, p_hi = wilson_interval(successes, counted)
        eta = (n - counted) / rate if rate > 0 else float("nan")
        show(f"monte carlo: {counted}/{n} samples, {rate:.1f} samples/s, success "
             f"{successes / counted:.4f} [{float(p_lo):.4f}, {float(p_hi):.4f}], eta {eta:.0f} s",
             **({"final": counted == n} if not callable(progress) and progress else {}))
    pool.shutdown()
    if out is not None:
        for c in cols.values():
            c.close()
        if n_proc > 1:
            _wait_for_others(out, n_chunks, wait_s, show)
        return load_result(out, criteria)
    return _result_from_table(cols, seed, criteria, None)


def _wait_for_others(out, n_chunks, wait_s, show):
    """Block until every chunk of a multi-host run is finished; fail if none finishes for wait_s."""
    last, since = -1, time.monotonic()
    while True:
        finished = len(_chunks_done(out))
        if finished == n_chunks:
            return
        if finished != last:
            last, since = finished, time.monotonic()
            show(f"monte carlo: waiting for the other processes, {finished}/{n_chunks} chunks finished")
        elif time.monotonic() - since > wait_s:
            raise MonteCarloError(f"out = {out!r}: no chunk finished for {wait_s:g} s ({finished} of {n_chunks} "
                                  "done); a process has stopped: run again with resume to finish")
        time.sleep(0.2)


# ---------------------------------------------------------------- drivers of failure

_DRIVERS = {}


def _drivers_fn(structure, paths, criteria):
    """The pathwise gradient program of `failure_drivers`: d(margin)/d(inputs at `paths`) of
    each sample, vmapped; called as fn(idx, x, fixed, seed, base). Cached per (dispersions'
    structure, paths, criteria, the step's compile options): the base scenario, the seed and
    the fixed inputs are arguments, as in `_batch_fn`, so a later call for another run, design
    or spread reuses it."""
    cache_key = (structure, paths, criteria) + integrate.compile_forms()
    if cache_key not in _DRIVERS:
        def margin(x, key, fixed, base):
            values = dict(fixed)
            values.update({p: x[j] for j, p in enumerate(paths)})
            # the step's default stages, not MC_UNROLL_STAGES: differentiated, unrolled stages
            # compile slowly. `apply` reads only the paths of `values`.
            return criteria.margin(run_sample(base, Dispersions({}), values, key, BATCH_AXIS))

        def grad_one(i, x, fixed, seed, base):
            return jax.jacfwd(margin)(x, sample_key(seed, i), fixed, base)

        _DRIVERS[cache_key] = jax.jit(jax.vmap(grad_one, in_axes=(0, 0, None, None, None),
                                               axis_name=BATCH_AXIS))
    return _DRIVERS[cache_key]


def failure_drivers(scenario, dispersions, result: MonteCarloResult, n_grad=128, chunk_size=64):
    """Which dispersed inputs move the success margin, two ways.

    Pathwise: d(margin)/d(input) by forward-mode differentiation of the simulator, averaged
    over the first n_grad samples (finite ones) and scaled by the input's spread, i.e. the
    mean change of the margin for a one-standard-deviation change of that input. Rank: the
    Spearman correlation of the input with the margin over the first `FIGURE_SAMPLES`
    samples (all of a smaller run; `load_head`). Rows sorted by the size of the pathwise
    effect; fixed inputs are left out."""
    result = _head(result)
    criteria = result.criteria
    paths = [p for p, d in dispersions.fields.items() if not isinstance(d, Fixed)]
    spreads = dispersions.spreads()
    n_grad = int(min(n_grad, result.n))
    if not paths or n_grad == 0:
        return []

    g_fn = _drivers_fn(dispersions.structure, tuple(paths), criteria)
    fixed = {p: jnp.asarray(d.value, _float_dtype()) for p, d in dispersions.fields.items()
             if isinstance(d, Fixed)}
    seed = np.asarray(result.seed, np.uint32)
    grads = []
    for lo in range(0, n_grad, chunk_size):
        hi = min(n_grad, lo + chunk_size)
        pad = chunk_size - (hi - lo)
        idx = np.concatenate([result.index[lo:hi], np.repeat(result.index[hi - 1:hi], pad)])
        x = np.stack([np.concatenate([result.inputs[p][lo:hi], np.repeat(result.inputs[p][hi - 1:hi], pad)])
                      for p in paths], axis=1)
        grads.append(np.asarray(g_fn(jnp.asarray(idx, jnp.int32), jnp.asarray(x), fixed, seed, scenario))[: hi - lo])
    grads = np.concatenate(grads)
    m_all = np.asarray(criteria.margin(result.metrics), float)
    rows = []
    for j, p in enumerate(paths):
        g = grads[:, j]
        ok = np.isfinite(g)
        mean_g = float(np.mean(g[ok])) if ok.any() else float("nan")
        rows.append({"path": p, "spread": spreads[p], "mean_gradient": mean_g,
                     "effect_per_std": mean_g * spreads[p], "n_gradients": int(ok.sum()),
                     "rank_correlation": spearman(result.inputs[p], m_all), "n_ranked": result.n})
    rows.sort(key=lambda r: -abs(r["effect_per_std"]) if math.isfinite(r["effect_per_std"]) else 0.0)
    return rows


def _ranks(x):
    """Average ranks (ties share their mean rank)."""
    x = np.asarray(x, float)
    order = np.argsort(x, kind="mergesort")
    ranks = np.empty(x.size)
    ranks[order] = np.arange(x.size, dtype=float)
    xs = x[order]
    starts = np.flatnonzero(np.r_[True, xs[1:] != xs[:-1]])
    ends = np.r_[starts[1:], x.size]
    for s, e in zip(starts, ends):
        if e - s > 1:
            ranks[order[s:e]] = 0.5 * (s + e - 1)
    return ranks


def spearman(x, y):
    """Spearman's rank correlation over the pairs where both are finite (NaN if < 3 or constant)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return float("nan")
    rx, ry = _ranks(x[ok]), _ranks(y[ok])
    sx, sy = rx.std(), ry.std()
    if sx == 0.0 or sy == 0.0:
        return float("nan")
    return float(np.mean((rx - rx.mean()) * (ry - ry.mean())) / (sx * sy))


# ---------------------------------------------------------------- report

_UNITS = {"_dps": "deg/s", "_deg": "deg", "_s": "s", "_m": "m"}


def _unit(name):
    return next((u for suffix, u in _UNITS.items() if name.endswith(suffix)), "")


def _head(result, rows=FIGURE_SAMPLES):
    """The first `rows` samples of a result, in memory (the result itself if it is small)."""
    if result.n <= rows:
        return result
    if result.out is not None:
        return load_head(result.out, rows, result.criteria)
    return MonteCarloResult(index=np.asarray(result.index[:rows]),
                            inputs={p: np.asarray(v[:rows]) for p, v in result.inputs.items()},
                            metrics=Metrics(**{k: np.asarray(v[:rows]) for k, v in result.metrics_dict().items()}),
                            seed=result.seed, criteria=result.criteria, out=None)


def report_markdown(result, dispersions, drivers=None, title="Monte Carlo") -> str:
    """The run's summary: success with its interval, failures by criterion, quantiles of every
    metric, the dispersions and (if given) the drivers of failure. `result`: a RunSummary, or
    a MonteCarloResult to summarise."""
    if not isinstance(result, RunSummary):
        result = summarise(result)
    c = result.criteria
    lo, hi = result.success_interval
    n_ok = result.successes
    lines = [f"# {title}", "",
             f"{result.n} samples, seed {result.seed}. Success: ignition found, run finite, ignition "
             f"pitch in [{c.pitch_min_deg:g}, {c.pitch_max_deg:g}] deg, |pitch rate at ignition| <= "
             f"{c.max_ignition_rate_dps:g} deg/s, minimum ceiling clearance >= {c.min_clearance_m:g} m, "
             f"separation at ignition >= {c.min_separation_m:g} m.", "",
             f"**Success probability: {result.success_probability:.4f}** ({n_ok} of {result.n}; "
             f"95 % Wilson interval [{lo:.4f}, {hi:.4f}])", "",
             "| criterion | samples failing it | fraction |", "|---|---:|---:|"]
    for name, bad in result.failing.items():
        lines.append(f"| {name} | {bad} | {bad / result.n:.4f} |")
    heads = " | ".join("median" if q == 0.5 else f"{100 * q:g} %" for q in result.quantile_levels)
    lines += ["", f"| metric | unit | {heads} |", "|---|---|" + "---:|" * len(result.quantile_levels)]
    for name, vals in result.quantiles.items():
        lines.append(f"| {name} | {_unit(name)} | " + " | ".join(f"{v:.4g}" for v in vals) + " |")
    lines += ["", "| dispersed input | distribution | source |", "|---|---|---|"]
    for path, dist in dispersions.fields.items():
        lines.append(f"| `{path}` | {describe(dist)} | {dispersions.sources.get(path, '')} |")
    if drivers:
        n_g = max(r["n_gradients"] for r in drivers)
        n_r = max(r.get("n_ranked", result.n) for r in drivers)
        over = f"all {n_r}" if n_r >= result.n else f"the first {n_r} (a random subsample: samples are i.i.d. by index)"
        lines += ["", f"Drivers of failure: the pathwise derivative of the smooth success margin "
                  f"(`SuccessCriteria.margin`; 0 at the thresholds, 1 = comfortable) times the input's "
                  f"standard deviation, averaged over {n_g} samples, and Spearman's rank correlation of "
                  f"the input with the margin over {over}.", "",
                  "| rank | input | std | margin change per std | rank correlation |",
                  "|---:|---|---:|---:|---:|"]
        for k, r in enumerate(drivers, 1):
            lines.append(f"| {k} | `{r['path']}` | {r['spread']:.4g} | {r['effect_per_std']:+.4f} | "
                         f"{r['rank_correlation']:+.3f} |")
    return "\n".join(lines) + "\n"


def write_report(result, scenario, dispersions, out_dir, drivers=None, title="Monte Carlo", summary=None):
    """summary.md and the four figures (`mc_plots`) in out_dir; returns their paths.

    The counts, quantiles and convergence curve cover every sample (`summarise`, streamed
    from disk for a run kept there); the scatter plots and histograms draw the first
    `FIGURE_SAMPLES` samples of a larger run (`load_head`), so the memory stays bounded."""
    from ..pictures.montecarlo import plot_monte_carlo
    summary = summarise(result) if summary is None else summary
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "summary.md")
    with open(path, "w") as f:
        f.write(report_markdown(summary, dispersions, drivers, title))
    head = _head(result)
    if head.n < summary.n:
        title = f"{title} (first {head.n:,} of {summary.n:,} samples)".strip()
    inputs = {p: np.asarray(v) for p, v in head.inputs.items()}
    alt = inputs.get("carrier.altitude_m", float(scenario.carrier.altitude_m))
    pngs = plot_monte_carlo({k: np.asarray(v) for k, v in head.metrics_dict().items()}, np.asarray(head.success),
                            inputs, out_dir,
                            window_deg=(result.criteria.pitch_min_deg, result.criteria.pitch_max_deg),
                            clearance_margin_m=result.criteria.min_clearance_m,
                            carrier_altitude_m=alt, title=title,
                            convergence=(summary.convergence_n, summary.convergence_successes))
    return [path] + list(pngs)
