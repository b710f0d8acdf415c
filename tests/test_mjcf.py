"""The MJCF export: plain XML without MuJoCo; with MuJoCo, the model loads for the default and
for random valid scenarios, with the scenario's mass properties and geometry."""
import dataclasses
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import jax
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.physics.atmosphere import G0_MPS2
from airlaunch_jax.crosscheck.mjcf import to_mjcf
from airlaunch_jax.physics import vehicle_body
from airlaunch_jax.sim.state import initial_state

jax.config.update("jax_enable_x64", True)

DEFAULT = aj.default_scenario()


def _with(scenario, part, **changes):
    return dataclasses.replace(scenario, **{part: dataclasses.replace(getattr(scenario, part), **changes)})


# ---------------------------------------------------------------------------- without MuJoCo

def test_export_needs_no_mujoco():
    """With `import mujoco` made to fail, the module imports and writes well-formed XML."""
    code = ("import sys; sys.modules['mujoco'] = None\n"
            "import airlaunch_jax as aj\n"
            "import xml.etree.ElementTree as ET\n"
            "root = ET.fromstring(aj.to_mjcf(aj.default_scenario()))\n"
            "print(root.tag, len(list(root.find('worldbody').iter('geom'))))\n")
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    # floor, sill, ceiling, 2 walls, skin, nose, 2 rails, 2 tips; the canopy and its 8 drawn lines
    assert out.stdout.split() == ["mujoco", "20"]


def test_xml_states_frame_and_gravity():
    text = to_mjcf(DEFAULT)
    root = ET.fromstring(text)
    th = math.radians(DEFAULT.carrier.pitch_deg)
    gravity = [float(x) for x in root.find("option").get("gravity").split()]
    np.testing.assert_allclose(gravity, [-G0_MPS2 * math.sin(th), 0.0, -G0_MPS2 * math.cos(th)], rtol=1e-15)
    assert "carrier frame" in text and "gravity" in text      # the comment stating the frame
    assert root.find("compiler").get("inertiafromgeom") == "false"


