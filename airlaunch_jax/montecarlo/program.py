"""The per-sample program of the Monte Carlo: one sample's metrics, the compiled block program and its
cache, and the block and chunk sizes for a device."""
import jax
import jax.numpy as jnp
import numpy as np

from ..model.dispersions import path_salt, sample_numbers
from ..sim.metrics import metrics_of_running
from ..sim.options import options_or_default
from ..sim.programs import ProgramCache
from ..sim.trajectory import run_to_end


TURBULENCE_SALT = path_salt("turbulence realisation")


def sample_key(seed, i):
    """The key of sample i of a run with this seed."""
    return jax.random.fold_in(jax.random.key(seed), i)


def sample_inputs(dispersions, seed, i, dtype=jnp.float32):
    """The inputs {path: value} drawn for sample i of a run with this seed."""
    return dispersions.sample(sample_key(seed, i), dtype)


def draw_sample(structure, numbers, seed, i, dtype):
    """(key, inputs) of sample i: its key, and the inputs a dispersion `structure` with these
    `numbers` (`Dispersions.numbers`) draws from it; the Monte Carlo and the robust optimiser
    both draw this way, so a design's training samples are the Monte Carlo's samples."""
    key = sample_key(seed, i)
    return key, sample_numbers(structure, numbers, key, dtype)


BATCH_AXIS = "samples"   # the name of the vmap axis over samples (batch-wide contact gates)


def run_sample(base, dispersions, values, key, axis_name=None, options=None, segments=None):
    """Metrics of one sample: base scenario with `values` set, gusts from `key`; axis_name: the
    enclosing vmap axis, if any; options and segments as in `sim.trajectory.run_to_end`."""
    scenario = dispersions.apply(base, values)
    return metrics_of_running(run_to_end(scenario, jax.random.fold_in(key, TURBULENCE_SALT), segments=segments,
                                         axis_name=axis_name, options=options))


# The block programs of recent runs (`sim.programs`): a run with other numbers, seed or base
# scenario reuses one; a run of another dispersion structure, block or options compiles its own.
_BATCH = ProgramCache("Monte Carlo block", size=8)


def batch_options(options=None, backend=None):
    """The options the Monte Carlo's block program compiles with: `options` (None: the
    default) with "auto" stages resolved for a forward batch on `backend` (None: JAX's
    default). On an accelerator that writes the stages in line: 1e6 samples in blocks of
    131,072 took 15.85 s unrolled against 17.92 s with the loop on one H100 (jax 0.11.2,
    benchmarks/RESULTS.md), for a first call 12 s longer. On the 2-core CPU the unrolled
    program steps a block of 64 about 1.4x faster and compiles in about 1.5x the time: worth it
    for runs of some thousands of samples, not for short ones, so the CPU keeps the loop. The
    forms agree to rounding, so a run's bits depend on them; the manifest records these."""
    return options_or_default(options).resolved(batched_forward=True, backend=backend)


def _batch_fn(dispersions, block, options=None):
    """The program one device runs on its share of a chunk: its indices in blocks of `block`
    samples, one `vmap` per block in a loop; called as fn(idx, seed, base, numbers, n_blocks)
    with numbers = `dispersions.numbers(dtype)`.

    Every device runs this same single-device program (`_run_chunk`), and every sample is
    computed by the same block inside it, whatever the chunk size or the number of devices,
    so its result is bitwise the same. (An SPMD program partitioned over the devices by XLA,
    `shard_map` or `pmap`, is fused differently from the one-device program and changes the
    last bits of some metrics.) Cached per (`dispersions.structure`, block, `batch_options`,
    float precision): the base scenario and the distributions' numbers are arguments, so a
    run with other values reuses the program."""
    opts = batch_options(options)
    structure = dispersions.structure
    dtype = _float_dtype()

    def build():
        def one(i, seed, base, numbers):
            key, values = draw_sample(structure, numbers, seed, i, dtype)
            # `apply` reads only the paths, which the structure fixes, not the numbers
            return values, run_sample(base, dispersions, values, key, BATCH_AXIS, opts)
        vone = jax.vmap(one, in_axes=(0, None, None, None), axis_name=BATCH_AXIS)

        return jax.jit(_in_blocks(vone, block))
    return _BATCH.get((structure, block, opts, jnp.dtype(dtype).name), build)


def _in_blocks(vone, block):
    """fn(idx, *args, n_blocks): `vone(indices, *args)` over `idx` in blocks of `block`, one
    block after another in a loop."""
    def local(idx, *args):
        *args, n_blocks = args
        # a loop over blocks whose trip count XLA cannot see: it is never unrolled or
        # removed (a one-trip loop would be, and its body compiled differently)
        blocks = idx.reshape(-1, block)
        shapes = jax.eval_shape(vone, blocks[0], *args)
        out0 = jax.tree_util.tree_map(lambda a: jnp.zeros((blocks.shape[0],) + a.shape, a.dtype), shapes)

        def body(j, out):
            res = vone(blocks[j], *args)
            return jax.tree_util.tree_map(lambda o, r: jax.lax.dynamic_update_index_in_dim(o, r, j, 0),
                                          out, res)
        out = jax.lax.fori_loop(0, n_blocks, body, out0)
        return jax.tree_util.tree_map(lambda x: x.reshape((-1,) + x.shape[2:]), out)
    return local


def _nested_batch_fn(dispersions, epistemic, block, options=None):
    """The nested run's program, as `_batch_fn`: called as fn(idx, seed, base, numbers,
    e_numbers, n_inner, n_blocks), row j = k * n_inner + i being sample i of epistemic draw k
    (`model.epistemic.nested_values`); returns (inputs, epistemic draws, metrics). Cached per
    (both structures, block, options, float precision)."""
    from ..model.epistemic import apply_values, nested_values
    opts = batch_options(options)
    structure, e_structure = dispersions.structure, epistemic.structure
    dtype = _float_dtype()

    def build():
        def one(j, seed, base, numbers, e_numbers, n_inner):
            k = j // n_inner
            key, values, theta = nested_values(structure, numbers, e_structure, e_numbers, seed, k, j - k * n_inner,
                                               dtype)
            m = metrics_of_running(run_to_end(apply_values(base, values), jax.random.fold_in(key, TURBULENCE_SALT),
                                              axis_name=BATCH_AXIS, options=opts))
            return values, theta, m
        vone = jax.vmap(one, in_axes=(0, None, None, None, None, None), axis_name=BATCH_AXIS)
        return jax.jit(_in_blocks(vone, block))
    return _BATCH.get(("nested", structure, e_structure, block, opts, jnp.dtype(dtype).name), build)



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
