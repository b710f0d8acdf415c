"""`monte_carlo`: the entry point that draws, runs and stores n dispersed extractions in chunks over the
local devices (and several hosts)."""
import json
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import jax
import numpy as np

from ..model.dispersions import Dispersions, DispersionError
from ..model.validation import validate
from ..sim.metrics import FLAGS, NAMES
from .criteria import MonteCarloError, SuccessCriteria
from .program import (_batch_fn, _float_dtype, _nested_batch_fn, batch_options, _on_devices, _run_chunk,
                      default_block_size, default_chunk_size)
from .result import MonteCarloResult, _result_from_table
from .intervals import wilson_interval
from .store import (_column_dtype, _join_folder, _manifest, _open_folder, _progress_path, _wait_for_others,
                    _write_json_atomic, load_result)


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
                block_size=None, devices=None, processes=None, wait_s=600.0, options=None,
                epistemic=None, n_epistemic=None) -> MonteCarloResult:
    """Run n dispersed extractions of `scenario`; see the module docstring.

    epistemic: an `Epistemic` (what we do not know) for a nested run: n_epistemic draws from
    it, each with n flights of the aleatory `dispersions` (n_epistemic * n rows in all, row
    k * n + i being sample i of draw k; `model.epistemic` says how they are drawn). One
    program, chunked, resumable and bitwise the same for any chunk size, as a plain run; the
    result's `draw_counts()` gives each draw's success probability (`montecarlo.nested`).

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
    options: an `Options` (how the block program is compiled; None: the default, its "auto"
    stages resolved for this backend, `program.batch_options`). The manifest records them, and a
    resume under other options is refused by name.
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
    if epistemic is not None:
        from ..model.epistemic import Epistemic, EpistemicError
        if not isinstance(epistemic, Epistemic):
            raise EpistemicError(f"epistemic: expected an Epistemic, got {type(epistemic).__name__}")
        if isinstance(n_epistemic, bool) or not isinstance(n_epistemic, (int, np.integer)) or n_epistemic < 1:
            raise MonteCarloError(f"n_epistemic = {n_epistemic!r}: expected an integer >= 1 with an epistemic "
                                  "distribution")
        epistemic.check(scenario, dispersions)
        if int(n) * int(n_epistemic) >= 2**31:
            raise MonteCarloError(f"n x n_epistemic = {int(n) * int(n_epistemic)}: at most 2**31 - 1 rows")
    elif n_epistemic is not None:
        raise MonteCarloError(f"n_epistemic = {n_epistemic!r} needs an epistemic distribution")
    n_inner = int(n)
    K = 1 if epistemic is None else int(n_epistemic)
    n = n_inner * K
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
    opts = batch_options(options)
    manifest = _manifest(scenario, dispersions, n, seed, chunk_size, block, opts, epistemic, K)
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
    input_paths = [c[len("input."):] for c in columns if c.startswith("input.")]
    n_chunks = -(-n // chunk_size)
    pool = ThreadPoolExecutor(max_workers=n_dev)
    if epistemic is None:
        fn = _batch_fn(dispersions, block, opts)
        placed = _on_devices(devices, np.asarray(seed, np.uint32), scenario, dispersions.numbers(_float_dtype()),
                             np.asarray(blocks_needed, np.int32))
    else:
        fn = _nested_batch_fn(dispersions, epistemic, block, opts)
        placed = _on_devices(devices, np.asarray(seed, np.uint32), scenario, dispersions.numbers(_float_dtype()),
                             epistemic.numbers(_float_dtype()), np.asarray(n_inner, np.int32),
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
        out_chunk = _run_chunk(fn, devices, np.arange(lo, lo + padded, dtype=np.int32), placed, pool)
        k = hi - lo
        chunk = {"index": np.arange(lo, hi, dtype=np.int64)}
        if epistemic is None:
            values, m = out_chunk
        else:
            values, theta, m = out_chunk
            chunk["draw"] = (np.arange(lo, hi) // n_inner).astype(np.int32)
            chunk.update({f"epistemic.{p}": np.asarray(theta[p])[:k] for p in epistemic.paths})
        chunk.update({f"input.{p}": np.asarray(values[p])[:k] for p in input_paths})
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
        draws = "" if epistemic is None else f" ({counted // n_inner}/{K} epistemic draws)"
        show(f"monte carlo: {counted}/{n} samples{draws}, {rate:.1f} samples/s, {'pooled ' if draws else ''}success "
             f"{successes / counted:.4f} [{float(p_lo):.4f}, {float(p_hi):.4f}], eta {eta:.0f} s",
             **({"final": counted == n} if not callable(progress) and progress else {}))
    pool.shutdown()
    if out is not None:
        for c in cols.values():
            c.close()
        if n_proc > 1:
            _wait_for_others(out, n_chunks, wait_s, show)
        return load_result(out, criteria)
    return _result_from_table(cols, seed, criteria, None, K)
