"""A fitted carrier wake: a smooth field of the air velocity, fitted to CFD or tunnel tables.

The field is a tensor-product uniform cubic B-spline in carrier-frame position (de Boor, A
Practical Guide to Splines, 1978, ch. IX) for each tabulated carrier pitch, joined across
pitch by the natural cubic spline through the angles. It gives F, the air velocity relative
to the carrier divided by the free-stream speed V, in carrier axes. The flow is symmetric
about the hold's centre plane y = 0: the coefficients are stored for y >= 0 and extended
evenly (u, w) and oddly (v), so the field is C2 across the plane.

Why a spline: in the inner loop each point costs 64 coefficient reads and about 250
multiply-adds per tabulated angle, C2 in position (so the air loads' gradients are
continuous), and its coefficients enter linearly, so the fit is a least-squares problem; a
small network of similar accuracy costs tens of times more per point.

Inside the fitted box the air velocity is V F + r (gust + downwash), with r = |F| the local
speed ratio: the atmospheric gust and the wing's vortex-pair downwash (`wake.vortex_downwash`,
not in a fuselage-only flow solution) are shielded like the free stream they ride on, as in
the analytic wake. Over a band of `blend_m` inside the box's faces the field blends, with a
C2 step, to the free stream plus gust plus downwash, which is what it gives outside.
"""
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp

from . import frames


def _leaf(doc):
    return field(metadata=dict(doc=doc))


@dataclass(frozen=True)
class FittedWake:
    """Spline coefficients and their grid (every field an array leaf, so vmap and grad reach
    them). Shapes: coefficients (n_pitch, nx, ny, nz, 3), pitch_deg (n_pitch,), increasing.
    Nodes are uniform in a stretched coordinate (`node_coordinate`): spacing_m far out,
    stretch[0] inside the box stretch[1]..stretch[2], joined smoothly over stretch[3]; node 0
    of axis a at origin_m[a] (y nodes from the centre plane, y = 0, up)."""
    coefficients: jax.Array = _leaf("B-spline coefficients of F = u / V, carrier axes")
    pitch_deg: jax.Array = _leaf("carrier pitch of each coefficient set (deg), increasing")
    origin_m: jax.Array = _leaf("carrier-frame position of node (0, 0, 0) (m); origin_m[1] = 0")
    spacing_m: jax.Array = _leaf("node spacing along x, y, z far from the stretch box (m)")
    stretch: jax.Array = _leaf("(4, 3): node spacing in the stretch box, its lower and upper corner, "
                               "the width of the change (m)")
    box_lo_m: jax.Array = _leaf("lower corner of the fitted box (m)")
    box_hi_m: jax.Array = _leaf("upper corner of the fitted box (m); the box spans -hi..hi in y")
    blend_m: jax.Array = _leaf("width of the band inside the box's faces where the fit blends out (m)")
    name: str = field(default="", metadata=dict(doc="where it came from: a file, or 'cfd' (static)"))


jax.tree_util.register_dataclass(FittedWake, data_fields=[
    "coefficients", "pitch_deg", "origin_m", "spacing_m", "stretch", "box_lo_m", "box_hi_m", "blend_m"],
    meta_fields=["name"])


def bspline_weights(f):
    """Uniform cubic B-spline basis at fraction f in [0, 1) of a knot interval, shape (..., 4)."""
    g = 1.0 - f
    return jnp.stack([g * g * g, 3.0 * f * f * f - 6.0 * f * f + 4.0,
                      -3.0 * f * f * f + 3.0 * f * f + 3.0 * f + 1.0, f * f * f], axis=-1) / 6.0


def _axis(t, lo, hi):
    """First of the four nodes and the fraction for spline coordinate t (node units), the cell
    clamped to [lo, hi] so that the four nodes exist: beyond the grid the last cubic continues."""
    i = jnp.clip(jnp.floor(t), lo, hi)
    return i.astype(jnp.int32) - 1, t - i


