"""Mesh, solve and sample the carrier wake at several pitch angles; write the dataset.

One mesh serves every angle (the geometry is fixed in carrier axes; only the far-field
direction changes). Each angle starts from the converged field of the nearest angle
already solved, which roughly halves the iterations.
"""
import datetime
import json
import os
import re
import shutil
import time

import numpy as np

from .case import (FreeStream, mesh_settings, validate_free_stream, write_flow_case, write_mesh_case,
                   check_pitch)
from .dataset import FIELDS, grid_axes, sample_points, save_wake_dataset
from .geometry import CarrierGeometry, validate_geometry
from .openfoam import OpenFOAMError, last_time, openfoam_version, require_openfoam, residual_history, run_tool

DEFAULT_ANGLES_DEG = (2.0, 3.0, 5.0, 6.5, 8.0)
TOOLS = ("blockMesh", "snappyHexMesh", "simpleFoam", "decomposePar", "reconstructPar", "postProcess")


def _say(progress, text):
    if progress:
        print(text, flush=True)


def build_mesh(out_dir, geometry=None, mesh="production", n_procs=2, progress=True, resume=False):
    """blockMesh + snappyHexMesh in out_dir/mesh_<name>; returns (case, cell count, seconds)."""
    m = mesh_settings(mesh)
    case = os.path.join(out_dir, f"mesh_{m.name}")
    done = os.path.join(case, "mesh_seconds.txt")
    if resume and os.path.exists(done):
        _say(progress, f"[{m.name}] reusing the mesh in {case}")
        return case, cell_count(case), float(open(done).read())
    t0 = time.time()
    write_mesh_case(case, geometry, m, n_procs)
    _say(progress, f"[{m.name}] blockMesh + snappyHexMesh in {case}")
    run_tool(case, ["blockMesh"], "blockMesh")
    run_tool(case, ["snappyHexMesh", "-overwrite"], "snappyHexMesh")
    run_tool(case, ["checkMesh"], "checkMesh")
    n = cell_count(case)
    dt = time.time() - t0
    with open(done, "w") as f:
        f.write(f"{dt:.1f}\n")
    _say(progress, f"[{m.name}] {n} cells in {dt:.0f} s")
    return case, n, dt


def cell_count(case):
    with open(os.path.join(case, "constant", "polyMesh", "owner")) as f:
        head = f.read(2000)
    m = re.search(r"nCells:\s*(\d+)", head)
    if m is None:
        raise OpenFOAMError(f"cannot read the cell count of {case}")
    return int(m.group(1))


def _splice_internal(new_text, old_text):
    """Put old_text's internalField (a converged field) into new_text (fresh boundary values)."""
    a = old_text.index("internalField")
    b = old_text.index("boundaryField")
    c = new_text.index("internalField")
    d = new_text.index("boundaryField")
    return new_text[:c] + old_text[a:b] + new_text[d:]


def solve_angle(out_dir, mesh_case, pitch_deg, free_stream=None, n_iter=300, n_procs=2,
                init_from=None, points=(), progress=True, tag="", resume=False):
    """One pitch angle: copy the mesh, write the case, run simpleFoam, sample the grid."""
    pitch = check_pitch(pitch_deg)
    case = os.path.join(out_dir, f"pitch_{pitch:g}{tag}")
    info_path = os.path.join(case, "run_info.json")
    if resume and os.path.exists(info_path):
        _say(progress, f"[pitch {pitch:g} deg{tag}] reusing the finished run in {case}")
        with open(info_path) as f:
            return case, json.load(f)
    if os.path.exists(case):
        shutil.rmtree(case)
    write_flow_case(case, pitch, free_stream, n_iter, n_procs, points)
    shutil.copytree(os.path.join(mesh_case, "constant", "polyMesh"),
                    os.path.join(case, "constant", "polyMesh"))
    if init_from is not None:
        t = last_time(init_from)
        for name in ("U", "p", "k", "omega", "nut"):
            with open(os.path.join(init_from, t, name)) as f:
                old = f.read()
            path = os.path.join(case, "0", name)
            with open(path) as f:
                new = f.read()
            with open(path, "w") as f:
                f.write(_splice_internal(new, old))
    t0 = time.time()
    _say(progress, f"[pitch {pitch:g} deg{tag}] simpleFoam, up to {n_iter} iterations, {n_procs} processes"
         + (f", started from {os.path.basename(init_from)}" if init_from else ""))
    if n_procs > 1:
        run_tool(case, ["decomposePar", "-force"], "decomposePar")
    run_tool(case, ["simpleFoam"], "simpleFoam", n_procs=n_procs)
    if n_procs > 1:
        run_tool(case, ["reconstructPar", "-latestTime"], "reconstructPar")
    solve_s = time.time() - t0
    hist = residual_history(os.path.join(case, "log.simpleFoam"))
    run_tool(case, ["postProcess", "-func", "sampleWake", "-latestTime"], "sample")
    info = {"pitch_deg": pitch, "case": case, "iterations": len(hist.get("Ux", [])),
            "solve_s": round(solve_s, 1),
            "final_residuals": {k: v[-1] for k, v in hist.items()},
            "max_residuals_last_100": {k: max(v[-100:]) for k, v in hist.items()}}
    _say(progress, f"[pitch {pitch:g} deg{tag}] {info['iterations']} iterations in {solve_s:.0f} s; "
         "final residuals " + ", ".join(f"{k} {v:.1e}" for k, v in info["final_residuals"].items()))
    with open(info_path, "w") as f:
        json.dump(info, f, indent=1)
    return case, info


