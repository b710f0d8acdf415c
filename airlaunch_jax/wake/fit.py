"""Fit a carrier wake to flow-field tables: the user's CFD or tunnel data, or the shipped CFD set.

A table is a set of points: carrier-frame position, carrier pitch and the air velocity
relative to the carrier at that point, in carrier axes. `load_wake_table` reads one from CSV
and refuses what cannot be fitted, naming the problem; `fit_wake` fits the spline field of
`physics.wake_field` to it with optax (L-BFGS on a least-squares loss with a small curvature
penalty), holding out a random part of the points for validation and stopping when the
validation error stops falling; `save_fitted_wake` / `load_fitted_wake` keep the result in a
NumPy .npz file that a scenario names (`[aero] wake = "file.npz"`).

CSV format (one header row; lines starting with # are comments):

    x_m, y_m, z_m      carrier frame (origin at the sill, x forward along the floor, y left,
                       z up from the floor), metres
    pitch_deg          carrier pitch (angle of attack) of the solution, degrees
    u_over_v, v_over_v, w_over_v
                       air velocity relative to the carrier, carrier axes, divided by the
                       free-stream speed; or instead u_mps, v_mps, w_mps with free_stream_mps
    turbulence_intensity   optional: sqrt(2 k / 3) / V

Points with y < 0 are folded onto y > 0 (v changes sign): the flow is taken symmetric about
the hold's centre plane.
"""
import csv
import json
import math
import os
import zipfile
import sys
import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from ..physics.wake_field import FittedWake, spatial_spline

MIN_POINTS_PER_PITCH = 64
MIN_DISTINCT_PER_AXIS = 4
FORMAT = "airlaunch_jax fitted wake, version 1"


class WakeTableError(ValueError):
    """A flow-field table that cannot be used, with what is wrong with it."""


@dataclass(frozen=True)
class WakeTable:
    """Flow-field points (NumPy). points_m (n, 3), pitch_deg (n,), velocity_over_v (n, 3),
    turbulence_intensity (n,) or None; every y >= 0."""
    points_m: np.ndarray
    pitch_deg: np.ndarray
    velocity_over_v: np.ndarray
    turbulence_intensity: np.ndarray | None = None
    source: str = ""

    @property
    def n(self):
        return int(self.pitch_deg.shape[0])

    @property
    def pitches(self):
        return np.unique(self.pitch_deg)


def _fold(points, velocity):
    points, velocity = np.array(points, float), np.array(velocity, float)
    neg = points[:, 1] < 0.0
    points[neg, 1] *= -1.0
    velocity[neg, 1] *= -1.0
    return points, velocity


def check_table(table: WakeTable, where="table"):
    """Refuse non-finite values, duplicate points and too few points, naming what is wrong."""
    cols = {"x_m": table.points_m[:, 0], "y_m": table.points_m[:, 1], "z_m": table.points_m[:, 2],
            "pitch_deg": table.pitch_deg, "u_over_v": table.velocity_over_v[:, 0],
            "v_over_v": table.velocity_over_v[:, 1], "w_over_v": table.velocity_over_v[:, 2]}
    if table.turbulence_intensity is not None:
        cols["turbulence_intensity"] = table.turbulence_intensity
    for name, v in cols.items():
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise WakeTableError(f"{where}: column {name} is not finite at {bad.size} point(s), the first "
                                 f"at data row {bad[0] + 1} ({v[bad[0]]!r})")
    key = np.column_stack([table.points_m, table.pitch_deg])
    _, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
    if np.any(counts > 1):
        j = first[np.argmax(counts > 1)]
        x, y, z, p = key[j]
        raise WakeTableError(f"{where}: duplicate point x_m={x:g}, y_m={y:g}, z_m={z:g} at pitch_deg={p:g} "
                             f"({int(counts.max())} rows; after folding y < 0 onto y > 0)")
    for p in table.pitches:
        sel = table.pitch_deg == p
        if sel.sum() < MIN_POINTS_PER_PITCH:
            raise WakeTableError(f"{where}: pitch_deg={p:g} has {int(sel.sum())} points; at least "
                                 f"{MIN_POINTS_PER_PITCH} are needed to fit a field")
        for a, name in enumerate(("x_m", "y_m", "z_m")):
            distinct = np.unique(table.points_m[sel, a]).size
            if distinct < MIN_DISTINCT_PER_AXIS:
                raise WakeTableError(f"{where}: pitch_deg={p:g} has {distinct} distinct {name} value(s); "
                                     f"at least {MIN_DISTINCT_PER_AXIS} are needed")
    return table


