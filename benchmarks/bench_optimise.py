"""Wall time of one nominal two-variable optimisation of the default scenario, compilation
included, for each optimiser; each in a fresh process so nothing is compiled beforehand.

    python -m benchmarks.bench_optimise --out results/benchmark_optimise.md
"""
import argparse
import json
import subprocess
import sys

_CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import airlaunch_jax as aj
from airlaunch_jax.design.optimise import optimise
method = sys.argv[1]
opt = optimise(aj.default_scenario(), {"carrier.pitch_deg": (3.0, 8.0), "chute.drag_area_m2": (1.0, 6.0)},
               steps=int(sys.argv[2]), method=method, progress=False)
wall = time.perf_counter() - t0
first = opt.history[0]["time_s"]
print(json.dumps({"method": method, "wall_s": wall, "first_gradient_s": first, "steps": len(opt.history),
                  "converged": opt.converged, "loss": opt.loss, "values": opt.values,
                  "ignition_pitch_deg": float(opt.metrics.ignition_pitch_deg), "message": opt.message}))
"""


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--methods", nargs="+", default=["adam", "lbfgs"])
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    rows = []
    for method in args.methods:
        proc = subprocess.run([sys.executable, "-c", _CHILD, method, str(args.steps)], capture_output=True,
                              text=True, check=True)
        row = json.loads(proc.stdout.strip().splitlines()[-1])
        print(json.dumps(row), flush=True)
        rows.append(row)
    from .bench_simulate import emit, machine_line
    text = (f"{machine_line()}, "
            "float32. Default scenario, variables carrier pitch 3-8 deg and drag area 1-6 m^2, forward-mode "
            "gradients, each optimiser in a fresh process (wall time includes import and compilation).\n\n"
            "| optimiser | wall (s) | first gradient (s) | steps | converged | loss | carrier pitch (deg) | "
            "drag area (m^2) | ignition pitch (deg) |\n|---|---:|---:|---:|---|---:|---:|---:|---:|\n")
    for r in rows:
        v = r["values"]
        text += (f"| {r['method']} | {r['wall_s']:.1f} | {r['first_gradient_s']:.1f} | {r['steps']} | "
                 f"{r['converged']} | {r['loss']:.5f} | {v['carrier.pitch_deg']:.4f} | "
                 f"{v['chute.drag_area_m2']:.4f} | {r['ignition_pitch_deg']:.3f} |\n")
    emit(text, args.out)


if __name__ == "__main__":
    main()