def read_samples(case, points, speed_mps):
    """The sampled fields on the grid: dict of (n_points,) arrays (NaN where not found) + found mask."""
    t = last_time(case)
    folder = os.path.join(case, "postProcessing", "sampleWake", t)
    u = np.loadtxt(os.path.join(folder, "wake_U.xy"), ndmin=2)
    k = np.loadtxt(os.path.join(folder, "wake_k.xy"), ndmin=2)
    key = lambda xyz: tuple(np.round(np.asarray(xyz) * 100).astype(np.int64))
    index = {key(p): i for i, p in enumerate(points)}
    n = len(points)
    out = {name: np.full(n, np.nan) for name in FIELDS}
    found = np.zeros(n, bool)
    for row in u:
        i = index.get(key(row[:3]))
        if i is None:
            raise OpenFOAMError(f"sampled point {row[:3]} is not on the grid")
        found[i] = True
        out["u_over_v"][i], out["v_over_v"][i], out["w_over_v"][i] = row[3:6] / speed_mps
    for row in k:
        i = index[key(row[:3])]
        out["turbulence_intensity"][i] = np.sqrt(2.0 * max(row[3], 0.0) / 3.0) / speed_mps
    return out, found


def run_wake_cfd(out_dir, angles_deg=DEFAULT_ANGLES_DEG, mesh="production", n_procs=2, progress=True,
                 geometry=None, free_stream=None, n_iter=300, n_iter_from_neighbour=150,
                 dataset_path=None, resume=False):
    """Mesh, solve every angle, sample, and write the npz dataset (returned path).

    The first angle (the one nearest 5 deg) runs up to `n_iter` SIMPLE iterations from
    the free stream; each other angle up to `n_iter_from_neighbour` from its nearest
    solved neighbour. With resume=True a mesh or an angle already finished in out_dir is
    reused. Needs OpenFOAM (v1912, the Debian/Ubuntu `openfoam` package); case folders go
    under out_dir, the dataset to dataset_path (default out_dir/wake_cfd.npz).
    """
    require_openfoam(TOOLS)
    g = validate_geometry(geometry or CarrierGeometry())
    fs = validate_free_stream(free_stream or FreeStream())
    angles = sorted(check_pitch(a) for a in angles_deg)
    if not angles:
        raise ValueError("angles_deg is empty: give at least one pitch angle in [-5, 15] deg")
    if not (isinstance(n_procs, int) and 1 <= n_procs <= 64):
        raise ValueError(f"n_procs = {n_procs!r} is outside its allowed range [1, 64]")
    os.makedirs(out_dir, exist_ok=True)
    m = mesh_settings(mesh)
    for name, v in (("n_iter", n_iter), ("n_iter_from_neighbour", n_iter_from_neighbour)):
        if not (isinstance(v, int) and 1 <= v <= 100000):
            raise ValueError(f"{name} = {v!r} is outside its allowed range [1, 100000]")
    mesh_case, n_cells, mesh_s = build_mesh(out_dir, g, m, n_procs, progress, resume)
    x, y, z = grid_axes()
    pts = sample_points(x, y, z)
    # solve outward from the middle angle, each from its solved neighbour
    mid = min(angles, key=lambda a: abs(a - 5.0))
    order = [mid] + sorted((a for a in angles if a != mid), key=lambda a: (abs(a - mid), a))
    solved, runs = {}, {}
    for a in order:
        near = min(solved, key=lambda b: abs(b - a)) if solved else None
        case, info = solve_angle(out_dir, mesh_case, a, fs, n_iter if near is None else n_iter_from_neighbour,
                                 n_procs, init_from=solved.get(near), points=pts, progress=progress,
                                 resume=resume)
        solved[a], runs[a] = case, info
    shape = (len(x), len(y), len(z))
    fields = {name: np.empty((len(angles),) + shape) for name in FIELDS}
    mask = None
    for i, a in enumerate(angles):
        vals, found = read_samples(solved[a], pts, fs.speed_mps)
        for name in FIELDS:
            fields[name][i] = vals[name].reshape(shape)
        solid = ~found.reshape(shape)
        mask = solid if mask is None else (mask | solid)
    for name in FIELDS:
        fields[name][:, mask] = np.nan
    meta = {
        "solver": "simpleFoam (steady incompressible RANS, SIMPLEC), k-omega SST (Menter 1994), "
                  "wall functions (nutkWallFunction, omegaWallFunction)",
        "openfoam_version": openfoam_version(),
        "mesh": {"name": m.name, "cells": n_cells, "background_cell_m": m.background_cell_m,
                 "boxes": [list(b) for b in m.boxes], "surface_levels": dict(m.surface_levels),
                 "mesher": "blockMesh + snappyHexMesh", "mesh_s": round(mesh_s, 1)},
        "geometry": json.loads(g.to_json()),
        "free_stream": {"speed_mps": fs.speed_mps, "density_kgpm3": fs.density_kgpm3,
                        "temperature_k": fs.temperature_k, "viscosity_pas": fs.viscosity_pas,
                        "nu_m2ps": fs.nu_m2ps, "mach": round(fs.mach, 4),
                        "turbulence_intensity": fs.turbulence_intensity,
                        "direction": "U = V (-cos a, 0, sin a) in carrier axes at carrier pitch a"},
        "runs": [runs[a] | {"case": os.path.basename(runs[a]["case"])} for a in angles],
        "frame": "carrier axes: origin at the sill, x forward along the floor, y left, z up; half model y >= 0",
        "y0_sampled_at_m": 0.02,
        "date": datetime.date.today().isoformat(),
    }
    path = dataset_path or os.path.join(out_dir, "wake_cfd.npz")
    save_wake_dataset(path, x, y, z, angles, fields, mask, meta)
    with open(os.path.join(out_dir, "runs.json"), "w") as f:
        json.dump(meta, f, indent=1)
    _say(progress, f"wrote {path} ({os.path.getsize(path) / 1e6:.2f} MB)")
    return path
