"""Sill and floor contact on hand-built poses, each against a closed form worked out here.

Geometry (carrier axes, origin on the sill, x forward along the floor, z up): the floor is the
plane z = 0 for x >= 0; the sill is the cylinder of radius R about the line x = 0, z = -(R + drop),
its top lowered by the floor's static deflection under the vehicle, drop = m g / (2 L k'), so that
loaded rails roll onto it level. Each rail's bottom is a straight segment; a pose is placed by
putting one point of the rails' mid line where the closed form wants it. Everything expected is
computed in numpy from the scenario's fields, not from the package's helpers.

Static forces come from `contact.cradle_forces` and `contact.hold_contact` at rest; the rows of
`cradle_forces` are split into floor and sill by matching them with `floor_support` and
`sill_support`, and grouped per rail by their side of the vehicle, so the checks hold however
many points stand for a rail.

The pressing law. Once a contact is pressed in by more than the smoothing width s, every
penalty is affine in its penetration: the sill's and the skin's elastic term has a C1 onset over
s that leaves k (pen - s/2), and the no-pull blend of `contact.penalty` (width 0.1 k s + 1 N)
takes half its width off every contact point; the floor's foundation has no elastic onset. Per
contact point: F = k (pen - loss) - 0.5 N, loss = 0.55 s (sill, skin) or 0.05 s (floor, whose
k is k' times the rail length the point stands for). The closed forms below use that law with
the constants SILL_LOSS, FLOOR_LOSS and POINT_LOSS_N, and hold to rounding.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import airlaunch_jax as al
from airlaunch_jax.physics.atmosphere import G0_MPS2
from airlaunch_jax.physics import contact

jax.config.update("jax_enable_x64", True)

SCENARIO = al.default_scenario()
V, H = SCENARIO.vehicle, SCENARIO.hold
S = H.contact_smoothing_m
R = H.sill_radius_m
K_SILL = H.sill_stiffness_npm
K_FLOOR = H.floor_stiffness_npm2
K_SKIN = H.contact_stiffness_npm

# rail geometry in body axes (x to the nose, origin at the CG), from the scenario's definitions
X_NOZZLE = -V.cg_from_nozzle_fraction * V.length_m
X_AFT = X_NOZZLE + V.cradle_aft_m
X_FWD = X_NOZZLE + V.cradle_fwd_m
LENGTH = X_FWD - X_AFT
HALF_W = V.cradle_half_width_m
Z_RAIL = -(0.5 * V.diameter_m + V.cradle_height_m)
SIDES = (1.0, -1.0)
DROP = V.mass_kg * G0_MPS2 / (2.0 * LENGTH * K_FLOOR)   # sill top below the floor plane
AXIS = np.array([0.0, 0.0, -(R + DROP)])                # a point of the sill's axis (along y)
EZ = np.array([0.0, 0.0, 1.0])
ZERO3 = np.zeros(3)

# the pressing law (module docstring)
SILL_LOSS = 0.5 * S + 0.05 * S
FLOOR_LOSS = 0.05 * S
POINT_LOSS_N = 0.5
GAUSS = 1.0 / np.sqrt(3.0)      # the floor's points: two Gauss points of the part in contact
F_TOL = 1e-2                    # N per contact point: regularised norms (sqrt(d^2 + 1e-12)) and rounding


def sill_law(pen):
    assert np.all(pen >= S)
    return K_SILL * (pen - SILL_LOSS) - POINT_LOSS_N


def skin_law(pen):
    assert np.all(pen >= S)
    return K_SKIN * (pen - SILL_LOSS) - POINT_LOSS_N


def floor_law(pen_a, pen_b, length):
    """Resultant of one rail on the floor whose penetration runs linearly from pen_a at station
    0 to pen_b at station `length`: (force, station of its centre). The part in contact
    [u0, u1] carries k' (pen - FLOOR_LOSS) per metre, less POINT_LOSS_N at each of its two
    Gauss points (which lie symmetric about its middle)."""
    slope = (pen_b - pen_a) / length
    pen = lambda u: pen_a + slope * u
    u0, u1 = 0.0, length
    if pen_a <= 0.0:
        u0 = -pen_a / slope
    if pen_b <= 0.0:
        u1 = -pen_a / slope
    assert u1 > u0
    half = 0.5 * (u1 - u0)
    mid = 0.5 * (u0 + u1)
    assert min(pen(mid - GAUSS * half), pen(mid + GAUSS * half)) >= S   # both points pressed
    a = pen_a - FLOOR_LOSS
    force = K_FLOOR * (a * (u1 - u0) + 0.5 * slope * (u1 ** 2 - u0 ** 2)) - 2.0 * POINT_LOSS_N
    moment = K_FLOOR * (0.5 * a * (u1 ** 2 - u0 ** 2) + slope * (u1 ** 3 - u0 ** 3) / 3.0) \
        - POINT_LOSS_N * 2.0 * mid
    return force, moment / force


def pitched(theta):
    """Nose up by theta: rotation about -y (body x = (cos, 0, sin), body z = (-sin, 0, cos))."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def yaw_pitch_roll(yaw, pitch, roll):
    cz, sz = np.cos(yaw), np.sin(yaw)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    cx, sx = np.cos(roll), np.sin(roll)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    return rz @ pitched(pitch) @ rx