def natural_spline_weights(nodes, x):
    """Weights w_j(x) with s(x) = sum_j w_j s_j for the natural cubic spline through (nodes_j,
    s_j), shape (..., n). Constant beyond the end nodes (x is clamped). n >= 2; n = 2 is linear."""
    n = nodes.shape[0]
    if n == 1:
        return jnp.ones(jnp.shape(x) + (1,), nodes.dtype)
    x = jnp.clip(x, nodes[0], nodes[-1])
    if n == 2:
        t = (x - nodes[0]) / (nodes[1] - nodes[0])
        return jnp.stack([1.0 - t, t], axis=-1)
    h = jnp.diff(nodes)
    # second derivatives M = S y, from the tridiagonal system of the natural spline
    a = jnp.zeros((n, n)).at[0, 0].set(1.0).at[-1, -1].set(1.0)
    r = jnp.zeros((n, n))
    k = jnp.arange(1, n - 1)
    a = a.at[k, k - 1].set(h[:-1] / 6.0).at[k, k].set((h[:-1] + h[1:]) / 3.0).at[k, k + 1].set(h[1:] / 6.0)
    r = r.at[k, k - 1].set(1.0 / h[:-1]).at[k, k].set(-1.0 / h[:-1] - 1.0 / h[1:]).at[k, k + 1].set(1.0 / h[1:])
    s = jnp.linalg.solve(a, r)
    i = jnp.clip(jnp.searchsorted(nodes, x, side="right") - 1, 0, n - 2)
    hi = h[i]
    t = (x - nodes[i]) / hi
    eye = jnp.eye(n)
    e0, e1 = eye[i], eye[i + 1]
    c = ((1.0 - t) ** 3 - (1.0 - t)) * hi * hi / 6.0
    d = (t ** 3 - t) * hi * hi / 6.0
    return (1.0 - t)[..., None] * e0 + t[..., None] * e1 + c[..., None] * s[i] + d[..., None] * s[i + 1]


def uniform_stretch(spacing_m):
    """The stretch of a uniform grid: the same spacing inside the box as outside."""
    h = jnp.asarray(spacing_m)
    return jnp.stack([h, -jnp.ones_like(h), jnp.ones_like(h), jnp.ones_like(h)])


def softplus(u):
    """log(1 + e^u) as max(u, 0) + log1p(e^-|u|): the same function as logaddexp(0, u),
    without overflow, in one exp and one log1p (logaddexp's general form costs more). -|u| is
    written as a select whose branch at u = 0 is u, so that every derivative there is the
    softplus's own (the slope 1/2; abs and max would give 0)."""
    m = jnp.where(u > 0.0, -u, u)
    return jnp.where(u > 0.0, u, 0.0) + jnp.log1p(jnp.exp(m))


def node_coordinate(x, origin_m, spacing_m, stretch):
    """Position along each axis in node units, (..., 3): a C-infinity monotone map whose slope
    is 1/spacing far out and 1/stretch[0] inside [stretch[1], stretch[2]],
        t = (x - o)/h + (1/h_n - 1/h) w [D(x) - D(o)],  D(x) = sp((x - lo)/w) - sp((x - hi)/w),
    sp the softplus. With o = 0 and lo = -hi (the y axis) it is odd in x."""
    h_n, lo, hi, w = stretch[0], stretch[1], stretch[2], stretch[3]
    d = lambda u: softplus((u - lo) / w) - softplus((u - hi) / w)
    return (x - origin_m) / spacing_m + (1.0 / h_n - 1.0 / spacing_m) * w * (d(x) - d(origin_m))


