"""One GPU round in one command: every measurement the speed work needs, in priority order,
within a time budget, keeping whatever finished if it is cut off.

    python -m benchmarks.gpu_round --out DIR [--budget-s 540] [--probe FOLDER]

Steps, most important first (each a separate process, so that each program form compiles
from a clean start and one step's failure cannot take the others with it):
1. `mc1e6`: 1,000,000 default extractions, the unrolled stages, blocks of 524,288;
2. `robust-groups`, `robust-lanes`, `robust-reverse`: the 4,096-sample robust gradient in
   its three forms (`benchmarks.suite.robust_program`: forward mode with two tangents beside
   one primal, one tangent per lane of (sample, direction), reverse mode through checkpointed
   segments), each row with the gradient, so that the forms can be compared;
3. `probe`: the outside baseline script at 10,000 and 100,000 samples, in the same call;
   `nested`: the nested Monte Carlo's 1,000 epistemic draws x 1,000 flights
   (`benchmarks.nested_round --steps time`), with its compile and again compiled;
4. `profile`: time per step at blocks of 32,768 and 131,072, the HLO kernel table of the
   larger, and a kernel trace of the smaller;
5. `robust-step`, `robust-none`, `robust-none-cmdbuf`: the forward form with the other ways a
   step skips contact (one branch a step, no branch: `--contact-branches`), and with no
   branch under XLA's command buffers; `mc131k-sum`: a block of 131,072 with the summed
   vector form (`--vector-form sum`);
6. the variants of the fastest robust gradient (`forms`);
7. the fused kernels (`benchmarks.fused_split`, `benchmarks.fused_step`,
   `benchmarks.fused_robust`), all timed on 2026-12-24/25 (benchmarks/RESULTS.md, "The fused
   kernels on a GPU" and "The step cut into kernels"), last. First, side by side (`TOGETHER`:
   each compiles on its own CPU core, their timed runs take turns): the free step cut into 16,
   8 and 4 kernels and its tangent into 32 (`fused-split-K`, `fused-split-tangent-32`; they
   compiled in 32-115 s), the free step with a tangent in each lane (`fused-step-tangent`) and
   the whole flight's step (`fused-full`), neither of which compiled in 240 s, and the free step
   in programs of 32 flights (`fused-step-block32`). Then `fused-step` (2.6-3.7x XLA's step)
   and the robust gradient with every lane's whole flight in one kernel (`fused-robust`,
   `fused-robust-block32`), whose compile outlasts a call (more than 530 s): their caps let
   them run only in a round of their own (`--only`, `--budget-s`).

Each step's rows are appended to DIR/rows.jsonl as they are measured and DIR/table.md is
rewritten after every step, so a round cut short by its call's limit still reports the steps
that ended. A step gets the time that is left, at most its own cap.
"""
import argparse
import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

COMMAND_BUFFERS = "--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL --xla_gpu_graph_min_graph_size=1"
ROBUST = ["-m", "benchmarks", "--sizes", "--no-accuracy", "--no-gradients", "--robust", "4096",
          "--skip", "single", "flops", "--reps", "3"]


def steps(probe):
    """(name, extra environment, arguments after `python`, cap in seconds)."""
    out = [("mc1e6", {},
            ["-m", "benchmarks", "--sizes", "1000000", "--blocks", "524288", "--no-accuracy",
             "--no-gradients", "--skip", "single", "--reps", "1"], 150)]
    out.append(("robust-groups", {}, ROBUST + ["--contact-branches", "groups"], 110))
    for mode in ("lanes", "reverse"):
        out.append((f"robust-{mode}", {}, ROBUST + ["--contact-branches", "groups", "--robust-mode", mode], 120))
    if probe:
        out.append(("probe", {}, ["-m", "benchmarks", "--sizes", "--no-accuracy", "--no-gradients",
                                  "--skip", "single", "flops", "--probe", probe,
                                  "--probe-sizes", "10000", "100000"], 90))
    # the nested Monte Carlo's 1,000 epistemic draws x 1,000 flights (its first step), beside
    # the plain 1e6 of the same call
    out.append(("nested", {}, ["-m", "benchmarks.nested_round", "--steps", "time", "--budget-s", "180"], 200))
    # its two blocks and their tables: cut after the first at 150 s on one H100 (2026-12-25)
    out.append(("profile", {},
                ["-m", "benchmarks.gpu_profile", "--blocks", "32768", "131072",
                 "--hlo", "131072", "--trace", "32768", "--label", "round"], 240))
    for branches in ("step", "none"):
        out.append((f"robust-{branches}", {}, ROBUST + ["--contact-branches", branches], 110))
    out.append(("robust-none-cmdbuf", {"XLA_FLAGS": COMMAND_BUFFERS}, ROBUST + ["--contact-branches", "none"], 110))
    out.append(("mc131k-sum", {}, ["-m", "benchmarks.gpu_profile", "--blocks", "131072", "--vector-form", "sum",
                                   "--label", "sum"], 80))
    out += forms()
    # the free step cut into k kernels (`benchmarks.fused_split`), each k its own process: how
    # Triton's compile and the step's time go with the kernels' size; 8,192 flights
    split = ["-m", "benchmarks.fused_split", "--n", "8192", "--chunks"]
    out += [(f"fused-split-{k}", {}, split + [str(k)], 500) for k in (16, 8, 4)]
    out.append(("fused-split-tangent-32", {}, split + ["32", "--tangent"], 500))
    # 8,192 flights only (the robust gradient's lane count): each size is its own compile
    out += [("fused-step-tangent", {}, ["-m", "benchmarks.fused_step", "--n", "8192", "--tangent"], 500),
            ("fused-full", {}, ["-m", "benchmarks.fused_step", "--full", "--n", "8192"], 500),
            ("fused-step-block32", {}, ["-m", "benchmarks.fused_step", "--n", "4096", "--block", "32",
                                        "--num-warps", "1"], 150)]
    out += [("fused-step", {}, ["-m", "benchmarks.fused_step", "--n", "4096", "8192"], 200),
            ("fused-robust", {}, ["-m", "benchmarks.fused_robust", "--n", "4096"], 540),
            ("fused-robust-block32", {}, ["-m", "benchmarks.fused_robust", "--n", "4096", "--block", "32",
                                          "--num-warps", "1"], 540)]
    return out


