"""The output folder of a Monte Carlo run: its manifest, its columns written chunk by chunk, resume, several
hosts sharing one folder, and reading a table back."""
import json
import os
import time

import numpy as np

from ..io.scenario_toml import scenario_to_toml
from ..model.dispersions import dispersions_to_toml
from ..sim.cpu_loops import loop_kernel_bytes
from ..sim.metrics import FLAGS, NAMES, Metrics
from .criteria import MonteCarloError, SuccessCriteria
from .program import _float_dtype, batch_options
from .result import MonteCarloResult, _result_from_table


FORMAT = "airlaunch_jax monte carlo table, version 1"


FIGURE_SAMPLES = 200_000   # a larger run's figures and rank correlations use its first this many samples


def _columns(dispersions, epistemic=None):
    """The table's columns; a nested run adds its epistemic draw's index (`draw`) and value
    (`epistemic.<path>`) per row, and its inputs are every path either kind draws."""
    if epistemic is None:
        return (["index"] + [f"input.{p}" for p in dispersions.paths] + [f"metric.{m}" for m in NAMES]
                + [f"flag.{f}" for f in FLAGS])
    inputs = sorted(set(dispersions.paths) | set(epistemic.paths))
    return (["index", "draw"] + [f"input.{p}" for p in inputs] + [f"epistemic.{p}" for p in epistemic.paths]
            + [f"metric.{m}" for m in NAMES] + [f"flag.{f}" for f in FLAGS])


def _column_dtype(name, float_dtype):
    if name == "index":
        return np.int64
    if name == "draw":
        return np.int32
    if name.startswith("flag."):
        return np.bool_
    return np.dtype(float_dtype)


def _manifest(scenario, dispersions, n, seed, chunk_size, block, options, epistemic=None, n_epistemic=1):
    """What fixes a run's bits; `options` as compiled (`program.batch_options`, "auto" resolved).
    n: the table's rows (a nested run's n_epistemic draws times its samples per draw)."""
    from ..model.epistemic import epistemic_to_toml
    return {"format": FORMAT, "n": n, "seed": seed, "chunk_size": chunk_size, "block_size": block,
            "float_dtype": np.dtype(_float_dtype()).name, "options": options.as_dict(),
            "scenario_toml": scenario_to_toml(scenario),
            "dispersions_toml": dispersions_to_toml(dispersions),
            "epistemic_toml": None if epistemic is None else epistemic_to_toml(epistemic),
            "n_epistemic": int(n_epistemic),
            # how XLA compiles small loops on the CPU (`sim.cpu_loops`): the same values to rounding
            "cpu_loop_kernel_bytes": loop_kernel_bytes(),
            "columns": _columns(dispersions, epistemic)}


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
        # a run stored before options were recorded was compiled with the default options
        stored = old["options"] if "options" in old else batch_options().as_dict()
        for name, value in manifest["options"].items():
            if stored.get(name) != value:
                raise MonteCarloError(f"out = {out!r}: cannot resume, the run's options.{name} is "
                                      f"{stored.get(name)!r} there, {value!r} here (pass options with "
                                      f"{name}={stored.get(name)!r}, or choose an empty folder)")
        old.setdefault("epistemic_toml", None)      # a run stored before nested runs existed
        old.setdefault("n_epistemic", 1)
        old.setdefault("cpu_loop_kernel_bytes", None)   # a run stored before it was recorded
        for key in ("cpu_loop_kernel_bytes", "n_epistemic", "epistemic_toml", "n", "seed", "chunk_size", "block_size", "float_dtype",
                    "scenario_toml", "dispersions_toml", "columns"):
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
    return _result_from_table(table, manifest["seed"], criteria or SuccessCriteria(), out,
                              manifest.get("n_epistemic", 1))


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
    return _result_from_table(cols, table.manifest["seed"], criteria or SuccessCriteria(), None,
                              table.manifest.get("n_epistemic", 1))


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


def _head(result, rows=FIGURE_SAMPLES):
    """The first `rows` samples of a result, in memory (the result itself if it is small)."""
    if result.n <= rows:
        return result
    if result.out is not None:
        return load_head(result.out, rows, result.criteria)
    return MonteCarloResult(index=np.asarray(result.index[:rows]),
                            inputs={p: np.asarray(v[:rows]) for p, v in result.inputs.items()},
                            metrics=Metrics(**{k: np.asarray(v[:rows]) for k, v in result.metrics_dict().items()}),
                            seed=result.seed, criteria=result.criteria, out=None,
                            draw=None if result.draw is None else np.asarray(result.draw[:rows]),
                            epistemic={p: np.asarray(v[:rows]) for p, v in result.epistemic.items()},
                            n_epistemic=result.n_epistemic)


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