def place(rot, station_x, point):
    """CG position that puts body point (station_x, 0, Z_RAIL) of the rails' mid line at `point`."""
    return np.asarray(point, float) - rot @ np.array([station_x, 0.0, Z_RAIL])


def rail_point(pos, rot, side, station_x):
    return pos + rot @ np.array([station_x, side * HALF_W, Z_RAIL])


def _j(*arrays):
    return [jnp.asarray(a, dtype=jnp.float64) for a in arrays]


def supports(pos, rot, tip=True):
    """floor_support and sill_support of the two rails at a pose (the sill with the rails' skid
    tips, as cradle_forces has it; tip=False: square rail ends)."""
    r = contact.rails(*_j(pos, rot), V)
    tip_radius = V.rail_tip_radius_m if tip else None
    return contact.floor_support(r, H), contact.sill_support(r, H, contact.sill_drop(V, H), tip_radius)


def cradle_parts(pos, rot, vel=ZERO3, omega=ZERO3):
    """cradle_forces' rows split into (floor forces, floor points), (sill forces, sill points)."""
    forces, points = map(np.asarray, contact.cradle_forces(*_j(pos, rot, vel, omega), V, H))
    floor, sill = supports(pos, rot)
    nf = floor.points.shape[0]
    assert np.array_equal(points[:nf], np.asarray(floor.points))
    assert np.array_equal(points[nf:], np.asarray(sill.points))
    return (forces[:nf], points[:nf]), (forces[nf:], points[nf:])


def per_rail(forces, points, pos, rot):
    """{side: (total force, centre of pressure)} grouping rows by their side of the vehicle."""
    side = np.sign((points - pos) @ rot[:, 1])
    out = {}
    for sd in SIDES:
        sel = side == sd
        f = forces[sel].sum(axis=0)
        mag = np.linalg.norm(forces[sel], axis=1)
        centre = (mag[:, None] * points[sel]).sum(axis=0) / max(mag.sum(), 1e-300)
        out[sd] = (f, centre)
    return out


def floor_static(pos, rot):
    return per_rail(*cradle_parts(pos, rot)[0], pos, rot)


def totals(pos, rot, vel=ZERO3, omega=ZERO3):
    f, m = contact.hold_contact(*_j(pos, rot, vel, omega), V, H)
    return np.asarray(f), np.asarray(m)


def assert_totals(pos, loads, f, m, points):
    """hold_contact's totals against point loads [(point, force), ...]: the force to F_TOL per
    contact point, the moment about the CG (sum of r x F) to that at a vehicle length."""
    f_exp = sum((np.asarray(fi) for _, fi in loads), np.zeros(3))
    m_exp = sum((np.cross(np.asarray(p) - pos, fi) for p, fi in loads), np.zeros(3))
    np.testing.assert_allclose(f, f_exp, rtol=1e-12, atol=F_TOL * points)
    np.testing.assert_allclose(m, m_exp, rtol=1e-12, atol=F_TOL * points * V.length_m)


def assert_clear_of_skin_contacts(pos, rot):
    """The skin is far from the ceiling, so skin probes add nothing to hold_contact's totals."""
    assert float(contact.ceiling_clearance(*_j(pos, rot), V, H)) > 20.0 * S
    # walls: the skin reaches at most a radius sideways from the axis, which stays on y = 0 here
    assert 0.5 * V.diameter_m + 20.0 * S < 0.5 * H.width_m


# ------------------------------------------------------------------ sill: pitched on the roller

def test_sill_top_sits_at_the_loaded_floor_level():
    """The roller's top is lowered by the static deflection m g / (2 L k') of the floor support."""
    np.testing.assert_allclose(float(contact.sill_drop(V, H)), DROP, rtol=1e-14)
    assert 0.0 < DROP < 0.1 * R


def sill_pose(theta, delta, station_x):
    """Vehicle pitched nose up by theta whose rails' bottom line passes at R - delta from the
    sill's axis, the nearest point being the rails' body station `station_x` (the CG lies
    station_x aft of the sill along the axis). Returns pos, rot, the nearest point on the mid
    line, and the rail normal."""
    rot = pitched(theta)
    n = rot[:, 2]
    foot = AXIS + (R - delta) * n
    return place(rot, station_x, foot), rot, foot, n


# (pitch deg, delta / s, station): moderate pitches with the rail forward of the sill dipping into
# the floor (a triangle of floor contact near x = 0), and a steep one that clears the floor
SILL_CASES = [(3.0, 6.0, 2.0), (8.0, 6.0, 2.0), (15.0, 6.0, 2.0),
              (30.0, 2.5, X_FWD - 0.5), (30.0, 4.0, X_FWD - 0.5)]
SILL_IDS = [f"{t:g}deg-{d:g}s" for t, d, _ in SILL_CASES]


