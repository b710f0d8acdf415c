"""The wake dataset: its sampling grid, the npz file layout and the reader.

Arrays (float32), carrier axes, half model y >= 0 (mirror for y < 0: u, w even, v odd):
  x_m (nx,), y_m (ny,), z_m (nz,)       tensor-product grid axes
  pitch_deg (n_pitch,)                   carrier pitch of each run
  u_over_v, v_over_v, w_over_v           air velocity relative to the carrier / V,
  turbulence_intensity                   sqrt(2k/3) / V; all four (n_pitch, nx, ny, nz)
  solid_mask (nx, ny, nz) bool           True where the point is not in the fluid mesh
                                         (inside the carrier's skin, or within about half
                                         a cell of it); the four fields are NaN there
  metadata                               JSON string: solver, cells, version, geometry,
                                         free stream, date, residuals
"""
import json
import os
from dataclasses import dataclass

import numpy as np

DATASET_PATH = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "data",
                            "wake_cfd.npz")
FIELDS = ("u_over_v", "v_over_v", "w_over_v", "turbulence_intensity")
# The symmetry plane itself is a mesh boundary; the y = 0 row is sampled this far off it.
Y0_OFFSET_M = 0.02


def grid_axes():
    """The sampling grid: finer near the sill and inside the hold, coarser far aft and below.

    No node lies on the floor (z = 0), the hold's side wall (2.745 m) or its ceiling
    (4.11 m), so hold points are not lost to the walls' snapped faces.
    """
    x = np.concatenate([np.arange(-60.0, -30.0, 3.0), np.arange(-30.0, -10.0, 1.5),
                        np.arange(-10.0, 4.0, 0.5), np.arange(4.0, 27.01, 1.0)])
    y = np.array([0.0, 0.35, 0.7, 1.05, 1.4, 1.75, 2.1, 2.45, 3.0, 3.5, 4.25, 5.0, 6.0, 7.0, 8.0])
    z = np.concatenate([np.arange(-40.0, -10.0, 2.5), np.arange(-10.0, -2.0, 1.0),
                        np.arange(-2.0, 0.0, 0.5),
                        np.array([0.15, 0.5, 0.9, 1.3, 1.7, 2.1, 2.5, 2.9, 3.3, 3.7, 4.0]),
                        np.array([4.5, 5.0, 5.5, 6.0, 7.0, 8.0])])
    return x, y, z


def sample_points(x, y, z):
    """Grid points in C order (x slowest), y = 0 moved just off the symmetry plane."""
    ys = np.where(y == 0.0, Y0_OFFSET_M, y)
    X, Y, Z = np.meshgrid(x, ys, z, indexing="ij")
    return np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)


@dataclass(frozen=True)
class WakeDataset:
    """The CFD wake tables (numpy arrays; see the module docstring for shapes and units)."""
    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    pitch_deg: np.ndarray
    u_over_v: np.ndarray
    v_over_v: np.ndarray
    w_over_v: np.ndarray
    turbulence_intensity: np.ndarray
    solid_mask: np.ndarray
    metadata: dict

    @property
    def speed_ratio(self):
        return np.sqrt(self.u_over_v**2 + self.v_over_v**2 + self.w_over_v**2)


def save_wake_dataset(path, x, y, z, pitch_deg, fields, solid_mask, metadata):
    f32 = lambda a: np.asarray(a, dtype=np.float32)
    np.savez_compressed(path, x_m=f32(x), y_m=f32(y), z_m=f32(z), pitch_deg=f32(pitch_deg),
                        **{k: f32(fields[k]) for k in FIELDS}, solid_mask=np.asarray(solid_mask, bool),
                        metadata=np.array(json.dumps(metadata, sort_keys=True)))
    return path


def load_wake_dataset(path=None):
    """Read the wake dataset (default: the committed `airlaunch_jax/data/wake_cfd.npz`)."""
    path = path or DATASET_PATH
    with np.load(path, allow_pickle=False) as d:
        missing = [k for k in ("x_m", "y_m", "z_m", "pitch_deg", *FIELDS, "solid_mask", "metadata")
                   if k not in d.files]
        if missing:
            raise ValueError(f"{path}: not a wake dataset, missing arrays {missing}")
        arrays = {k: d[k] for k in d.files if k != "metadata"}
        meta = json.loads(str(d["metadata"]))
    for a in arrays.values():
        a.setflags(write=False)
    return WakeDataset(metadata=meta, **arrays)