def load_wake_table(path) -> WakeTable:
    """A WakeTable from a CSV file in the format of the module docstring, checked."""
    where = os.fspath(path)
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(line for line in fh if line.strip() and not line.lstrip().startswith("#"))]
    if not rows:
        raise WakeTableError(f"{where}: empty (no header row)")
    header = [h.strip() for h in rows[0]]
    body = rows[1:]
    need = ["x_m", "y_m", "z_m", "pitch_deg"]
    if all(c in header for c in ("u_over_v", "v_over_v", "w_over_v")):
        vel = ["u_over_v", "v_over_v", "w_over_v"]
    elif any(c in header for c in ("u_mps", "v_mps", "w_mps")):
        vel = ["u_mps", "v_mps", "w_mps", "free_stream_mps"]
    else:
        vel = ["u_over_v", "v_over_v", "w_over_v"]
    missing = [c for c in need + vel if c not in header]
    if missing:
        raise WakeTableError(f"{where}: missing column(s) {', '.join(missing)}; the header has "
                             f"{', '.join(header) or 'nothing'}")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise WakeTableError(f"{where}: column(s) {', '.join(dup)} appear more than once")
    wanted = need + vel + (["turbulence_intensity"] if "turbulence_intensity" in header else [])
    data = {}
    for c in wanted:
        j = header.index(c)
        vals = np.empty(len(body))
        for r, row in enumerate(body):
            try:
                vals[r] = float(row[j])
            except (ValueError, IndexError):
                got = row[j] if j < len(row) else "nothing"
                raise WakeTableError(f"{where}: data row {r + 1}, column {c}: expected a number, got "
                                     f"{got!r}") from None
        data[c] = vals
    if "u_mps" in data:
        v = data["free_stream_mps"]
        bad = np.flatnonzero(~(v > 0.0))
        if bad.size:
            raise WakeTableError(f"{where}: column free_stream_mps must be > 0; data row {bad[0] + 1} has "
                                 f"{v[bad[0]]!r}")
        velocity = np.column_stack([data["u_mps"], data["v_mps"], data["w_mps"]]) / v[:, None]
    else:
        velocity = np.column_stack([data["u_over_v"], data["v_over_v"], data["w_over_v"]])
    points = np.column_stack([data["x_m"], data["y_m"], data["z_m"]])
    points, velocity = _fold(points, velocity)
    table = WakeTable(points, data["pitch_deg"], velocity, data.get("turbulence_intensity"), source=where)
    return check_table(table, where)


def table_from_grid(x_m, y_m, z_m, pitch_deg, u, v, w, solid=None, turbulence=None, source=""):
    """A WakeTable from gridded fields of shape (n_pitch, nx, ny, nz), leaving out solid cells."""
    X, Y, Z = np.meshgrid(x_m, y_m, z_m, indexing="ij")
    pts, vel, pit, ti = [], [], [], []
    for k, p in enumerate(pitch_deg):
        keep = np.ones(X.shape, bool) if solid is None else ~np.asarray(solid, bool).reshape(X.shape)
        pts.append(np.column_stack([X[keep], Y[keep], Z[keep]]))
        vel.append(np.column_stack([u[k][keep], v[k][keep], w[k][keep]]))
        pit.append(np.full(int(keep.sum()), float(p)))
        if turbulence is not None:
            ti.append(turbulence[k][keep])
    points, velocity = _fold(np.concatenate(pts), np.concatenate(vel))
    return check_table(WakeTable(points, np.concatenate(pit), velocity,
                                 np.concatenate(ti) if turbulence is not None else None, source), source or "grid")


def table_from_dataset(path, pitches=None):
    """A WakeTable from a gridded CFD dataset .npz (arrays x_m, y_m, z_m, pitch_deg,
    u_over_v, v_over_v, w_over_v, optionally turbulence_intensity and solid_mask), solid cells
    left out; `pitches` keeps only those angles."""
    where = os.fspath(path)
    with np.load(path, allow_pickle=False) as z:
        missing = [k for k in ("x_m", "y_m", "z_m", "pitch_deg", "u_over_v", "v_over_v", "w_over_v")
                   if k not in z.files]
        if missing:
            raise WakeTableError(f"{where}: missing array(s) {', '.join(missing)}")
        d = {k: np.asarray(z[k]) for k in z.files if k != "meta"}
    p = np.asarray(d["pitch_deg"], float)
    keep = np.ones(p.size, bool) if pitches is None else np.isin(p, np.asarray(pitches, float))
    solid = d.get("solid_mask")
    if solid is not None and solid.ndim == 4:      # a mask per angle: the union is left out
        solid = np.any(solid[keep], axis=0)
    ti = d.get("turbulence_intensity")
    return table_from_grid(d["x_m"], d["y_m"], d["z_m"], p[keep], d["u_over_v"][keep], d["v_over_v"][keep],
                           d["w_over_v"][keep], solid, None if ti is None else ti[keep], source=where)


