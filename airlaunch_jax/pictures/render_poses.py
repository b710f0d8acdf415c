"""Poses to draw from a finished trajectory: vehicle, nozzle, canopy and riser, frame by frame.

Presentation only (numpy, no JAX tracing, no drawing library). Both the 2-D animation
(`animation2d`) and the 3-D renderer (`render3d`) draw from these, so the two pictures show
the same poses. The trajectory stores the canopy's aerodynamic centre but not its attitude;
the drawn canopy is turned so that its axis points along the riser, from the canopy to the
nozzle, which is where the riser's pull holds it (the simulator's canopy axis lags it by a
few degrees at most while the riser is taut). With the tension model (`ChuteModel.SIMPLE`)
there is no canopy state and none is drawn.
"""
import math
from dataclasses import dataclass

import numpy as np

from ..physics import parachute, vehicle_body


def _f(x):
    return float(np.asarray(x))


def rotations(quaternions):
    """Body-to-carrier rotation matrices of scalar-first unit quaternions, shape (n, 3, 3)."""
    q = np.asarray(quaternions, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = (q[..., i] for i in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


def carrier_to_world(pitch_deg):
    th = math.radians(pitch_deg)
    c, s = math.cos(th), math.sin(th)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def quat_from_x_axis(axis):
    """Unit quaternion (scalar first) turning body x onto `axis` by the shortest rotation, (n, 4)."""
    a = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    ex = np.array([1.0, 0.0, 0.0])
    w = 1.0 + a @ ex
    v = np.cross(np.broadcast_to(ex, a.shape), a)
    q = np.concatenate([w[..., None], v], axis=-1)
    flipped = w < 1e-9                         # axis = -x: half turn about z
    q[flipped] = [0.0, 0.0, 0.0, 1.0]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


@dataclass(frozen=True)
class Poses:
    """Drawn poses at the chosen frames, carrier axes (m), shape (n, ...)."""
    t_s: np.ndarray                  # (n,)
    vehicle_position_m: np.ndarray   # (n, 3) CG
    vehicle_quaternion: np.ndarray   # (n, 4) body to carrier
    nozzle_m: np.ndarray             # (n, 3)
    canopy_position_m: np.ndarray    # (n, 3) aerodynamic centre; NaN without a canopy state
    canopy_quaternion: np.ndarray    # (n, 4) body x along the riser, toward the nozzle
    confluence_m: np.ndarray         # (n, 3) riser's end at the canopy
    pitch_deg: np.ndarray            # (n,)
    has_canopy: bool


def frame_indices(trajectory, fps):
    """Sample indices that play the trajectory in real time at `fps` frames per second."""
    t = np.asarray(trajectory.t_s, dtype=float)
    step = max(1, int(round(1.0 / (fps * (t[1] - t[0]))))) if t.size > 1 else 1
    return np.arange(0, t.size, step)


def poses(trajectory, scenario, indices):
    """The drawn poses at the trajectory's samples `indices`."""
    idx = np.asarray(indices)
    pos = np.asarray(trajectory.vehicle_position_m, dtype=float)[idx]
    quat = np.asarray(trajectory.vehicle_quaternion, dtype=float)[idx]
    rot = rotations(quat)
    nozzle = pos + rot[:, :, 0] * _f(vehicle_body.nozzle_x(scenario.vehicle))
    canopy = np.asarray(trajectory.chute_position_m, dtype=float)[idx]
    has = scenario.chute is not None and bool(np.all(np.isfinite(canopy)))
    if has:
        q_c = quat_from_x_axis(nozzle - canopy)
        conf = canopy + rotations(q_c)[:, :, 0] * _f(parachute.line_length(scenario.chute))
    else:
        q_c = np.tile([1.0, 0.0, 0.0, 0.0], (idx.size, 1))
        conf = np.full_like(nozzle, np.nan)
    return Poses(np.asarray(trajectory.t_s, dtype=float)[idx], pos, quat, nozzle, canopy, q_c, conf,
                 np.asarray(trajectory.pitch_deg, dtype=float)[idx], has)
