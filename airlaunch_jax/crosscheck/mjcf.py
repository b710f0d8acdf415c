"""The hold and the vehicle on its cradle as an MJCF (MuJoCo XML) model, for cross-checks.

`to_mjcf(scenario)` builds the XML as a plain string from concrete values of the scenario,
so it needs no MuJoCo installed; `mujoco.MjModel.from_xml_string` loads it.

Frames are the simulator's: the MJCF world frame is the carrier frame (origin on the sill,
x forward along the floor, y to the left, z up normal to the floor), so gravity points
aft and down by the carrier's pitch. The vehicle is one free body whose frame sits at its
centre of gravity with x toward the nose; its mass and principal inertia are given
explicitly (not from the geoms), exactly those of `physics.vehicle_body`.

Geometry (carrier frame, L = floor + ramp length, R = sill radius):
- floor and ramp: a box whose top face is z = 0 over 0 <= x <= L, 2 R thick;
- sill: a capsule along y, axis at x = 0, z = -R, radius R: the rounded aft edge of the
  ramp, tangent to the floor at x = 0 and to the floor box's underside;
- ceiling: a box whose underside is z = ceiling height over ceiling_aft_x <= x <= L;
- side walls: boxes with inner faces y = +-width / 2 over 0 <= x <= L, 0 <= z <= ceiling height;
- vehicle skin: a cylinder from the nozzle end to the nose cone's base, and the cone (a
  convex mesh given by its vertices);
- cradle: two thin boxes whose bottom faces are the rail lines, body y = +-half spacing,
  body z = -(radius + cradle height), body x from the cradle's aft end to its forward end,
  and ahead of each a skid tip (a convex mesh whose bottom is the simulator's tip arc).

Contact filtering (contype / conaffinity bits): the rails touch only the floor and the
sill (bit 1), the tips only the sill (bit 4); the skin touches only the ceiling and the
walls (bit 2). Friction is
sliding only (condim 3, elliptic cone): the rolling coefficient on rails, floor and sill,
the side coefficient on skin, ceiling and walls. Air loads are absent.

Parachute (when the scenario has one): the canopy is a mocap body, a dome of the inflated
diameter (INFLATED_DIAMETER_RATIO of the nominal) with its suspension lines drawn to the confluence point, placed at the simulator's
initial canopy pose; the riser is a spatial tendon from a site on the nozzle to a site at the
confluence point. Both are drawn and touch nothing: the canopy has no degrees of freedom and
no contacts, the tendon no stiffness, so in MuJoCo's own viewer the system is shown whole
while the vehicle's motion is gravity and contact only. In `airlaunch_jax.crosscheck.mjx` the canopy
follows the simulator's Kirchhoff equations and the riser force reaches the nozzle through
`xfrc_applied` (docs/mjx.md says why); a renderer moves the mocap body to the canopy's pose.

`mjx=True` gives the variant MJX steps, without the drawn canopy and riser (they take no
part in the mechanics; MJX would compile their mesh and pose in as constants). MJX has no cylinder-box collision, so the
skin is a capsule of the body's radius whose flat aft end is rounded off (its cylindrical
flank, the part that can meet a wall or the ceiling, is the same), and the nose cone has
NOSE_SEGMENTS_MJX = 12 sides, its base edges up to 3.7 cm inside the true cone (the mesh-box
collision code MJX compiles for the nose is half its compilation time, and grows with the sides).
"""
import dataclasses
import math

import jax
import numpy as np

from ..physics.atmosphere import G0_MPS2
from ..physics import vehicle_body
from ..model.scenario import ChuteModel
from ..sim.state import initial_state

RAIL_HALF_HEIGHT_M = 0.05    # rail boxes: thin, so that their ends are sharp edges
RAIL_HALF_WIDTH_M = 0.05
SHELL_HALF_THICKNESS_M = 0.1  # ceiling and side walls
NOSE_SEGMENTS = 32            # sides of the polygonal cone of the nose
NOSE_SEGMENTS_MJX = 12        # MJX: its mesh-box collision code dominates compilation; 12 sides: 3.7 cm inside the cone at most
CANOPY_SEGMENTS = 16          # drawn dome: sides of its polygon
CANOPY_RINGS = 4              # drawn dome: latitude rings
CANOPY_DEPTH_RATIO = 0.5      # drawn dome: depth / inflated radius [est: a ring-slot canopy is shallow]
INFLATED_DIAMETER_RATIO = 0.7  # drawn dome: inflated / nominal diameter (Knacke: Dp/D0 ~ 0.67-0.7)
LINES_DRAWN = 8               # suspension lines drawn
RISER_WIDTH_M = 0.08          # riser's drawn radius (wider than the real ~2 cm strap, to be seen)

