"""Resident memory of a Monte Carlo run against its size: the host holds one chunk at a time.

Each n runs `airlaunch montecarlo` in a fresh process (default dispersions, drivers off) on a
short span, so that a million samples fit in minutes on the CPU; the span changes the cost
per sample, not what the host keeps. The peak resident set of each process (getrusage of
the finished child) is printed and, with --out, written as a Markdown table.

    python -m benchmarks.mc_memory --n 10000 100000 1000000 --span 0.1 --out results/mc_memory.md
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

from airlaunch_jax.io.scenario_toml import save_scenario


def run_one(n, span, workdir):
    import dataclasses

    import airlaunch_jax as aj
    s = aj.default_scenario()
    s = dataclasses.replace(s, sim=dataclasses.replace(s.sim, duration_s=span))
    scen = os.path.join(workdir, f"scenario_{n}.toml")
    save_scenario(s, scen)
    out = os.path.join(workdir, f"run_{n}")
    code = ("import resource, sys\n"
            "from airlaunch_jax.cli import main\n"
            "rc = main(sys.argv[1:])\n"
            "print('MAXRSS_KB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"
            "sys.exit(rc)\n")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, "montecarlo", "--scenario", scen, "-n", str(n),
                           "--out", out, "--drivers", "0"], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-2000:])
    rss_kb = int(next(line.split()[1] for line in proc.stdout.splitlines() if line.startswith("MAXRSS_KB")))
    table_mb = sum(os.path.getsize(os.path.join(out, "table", f)) for f in os.listdir(os.path.join(out, "table"))) / 1e6
    shutil.rmtree(out)
    return {"n": n, "span_s": span, "wall_s": wall, "peak_rss_mb": rss_kb / 1024.0, "table_mb": table_mb}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    p.add_argument("--span", type=float, default=0.1, help="simulated seconds per sample (default 0.1)")
    p.add_argument("--out", default=None, help="Markdown table to write")
    args = p.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for n in args.n:
            row = run_one(n, args.span, work)
            print(row, flush=True)
            rows.append(row)
    from .bench_simulate import emit, machine_line
    head = (f"{machine_line()}. "
            f"`airlaunch montecarlo`, default dispersions, {args.span:g} s span, drivers off, default chunks.\n\n"
            "| n | wall (s) | peak resident memory (MB) | table on disk (MB) |\n|---:|---:|---:|---:|\n")
    text = head + "".join(f"| {r['n']:,} | {r['wall_s']:.1f} | {r['peak_rss_mb']:.0f} | {r['table_mb']:.1f} |\n"
                          for r in rows)
    emit(text, args.out)


if __name__ == "__main__":
    main()
