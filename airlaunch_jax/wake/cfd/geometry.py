"""The carrier's outer shape for the wake CFD: parameters, checks and closed STL surfaces.

Carrier frame (as in `physics/frames.py`): origin at the sill, x forward along the floor,
y to the left, z up normal to the floor. The body is the union of three closed surfaces,
each a loft of cross-sections along x:

* `hold`: the fuselage around the hold, from the sill (x = 0) to the forward bulkhead
  (x = ramp + floor) and 0.5 m beyond, half a cross-section (y >= -0.5 m: it reaches past
  the symmetry plane so the mesher cuts it there). The section is a C: the outer
  super-ellipse, the floor and belly below z = 0, the side wall and the ceiling. Under the
  ramp the belly is the ramp itself (`ramp_thickness_m`); forward of the hinge it deepens
  to the full fuselage over `upsweep_length_m` (the aft upsweep).
* `forward`: the whole fuselage section from the forward bulkhead to the nose, with an
  ellipsoidal nose; its aft face is the bulkhead the hold sees.
* `tail`: the upper aft fuselage over and behind the open ramp, an inverted U (side walls
  and roof, open below), from the sill to `tail_length_m` aft of it. The raised door
  lies inside its roof: the ceiling line runs on to the tail's end. The lower edge of its
  side walls rises from the floor plane at the sill to `tail_opening_rise_m`.

Where two surfaces overlap (0.5 m at the bulkhead, 0.3 m at the sill), the buried one is
shrunk slightly so that no two surfaces coincide. The wing, the empennage, the landing-gear
sponsons and the engines are left out.
"""
import dataclasses
import json
import math
from dataclasses import dataclass, field

import numpy as np


def _param(default, lo, hi, source, lo_open=False):
    return field(default=default, metadata=dict(range=(lo, hi), lo_open=lo_open, source=source))


@dataclass(frozen=True)
class CarrierGeometry:
    """The carrier's outer shape and hold section (all lengths in metres)."""
    fuselage_diameter_m: float = _param(6.85, 2.0, 15.0, "C-17 fuselage diameter, manufacturer's data")
    fuselage_exponent: float = _param(2.5, 2.0, 6.0, "[est] super-ellipse exponent of the cross-section (2 = circle): a boxier section fits the hold's corners")
    fuselage_centre_height_m: float = _param(2.05, 0.0, 6.0, "[est] centre of the cross-section above the floor (the hold's mid-height)")
    floor_length_m: float = _param(20.7, 1.0, 60.0, "C-17 cargo floor, manufacturer's data")
    ramp_length_m: float = _param(6.1, 0.5, 15.0, "C-17 ramp, in line with the floor for airdrop, manufacturer's data")
    hold_width_m: float = _param(5.49, 1.0, 10.0, "C-17 floor width, manufacturer's data")
    ceiling_height_m: float = _param(4.11, 1.0, 10.0, "C-17 height aft of the wing box, manufacturer's data")
    ramp_thickness_m: float = _param(0.3, 0.05, 1.5, "[est] lowered ramp, structure under the floor plane")
    upsweep_length_m: float = _param(8.0, 0.5, 30.0, "[est] belly rises from full depth to the ramp over this length forward of the hinge")
    tail_length_m: float = _param(5.0, 0.5, 20.0, "[est] upper aft fuselage (with the raised door inside) aft of the sill")
    tail_opening_rise_m: float = _param(2.5, 0.0, 6.0, "[est] the tail's side-wall lower edge rises from the floor plane at the sill to this height at its aft end")
    fuselage_ahead_of_sill_m: float = _param(38.0, 5.0, 80.0, "[est] nose station: the 26.8 m hold plus about 11 m of flight deck and nose")
    nose_length_m: float = _param(7.0, 1.0, 30.0, "[est] ellipsoidal nose")

    def to_json(self):
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

    @property
    def bulkhead_x_m(self):
        return self.ramp_length_m + self.floor_length_m


class GeometryError(ValueError):
    """A carrier geometry parameter outside its range, or parameters that do not fit together."""