# Stiff contact. MuJoCo's contacts are soft constraints with a time constant tau and a damping
# ratio (solref), and an impedance d (solimp) that rises from 0.95 to 0.99 over 1 mm of
# overlap. At rest a contact carrying the acceleration a sinks by about (1 - d) / d * a * tau^2
# (~0.01 mm here). We take tau = 5 ms, critically damped, with the 0.5 ms step (tau must
# exceed two steps; ten resolve it): the deepest overlap over a tip-off is ~0.04 mm, the
# cradle's rocking chatter on its corner contacts stays small, and exit time, pitch and
# pitch rate at exit are within 0.01 %, 0.05 deg and 0.5 % of those at a 0.1 ms step.
STIFF_SOLREF = (0.005, 1.0)
STIFF_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)
# MuJoCo's defaults (tau = 20 ms): softer, still < 1 mm of overlap; for sensitivity checks
SOFT_SOLREF = (0.02, 1.0)
SOFT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)


TIP_SEGMENTS = 16


def _tip_vertices(x_end, y, z_rail, tip_radius):
    """Body-frame vertices of a rail's skid tip: its bottom is the arc of `tip_radius` tangent to
    the rail's bottom at x_end, rising `contact.TIP_RISE_M` over `contact.tip_length`; its top is
    the rail's top. Convex, so MuJoCo's hull of these points is the tip itself."""
    from ..physics.contact import TIP_RISE_M, tip_length
    length = float(tip_length(tip_radius))
    pts = []
    for i in range(TIP_SEGMENTS + 1):
        ds = length * i / TIP_SEGMENTS
        z = z_rail + tip_radius - math.sqrt(tip_radius * tip_radius - ds * ds)
        for dy in (-RAIL_HALF_WIDTH_M, RAIL_HALF_WIDTH_M):
            pts.append((x_end + ds, y + dy, z))
    for dy in (-RAIL_HALF_WIDTH_M, RAIL_HALF_WIDTH_M):
        pts.append((x_end, y + dy, z_rail + 2.0 * RAIL_HALF_HEIGHT_M))
        pts.append((x_end + length, y + dy, z_rail + 2.0 * RAIL_HALF_HEIGHT_M))
    assert TIP_RISE_M < 2.0 * RAIL_HALF_HEIGHT_M
    return " ".join(_vec(*p) for p in pts)


def jax_float64():
    """Context in which JAX computes in double precision, whatever the global setting."""
    enable = getattr(jax, "enable_x64", None)
    if enable is None:                               # older JAX: the experimental spelling
        from jax.experimental import enable_x64 as enable
    return enable(True)


def _num(x):
    """A concrete scalar as the shortest decimal that reads back to the same double."""
    return repr(float(x))


def _vec(*xs):
    return " ".join(_num(x) for x in xs)


def _box(name, cls, centre, half, rgba):
    """Box geom with its centre and half sizes along the frame's axes (world or body frame)."""
    return (f'<geom name="{name}" class="{cls}" type="box" pos="{_vec(*centre)}" '
            f'size="{_vec(*half)}" rgba="{rgba}"/>')


def _join(lines, indent):
    return ("\n" + " " * indent).join(lines)


def _nose_vertices(x_base, x_tip, radius, segments=NOSE_SEGMENTS):
    """Vertices of the nose cone (body frame): a polygon on the base circle, and the tip."""
    pts = [(x_base, radius * math.cos(a), radius * math.sin(a))
           for a in np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)]
    pts.append((x_tip, 0.0, 0.0))
    return " ".join(_vec(*p) for p in pts)


def _canopy_vertices(radius):
    """Canopy body frame (origin at the aerodynamic centre, x toward the riser): a dome whose
    rim, of the inflated radius, lies in the plane x = 0 and whose crown is CANOPY_DEPTH_RATIO
    of the radius behind it. Convex (MuJoCo draws and would collide its hull)."""
    depth = CANOPY_DEPTH_RATIO * radius
    pts = [(-depth, 0.0, 0.0)]
    for i in range(1, CANOPY_RINGS + 1):
        phi = 0.5 * math.pi * i / CANOPY_RINGS          # from the crown to the rim
        r, x = radius * math.sin(phi), -depth * math.cos(phi)
        pts += [(x, r * math.cos(a), r * math.sin(a))
                for a in np.linspace(0.0, 2.0 * math.pi, CANOPY_SEGMENTS, endpoint=False)]
    return " ".join(_vec(*p) for p in pts)