@pytest.mark.parametrize("theta_deg, delta_s, station", SILL_CASES, ids=SILL_IDS)
def test_pitched_rail_on_sill_penetration_normal_and_point(theta_deg, delta_s, station):
    delta = delta_s * S
    pos, rot, foot, n = sill_pose(np.deg2rad(theta_deg), delta, station)
    _, sup = supports(pos, rot)
    pts, normals, pen = map(np.asarray, (sup.points, sup.normals, sup.penetration))
    for i, side in enumerate(np.sign((pts - pos) @ rot[:, 1])):
        np.testing.assert_allclose(pts[i], foot + side * HALF_W * rot[:, 1], atol=1e-12)
    np.testing.assert_allclose(pen, delta, atol=1e-12)
    # unit normal from the axis, perpendicular to the rail: the rail's own normal (body z)
    np.testing.assert_allclose(normals, np.stack([n, n]), atol=1e-12)
    assert abs(float(normals[0] @ rot[:, 0])) < 1e-12
    np.testing.assert_allclose(float(contact.sill_gap(*_j(pos, rot), V, H)), -delta, atol=1e-12)


@pytest.mark.parametrize("theta_deg, delta_s, station", SILL_CASES, ids=SILL_IDS)
def test_pitched_rail_on_sill_static_force_and_moment(theta_deg, delta_s, station):
    """Each rail gets the pressing law of its penetration delta along the normal. Forward of
    the sill the rail rises at theta; where it still dips below the floor plane near x = 0 it
    lies on the floor over a triangle, penetration p0 - u sin(theta) from the station at x = 0,
    p0 = R + drop - (R - delta) / cos(theta). hold_contact's moment is sum r x F about the CG."""
    theta, delta = np.deg2rad(theta_deg), delta_s * S
    pos, rot, foot, n = sill_pose(theta, delta, station)
    assert_clear_of_skin_contacts(pos, rot)
    d = rot[:, 0]
    (floor_f, floor_p), (sill_f, _) = cradle_parts(pos, rot)
    np.testing.assert_allclose(sill_f, np.stack([sill_law(delta) * n] * 2), rtol=1e-12, atol=F_TOL)

    p0 = -(AXIS[2] + (R - delta) / np.cos(theta))
    loads = [(foot + sd * HALF_W * rot[:, 1], sill_law(delta) * n) for sd in SIDES]
    if p0 > 0.0:
        tri = p0 / np.sin(theta)                        # rail length in contact with the floor
        force, centre = floor_law(p0, p0 - LENGTH * np.sin(theta), LENGTH)
        for sd in SIDES:
            at_x0 = loads[SIDES.index(sd)][0] - (foot[0] / d[0]) * d     # rail's point at x = 0
            loads.append((at_x0 + centre * d, force * EZ))
        assert 0.0 < centre < tri
    else:
        assert p0 < -S and np.all(floor_f == 0.0)     # clear of the floor
    f, m = totals(pos, rot)
    assert_totals(pos, loads, f, m, points=6)


@pytest.mark.parametrize("end", ["forward", "aft"])
def test_rail_end_past_the_sill_is_a_corner_on_the_cylinder(end):
    """A rail whose nearest point to the axis is its end: penetration R - |end - axis|.

    forward: the vehicle pitched 10 deg has rolled off, its forward corner bearing on the
    cylinder 20 deg aft of the top (the infinite line would pass nearer the axis);
    aft: pitched 10 deg with the aft corner 5 deg aft of the top, the rail leaning away."""
    theta = np.deg2rad(10.0)
    rot = pitched(theta)
    alpha = np.deg2rad(-20.0 if end == "forward" else -5.0)   # corner's angle from the top
    rho = R - 3.0 * S
    corner = AXIS + rho * np.array([np.sin(alpha), 0.0, np.cos(alpha)])
    station = X_FWD if end == "forward" else X_AFT
    pos = place(rot, station, corner)
    _, sup = supports(pos, rot, tip=False)
    pts, normals, pen = map(np.asarray, (sup.points, sup.normals, sup.penetration))
    for i in range(2):
        side = np.sign((pts[i] - pos) @ rot[:, 1])
        expected_pt = corner + side * HALF_W * rot[:, 1]
        np.testing.assert_allclose(pts[i], expected_pt, atol=1e-12)
        radial = (expected_pt - AXIS) * np.array([1.0, 0.0, 1.0])
        np.testing.assert_allclose(pen[i], R - np.linalg.norm(radial), atol=1e-12)
        np.testing.assert_allclose(normals[i], radial / np.linalg.norm(radial), atol=1e-12)
    # the corner case is real: the unclipped foot of the perpendicular lies off the segment
    along = -(corner - AXIS) @ rot[:, 0]
    assert (along > 1e-3) if end == "forward" else (along < -1e-3)
    if end == "aft":        # forward of its end the real rail has a skid tip (next test)
        _, (sill_f, _) = cradle_parts(pos, rot)
        np.testing.assert_allclose(np.linalg.norm(sill_f, axis=1), sill_law(3.0 * S), rtol=1e-12, atol=F_TOL)