def spatial_spline(coefficients, points, origin_m, spacing_m, stretch, sets=None):
    """The spatial spline at points (n, 3): for every coefficient set, shape (n_sets, n, 3),
    or, with `sets` (n,) of set indices, each point's own set, shape (n, 3)."""
    _, nx, ny, nz, _ = coefficients.shape
    t = node_coordinate(points * jnp.array([1.0, 0.0, 1.0]) + jnp.abs(points) * jnp.array([0.0, 1.0, 0.0]),
                        origin_m, spacing_m, stretch)
    ix, fx = _axis(t[:, 0], 1, nx - 3)
    iz, fz = _axis(t[:, 2], 1, nz - 3)
    # y: the spline of |y|, whose first node may be node -1, i.e. node 1 mirrored
    iy, fy = _axis(t[:, 1], 0, ny - 3)
    wx, wy, wz = bspline_weights(fx), bspline_weights(fy), bspline_weights(fz)
    off = jnp.arange(4)
    jy = iy[:, None] + off
    sy = jnp.sign(jy).astype(coefficients.dtype)       # v's coefficients: odd in y, so 0 on the plane
    jy = jnp.abs(jy)
    gx = ix[:, None, None, None] + off[None, :, None, None]
    gy = jy[:, None, :, None]
    gz = iz[:, None, None, None] + off[None, None, None, :]
    parity = jnp.stack([jnp.ones_like(sy), sy, jnp.ones_like(sy)], axis=-1)[:, None, :, None, :]
    flip = jnp.stack([jnp.ones_like(t[:, 1]), jnp.where(points[:, 1] < 0.0, -1.0, 1.0),
                      jnp.ones_like(t[:, 1])], -1)
    # the weights' product and the sum over the 64 nodes written as elementwise work and one
    # reduction, which XLA fuses with the gather into one loop: on the CPU a flight's 4,800
    # evaluations of 16 points cost a third of the einsum's (whose small batched dots and
    # transposes are separate kernels); a 4 x 4 x 4 block gather per point costs the same
    w = (wx[:, :, None, None] * wy[:, None, :, None] * wz[:, None, None, :])[..., None]
    if sets is None:
        c = coefficients[:, gx, gy, gz] * parity[None]              # (n_sets, n, 4, 4, 4, 3)
        return jnp.sum(c * w[None], axis=(2, 3, 4)) * flip[None]
    c = coefficients[sets[:, None, None, None], gx, gy, gz] * parity  # (n, 4, 4, 4, 3)
    return jnp.sum(c * w, axis=(1, 2, 3)) * flip


def spline_field(wake: FittedWake, points, pitch_deg):
    """F at carrier-frame points (n, 3) for the carrier pitch, shape (n, 3), no blending."""
    f = spatial_spline(wake.coefficients, points, wake.origin_m, wake.spacing_m, wake.stretch)
    w = natural_spline_weights(wake.pitch_deg, pitch_deg)
    return jnp.einsum("p,pnd->nd", w, f)


def at_pitch(wake: FittedWake, pitch_deg) -> FittedWake:
    """The field for one carrier pitch as a one-angle FittedWake: the coefficient sets combined
    once with the natural-spline weights, so that each later evaluation reads one set instead
    of all (the carrier's pitch is constant through a flight). Gradients reach pitch_deg."""
    if wake.coefficients.shape[0] == 1:
        return wake
    w = natural_spline_weights(wake.pitch_deg, pitch_deg)
    coef = jnp.einsum("p,p...->...", w, wake.coefficients)[None]
    return FittedWake(coef, jnp.reshape(jnp.asarray(pitch_deg, wake.pitch_deg.dtype), (1,)), wake.origin_m,
                      wake.spacing_m, wake.stretch, wake.box_lo_m, wake.box_hi_m, wake.blend_m, name=wake.name)


def smootherstep(s):
    """C2 quintic step: 0 for s <= 0, 1 for s >= 1 (6 s^5 - 15 s^4 + 10 s^3)."""
    s = jnp.clip(s, 0.0, 1.0)
    return s * s * s * (s * (6.0 * s - 15.0) + 10.0)


def blend_weight(wake: FittedWake, points):
    """1 inside the box less the blend band, 0 outside the box, C2 between, shape (n,)."""
    lo = jnp.stack([wake.box_lo_m[0], -wake.box_hi_m[1], wake.box_lo_m[2]])
    hi = wake.box_hi_m
    b = wake.blend_m
    inside = smootherstep((points - lo) / b) * smootherstep((hi - points) / b)
    return jnp.prod(inside, axis=-1)


def air_velocity(wake: FittedWake, points, carrier, extra_c):
    """Air velocity relative to the carrier (carrier axes) at points (n, 3), m/s.

    extra_c (n, 3): gust plus vortex downwash at the points, added (shielded by the local
    speed ratio inside the fitted box). The spline is evaluated at every call, also when all
    points lie outside the box: skipping it there (`lax.cond` on every blend weight being 0,
    a quarter of a default flight's steps) was measured to save nothing on the CPU, the
    branch costing what the skipped spline does."""
    speed = carrier.speed_mps
    f = spline_field(wake, points, carrier.pitch_deg)
    ratio = jnp.sqrt(jnp.sum(f * f, axis=-1) + 1e-12)
    inside = speed * f + ratio[:, None] * extra_c
    outside = frames.free_stream(carrier)[None, :] + extra_c
    w = blend_weight(wake, points)[:, None]
    return w * inside + (1.0 - w) * outside