def validate_geometry(g):
    """Raise GeometryError naming the field, its value and the allowed range."""
    for f in dataclasses.fields(g):
        v = getattr(g, f.name)
        lo, hi = f.metadata["range"]
        lo_open = f.metadata["lo_open"]
        ok = isinstance(v, (int, float)) and math.isfinite(v) and (lo < v if lo_open else lo <= v) and v <= hi
        if not ok:
            br = "(" if lo_open else "["
            raise GeometryError(f"CarrierGeometry.{f.name} = {v!r} is outside its allowed range "
                                f"{br}{lo:g}, {hi:g}]")
    # the hold's corners must lie inside the outer section with some wall left
    a = b = 0.5 * g.fuselage_diameter_m
    n = g.fuselage_exponent
    for z in (0.0, g.ceiling_height_m):
        dz = abs(z - g.fuselage_centre_height_m)
        s = (0.5 * g.hold_width_m / a) ** n + (dz / b) ** n
        if s > 0.92:
            raise GeometryError(
                f"CarrierGeometry: the hold ({g.hold_width_m:g} m wide, ceiling {g.ceiling_height_m:g} m) "
                f"does not fit inside the fuselage section (diameter {g.fuselage_diameter_m:g} m, exponent "
                f"{n:g}, centre {g.fuselage_centre_height_m:g} m above the floor): corner at z = {z:g} m "
                f"has section value {s:.3f}, allowed range [0, 0.92]; enlarge fuselage_diameter_m or "
                "fuselage_exponent")
    if g.nose_length_m > g.fuselage_ahead_of_sill_m - g.bulkhead_x_m:
        raise GeometryError(
            f"CarrierGeometry.nose_length_m = {g.nose_length_m:g} exceeds the fuselage ahead of the "
            f"bulkhead ({g.fuselage_ahead_of_sill_m - g.bulkhead_x_m:g} m); allowed range "
            f"[1, fuselage_ahead_of_sill_m - ramp_length_m - floor_length_m]")
    if g.tail_opening_rise_m > g.ceiling_height_m - 0.3:
        raise GeometryError(
            f"CarrierGeometry.tail_opening_rise_m = {g.tail_opening_rise_m:g} is outside its allowed "
            f"range [0, ceiling_height_m - 0.3 = {g.ceiling_height_m - 0.3:g}]")
    return g


# ---- cross-sections ------------------------------------------------------------------------

Y_CUT_M = -0.5          # the half-body surfaces reach this far past the symmetry plane
N_ARC = 28              # points along each curved part of a section


def _superellipse_y(g, z, scale=1.0):
    """Half-width of the outer section at height z (0 outside its vertical extent)."""
    a = b = 0.5 * g.fuselage_diameter_m * scale
    n = g.fuselage_exponent
    dz = np.clip(np.abs(z - g.fuselage_centre_height_m) / b, 0.0, 1.0)
    return a * (1.0 - dz**n) ** (1.0 / n)


def _superellipse_z(g, y, upper, scale=1.0):
    a = b = 0.5 * g.fuselage_diameter_m * scale
    n = g.fuselage_exponent
    dy = np.clip(np.abs(y) / a, 0.0, 1.0)
    h = b * (1.0 - dy**n) ** (1.0 / n)
    return g.fuselage_centre_height_m + (h if upper else -h)


def _outer_upper(g, z_low, scale=1.0, y_start=Y_CUT_M):
    """Outer curve from its top at y = y_start round to the side at height z_low (N_ARC points)."""
    zc = g.fuselage_centre_height_m
    z_top = _superellipse_z(g, y_start, True, scale) if y_start is not None else zc + 0.5 * g.fuselage_diameter_m * scale
    # parametrise by the angle about the section centre (even spacing along the arc)
    t0 = math.atan2(z_top - zc, y_start if y_start is not None else 0.0)
    t1 = math.atan2(z_low - zc, _superellipse_y(g, z_low, scale))
    pts = []
    a = 0.5 * g.fuselage_diameter_m * scale
    n = g.fuselage_exponent
    for t in np.linspace(t0, t1, N_ARC):
        c, s = math.cos(t), math.sin(t)
        r = a / (abs(c) ** n + abs(s) ** n) ** (1.0 / n)
        pts.append((r * c, zc + r * s))
    pts[0] = (y_start if y_start is not None else 0.0, z_top)
    pts[-1] = (float(_superellipse_y(g, z_low, scale)), z_low)
    return pts


