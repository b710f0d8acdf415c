"""Running OpenFOAM's programs on a case folder, and reading their logs.

Only this module (and `run.py`, which calls it) needs OpenFOAM installed; the case writers
are plain Python.
"""
import os
import re
import shutil
import subprocess

INSTALL_HINT = ("OpenFOAM was not found on PATH (blockMesh, snappyHexMesh, simpleFoam). On "
                "Debian or Ubuntu install it with `sudo apt-get install openfoam` (the "
                "OpenFOAM.com v1912 build these cases were written for), then run again.")


class OpenFOAMError(RuntimeError):
    """OpenFOAM is missing, or one of its programs failed (the message names the log)."""


def require_openfoam(tools=("blockMesh", "simpleFoam")):
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        raise OpenFOAMError(f"{INSTALL_HINT} Missing: {', '.join(missing)}.")


def openfoam_version():
    """The installed package's version string, e.g. 'openfoam 1912.200626-1+b1'."""
    try:
        out = subprocess.run(["dpkg-query", "-W", "-f=${Version}", "openfoam"],
                             capture_output=True, text=True, check=True).stdout.strip()
        if out:
            return f"OpenFOAM v1912 (Debian package openfoam {out})"
    except (OSError, subprocess.CalledProcessError):
        pass
    return os.environ.get("WM_PROJECT_VERSION", "unknown")


BASHRC_CANDIDATES = ("/usr/share/openfoam/etc/bashrc", "/usr/lib/openfoam/openfoam/etc/bashrc")
_ENV = None


def foam_env():
    """The environment OpenFOAM's programs need (its etc/bashrc sourced once), cached."""
    global _ENV
    if _ENV is None:
        env = dict(os.environ)
        if "WM_PROJECT_DIR" not in env:
            for rc in BASHRC_CANDIDATES:
                if os.path.exists(rc):
                    out = subprocess.run(["bash", "-c", f". {rc} >/dev/null 2>&1; env -0"],
                                         capture_output=True, text=True).stdout
                    env = dict(item.split("=", 1) for item in out.split("\0") if "=" in item)
                    break
        _ENV = env
    return _ENV


def run_tool(case, args, log_name, n_procs=1, nice=5):
    """Run one OpenFOAM program in `case`, its output to `case/log.<log_name>`.

    With n_procs > 1 the program runs under `mpirun -np n_procs ... -parallel`.
    """
    cmd = list(args)
    if n_procs > 1:
        cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(n_procs)] + cmd + ["-parallel"]
    if nice:
        cmd = ["nice", "-n", str(nice)] + cmd
    log = os.path.join(case, f"log.{log_name}")
    with open(log, "w") as f:
        proc = subprocess.run(cmd, cwd=case, stdout=f, stderr=subprocess.STDOUT, env=foam_env())
    if proc.returncode != 0:
        tail = open(log).read()[-2000:]
        raise OpenFOAMError(f"{' '.join(args)} failed in {case} (exit {proc.returncode}); "
                            f"see {log}. Last output:\n{tail}")
    return log


_RESIDUAL = re.compile(r"Solving for (\w+), Initial residual = ([0-9.eE+-]+)")


def residual_history(log_path):
    """Initial residuals per iteration from a steady solver's log: {field: [r0, r1, ...]}."""
    hist = {}
    with open(log_path) as f:
        text = f.read()
    for block in re.split(r"\nTime = ", text)[1:]:
        seen = set()
        for name, r in _RESIDUAL.findall(block):
            if name in seen:      # later correctors of the same field: keep the first
                continue
            seen.add(name)
            hist.setdefault(name, []).append(float(r))
    return hist


def last_time(case):
    """Largest numeric time folder written in a case (serial layout)."""
    times = []
    for name in os.listdir(case):
        try:
            times.append((float(name), name))
        except ValueError:
            pass
    if not times:
        raise OpenFOAMError(f"no time folders in {case}")
    return max(times)[1]