def test_cli_writes_the_model(tmp_path, capsys):
    from airlaunch_jax.cli import main

    out = tmp_path / "models" / "scene.xml"
    assert main(["export-mjcf", "--out", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    assert out.read_text() == to_mjcf(DEFAULT)
    assert main(["export-mjcf", "--scenario", str(tmp_path / "missing.toml"), "--out", str(out)]) == 2


# ------------------------------------------------------------------------------ with MuJoCo

def _corners(model, data, name, face=None):
    """World corners of a box geom, optionally of one face only (axis, sign) in geom axes."""
    g = model.geom(name).id
    half = model.geom_size[g]
    signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=float)
    if face is not None:
        axis, sign = face
        signs = signs[signs[:, axis] == sign]
    return data.geom_xpos[g] + (signs * half) @ data.geom_xmat[g].reshape(3, 3).T


def _bounds(model, data, name):
    c = _corners(model, data, name)
    return c.min(axis=0), c.max(axis=0)


def _collide(model, a, b):
    ga, gb = model.geom(a).id, model.geom(b).id
    return bool((model.geom_contype[ga] & model.geom_conaffinity[gb])
                or (model.geom_contype[gb] & model.geom_conaffinity[ga]))


def check_model(scenario, mjx=False):
    """Load the scenario's MJCF and check mass properties, pose and every geom's placement;
    return how far the key "on_floor" raises the vehicle above the simulator's initial pose."""
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_string(to_mjcf(scenario, mjx=mjx))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    v, hold, carrier = scenario.vehicle, scenario.hold, scenario.carrier
    tight = dict(rtol=1e-12, atol=1e-12)

    # gravity in carrier axes, mass properties exactly the scenario's, frame at the CG
    th = math.radians(float(carrier.pitch_deg))
    np.testing.assert_allclose(model.opt.gravity, [-G0_MPS2 * math.sin(th), 0.0, -G0_MPS2 * math.cos(th)],
                               **tight)
    b = model.body("vehicle").id
    assert model.body_mass[b] == float(v.mass_kg)
    np.testing.assert_allclose(model.body_inertia[b], np.asarray(vehicle_body.inertia_diag(v)), **tight)
    np.testing.assert_allclose(model.body_ipos[b], 0.0, atol=0.0)
    np.testing.assert_allclose(model.body_iquat[b], [1.0, 0.0, 0.0, 0.0], atol=0.0)
    assert model.nv == 6 and model.body_mass.sum() == float(v.mass_kg)

    # initial pose: the simulator's initial state; key "on_floor": rails just on the floor
    vs = initial_state(scenario).vehicle
    np.testing.assert_allclose(data.qpos[:3], np.asarray(vs.position_m), **tight)
    np.testing.assert_allclose(data.qpos[3:7], np.asarray(vs.quaternion), **tight)
    rot = data.xmat[b].reshape(3, 3)
    pos = data.xpos[b].copy()

    # rails: bottom faces on the lines body y = +-half spacing, z = z_rail, from x_aft to x_fwd
    x_aft, x_fwd, half_w, z_rail = (float(a) for a in vehicle_body.rail_ends(v))
    for name, side in (("rail_left", 1.0), ("rail_right", -1.0)):
        bottom = _corners(model, data, name, face=(2, -1.0))
        body = (bottom - pos) @ rot                    # back to body axes
        np.testing.assert_allclose(body[:, 2], z_rail, atol=1e-9)
        np.testing.assert_allclose(sorted(set(np.round(body[:, 0], 9))), [x_aft, x_fwd], atol=1e-9)
        np.testing.assert_allclose(body[:, 1].mean(), side * half_w, atol=1e-9)
        assert np.ptp(body[:, 1]) < 0.2                   # a thin rail
    # skin: cylinder from the nozzle to the nose cone's base (MJX: a capsule whose aft cap ends
    # at the nozzle); the cone ends at the nose
    g = model.geom("skin").id
    radius = float(vehicle_body.radius(v))
    x_cone = float(vehicle_body.nose_x(v)) - float(v.nose_length_m)
    x_aft_skin = float(vehicle_body.nozzle_x(v)) + (radius if mjx else 0.0)
    centre = (data.geom_xpos[g] - pos) @ rot
    kind = mujoco.mjtGeom.mjGEOM_CAPSULE if mjx else mujoco.mjtGeom.mjGEOM_CYLINDER
    assert model.geom_type[g] == kind
    np.testing.assert_allclose(model.geom_size[g, :2], [radius, 0.5 * (x_cone - x_aft_skin)], rtol=1e-12)
    np.testing.assert_allclose(centre, [0.5 * (x_cone + x_aft_skin), 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(np.abs(rot.T @ data.geom_xmat[g].reshape(3, 3)[:, 2]), [1.0, 0.0, 0.0], atol=1e-9)
    g = model.geom("nose").id
    m = model.geom_dataid[g]
    verts = model.mesh_vert[model.mesh_vertadr[m]:model.mesh_vertadr[m] + model.mesh_vertnum[m]]
    world = data.geom_xpos[g] + verts @ data.geom_xmat[g].reshape(3, 3).T
    body = (world - pos) @ rot
    np.testing.assert_allclose(body[:, 0].max(), float(vehicle_body.nose_x(v)), atol=1e-6)
    np.testing.assert_allclose(body[:, 0].min(), x_cone, atol=1e-6)
    np.testing.assert_allclose(np.max(np.hypot(body[:, 1], body[:, 2])), radius, rtol=1e-6)

    # hold: floor top z = 0 over [0, floor + ramp], sill cylinder tangent to it at x = 0
    x_end = float(hold.floor_length_m) + float(hold.ramp_length_m)
    half_width, height, r_sill = 0.5 * float(hold.width_m), float(hold.ceiling_height_m), float(hold.sill_radius_m)
    lo, hi = _bounds(model, data, "floor")
    np.testing.assert_allclose([lo[0], hi[0], hi[2], lo[2]], [0.0, x_end, 0.0, -2 * r_sill], atol=1e-9)
    np.testing.assert_allclose([lo[1], hi[1]], [-half_width, half_width], atol=1e-9)
    g = model.geom("sill").id
    assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
    np.testing.assert_allclose(data.geom_xpos[g], [0.0, 0.0, -r_sill], atol=1e-12)
    np.testing.assert_allclose(model.geom_size[g, :2], [r_sill, half_width], rtol=1e-12)
    np.testing.assert_allclose(np.abs(data.geom_xmat[g].reshape(3, 3)[:, 2]), [0.0, 1.0, 0.0], atol=1e-12)
    if x_end > float(hold.ceiling_aft_x_m):
        lo, hi = _bounds(model, data, "ceiling")
        np.testing.assert_allclose([lo[0], hi[0], lo[2]], [float(hold.ceiling_aft_x_m), x_end, height], atol=1e-9)
        assert lo[1] < -half_width and hi[1] > half_width
    for name, inner in (("wall_left", half_width), ("wall_right", -half_width)):
        lo, hi = _bounds(model, data, name)
        face = lo[1] if inner > 0 else hi[1]
        np.testing.assert_allclose([face, lo[0], hi[0], lo[2], hi[2]], [inner, 0.0, x_end, 0.0, height], atol=1e-9)

    # contacts: rails with floor and sill only, skin and nose with ceiling and walls only
    enclosure = ["wall_left", "wall_right"] + (["ceiling"] if x_end > float(hold.ceiling_aft_x_m) else [])
    for rail in ("rail_left", "rail_right"):
        assert _collide(model, rail, "floor") and _collide(model, rail, "sill")
        assert not any(_collide(model, rail, n) for n in enclosure)
    for skin in ("skin", "nose"):
        assert all(_collide(model, skin, n) for n in enclosure)
        assert not _collide(model, skin, "floor") and not _collide(model, skin, "sill")
    mu = float(hold.friction_coefficient)
    for name in ("floor", "sill", "rail_left", "rail_right"):
        np.testing.assert_allclose(model.geom_friction[model.geom(name).id], [mu, 0.0, 0.0], atol=0.0)
        assert model.geom_condim[model.geom(name).id] == 3

    # parachute: a mocap canopy at the simulator's initial canopy pose, drawn only; the riser
    # tendon from the nozzle to the confluence point at its unstretched length
    if scenario.chute is None or mjx:          # the MJX variant leaves the drawn canopy out
        assert model.nmocap == 0 and model.ntendon == 0
    else:
        cs = initial_state(scenario).chute
        c = model.body("canopy").id
        assert model.body_mocapid[c] == 0 and model.body_dofnum[c] == 0 and model.body_mass[c] == 0.0
        np.testing.assert_allclose(data.mocap_pos[0], np.asarray(cs.position_m), **tight)
        np.testing.assert_allclose(data.mocap_quat[0], np.asarray(cs.quaternion), **tight)
        for gi in np.nonzero(model.geom_bodyid == c)[0]:
            assert model.geom_contype[gi] == 0 and model.geom_conaffinity[gi] == 0
        np.testing.assert_allclose(data.site_xpos[model.site("nozzle").id],
                                   pos + rot[:, 0] * float(vehicle_body.nozzle_x(v)), atol=1e-9)
        np.testing.assert_allclose(data.ten_length[model.tendon("riser").id], float(scenario.chute.riser_length_m),
                                   rtol=1e-9)
        assert model.tendon_stiffness[0] == 0.0 and model.tendon_damping[0] == 0.0

    # the key "on_floor": same pose raised so that the lowest rail corner touches z = 0
    mujoco.mj_resetDataKeyframe(model, data, model.key("on_floor").id)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qpos[[0, 1]], np.asarray(vs.position_m)[:2], atol=0.0)
    np.testing.assert_allclose(data.qpos[3:7], np.asarray(vs.quaternion), **tight)
    lowest = min(_corners(model, data, n, face=(2, -1.0))[:, 2].min() for n in ("rail_left", "rail_right"))
    assert abs(lowest) < 1e-9
    raised = data.qpos[2] - float(vs.position_m[2])    # the simulator's static floor deflection
    assert raised >= -1e-12
    return raised


def test_default_model_loads_with_the_scenarios_mass_and_geometry():
    raised = check_model(DEFAULT)
    assert raised < 0.01          # a few millimetres for the default vehicle


# fields the MJCF depends on, drawn uniformly in their declared ranges; the others keep
# their defaults (contact laws, air loads) and the simulator's step is made small so that
# its stability check refuses no draw: only geometric inconsistency is skipped
DRAWN = {
    "carrier": ("pitch_deg",),
    "hold": ("floor_length_m", "ramp_length_m", "width_m", "ceiling_height_m", "ceiling_aft_x_m",
             "friction_coefficient", "side_friction_coefficient", "sill_radius_m"),
    "vehicle": ("length_m", "mass_kg", "diameter_m", "cg_from_nozzle_fraction", "nose_length_m",
                "cradle_height_m", "cradle_aft_m", "cradle_fwd_m", "cradle_half_width_m",
                "nozzle_to_sill_m", "lateral_offset_m", "yaw_deg"),
}


def _random_scenario(rng):
    s = _with(DEFAULT, "sim", dt_s=1e-4, output_interval_s=1e-3)
    for part, names in DRAWN.items():
        meta = {f.name: f.metadata for f in dataclasses.fields(type(getattr(s, part)))}
        draws = {}
        for name in names:
            lo, hi = meta[name]["range"]
            x = rng.uniform(lo, hi)
            while meta[name].get("lo_open") and x <= lo:
                x = rng.uniform(lo, hi)
            draws[name] = float(x)
        s = _with(s, part, **draws)
    return s


def _valid_random_scenarios(n, seed=20240601, max_tries=20_000):
    rng = np.random.default_rng(seed)
    kept = []
    for _ in range(max_tries):
        s = _random_scenario(rng)
        try:
            aj.validate(s)
        except aj.ScenarioError:
            continue
        kept.append(s)
        if len(kept) == n:
            return kept
    raise AssertionError(f"only {len(kept)} of {n} valid scenarios in {max_tries} draws")


def test_random_valid_scenarios_load_with_their_mass_and_geometry():
    pytest.importorskip("mujoco")
    for s in _valid_random_scenarios(50):
        check_model(s)


def test_default_without_parachute_has_no_canopy():
    check_model(dataclasses.replace(DEFAULT, chute=None))


def test_mjx_variant_loads_for_the_default_and_random_scenarios():
    """The MJX variant (capsule skin) passes the same checks and MJX accepts it: every
    collision pair has an MJX collision function."""
    pytest.importorskip("mujoco")
    mjx = pytest.importorskip("mujoco.mjx")
    import mujoco
    for s in [DEFAULT] + _valid_random_scenarios(50):
        check_model(s, mjx=True)
    for s in [DEFAULT] + _valid_random_scenarios(5):
        mjx.put_model(mujoco.MjModel.from_xml_string(to_mjcf(s, mjx=True)))


def test_stiff_contact_settles_within_a_millimetre():
    """At rest on the floor (carrier level, so nothing slides), the rails sink by far less
    than a millimetre, and the floor carries the weight."""
    mujoco = pytest.importorskip("mujoco")
    s = _with(DEFAULT, "carrier", pitch_deg=0.0)
    model = mujoco.MjModel.from_xml_string(to_mjcf(s))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("on_floor").id)
    mujoco.mj_step(model, data, nstep=int(round(0.5 / model.opt.timestep)))
    assert data.ncon > 0
    assert -np.min(data.contact.dist[:data.ncon]) < 1e-3
    assert np.max(np.abs(data.qvel)) < 1e-3
    normal = 0.0
    force = np.zeros(6)
    for i in range(data.ncon):
        mujoco.mj_contactForce(model, data, i, force)
        normal += force[0] * data.contact.frame[i][2]      # normal component, carrier z
    np.testing.assert_allclose(abs(normal), float(s.vehicle.mass_kg) * G0_MPS2, rtol=1e-3)