def hold_section(g, x, scale=1.0, inner_grow=0.0):
    """C-shaped section of the fuselage around the hold at station x, as (y, z) points."""
    wall_y = 0.5 * g.hold_width_m + inner_grow
    ceil = g.ceiling_height_m + inner_grow
    # belly depth under the floor plane: the ramp's thickness aft of the hinge, rising to full
    # depth over the upsweep (a smooth cosine blend)
    full = 0.5 * g.fuselage_diameter_m * scale - g.fuselage_centre_height_m
    u = np.clip((x - g.ramp_length_m) / g.upsweep_length_m, 0.0, 1.0)
    depth = g.ramp_thickness_m + (full - g.ramp_thickness_m) * 0.5 * (1.0 - math.cos(math.pi * u))
    outer = _outer_upper(g, 0.0, scale)
    y_side = outer[-1][0]
    lower = []
    for t in np.linspace(0.0, 0.5 * math.pi, N_ARC)[1:]:
        # lower curve: a squarish quarter (exponent 4) from the side at z = 0 to the bottom
        c, s = math.cos(t), math.sin(t)
        lower.append((y_side * c ** 0.5, -depth * s ** 0.5))
    lower[-1] = (0.0, -depth)
    lower.append((Y_CUT_M, -depth))
    inner = [(Y_CUT_M, 0.0), (wall_y, 0.0), (wall_y, ceil), (Y_CUT_M, ceil)]
    # subdivide the long straight inner edges so the surface triangles stay moderate
    nominal = (0.5 * g.hold_width_m - Y_CUT_M, g.ceiling_height_m, 0.5 * g.hold_width_m - Y_CUT_M)
    inner_fine = []
    for (p, q), length in zip(zip(inner[:-1], inner[1:]), nominal):
        k = max(1, int(length / 0.5))          # counts from the nominal section: same in every station
        for j in range(k):
            inner_fine.append((p[0] + (q[0] - p[0]) * j / k, p[1] + (q[1] - p[1]) * j / k))
    inner_fine.append(inner[-1])
    return outer + lower + inner_fine


def tail_section(g, x, shrink=False):
    """Inverted-U section of the tail (whole span) at station x <= 0, as (y, z) points."""
    scale = 0.985 if shrink else 1.0
    grow = 0.05 if shrink else 0.0
    u = np.clip(-x / g.tail_length_m, 0.0, 1.0)
    z_low = g.tail_opening_rise_m * u
    wall_y = 0.5 * g.hold_width_m + grow
    ceil = g.ceiling_height_m + grow
    right = _outer_upper(g, z_low, scale, y_start=None)      # top centre round to the +y side
    left = [(-y, z) for y, z in reversed(right[1:])]          # -y side back up to the top
    outer = left + right                                      # -y side, over the top, +y side
    inner = [(wall_y, z_low)]
    k = max(1, int(g.ceiling_height_m / 0.5))     # counts from the nominal section: same in every station
    inner += [(wall_y, z_low + (ceil - z_low) * j / k) for j in range(1, k + 1)]
    m = max(2, int(g.hold_width_m / 0.5))
    inner += [(wall_y - 2 * wall_y * j / m, ceil) for j in range(1, m + 1)]
    inner += [(-wall_y, ceil - (ceil - z_low) * j / k) for j in range(1, k + 1)]
    return outer + inner


def forward_section(g, x, n_pts=2 * N_ARC):
    """Whole outer section ahead of the bulkhead, shrunk along the ellipsoidal nose."""
    x0 = g.fuselage_ahead_of_sill_m - g.nose_length_m
    u = np.clip((x - x0) / g.nose_length_m, 0.0, 1.0)
    s = math.sqrt(max(1.0 - u * u, 0.0))
    a = 0.5 * g.fuselage_diameter_m * s
    n = g.fuselage_exponent
    pts = []
    for t in np.linspace(0.5 * math.pi, 2.5 * math.pi, n_pts, endpoint=False):
        c, sn = math.cos(t), math.sin(t)
        r = a / (abs(c) ** n + abs(sn) ** n) ** (1.0 / n)
        pts.append((r * c, g.fuselage_centre_height_m + r * sn))
    return pts


# ---- lofting -------------------------------------------------------------------------------

def _polygon_area(poly):
    p = np.asarray(poly)
    return 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))


def ear_clip(poly):
    """Triangulate a simple polygon (counter-clockwise, (y, z) points) by ear clipping."""
    pts = [tuple(p) for p in poly]
    idx = list(range(len(pts)))
    tris = []

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def inside(p, a, b, c):
        return cross(a, b, p) >= -1e-12 and cross(b, c, p) >= -1e-12 and cross(c, a, p) >= -1e-12

    guard = 0
    while len(idx) > 3:
        guard += 1
        if guard > 10 * len(pts) ** 2:
            raise RuntimeError("ear clipping failed: the section is not a simple polygon")
        for k in range(len(idx)):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = pts[i0], pts[i1], pts[i2]
            if cross(a, b, c) <= 1e-12:
                continue
            if any(inside(pts[j], a, b, c) for j in idx if j not in (i0, i1, i2)):
                continue
            tris.append((i0, i1, i2))
            del idx[k]
            break
        else:
            raise RuntimeError("ear clipping found no ear: the section is not a simple polygon")
    tris.append(tuple(idx))
    return tris


