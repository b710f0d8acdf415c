"""Write airlaunch_jax/data/default_epistemic.toml: the calibration's posterior (its priors as
marginals, its mean and covariance in standard coordinates from results/calibration_paper/
posterior.json, written by `airlaunch calibrate`) plus the air-load and wake parameters that
no calibration has constrained, each with its source.

    python docs/default_epistemic.py
"""
import json
import os

from airlaunch_jax.model.dispersions import TruncatedNormal, load_dispersions
from airlaunch_jax.model.epistemic import Epistemic, Joint, epistemic_to_toml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
POSTERIOR = os.path.join(ROOT, "results", "calibration_paper", "posterior.json")
PRIORS = os.path.join(ROOT, "airlaunch_jax", "data", "paper_priors.toml")
OUT = os.path.join(ROOT, "airlaunch_jax", "data", "default_epistemic.toml")
CALIBRATE = ("airlaunch calibrate airlaunch_jax/data/paper_experiments.toml --priors "
             "airlaunch_jax/data/paper_priors.toml --method importance --prior-draws 4096")

# Jorgensen's crossflow factor at the default's fineness ratio, L/D = 20.1 / 2.2 = 9.14, on his
# curve (NASA TR R-474: 0.65 at L/D 7, 0.68 at 10, linear between)
ETA_TABLE = 0.65 + (0.68 - 0.65) * (20.1 / 2.2 - 7.0) / 3.0

EXTRA = {
    "aero.crossflow_factor": (
        TruncatedNormal(round(ETA_TABLE, 4), 0.035, 0.5, 0.85),
        f"Jorgensen's crossflow factor eta at the default's L/D 9.14, {ETA_TABLE:.3f} on his curve (NASA TR "
        "R-474); [est] +-0.1 at 3 std, the curve's reach between L/D 5 and 20 (0.62-0.75): a fit to "
        "measured cylinders, not to this vehicle"),
    "aero.hold_shield_factor": (
        TruncatedNormal(0.1, 0.04, 0.0, 0.3),
        "the flow speed ratio in the hold, 0.1 [est]; its spread is the shipped CFD's mesh uncertainty, the "
        "RMS velocity difference between meshes of 3.1-3.9 % of V inside the hold and 4.8 % along the "
        "vehicle's fall (results/cfd/mesh_convergence.md): std 0.04"),
    "aero.wake_downwash": (
        TruncatedNormal(1.0, 0.1, 0.5, 1.5),
        "scale on the idealised vortex pair's downwash (Ahmad, Proctor et al., AIAA 2014); [est] +-30 % at "
        "3 std: no measurement of the carrier's wake at its ramp"),
}


def main():
    with open(POSTERIOR) as f:
        post = json.load(f)
    priors = load_dispersions(PRIORS)
    paths = post["paths"]
    marg = {p: priors.fields[p] for p in paths}
    src = {p: f"the calibration's prior ({priors.sources.get(p, '')}), correlated by its posterior: the "
              "[[joint]] table" for p in paths}
    for p, (d, s) in EXTRA.items():
        marg[p], src[p] = d, s
    joint = Joint(tuple(paths), tuple(post["mean_u"]), tuple(map(tuple, post["covariance_u"])),
                  f"posterior of the calibration to the paper's section 3.2 outcome, the normal with the importance "
                  f"draws' mean and covariance in standard coordinates ({CALIBRATE}; results/calibration_paper)")
    e = Epistemic(marg, src, (joint,))
    head = ("# airlaunch_jax epistemic distribution: what we do not know of the default's vehicle and air,\n"
            "# fixed from flight to flight (the dispersions file holds what scatters between flights).\n"
            "# Marginals in the dispersions format; [[joint]] correlates paths in standard coordinates.\n"
            "# Written by docs/default_epistemic.py; load with airlaunch_jax.load_epistemic(path).\n\n")
    with open(OUT, "w") as f:
        f.write(head + epistemic_to_toml(e))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