def load_table_file(path):
    """A WakeTable from a CSV table or a gridded dataset .npz, by the file's extension."""
    if os.fspath(path).lower().endswith(".npz"):
        return table_from_dataset(path)
    return load_wake_table(path)


# ----------------------------------------------------------------------------- fitting

@dataclass(frozen=True)
class FitReport:
    """How a fit went: RMS errors of |F_fit - F| over the training and validation points (in
    units of the free-stream speed), the steps taken and why it stopped."""
    train_rms: float
    validation_rms: float
    validation_rms_by_pitch: dict
    steps: int
    stopped: str
    n_train: int
    n_validation: int
    n_coefficients: int
    seconds: float

    def as_dict(self):
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def _node_coordinate_np(x, o, h, hn, lo, hi, w):
    sp = lambda u: np.logaddexp(0.0, u)
    d = lambda u: sp((u - lo) / w) - sp((u - hi) / w)
    return (x - o) / h + (1.0 / hn - 1.0 / h) * w * (d(x) - d(o))


def _grid(table, spacing_m, near):
    """Origin, far spacing, stretch (4, 3), node counts and the data's box. near: None, or
    (spacing (3,), lower corner (3,), upper corner (3,)) of a box of finer nodes."""
    lo = table.points_m.min(axis=0)
    hi = table.points_m.max(axis=0)
    lo[1] = 0.0
    spacing = np.asarray(spacing_m, float)
    if near is None:
        stretch = np.stack([spacing, -np.ones(3), np.ones(3), np.ones(3)])
    else:
        hn, nlo, nhi = (np.asarray(v, float) for v in near)
        nlo = nlo.copy()
        nlo[1] = -nhi[1]                 # the y box is symmetric about the centre plane
        stretch = np.stack([hn, nlo, nhi, 0.5 * spacing])
    origin = np.zeros(3)
    n = np.zeros(3, int)
    for a in range(3):
        args = (spacing[a], *stretch[:, a])
        if a == 1:
            o = 0.0
        else:                            # node coordinate 1.5 at the data's lower edge
            o_lo, o_hi = lo[a] - 10.0 * spacing[a], lo[a]
            for _ in range(100):
                mid = 0.5 * (o_lo + o_hi)
                o_lo, o_hi = (mid, o_hi) if _node_coordinate_np(lo[a], mid, *args) > 1.5 else (o_lo, mid)
            o = 0.5 * (o_lo + o_hi)
        origin[a] = o
        n[a] = int(np.ceil(_node_coordinate_np(hi[a], o, *args))) + 3
    return origin, spacing, stretch, n, lo, hi


def _curvature(coef):
    """Sum of squared second differences of the coefficients along x, y and z."""
    total = 0.0
    for axis in (1, 2, 3):
        d2 = jnp.diff(coef, n=2, axis=axis)
        total = total + jnp.sum(d2 * d2)
    return total


def fit_wake(table: WakeTable, spacing_m=(2.0, 1.0, 1.0), near=None, blend_m=1.0, validation_fraction=0.2,
             smoothing=1e-2, max_steps=400, patience=25, check_every=5, seed=0, progress=True, name=""):
    """Fit the spline field to a table; returns (FittedWake, FitReport). The fit runs in
    float64 whatever the default; the FittedWake comes back in the default float type.

    spacing_m: node spacing along x, y, z (m). near: optional (spacing, lower corner, upper
    corner) of a box with finer nodes (the hold and the shear layers behind it), joined
    smoothly to spacing_m (`wake_field.node_coordinate`). blend_m: width of the band inside
    the data's box where the fit blends to the free stream (m; keep it narrow where a face of
    the box lies inside the carrier, as the hold's forward end does in the CFD set). smoothing: weight of the curvature penalty relative to the mean
    squared error. Training stops after max_steps L-BFGS steps, or when the validation RMS
    has not improved for `patience` steps; the coefficients with the best validation RMS
    are kept."""
    dt = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
    with jax.enable_x64(True):
        wake, report = _fit(table, spacing_m, near, blend_m, validation_fraction, smoothing, max_steps,
                            patience, check_every, seed, progress, name)
        arrays = {k: np.asarray(getattr(wake, k)) for k in ("coefficients", "pitch_deg", "origin_m", "spacing_m",
                                                             "stretch", "box_lo_m", "box_hi_m", "blend_m")}
    return FittedWake(**{k: jnp.asarray(v, dt) for k, v in arrays.items()}, name=wake.name), report