def loft(stations, sections, cap_start=True, cap_end=True, apex_end=None):
    """Closed triangle surface through sections (same point count) at stations x.

    Returns (vertices (n, 3), triangles (m, 3)) with outward normals.
    """
    n = len(sections[0])
    if any(len(s) != n for s in sections):
        raise ValueError("every section of a loft needs the same number of points")
    secs = []
    for s in sections:                               # all counter-clockwise in (y, z)
        secs.append(list(s) if _polygon_area(s) > 0 else list(reversed(s)))
    verts = [(x, y, z) for x, s in zip(stations, secs) for (y, z) in s]
    tris = []
    for k in range(len(stations) - 1):
        a0, b0 = k * n, (k + 1) * n
        for i in range(n):
            j = (i + 1) % n
            tris.append((a0 + i, b0 + i, b0 + j))
            tris.append((a0 + i, b0 + j, a0 + j))
    if cap_start:
        tris += list(ear_clip(secs[0]))
    if apex_end is not None:
        verts.append(apex_end)
        top = len(verts) - 1
        last = (len(stations) - 1) * n
        tris += [(last + i, top, last + (i + 1) % n) for i in range(n)]
    elif cap_end:
        last = (len(stations) - 1) * n
        tris += [(last + c, last + b, last + a) for a, b, c in ear_clip(secs[-1])]
    v = np.array(verts, dtype=float)
    t = np.array(tris, dtype=np.int64)
    if signed_volume(v, t) < 0:
        t = t[:, ::-1]
    return v, t


def signed_volume(v, t):
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def open_edges(t):
    """Edges not shared by exactly two triangles with opposite directions (0 when closed)."""
    from collections import Counter
    directed = Counter()
    for a, b, c in t:
        for e in ((a, b), (b, c), (c, a)):
            directed[e] += 1
    bad = 0
    for (a, b), m in directed.items():
        if m != 1 or directed.get((b, a), 0) != 1:
            bad += 1
    return bad


def surfaces(g):
    """The three closed surfaces {name: (vertices, triangles)} of the carrier."""
    validate_geometry(g)
    xb = g.bulkhead_x_m
    # the hold: stations denser across the upsweep
    xs = sorted(set(np.round(np.concatenate([
        np.linspace(0.0, g.ramp_length_m, 4),
        np.linspace(g.ramp_length_m, g.ramp_length_m + g.upsweep_length_m, 9),
        np.linspace(min(g.ramp_length_m + g.upsweep_length_m, xb), xb, 4)]), 6)))
    xs = [x for x in xs if x <= xb] + [xb + 0.05, xb + 0.5]
    hold = loft(xs, [hold_section(g, x, scale=(1.0 if x <= xb else 0.985),
                                  inner_grow=(0.0 if x <= xb else -0.05)) for x in xs])
    # tail: exact for x <= -0.05, shrunk where it overlaps the hold (x up to +0.3)
    xt = list(np.linspace(-g.tail_length_m, -0.05, 6)) + [0.0, 0.3]
    tail = loft(xt, [tail_section(g, x, shrink=x > -0.01) for x in xt])
    # forward fuselage and nose
    x0 = g.fuselage_ahead_of_sill_m - g.nose_length_m
    xf = [xb] + list(x0 + g.nose_length_m * np.array([0.0, 0.3, 0.55, 0.75, 0.88, 0.95, 0.985]))
    fwd = loft(xf, [forward_section(g, x) for x in xf], cap_end=False,
               apex_end=(g.fuselage_ahead_of_sill_m, 0.0, g.fuselage_centre_height_m))
    return {"hold": hold, "forward": fwd, "tail": tail}


def stl_text(name, v, t):
    lines = [f"solid {name}"]
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    nrm = np.cross(b - a, c - a)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    for k in range(len(t)):
        lines.append(f"  facet normal {nrm[k, 0]:.6e} {nrm[k, 1]:.6e} {nrm[k, 2]:.6e}")
        lines.append("    outer loop")
        for p in (a[k], b[k], c[k]):
            lines.append(f"      vertex {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}")
        lines.append("    endloop")
        lines.append("  endfacet")
    lines.append(f"endsolid {name}")
    return "\n".join(lines) + "\n"