def forms():
    """Variants of the fastest robust form (one tangent per lane), the primal alone at the
    same batch (its floor) and the lane form's trace, after the round's own steps; `--only`
    picks them out. Stages written in line remove the stage loop's iterations (each a read of
    its predicate by the host on a GPU), several steps an iteration the step loop's; the three
    together (no stage loop, no contact branch, summed vectors) leave XLA the fewest boundaries
    between fusions. The first four steps are the two changes that each paid on one H100 on
    2026-12-24 (stages in line, summed vectors), together: timed, as the primal's floor, under
    command buffers, and profiled."""
    lanes = ROBUST + ["--robust-mode", "lanes"]
    inline = lanes + ["--stages", "unrolled"]
    mc4096 = ["-m", "benchmarks", "--sizes", "4096", "--blocks", "4096", "--no-accuracy",
              "--no-gradients", "--skip", "single", "flops", "--reps", "3"]
    both = inline + ["--vector-form", "sum"]
    return [("robust-lanes-unrolled-sum", {}, both, 150),
            ("mc4096-sum", {}, mc4096 + ["--vector-form", "sum"], 90),
            ("robust-lanes-unrolled-sum-cmdbuf", {"XLA_FLAGS": COMMAND_BUFFERS}, both, 150),
            ("profile-robust-lanes-unrolled-sum", {},
             ["-m", "benchmarks.gpu_profile", "--blocks", "--robust", "4096", "--robust-mode", "lanes",
              "--stages", "unrolled", "--vector-form", "sum", "--label", "lanes-unrolled-sum"], 150),
            ("mc4096", {}, mc4096, 90),
            ("robust-lanes-unrolled", {}, inline, 150),
            ("robust-lanes-unrolled-none", {}, inline + ["--contact-branches", "none"], 150),
            ("robust-lanes-unrolled-none-sum", {}, inline + ["--contact-branches", "none", "--vector-form", "sum"], 150),
            ("robust-lanes-unrolled-unroll4", {}, inline + ["--step-unroll", "4"], 170),
            ("robust-lanes-unroll2", {}, lanes + ["--step-unroll", "2"], 120),
            ("robust-lanes-sum", {}, lanes + ["--vector-form", "sum"], 110),
            ("robust-lanes-none", {}, lanes + ["--contact-branches", "none"], 110),
            ("profile-robust-lanes", {}, ["-m", "benchmarks.gpu_profile", "--blocks", "--robust", "4096",
                                          "--robust-mode", "lanes", "--label", "lanes"], 120),
            ("robust-reverse-long", {}, ROBUST + ["--robust-mode", "reverse"], 330)]


def table(done):
    lines = ["| step | status | wall (s) | what | compile (s) | run (s) | sample-steps/s | note |",
             "|---|---|---:|---|---:|---:|---:|---|"]
    for name, status, wall, rows in done:
        measured = [r for r in rows if "what" in r] or [{}]
        for r in measured:
            grad = f"gradient {', '.join(f'{v:.6g}' for v in r['gradient'])}" if "gradient" in r else ""
            note = r.get("note") or r.get("error") or grad or (f"{r['us_per_step']} us/step, {r.get('temp_bytes_per_sample')} "
                                                       f"temp B/sample" if "us_per_step" in r else "")
            lines.append(f"| {name} | {status} | {wall:.0f} | {r.get('what', '')} {r.get('block', '')} | "
                         f"{r.get('compile_s', r.get('compile_plus_first_s', ''))} | "
                         f"{r.get('run_s', '')} | {r.get('sample_steps_per_s', '')} | {note} |")
    return "\n".join(lines) + "\n"