def _fit(table, spacing_m, near, blend_m, validation_fraction, smoothing, max_steps, patience, check_every, seed,
         progress, name):
    import optax

    check_table(table)
    if not 0.0 < validation_fraction < 0.9:
        raise WakeTableError(f"validation_fraction = {validation_fraction!r}: expected a number in (0, 0.9)")
    if any(not (s > 0.0) for s in spacing_m):
        raise WakeTableError(f"spacing_m = {spacing_m!r}: expected three positive spacings")
    origin, spacing, stretch, n, lo, hi = _grid(table, spacing_m, near)
    if n.prod() * table.pitches.size > 5e7:
        raise WakeTableError(f"spacing_m = {spacing_m!r} gives {int(n.prod())} nodes per angle; use coarser spacing")
    blend = float(blend_m)
    if not blend > 0.0:
        raise WakeTableError(f"blend_m = {blend_m!r}: expected a width > 0 (m)")
    pitches = table.pitches
    pidx = np.searchsorted(pitches, table.pitch_deg)
    rng = np.random.default_rng(seed)
    is_val = rng.random(table.n) < validation_fraction
    dt = jnp.float64
    pts = jnp.asarray(table.points_m, dt)
    f_data = jnp.asarray(table.velocity_over_v, dt)
    pid = jnp.asarray(pidx, jnp.int32)
    tr, va = np.flatnonzero(~is_val), np.flatnonzero(is_val)
    org, spc, stc = jnp.asarray(origin, dt), jnp.asarray(spacing, dt), jnp.asarray(stretch, dt)
    # start from the free stream of each angle: F = (-cos a, 0, sin a)
    a = np.deg2rad(pitches)
    start = np.zeros((pitches.size, *n, 3))
    start[..., 0] = -np.cos(a)[:, None, None, None]
    start[..., 2] = np.sin(a)[:, None, None, None]
    coef0 = jnp.asarray(start, dt)

    def residual(coef, rows):
        f = spatial_spline(coef, pts[rows], org, spc, stc, sets=pid[rows])   # each point's own angle
        return f - f_data[rows]

    def loss(coef):
        r = residual(coef, tr)
        return jnp.mean(jnp.sum(r * r, axis=-1)) + smoothing * _curvature(coef) / coef[..., 0].size

    def rms(coef, rows):
        r = residual(coef, rows)
        return jnp.sqrt(jnp.mean(jnp.sum(r * r, axis=-1)))

    opt = optax.lbfgs()
    value_and_grad = optax.value_and_grad_from_state(loss)

    @jax.jit
    def step(coef, state):
        value, grad = value_and_grad(coef, state=state)
        updates, state = opt.update(grad, state, coef, value=value, grad=grad, value_fn=loss)
        return optax.apply_updates(coef, updates), state, value

    rms_val = jax.jit(lambda c: rms(c, va))
    coef, state = coef0, opt.init(coef0)
    best, best_val, best_step, stopped = coef0, float(rms_val(coef0)), 0, f"max_steps ({max_steps})"
    t0 = time.perf_counter()
    k = 0
    for k in range(1, max_steps + 1):
        coef, state, value = step(coef, state)
        if k % check_every == 0 or k == max_steps:
            v = float(rms_val(coef))
            if not math.isfinite(v):
                stopped = f"validation error not finite at step {k}"
                break
            if v < best_val:
                best, best_val, best_step = coef, v, k
            if progress:
                sys.stderr.write(f"fit-wake: step {k}, loss {float(value):.3e}, validation RMS {v:.4f} V "
                                 f"(best {best_val:.4f} at {best_step})\n")
            if k - best_step >= patience:
                stopped = f"early stop: no validation gain for {patience} steps"
                break
    by_pitch = {}
    for j, p in enumerate(pitches):
        rows = va[pidx[va] == j]
        by_pitch[float(p)] = float(rms(best, rows)) if rows.size else float("nan")
    wake = FittedWake(best, jnp.asarray(pitches, dt), org, spc, stc, jnp.asarray(lo, dt), jnp.asarray(hi, dt),
                      jnp.asarray(blend, dt), name=name)
    report = FitReport(train_rms=float(rms(best, tr)), validation_rms=best_val, validation_rms_by_pitch=by_pitch,
                       steps=k, stopped=stopped, n_train=int(tr.size), n_validation=int(va.size),
                       n_coefficients=int(np.prod(best.shape)), seconds=time.perf_counter() - t0)
    return wake, report