def canopy_radius(chute):
    """Drawn (inflated) canopy radius, m: INFLATED_DIAMETER_RATIO of the nominal diameter."""
    from ..physics.parachute import nominal_diameter
    return 0.5 * INFLATED_DIAMETER_RATIO * float(nominal_diameter(chute))


def _canopy_pose(scenario):
    """The simulator's initial canopy position (carrier axes) and attitude, as floats."""
    with jax_float64():
        cs = initial_state(scenario).chute
        if cs is None:       # the tension model has no canopy state: draw it where it would start
            scenario = dataclasses.replace(scenario, chute=dataclasses.replace(scenario.chute,
                                                                               model=ChuteModel.KIRCHHOFF))
            cs = initial_state(scenario).chute
        return [float(x) for x in cs.position_m], [float(x) for x in cs.quaternion]


def _canopy_xml(scenario):
    """The mocap canopy body with its dome, drawn lines and the riser's confluence site."""
    from ..physics.parachute import line_length
    c = scenario.chute
    pos, quat = _canopy_pose(scenario)
    radius = canopy_radius(c)
    ls = float(line_length(c))
    lines = []
    for i, a in enumerate(np.linspace(0.0, 2.0 * math.pi, LINES_DRAWN, endpoint=False)):
        rim = (0.0, radius * math.cos(a), radius * math.sin(a))
        lines.append(f'<geom name="line_{i}" class="drawn" type="capsule" size="0.01" '
                     f'fromto="{_vec(*rim, ls, 0.0, 0.0)}" rgba="0.9 0.9 0.8 1"/>')
    return f"""<body name="canopy" mocap="true" pos="{_vec(*pos)}" quat="{_vec(*quat)}">
      <!-- guide parachute, drawn: origin at the aerodynamic centre, x toward the riser; no
           degrees of freedom, no contacts (its motion is the simulator's Kirchhoff canopy) -->
      <geom name="canopy" class="drawn" type="mesh" mesh="canopy" rgba="1 0.55 0.1 1" material="canopy"/>
      {_join(lines, 6)}
      <site name="confluence" pos="{_vec(ls, 0.0, 0.0)}" size="0.05"/>
    </body>"""


def _look_at(pos, target):
    """MJCF xyaxes of a camera at `pos` looking at `target`, image up toward +z (the floor's
    normal): the camera looks along its -z, x is to the image's right."""
    d = np.asarray(target, float) - np.asarray(pos, float)
    d /= np.linalg.norm(d)
    x = np.cross(d, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(x, d)
    return _vec(*x, *y)


SIDE_CAMERA_M = (-15.0, -75.0, 0.0)   # from the vehicle's CG: on its right, 15 m aft (the canopy is ~40 m aft)
CHASE_CAMERA_M = (-45.0, -30.0, 22.0)  # from the vehicle's CG: aft, right and above


def _concrete_pose(scenario):
    """The simulator's initial CG position and attitude (body to carrier), as floats."""
    with jax_float64():
        vs = initial_state(scenario).vehicle
        return [float(x) for x in vs.position_m], [float(x) for x in vs.quaternion]


def _rail_bottom_corners(vehicle):
    """Body-frame corners of the rails' bottom faces, shape (8, 3)."""
    x_aft, x_fwd, rail_y, z_rail = (float(a) for a in vehicle_body.rail_ends(vehicle))
    return np.array([(x, side * rail_y + dy, z_rail) for x in (x_aft, x_fwd) for side in (1.0, -1.0)
                     for dy in (-RAIL_HALF_WIDTH_M, RAIL_HALF_WIDTH_M)])


def _on_floor_height(vehicle, quat):
    """CG height at which the lowest rail corner just touches the floor, attitude kept."""
    w, x, y, z = quat
    row_z = np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])
    return -float(np.min(_rail_bottom_corners(vehicle) @ row_z))


def _inertia(vehicle):
    with jax_float64():
        return [float(x) for x in vehicle_body.inertia_diag(vehicle)]