# Steps that run side by side when selected together: each compiles for minutes on one CPU
# core while the GPU idles. Their processes reserve GPU memory as they need it (JAX reserves
# 75 % of the card per process by default, which fails a second process) and hold a shared
# file lock for their timed runs only (`fused_step.held`), so that no two timings overlap.
TOGETHER = ("fused-split-16", "fused-split-8", "fused-split-4", "fused-split-tangent-32",
            "fused-step-tangent", "fused-full", "fused-step-block32")
SHARED_GPU_ENV = {"XLA_PYTHON_CLIENT_PREALLOCATE": "false"}


def batches(selected):
    """`selected` steps in order, grouped: consecutive steps of TOGETHER in one batch, each
    other step alone."""
    out = []
    for st in selected:
        if out and st[0] in TOGETHER and out[-1][-1][0] in TOGETHER:
            out[-1].append(st)
        else:
            out.append([st])
    return out


def _tail(path, n=4000):
    try:
        with open(path, errors="replace") as f:
            return f.read()[-n:]
    except OSError:
        return ""


def run_batch(batch, work, left):
    """Start the batch's steps at once and wait for each, at most its cap (and `left`):
    [(name, env, status, wall s, log, its folder)]."""
    lock = os.path.join(work, "timing.lock") if len(batch) > 1 else None
    started = []
    for name, env, args, cap in batch:
        sub = os.path.join(work, name)
        os.makedirs(sub, exist_ok=True)
        env = dict(env, **SHARED_GPU_ENV) if lock else dict(env)
        cmd = [sys.executable] + args + ["--out", sub] + (["--timing-lock", lock] if lock else [])
        limit = min(cap, left)
        print(f"[gpu_round] {name}: {' '.join(f'{k}={v}' for k, v in env.items())} {' '.join(cmd[1:])} "
              f"(at most {limit:.0f} s)", flush=True)
        out, err = open(os.path.join(sub, "stdout.txt"), "w"), open(os.path.join(sub, "stderr.txt"), "w")
        p = subprocess.Popen(cmd, env=dict(os.environ, **env), stdout=out, stderr=err, text=True)
        started.append((name, env, sub, p, time.monotonic(), limit, out, err))
    results = []
    for name, env, sub, p, t0, limit, out, err in started:
        try:
            p.wait(timeout=max(0.0, t0 + limit - time.monotonic()))
            status = "ok" if p.returncode == 0 else f"rc {p.returncode}"
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
            status = "timed out"
        wall = time.monotonic() - t0
        out.close()
        err.close()
        log = _tail(os.path.join(sub, "stdout.txt")) + _tail(os.path.join(sub, "stderr.txt"))
        results.append((name, env, status, wall, log, sub))
    return results


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--budget-s", type=float, default=540.0)
    ap.add_argument("--probe", default=None, help="folder holding the baseline naive_probe.py")
    ap.add_argument("--only", nargs="*", default=None, help="run only these steps")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    t_end = time.monotonic() + a.budget_s
    work = tempfile.mkdtemp(prefix="gpu_round_")
    done = []
    selected = [st for st in steps(a.probe) if a.only is None or st[0] in a.only]
    for batch in batches(selected):
        left = t_end - time.monotonic()
        if left < 20:
            done += [(st[0], "not run (budget)", 0.0, []) for st in batch]
            continue
        for name, env, status, wall, log, sub in run_batch(batch, work, left):
            rows = []
            for path in glob.glob(os.path.join(sub, "rows.jsonl")):
                with open(path) as f:
                    rows = [json.loads(line) for line in f if line.strip()]
            with open(os.path.join(a.out, "rows.jsonl"), "a") as f:
                for r in rows:
                    f.write(json.dumps(dict(r, step=name, env=env)) + "\n")
            with open(os.path.join(a.out, "log.txt"), "a") as f:
                f.write(f"=== {name} ({status}, {wall:.1f} s)\n{log}\n")
            for extra in (glob.glob(os.path.join(sub, "hlo_*.md")) + glob.glob(os.path.join(sub, "kernels_*.json"))
                          + glob.glob(os.path.join(sub, "nested_round.*")) + glob.glob(os.path.join(sub, "*.png"))):
                shutil.copy(extra, os.path.join(a.out, os.path.basename(extra)))
            done.append((name, status, wall, rows))
            with open(os.path.join(a.out, "table.md"), "w") as f:
                f.write(table(done))
            print(f"[gpu_round] {name}: {status} in {wall:.0f} s", flush=True)
    print(table(done))
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