# ----------------------------------------------------------------------------- files

def save_fitted_wake(wake: FittedWake, path, report: FitReport | None = None, source=""):
    """Write a fitted wake as .npz (float32 coefficients, the grid, and the fit's report)."""
    meta = {"format": FORMAT, "source": source, "report": report.as_dict() if report else None}
    # the name a scenario refers to it by is given when it is loaded, not stored
    np.savez_compressed(path, coefficients=np.asarray(wake.coefficients, np.float32),
                        pitch_deg=np.asarray(wake.pitch_deg, float), origin_m=np.asarray(wake.origin_m, float),
                        spacing_m=np.asarray(wake.spacing_m, float), stretch=np.asarray(wake.stretch, float),
                        box_lo_m=np.asarray(wake.box_lo_m, float),
                        box_hi_m=np.asarray(wake.box_hi_m, float), blend_m=np.asarray(wake.blend_m, float),
                        meta=np.asarray(json.dumps(meta)))


def load_fitted_wake(path, dtype=None, name=None) -> FittedWake:
    """A FittedWake from a file written by `save_fitted_wake`; `name` (default: the path) is
    what a scenario file written with it names."""
    where = os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if meta.get("format") != FORMAT:
                raise WakeTableError(f"{where}: not a fitted wake of this package (format {meta.get('format')!r})")
            arrays = {k: np.asarray(z[k]) for k in ("coefficients", "pitch_deg", "origin_m", "spacing_m", "stretch",
                                                     "box_lo_m", "box_hi_m", "blend_m")}
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as e:
        if isinstance(e, WakeTableError):
            raise
        raise WakeTableError(f"{where}: cannot read a fitted wake ({type(e).__name__}: {e})") from None
    _check_arrays(where, arrays)
    dt = dtype or (jnp.float64 if jax.config.jax_enable_x64 else jnp.float32)
    return FittedWake(**{k: jnp.asarray(v, dt) for k, v in arrays.items()}, name=where if name is None else name)


# the shape of each array of a fitted wake: "P" the number of pitch angles, "." any size >= 4
_SHAPES = {"coefficients": ("P", ".", ".", ".", 3), "pitch_deg": ("P",), "origin_m": (3,), "spacing_m": (3,),
           "stretch": (4, 3), "box_lo_m": (3,), "box_hi_m": (3,), "blend_m": ()}


def _check_arrays(where, arrays):
    """Each array of a fitted wake finite, numeric and of its shape, the pitch angles increasing:
    a file that is not is refused by the array's name, before any of it reaches a flight."""
    n_pitch = None
    for key, want in _SHAPES.items():
        a = arrays[key]
        if not np.issubdtype(a.dtype, np.number) or not np.all(np.isfinite(a)):
            raise WakeTableError(f"{where}: {key} holds {a.dtype} values, not all finite numbers")
        ok = a.ndim == len(want)
        for size, w in zip(a.shape, want):
            if w == "P":
                n_pitch = size if n_pitch is None else n_pitch
                ok &= size == n_pitch and size >= 1
            elif w == ".":
                ok &= size >= 4
            else:
                ok &= size == w
        if not ok:
            shown = tuple("n_pitch" if w == "P" else ">=4" if w == "." else w for w in want)
            raise WakeTableError(f"{where}: {key} has shape {a.shape}; expected {shown}")
    if np.any(np.diff(arrays["pitch_deg"]) <= 0):
        raise WakeTableError(f"{where}: pitch_deg = {arrays['pitch_deg'].tolist()} must increase")


def fitted_wake_meta(path):
    with np.load(path, allow_pickle=False) as z:
        return json.loads(str(z["meta"]))


SHIPPED_FIT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data",
                           "wake_cfd_fit.npz")


def shipped_wake(dtype=None) -> FittedWake:
    """The wake fitted to the shipped OpenFOAM solutions (`airlaunch fit-wake` on the CFD set)."""
    return load_fitted_wake(SHIPPED_FIT, dtype, name="cfd")