@pytest.mark.parametrize("ahead", [0.05, 0.3])
def test_skid_tip_rolls_over_the_sill_as_a_circle(ahead):
    """Past its forward end the rail is its skid tip, an arc of radius R_t tangent to the bottom
    at the end, curving up into the vehicle: the sill meets it as a circle of centre
    c = end + R_t n (n the rail normal), penetration R + R_t - |c - axis| in the rail's plane,
    normal along c - axis. The sill here is `ahead` metres forward of the end, pressed 3 s in."""
    theta = np.deg2rad(10.0)
    rot = pitched(theta)
    r_t = float(V.rail_tip_radius_m)
    assert ahead < float(contact.tip_length(r_t))
    # put the tip's contact point on the cylinder, 3 s deep, at angle alpha from the top
    alpha = np.arctan2(ahead, r_t)                       # tip normal tilts forward along the arc
    n_rail, d_rail = rot[:, 2], rot[:, 0]
    n_tip = np.cos(alpha) * n_rail - np.sin(alpha) * d_rail   # from the tip's centre toward the contact
    contact_pt = AXIS + (R - 3.0 * S) * n_tip           # the normal runs from the axis to the centre
    centre = contact_pt + r_t * n_tip
    end = centre - r_t * n_rail
    pos = place(rot, X_FWD, end)
    parts = cradle_parts(pos, rot)
    _, (sill_f, sill_pts) = parts
    for i in range(2):
        side = np.sign((np.asarray(sill_pts[i]) - pos) @ rot[:, 1])
        c_i = centre + side * HALF_W * rot[:, 1]
        radial = (c_i - AXIS) * np.array([1.0, 0.0, 1.0])
        pen = R + r_t - np.linalg.norm(radial)
        np.testing.assert_allclose(pen, 3.0 * S, atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(np.asarray(sill_f[i])), sill_law(pen), rtol=1e-9, atol=F_TOL)
        np.testing.assert_allclose(np.asarray(sill_f[i]) / np.linalg.norm(np.asarray(sill_f[i])),
                                   radial / np.linalg.norm(radial), atol=1e-6)


def test_skid_tip_ends_where_it_has_risen():
    """Beyond the tip's length the circle is not part of the rail: no force there however deep."""
    rot = pitched(np.deg2rad(10.0))
    r_t = float(V.rail_tip_radius_m)
    beyond = float(contact.tip_length(r_t)) + 0.2
    alpha = np.arctan2(beyond, r_t)
    n_tip = np.cos(alpha) * rot[:, 2] - np.sin(alpha) * rot[:, 0]
    centre = AXIS + (R - 5.0 * S) * n_tip + r_t * n_tip
    pos = place(rot, X_FWD, centre - r_t * rot[:, 2])
    _, (sill_f, _) = cradle_parts(pos, rot)
    assert np.all(np.asarray(sill_f) == 0.0)


def test_skewed_rails_nearest_point_matches_in_plane_distance():
    """Yawed, pitched and rolled rails anywhere near the sill: the distance from a point to the
    sill's axis is sqrt(x^2 + (z + R + drop)^2), a quadratic in the rail station once squared;
    its minimum over the segment gives the point and the penetration."""
    rng = np.random.default_rng(7)
    for _ in range(25):
        rot = yaw_pitch_roll(*np.deg2rad(rng.uniform([-20, -20, -10], [20, 20, 10])))
        station = rng.uniform(X_AFT - 1.0, X_FWD + 1.0)   # ends past the sill included
        pos = place(rot, station, [rng.uniform(-0.05, 0.05), rng.uniform(-0.3, 0.3), rng.uniform(-0.02, 0.02)])
        _, sup = supports(pos, rot, tip=False)
        pts, pen = np.asarray(sup.points), np.asarray(sup.penetration)
        d = rot[:, 0] * np.array([1.0, 0.0, 1.0])
        for i, side in enumerate(np.sign((pts - pos) @ rot[:, 1])):
            aft = rail_point(pos, rot, side, X_AFT)
            w = (aft - AXIS) * np.array([1.0, 0.0, 1.0])
            sigma = np.clip(-(w @ d) / (d @ d), 0.0, LENGTH)
            np.testing.assert_allclose(pts[i], aft + sigma * rot[:, 0], atol=1e-10)
            np.testing.assert_allclose(pen[i], R - np.linalg.norm(w + sigma * d), atol=1e-12)


# -------------------------------------------------------------- compact support: exactly zero

TIP = np.deg2rad(25.0)       # steep enough for the rails to clear the floor while on the sill


def clear_pose(kind, gap):
    """flat: rails level across the sill, `gap` above the floor plane (the sill's top lies
    `drop` lower still); pitched: tipping 25 deg on the sill, the rails' line at R + gap from
    its axis, clear of the floor. Negative gap = pressed in."""
    if kind == "flat":
        rot = np.eye(3)
        return place(rot, X_AFT, [-4.0, 0.0, gap]), rot
    rot = pitched(TIP)
    return place(rot, X_FWD - 0.5, AXIS + (R + gap) * rot[:, 2]), rot


