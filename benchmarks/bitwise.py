"""Bits of the baseline and of a Monte Carlo table, to compare two versions of the package.

    python -m benchmarks.bitwise save float32 OUT.npz     # with the version under test importable
    python -m benchmarks.bitwise compare A.npz B.npz      # every array's bytes equal, or which differ

`save` writes the default flight's metrics and saved pitch and position, a 64-sample Monte
Carlo table of the default dispersions (seed 3: inputs and metrics), and the same run stored in
chunks of 32, its second chunk forgotten and resumed. To compare an older commit, check it out
in a worktree and run `save` with that worktree first on PYTHONPATH.
"""
import json
import os
import shutil
import sys
import tempfile

import numpy as np

METRICS = ("exit_time_s", "max_pitch_deg", "max_pitch_rate_dps", "ignition_time_s", "ignition_pitch_deg",
           "ignition_pitch_rate_dps", "ignition_altitude_m", "ignition_separation_m", "min_ceiling_clearance_m",
           "ignition_found", "finite")


def save(dtype, path):
    import jax
    jax.config.update("jax_enable_x64", dtype == "float64")
    import airlaunch_jax as aj
    s, d = aj.default_scenario(), aj.default_dispersions()
    traj = aj.simulate(s)
    m = aj.metrics(traj)
    out = {f"metric.{k}": np.asarray(getattr(m, k)) for k in METRICS}
    out["traj.pitch_deg"], out["traj.position_m"] = np.asarray(traj.pitch_deg), np.asarray(traj.vehicle_position_m)
    r = aj.monte_carlo(s, d, 64, seed=3, progress=False)
    out.update({f"mc.input.{k}": np.asarray(v) for k, v in r.inputs.items()})
    out.update({f"mc.metric.{k}": np.asarray(getattr(r.metrics, k)) for k in METRICS})
    folder = tempfile.mkdtemp(prefix="bitwise_")
    try:
        run = os.path.join(folder, "run")
        aj.monte_carlo(s, d, 64, seed=3, out=run, chunk_size=32, progress=False)
        progress = [f for f in os.listdir(run) if f.startswith("progress")][0]
        with open(os.path.join(run, progress)) as f:
            done = json.load(f)
        done["chunks_done"] = done["chunks_done"][:1]
        with open(os.path.join(run, progress), "w") as f:
            json.dump(done, f)
        rr = aj.monte_carlo(s, d, 64, seed=3, out=run, chunk_size=32, progress=False, resume=True)
        out.update({f"resumed.{k}": np.asarray(getattr(rr.metrics, k)) for k in METRICS})
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    np.savez(path, **out)
    print(f"{len(out)} arrays ({dtype}) -> {path}")


def compare(a_path, b_path):
    a, b = np.load(a_path), np.load(b_path)
    if sorted(a.files) != sorted(b.files):
        print("different arrays:", sorted(set(a.files) ^ set(b.files)))
        return 1
    bad = [k for k in a.files if a[k].dtype != b[k].dtype or a[k].tobytes() != b[k].tobytes()]
    print(f"{len(a.files)} arrays: " + ("bitwise equal" if not bad else f"DIFFER: {', '.join(bad)}"))
    return 1 if bad else 0


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "save":
        save(sys.argv[2], sys.argv[3])
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    else:
        sys.exit(__doc__)