def to_mjcf(scenario, *, stiff=True, timestep_s=5e-4, mjx=False) -> str:
    """MJCF XML of the hold and the vehicle with its cradle, at the simulator's initial state,
    with the parachute and riser drawn when the scenario has one.

    stiff: MuJoCo contacts with a 5 ms time constant (hundredths of a millimetre of overlap
    under the weight); False keeps MuJoCo's default 20 ms. timestep_s: the model's step.
    mjx: the variant MJX can collide (capsule skin, coarser nose cone; module docstring).
    """
    carrier, hold, v = scenario.carrier, scenario.hold, scenario.vehicle
    pitch = math.radians(float(carrier.pitch_deg))
    gravity = (-G0_MPS2 * math.sin(pitch), 0.0, -G0_MPS2 * math.cos(pitch))
    solref, solimp = (STIFF_SOLREF, STIFF_SOLIMP) if stiff else (SOFT_SOLREF, SOFT_SOLIMP)

    length_end = float(hold.floor_length_m) + float(hold.ramp_length_m)
    half_width = 0.5 * float(hold.width_m)
    height = float(hold.ceiling_height_m)
    r_sill = float(hold.sill_radius_m)
    t = SHELL_HALF_THICKNESS_M
    mu_roll, mu_side = float(hold.friction_coefficient), float(hold.side_friction_coefficient)

    radius = float(vehicle_body.radius(v))
    x_nozzle = float(vehicle_body.nozzle_x(v))
    x_nose = float(vehicle_body.nose_x(v))
    x_cone = x_nose - float(v.nose_length_m)
    x_aft, x_fwd, rail_y, z_rail = (float(a) for a in vehicle_body.rail_ends(v))
    pos, quat = _concrete_pose(scenario)
    inertia = _inertia(v)
    on_floor = [pos[0], pos[1], _on_floor_height(v, quat)]

    if mjx:
        skin = (f'<geom name="skin" class="enclosure" type="capsule" size="{_num(radius)}" '
                f'fromto="{_vec(x_nozzle + radius, 0.0, 0.0, x_cone, 0.0, 0.0)}" rgba="0.9 0.9 0.92 1"/>')
    else:
        skin = (f'<geom name="skin" class="enclosure" type="cylinder" size="{_num(radius)}" '
                f'fromto="{_vec(x_nozzle, 0.0, 0.0, x_cone, 0.0, 0.0)}" rgba="0.9 0.9 0.92 1"/>')
    # the MJX variant leaves the drawn canopy out: it has no part in the mechanics, and MJX
    # keeps meshes and keyframes as compile-time constants, so its size and pose (which move
    # with the drag area and the carrier pitch) would recompile MJX's step for every case
    has_chute = scenario.chute is not None and not mjx
    canopy = _canopy_xml(scenario) if has_chute else ""
    canopy_mesh = (f'<mesh name="canopy" vertex="{_canopy_vertices(canopy_radius(scenario.chute))}"/>\n'
                   '    <material name="canopy" rgba="1 0.55 0.1 1" emission="0.6"/>'
                   if has_chute else "")
    riser = (f"""<tendon>
    <!-- the riser, drawn from the nozzle to the confluence point; no stiffness: it exerts no force -->
    <spatial name="riser" width="{_num(RISER_WIDTH_M)}" rgba="0.95 0.85 0.2 1">
      <site site="nozzle"/>
      <site site="confluence"/>
    </spatial>
  </tendon>""" if has_chute else "")
    nose_segments = NOSE_SEGMENTS_MJX if mjx else NOSE_SEGMENTS
    shell = "0.6 0.6 0.65 0.3"
    mid_x = 0.5 * length_end
    world = [
        _box("floor", "support", (mid_x, 0.0, -r_sill), (mid_x, half_width, r_sill), "0.55 0.55 0.6 1"),
        f'<geom name="sill" class="support" conaffinity="5" type="capsule" size="{_num(r_sill)}" '
        f'fromto="{_vec(0.0, -half_width, -r_sill, 0.0, half_width, -r_sill)}" rgba="0.8 0.5 0.2 1"/>',
    ]
    aft_x = float(hold.ceiling_aft_x_m)
    if length_end > aft_x:    # else no ceiling stands over the floor
        world.append(_box("ceiling", "enclosure", (0.5 * (aft_x + length_end), 0.0, height + t),
                          (0.5 * (length_end - aft_x), half_width + 2.0 * t, t), shell))
    for name, side in (("wall_left", 1.0), ("wall_right", -1.0)):
        world.append(_box(name, "enclosure", (mid_x, side * (half_width + t), 0.5 * height),
                          (mid_x, t, 0.5 * height), shell))
    rail_half = (0.5 * (x_fwd - x_aft), RAIL_HALF_WIDTH_M, RAIL_HALF_HEIGHT_M)
    rails = [_box(f"rail_{name}", "support", (0.5 * (x_aft + x_fwd), side * rail_y, z_rail + RAIL_HALF_HEIGHT_M),
                  rail_half, "0.3 0.3 0.3 1")
             for name, side in (("left", 1.0), ("right", -1.0))]
    tip_radius = float(v.rail_tip_radius_m)
    tips = [f'<geom name="tip_{name}" class="support" contype="4" conaffinity="4" type="mesh" '
            f'mesh="tip_{name}" rgba="0.3 0.3 0.3 1"/>' for name in ("left", "right")]
    tip_meshes = [f'<mesh name="tip_{name}" vertex="{_tip_vertices(x_fwd, side * rail_y, z_rail, tip_radius)}"/>'
                  for name, side in (("left", 1.0), ("right", -1.0))]
    return f"""<mujoco model="airlaunch_tipoff">
  <!-- World frame = the carrier frame: origin on the sill (aft edge of the ramp), x forward
       along the floor, y to the left, z up normal to the floor. The carrier flies level at
       pitch {float(carrier.pitch_deg)!r} deg, so gravity in this frame is
       (-g sin(pitch), 0, -g cos(pitch)) with g = {G0_MPS2!r} m/s^2. No air loads; the parachute,
       if any, is drawn and exerts no force (see airlaunch_jax/crosscheck/mjcf.py). -->
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <visual>
    <!-- offscreen buffer for the renderer (airlaunch render), and a far clipping plane that
         reaches the canopy tens of metres behind the sill -->
    <global offwidth="1280" offheight="720"/>
    <map znear="0.01" zfar="500"/>
  </visual>
  <option timestep="{_num(timestep_s)}" gravity="{_vec(*gravity)}" cone="elliptic" integrator="implicitfast"/>
  <!-- contact: time constant {solref[0]!r} s, critical damping; impedance {solimp[0]!r}-{solimp[1]!r} -->
  <default>
    <geom condim="3" solref="{_vec(*solref)}" solimp="{_vec(*solimp)}"/>
    <!-- bit 1: cradle rails on floor and sill, rolling coefficient -->
    <default class="support">
      <geom contype="1" conaffinity="1" friction="{_vec(mu_roll, 0.0, 0.0)}"/>
    </default>
    <!-- bit 2: vehicle skin on ceiling and walls, side (sliding) coefficient -->
    <default class="enclosure">
      <geom contype="2" conaffinity="2" friction="{_vec(mu_side, 0.0, 0.0)}"/>
    </default>
    <!-- drawn only: no contacts -->
    <default class="drawn">
      <geom contype="0" conaffinity="0"/>
    </default>
  </default>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.15 0.25 0.45"
             width="64" height="64"/>
    <mesh name="nose_cone" vertex="{_nose_vertices(x_cone, x_nose, radius, nose_segments)}"/>
    {_join(tip_meshes, 4)}
    {canopy_mesh}
  </asset>
  <worldbody>
    <light name="hold_light" pos="{_vec(0.5 * length_end, 0.0, height + 10.0)}" dir="0 0 -1" directional="true"/>
    {_join(world, 4)}
    <body name="vehicle" pos="{_vec(*pos)}" quat="{_vec(*quat)}">
      <!-- body frame at the CG, x toward the nose, z away from the cradle -->
      <freejoint name="vehicle"/>
      <inertial pos="0 0 0" mass="{_num(v.mass_kg)}" diaginertia="{_vec(*inertia)}"/>
      {skin}
      <geom name="nose" class="enclosure" type="mesh" mesh="nose_cone" rgba="0.9 0.3 0.2 1"/>
      <site name="nozzle" pos="{_vec(x_nozzle, 0.0, 0.0)}" size="0.05"/>
      <!-- cameras that follow the CG (orientation fixed in the carrier frame): "side" from the
           right, x forward to the image's right; "chase" from aft, right and above -->
      <camera name="side" mode="trackcom" pos="{_vec(*SIDE_CAMERA_M)}"
              xyaxes="{_look_at(SIDE_CAMERA_M, (SIDE_CAMERA_M[0], 0.0, 0.0))}" fovy="45"/>
      <camera name="chase" mode="trackcom" pos="{_vec(*CHASE_CAMERA_M)}"
              xyaxes="{_look_at(CHASE_CAMERA_M, (-12.0, 0.0, 0.0))}" fovy="50"/>
      {_join(rails, 6)}
      <!-- skid tips (bit 4: the sill only): arcs tangent to the rails' bottoms at their forward ends -->
      {_join(tips, 6)}
    </body>
    {canopy}
  </worldbody>
  {riser}
  <!-- The body pose above is the simulator's initial state, whose rails sink into its compliant
       floor by the static deflection (millimetres). Against this stiff floor that overlap would be
       expelled within a few milliseconds and throw the vehicle up; the key "on_floor" is the same
       pose with the rails just touching the floor, where a roll-out should start. -->
  <keyframe>
    <key name="on_floor" qpos="{_vec(*on_floor, *quat)}"/>
  </keyframe>
</mujoco>
"""