def clearances(pos, rot):
    """(floor, sill) clearance of the rails in numpy: lowest rail point over x >= 0, and the
    in-plane distance of the rail's line from the sill's axis minus R."""
    ends = [rail_point(pos, rot, sd, x) for sd in SIDES for x in (X_AFT, X_FWD)]
    d = rot[:, 0]
    at_sill = ends[0] - (ends[0][0] / d[0]) * d
    floor = min(min(e[2] for e in ends if e[0] >= 0.0), at_sill[2] if ends[0][0] < 0.0 else np.inf)
    w = (ends[0] - AXIS) * np.array([1.0, 0.0, 1.0])
    sill = np.linalg.norm(w - (w @ d) * d) - R
    return floor, sill


MOVING = (np.array([-0.5, 0.1, -1.5]), np.array([0.01, -0.2, 0.02]))   # into floor and sill


@pytest.mark.parametrize("gap_over_s", [1.01, 3.0])
@pytest.mark.parametrize("kind", ["flat", "pitched"])
def test_contact_clear_by_more_than_smoothing_is_exactly_zero(kind, gap_over_s):
    pos, rot = clear_pose(kind, gap_over_s * S)
    floor, sill = clearances(pos, rot)
    np.testing.assert_allclose(min(floor, sill), gap_over_s * S, atol=1e-12)
    assert_clear_of_skin_contacts(pos, rot)
    # moving into floor and sill: the damping term must not leak in either
    f, m = totals(pos, rot, *MOVING)
    assert np.all(f == 0.0) and np.all(m == 0.0), (f, m)
    forces, _ = contact.cradle_forces(*_j(pos, rot, *MOVING), V, H)
    assert np.all(np.asarray(forces) == 0.0)
    np.testing.assert_allclose(float(contact.sill_gap(*_j(pos, rot), V, H)), sill, atol=1e-12)


@pytest.mark.parametrize("kind", ["flat", "pitched"])
def test_contact_half_a_smoothing_width_in_is_nonzero(kind):
    """Pressed in by 0.5 s (the floor for the level rails, the sill for the tipping ones): the
    smoothed onset already pushes, by less than the pressing law gives one width in."""
    pos, rot = clear_pose(kind, -0.5 * S)
    (floor_f, _), (sill_f, _) = cradle_parts(pos, rot)
    f, _ = totals(pos, rot)
    if kind == "flat":
        assert np.all(sill_f == 0.0) and np.all(floor_f[:, 2] > 0.0)
        full, _ = floor_law(S, S, LENGTH - 4.0)
        assert 0.0 < f[2] < 2.0 * full
    else:
        assert np.all(floor_f == 0.0) and np.all(sill_f @ EZ > 0.0)
        assert np.all(np.linalg.norm(sill_f, axis=1) < sill_law(S))
        np.testing.assert_allclose(f, sill_f.sum(axis=0), rtol=1e-12)


# ------------------------------------------------------------------ floor: Winkler foundation

def level_pose(aft_x, depth):
    rot = np.eye(3)
    return place(rot, X_AFT, [aft_x, 0.0, -depth]), rot


def test_flat_rail_on_floor_carries_k_depth_length_at_its_middle():
    depth = 3e-3
    pos, rot = level_pose(3.0, depth)
    force, centre = floor_law(depth, depth, LENGTH)
    np.testing.assert_allclose(centre, 0.5 * LENGTH, rtol=1e-12)
    np.testing.assert_allclose(force, K_FLOOR * (depth - FLOOR_LOSS) * LENGTH - 1.0, rtol=1e-12)
    for side, (f, c) in floor_static(pos, rot).items():
        np.testing.assert_allclose(f, force * EZ, rtol=1e-12, atol=2 * F_TOL)
        np.testing.assert_allclose(c, [3.0 + 0.5 * LENGTH, side * HALF_W, -depth], atol=1e-9)
    # the sill is metres away: cradle_forces and hold_contact add nothing else
    assert_clear_of_skin_contacts(pos, rot)
    f, m = totals(pos, rot)
    assert_totals(pos, [(np.array([3.0 + 0.5 * LENGTH, sd * HALF_W, -depth]), force * EZ) for sd in SIDES],
                  f, m, points=4)


def tilted_pose(aft_x, pen_aft, pen_fwd):
    """Rail straight from penetration pen_aft at its aft end to pen_fwd at its forward end."""
    theta = np.arcsin((pen_aft - pen_fwd) / LENGTH)
    rot = pitched(theta)
    return place(rot, X_AFT, [aft_x, 0.0, -pen_aft]), rot


