"""Profile of the Monte Carlo device program: time per step against the block size, the
compiled program's kernels per step (from its HLO), and a kernel trace of one block.

    python -m benchmarks.gpu_profile --out DIR [--blocks 32768 131072] [--hlo 131072]
                                     [--trace 32768]

For each block size B it compiles the program one device runs (`montecarlo.program._batch_fn`) for
one block, runs it twice and times the second run: seconds per step, and sample-steps/s. If
the time per step grows with B the program is bound by the kernels' work (memory traffic or
arithmetic); if it does not, by their number (launch and synchronisation). `--hlo B` writes
the optimised HLO of that program and its kernel table (`benchmarks.hlo_stats`); `--trace B`
runs one block under `jax.profiler` and writes the kernels that took the device's time, from
the trace (the device's own timings). `--robust N` does the same for the N-sample robust
gradient of `benchmarks.suite` in the form `--robust-mode` (its time, its HLO kernel table
and its trace): what bounds that program. Each row goes to DIR/rows.jsonl as it is measured.
XLA_FLAGS in the environment apply, so variants of XLA's options run as separate processes.
"""
import argparse
import collections
import glob
import gzip
import json
import os
import shutil
import time

import jax
import jax.numpy as jnp

import airlaunch_jax as aj
from airlaunch_jax.montecarlo.program import _batch_fn, _float_dtype

from . import hlo_stats, suite
from .bench_simulate import _median_time, machine


def compiled_block(block):
    base, disp = aj.default_scenario(), aj.default_dispersions()
    idx = jnp.arange(block, dtype=jnp.int32)
    t0 = time.perf_counter()
    args = (idx, 0, base, disp.numbers(_float_dtype()), 1)
    c = _batch_fn(disp, block, suite.options()).lower(*args).compile()
    return c, args, time.perf_counter() - t0


def time_block(c, args):
    """Seconds of one run of the compiled block after a warm-up run."""
    jax.block_until_ready(c(*args))
    return _median_time(lambda: c(*args), 1)


def kernel_table(trace_dir, steps, top=25):
    """Device kernels from the Perfetto trace that `jax.profiler.trace` wrote: (summary, rows)."""
    files = glob.glob(os.path.join(trace_dir, "**", "*.trace.json.gz"), recursive=True) + \
        glob.glob(os.path.join(trace_dir, "**", "perfetto_trace.json.gz"), recursive=True)
    if not files:
        return dict(error="no trace file written"), []
    with gzip.open(files[0], "rt") as f:
        trace = json.load(f)
    events = trace["traceEvents"] if isinstance(trace, dict) else trace
    names = {e["pid"]: e.get("args", {}).get("name", "") for e in events
             if e.get("ph") == "M" and e.get("name") == "process_name"}
    dev = {p for p, n in names.items() if "GPU" in n or "gpu" in n or "device" in n.lower()}
    kern = [e for e in events if e.get("ph") == "X" and e.get("pid") in dev]
    if not kern:
        return dict(error="no device events", processes=sorted(set(names.values()))), []
    by = collections.defaultdict(lambda: [0, 0.0])
    for e in kern:
        by[e["name"]][0] += 1
        by[e["name"]][1] += float(e.get("dur", 0.0))
    t_lo = min(float(e["ts"]) for e in kern)
    t_hi = max(float(e["ts"]) + float(e.get("dur", 0.0)) for e in kern)
    busy = sum(v[1] for v in by.values())
    summary = dict(device_events=len(kern), events_per_step=round(len(kern) / steps, 1),
                   span_ms=round((t_hi - t_lo) / 1e3, 2), busy_ms=round(busy / 1e3, 2),
                   busy_fraction=round(busy / max(t_hi - t_lo, 1e-9), 3),
                   mean_event_us=round(busy / len(kern), 2), processes=sorted(names[p] for p in dev))
    rows = sorted(by.items(), key=lambda kv: -kv[1][1])[:top]
    return summary, [dict(name=k[:90], count=v[0], per_step=round(v[0] / steps, 2), total_ms=round(v[1] / 1e3, 2),
                          mean_us=round(v[1] / v[0], 2), share=round(v[1] / busy, 3)) for k, v in rows]


def _trace_table(c, args, tdir, steps):
    try:
        with jax.profiler.trace(tdir, create_perfetto_trace=True):
            jax.block_until_ready(c(*args))
        return kernel_table(tdir, steps)
    except Exception as e:           # no profiler on this machine, or a trace this parser does not know
        return dict(error=repr(e)[:300]), []
    finally:
        shutil.rmtree(tdir, ignore_errors=True)     # the table is what is kept