@pytest.mark.parametrize("pens", [(6e-3, 3e-3), (2.5e-3, 8e-3)], ids=["nose_up", "nose_down"])
def test_tilted_rail_fully_in_contact_carries_a_trapezoid(pens):
    """k' L (mean penetration less the loss), centred at the trapezoid's centroid."""
    d1, d2 = pens
    pos, rot = tilted_pose(3.0, d1, d2)
    force, centre = floor_law(d1, d2, LENGTH)
    e1, e2 = d1 - FLOOR_LOSS, d2 - FLOOR_LOSS
    np.testing.assert_allclose(force, K_FLOOR * LENGTH * 0.5 * (e1 + e2) - 1.0, rtol=1e-12)
    trapezoid = LENGTH * (e1 + 2.0 * e2) / (3.0 * (e1 + e2))
    assert abs(centre - trapezoid) < 1e-4          # the two 0.5 N point losses, nothing more
    for side, (f, c) in floor_static(pos, rot).items():
        np.testing.assert_allclose(f, force * EZ, rtol=1e-12, atol=2 * F_TOL)
        np.testing.assert_allclose(c, rail_point(pos, rot, side, X_AFT + centre), atol=1e-9)


@pytest.mark.parametrize("which_end", ["aft", "forward"])
def test_tilted_rail_partly_in_contact_carries_a_triangle(which_end):
    """Only one end dips below the floor: about k' delta^2 / (2 slope) over delta / slope of
    rail (slope: change of penetration per metre of rail), a third of the way in."""
    delta, contact_length = 12e-3, 6.0
    slope = delta / contact_length
    rise = slope * LENGTH
    pens = (delta, delta - rise) if which_end == "aft" else (delta - rise, delta)
    pos, rot = tilted_pose(3.0, *pens)
    force, centre = floor_law(*pens, LENGTH)
    triangle = K_FLOOR * delta ** 2 / (2.0 * slope)
    np.testing.assert_allclose(force, triangle - K_FLOOR * FLOOR_LOSS * contact_length - 1.0, rtol=1e-12)
    third = contact_length / 3.0 if which_end == "aft" else LENGTH - contact_length / 3.0
    assert abs(centre - third) < 0.01 * contact_length
    for side, (f, c) in floor_static(pos, rot).items():
        np.testing.assert_allclose(f, force * EZ, rtol=1e-12, atol=2 * F_TOL)
        np.testing.assert_allclose(c, rail_point(pos, rot, side, X_AFT + centre), atol=1e-9)


def test_rail_half_past_sill_is_supported_by_the_floor_part_only():
    """Aft end 4 m past the sill, 2.5 smoothing widths below the sill's top: the floor carries
    the part with x >= 0; the sill, its axis under x = 0, adds its own contact there, straight
    up, with penetration depth - drop."""
    depth, past = DROP + 2.5 * S, 4.0
    pos, rot = level_pose(-past, depth)
    on_floor = LENGTH - past
    force, centre = floor_law(depth, depth, on_floor)
    for side, (f, c) in floor_static(pos, rot).items():
        np.testing.assert_allclose(f, force * EZ, rtol=1e-12, atol=2 * F_TOL)
        np.testing.assert_allclose(c, [centre, side * HALF_W, -depth], atol=1e-9)
    _, sup = supports(pos, rot)
    np.testing.assert_allclose(np.asarray(sup.penetration), depth - DROP, atol=1e-12)
    loads = []
    for sd in SIDES:
        loads.append((np.array([centre, sd * HALF_W, -depth]), force * EZ))
        loads.append((np.array([0.0, sd * HALF_W, -depth]), sill_law(depth - DROP) * EZ))
    assert_clear_of_skin_contacts(pos, rot)
    f, m = totals(pos, rot)
    assert_totals(pos, loads, f, m, points=6)


def test_floor_support_is_continuous_as_the_aft_end_passes_the_sill():
    """Level rails 3 mm deep, their aft ends moved from 3 cm past the sill to 3 cm forward of it
    in 0.05 mm steps: the floor's load k' (depth - loss) (length on the floor) gains at most
    k' (depth - loss) per metre moved, and its slope turns over the smoothing width (second
    difference <= k' (depth - loss) h^2 / 2s): no jump, no kink."""
    depth, h = 3e-3, 5e-5
    xs = np.arange(-600, 601) * h
    floor0, _ = supports(*level_pose(0.1, depth))
    nf = floor0.points.shape[0]

    def load(aft_x):
        pos = jnp.stack([aft_x, 0.0, -depth]) - jnp.asarray([X_AFT, 0.0, Z_RAIL])
        forces, _ = contact.cradle_forces(pos, jnp.eye(3), jnp.zeros(3), jnp.zeros(3), V, H)
        return jnp.sum(forces[:nf, 2])                 # the floor's rows

    f = np.asarray(jax.jit(jax.vmap(load))(jnp.asarray(xs)))
    per_metre = 2.0 * K_FLOOR * (depth - FLOOR_LOSS)   # both rails
    d1, d2 = np.diff(f), np.diff(f, 2)
    assert np.all(d1 >= -1e-6) and np.max(d1) <= per_metre * h * (1.0 + 1e-9)
    assert np.max(np.abs(d2)) <= per_metre * h * h / (2.0 * S) * (1.0 + 1e-6) + 1e-6
    # exact away from the edge: whole rail on the floor, or the part with x >= 0
    on = np.where(xs >= S, LENGTH, LENGTH + xs)
    exact = np.abs(xs) >= S
    expected = np.array([2.0 * floor_law(depth, depth, length)[0] for length in on[exact]])
    np.testing.assert_allclose(f[exact], expected, rtol=1e-12, atol=4 * F_TOL)


# ---------------------------------------------------------------------------- ceiling strike

def _stations():
    """Body stations (x, local skin radius) from the scenario: n strips, cylinder then cone."""
    n = V.body_stations
    x = X_NOZZLE + (np.arange(n) + 0.5) * V.length_m / n
    nose_tip = (1.0 - V.cg_from_nozzle_fraction) * V.length_m
    return x, 0.5 * V.diameter_m * np.clip((nose_tip - x) / V.nose_length_m, 0.0, 1.0)


@pytest.mark.parametrize("theta_deg", [0.0, 2.0])
def test_ceiling_strike_clearance_and_skin_force(theta_deg):
    """Skin 5 cm above the ceiling plane, the whole body under the ceiling: the clearance is
    -0.05 m and each station whose top is above the ceiling pushes down at that top point with
    the pressing law of contact_stiffness_npm."""
    theta = np.deg2rad(theta_deg)
    rot = pitched(theta)
    x, r = _stations()
    n = rot[:, 2]
    top_rel = x[:, None] * rot[:, 0][None, :] + r[:, None] * n[None, :]   # highest skin point
    x_end = H.floor_length_m + H.ramp_length_m
    margin = 2.0 * 10.0 * S        # clear of the ceiling's blended ends
    lo, hi = H.ceiling_aft_x_m + margin - top_rel[:, 0].min(), x_end - margin - top_rel[:, 0].max()
    assert lo < hi
    pos = np.array([0.5 * (lo + hi), 0.0, H.ceiling_height_m + 0.05 - np.max(top_rel[:, 2])])
    np.testing.assert_allclose(float(contact.ceiling_clearance(*_j(pos, rot), V, H)), -0.05, atol=1e-9)
    pen = pos[2] + top_rel[:, 2] - H.ceiling_height_m
    assert np.all((pen < 0.0) | (pen > 1.5 * S))     # no station inside the smoothing band
    hit = pen > 0.0
    assert hit.sum() >= (V.body_stations // 2 if theta_deg == 0.0 else 2)
    loads = [(pos + top_rel[i], -skin_law(pen[i]) * EZ) for i in np.flatnonzero(hit)]
    f, m = totals(pos, rot)
    # the top point comes through a normalisation regularised by 1e-9: r * 5e-10 in, 2e-3 N
    assert_totals(pos, loads, f, m, points=int(hit.sum()))
    # the skin's probes alone carry it: the cradle is far from floor and sill
    forces, _ = contact.cradle_forces(*_j(pos, rot, ZERO3, ZERO3), V, H)
    assert np.all(np.asarray(forces) == 0.0)


# ------------------------------------------------------------------------------ gradients

@pytest.mark.parametrize("moving", [False, True], ids=["static", "sinking"])
def test_sill_force_gradient_matches_central_differences_across_the_band(moving):
    """d(sill force)/d(height) from jax.grad against central differences, from clear of the sill
    to past the band (pen/s from -1.4 to 1.4), for a vehicle tipping 25 deg on the sill, its
    rails clear of the floor: the cradle's force along z, all from the sill. Sinking (and
    rolling aft) adds the damping term, which fades in over the band too, and rolling friction.
    Tolerance: the law is C1 with second-derivative jumps of ~k/s = 2e10 N/m^2 at the band's
    edges, so a 1e-7 m central difference is off by at most ~2e3 N/m, 5e-5 k."""
    theta = TIP
    rot = pitched(theta)
    pos0, _ = clear_pose("pitched", 0.0)                                   # pen = 0 exactly
    assert clearances(pos0 - 1.4 * S / np.cos(theta) * EZ, rot)[0] > 1.5 * S
    vel = np.array([-0.5, 0.0, -1.0]) if moving else ZERO3     # into the sill: v.n < 0
    rot_j, vel_j, zero = _j(rot, vel, ZERO3)

    def sill_force(dz):
        pos = jnp.asarray(pos0) + dz * jnp.array([0.0, 0.0, 1.0])
        forces, _ = contact.cradle_forces(pos, rot_j, vel_j, zero, V, H)
        return jnp.sum(forces[:, 2])

    dzs = -np.linspace(-1.4, 1.4, 57) * S / np.cos(theta) + 1.234e-6
    grad = np.asarray(jax.jit(jax.vmap(jax.grad(sill_force)))(jnp.asarray(dzs)))
    f = jax.jit(jax.vmap(sill_force))
    h = 1e-7
    fd = (np.asarray(f(jnp.asarray(dzs + h))) - np.asarray(f(jnp.asarray(dzs - h)))) / (2 * h)
    assert np.all(np.isfinite(grad))
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-4 * K_SILL)
    # the force grows as the vehicle sinks; past the band, at rest, dF_z/dz = -2 k cos^2(theta)
    assert np.all(grad <= 1e-9)
    assert np.any(grad < -0.5 * K_SILL)
    if not moving:
        np.testing.assert_allclose(grad[-1], -2.0 * K_SILL * np.cos(theta) ** 2, rtol=1e-9)
    # clear of the sill the force and its gradient are exactly zero
    g_clear = float(jax.grad(sill_force)(jnp.asarray(3.0 * S / np.cos(theta))))
    assert g_clear == 0.0 and float(sill_force(jnp.asarray(3.0 * S / np.cos(theta)))) == 0.0