def profile_robust(n, out, tag, steps, mode="jacfwd", trace=True):
    """The robust gradient's program in the form `mode` (`suite.robust_program`): its time,
    optimised HLO (gzipped text) and kernel table, and (`trace`) its device trace."""
    jac, x = suite.robust_program(n, "float32", mode)
    t0 = time.perf_counter()
    c = jax.jit(jac).lower(x).compile()
    comp = time.perf_counter() - t0
    run = time_block(c, (x,))
    suite._log(dict(what="robust", mode=mode, samples=n, compile_s=round(comp, 2), run_s=round(run, 4),
                    us_per_step=round(1e6 * run / steps, 1)))
    text = c.as_text()
    with gzip.open(os.path.join(out, f"robust{tag}_{n}.hlo.txt.gz"), "wt") as f:
        f.write(text)
    with open(os.path.join(out, f"hlo{tag}_robust{n}.md"), "w") as f:
        f.write(hlo_stats.report(text) + "\n")
    if not trace:
        return
    summary, rows = _trace_table(c, (x,), os.path.join(out, f"trace{tag}_robust{n}"), steps)
    suite._log(dict(what="trace", program=f"robust {n} {mode}", **summary))
    with open(os.path.join(out, f"kernels{tag}_robust{n}.json"), "w") as f:
        json.dump(dict(summary=summary, kernels=rows), f, indent=1)


def parser():
    """The command line of `python -m benchmarks.gpu_profile`."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--blocks", type=int, nargs="*", default=[32768, 131072])
    ap.add_argument("--hlo", type=int, default=None, help="block whose HLO and kernel table to write")
    ap.add_argument("--trace", type=int, default=None, help="block to run under the profiler")
    ap.add_argument("--label", default="", help="name of this variant (e.g. its XLA_FLAGS)")
    ap.add_argument("--robust", type=int, default=0,
                    help="samples of the robust gradient to time, tabulate and trace first (0: skip)")
    ap.add_argument("--robust-mode", default="jacfwd", choices=suite.ROBUST_MODES,
                    help="the robust gradient's form (`suite.robust_program`)")
    ap.add_argument("--no-robust-trace", action="store_true",
                    help="skip the robust gradient's device trace (its parse can outlast a call)")
    suite.add_options_args(ap)
    return ap


def main(argv=None):
    a = parser().parse_args(argv)
    suite.OPTIONS[0] = suite.options_from_args(a)
    os.makedirs(a.out, exist_ok=True)
    suite._ROWS_FILE[:] = [os.path.join(a.out, "rows.jsonl")]    # each row kept as it is measured
    tag = "".join(ch if ch.isalnum() else "-" for ch in a.label)
    tag = f"_{tag}" if tag else ""
    s = aj.default_scenario()
    steps = int(round(s.sim.duration_s / s.sim.dt_s))
    dev = jax.devices()[0]
    suite._log(dict(machine=dict(machine(), device=str(getattr(dev, "device_kind", dev.platform))),
                     label=a.label, forms=suite.program_forms()))
    if a.robust:
        profile_robust(a.robust, a.out, tag, steps, a.robust_mode, trace=not a.no_robust_trace)
    for block in sorted(set(a.blocks + [b for b in (a.hlo, a.trace) if b])):
        try:
            c, args, comp = compiled_block(block)
            mem = c.memory_analysis()
            temp = getattr(mem, "temp_size_in_bytes", None) if mem is not None else None
            run = time_block(c, args)
        except Exception as e:             # e.g. a block too large for the device's memory
            suite._log(dict(what="block", label=a.label, block=block, error=repr(e)[:300]))
            continue
        suite._log(dict(what="block", label=a.label, block=block, compile_s=round(comp, 2),
                         run_s=round(run, 4), us_per_step=round(1e6 * run / steps, 1),
                         sample_steps_per_s=float(f"{block * steps / run:.3g}"),
                         temp_bytes_per_sample=None if temp is None else round(temp / block)))
        if block == a.hlo:
            text = c.as_text()
            with gzip.open(os.path.join(a.out, f"block{tag}_{block}.hlo.txt.gz"), "wt") as f:
                f.write(text)
            with open(os.path.join(a.out, f"hlo{tag}_{block}.md"), "w") as f:
                f.write(hlo_stats.report(text) + "\n")
        if block == a.trace:
            summary, rows = _trace_table(c, args, os.path.join(a.out, f"trace{tag}_{block}"), steps)
            suite._log(dict(what="trace", label=a.label, block=block, **summary))
            with open(os.path.join(a.out, f"kernels{tag}_{block}.json"), "w") as f:
                json.dump(dict(summary=summary, kernels=rows), f, indent=1)


if __name__ == "__main__":
    main()