def test_the_skid_tips_support_fades_over_its_end():
    """A level rail whose skid tip rides over the sill: where the tip meets the sill, `ahead`
    of the rail's end (computed here from the circle's geometry), its stiffness is full up to
    TIP_FADE_M / 2 before the tip's end, none from TIP_FADE_M / 2 after, and the C1 step
    1 - smoothstep between; the penetration is the circle's, R + R_t - distance."""
    r_t, w = V.rail_tip_radius_m, contact.TIP_FADE_M
    drop = float(contact.sill_drop(V, H))
    z_axis = -(R + drop)
    z = -drop - 0.05                         # the rail's bottom 5 cm below the sill's top: always pressed
    length = 10.0
    end_tip = float(np.sqrt(2.0 * r_t * contact.TIP_RISE_M))
    seen = []
    for x_e in np.linspace(-(end_tip + w), -0.2, 41):
        aft = np.array([[x_e - length, 0.5, z], [x_e - length, -0.5, z]])
        rails = contact.Rails(jnp.asarray(aft), jnp.array([1.0, 0.0, 0.0]), jnp.array([0.0, 0.0, 1.0]),
                              jnp.asarray(length))
        sup = contact.sill_support(rails, H, drop, r_t)
        centre = np.array([x_e, 0.0, z + r_t])
        to_axis = np.array([centre[0], centre[2] - z_axis])
        dist = np.hypot(*to_axis)
        tip_x = centre[0] - r_t * to_axis[0] / dist
        ahead = tip_x - x_e
        u = np.clip((ahead - (end_tip - 0.5 * w)) / w, 0.0, 1.0)
        fade = 1.0 - u * u * (3.0 - 2.0 * u)
        np.testing.assert_allclose(np.asarray(sup.stiffness), K_SILL * fade, rtol=1e-12, atol=1e-6)
        np.testing.assert_allclose(np.asarray(sup.penetration), R + r_t - dist, rtol=0, atol=1e-12)
        seen.append(fade)
    assert 1.0 in seen and 0.0 in seen and sum(0.0 < f < 1.0 for f in seen) >= 5   # the scan spans the fade


def _tip_normal_slope(x_e, dtype):
    """d(normal_x)/d(x_e) of the sill contact for a level rail whose forward end sits at x_e (the
    sill's axis at x = 0), 2 mm pressed, its aft end 14 m away as in flight: 0 on the straight
    bottom (x_e > 0), about 1 / (R + R_t) on the skid tip (x_e < 0)."""
    r_t = jnp.asarray(V.rail_tip_radius_m, dtype)
    drop = float(contact.sill_drop(V, H))
    z = -drop - 2.0e-3
    hold = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype) if isinstance(x, float) else x, H)

    def normal_x(x):
        aft = jnp.stack([jnp.stack([x - 14.0, jnp.asarray(0.5, dtype), jnp.asarray(z, dtype)]),
                         jnp.stack([x - 14.0, jnp.asarray(-0.5, dtype), jnp.asarray(z, dtype)])])
        rails = contact.Rails(aft, jnp.array([1.0, 0.0, 0.0], dtype), jnp.array([0.0, 0.0, 1.0], dtype),
                              jnp.asarray(14.0, dtype))
        return contact.sill_support(rails, hold, jnp.asarray(drop, dtype), r_t).normals[0, 0]
    return float(jax.jacfwd(normal_x)(jnp.asarray(x_e, dtype)))


@pytest.mark.parametrize("x_e", [-8e-3, -3e-3, -1e-3, -3e-4, 3e-4, 1e-3, 3e-3, 8e-3])
def test_the_skid_tip_takes_over_exactly_at_the_rails_end_in_float32(x_e):
    """The straight bottom hands over to the skid tip where the tip's contact point passes the
    bottom's end. Within millimetres of the end the two penetrations differ only by x^2 / 2R_t
    (2e-6 m at 9 mm), below float32's rounding of the tip's, a difference of 20 m lengths: chosen
    by comparing them, float32 picked either branch at random there, and with it the slope of the
    contact normal (0 on the bottom, 1 / (R + R_t) on the tip), which set the forward-mode
    derivative of every metric percents off float64's. Chosen by the point's place, float32 and
    float64 take the same branch to the tenth of a millimetre."""
    slope64 = _tip_normal_slope(x_e, jnp.float64)
    slope32 = _tip_normal_slope(x_e, jnp.float32)
    expect = 0.0 if x_e > 0 else 1.0 / (R + float(V.rail_tip_radius_m))
    assert abs(slope64 - expect) <= 1e-3 * abs(1.0 / (R + float(V.rail_tip_radius_m)))
    assert abs(slope32 - slope64) <= 1e-2 * abs(1.0 / (R + float(V.rail_tip_radius_m))), (slope32, slope64)
