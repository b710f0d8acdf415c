"""Pictures of the extraction: the drawn poses, the 2-D animation (in CI, low resolution) and
the 3-D renderer (only where an offscreen OpenGL exists; skipped with the reason otherwise).

Cost: the 2-D animation of the baseline at 2 frames per second and 160 x 80 pixels, a few
seconds (the simulation is usually compiled already by other tests); the 3-D frames are two
poses at 64 x 48 pixels in a child process.
"""
import json
import os
import subprocess
import sys
from types import SimpleNamespace

import jax
import numpy as np
import pytest

import airlaunch_jax as aj
from airlaunch_jax.pictures import render_poses as rp
from airlaunch_jax.pictures.animation2d import vehicle_outline
from airlaunch_jax.physics import parachute, vehicle_body
from airlaunch_jax.sim.state import initial_state

jax.config.update("jax_enable_x64", True)

BASE = aj.default_scenario()


def _two_pose_trajectory(scenario):
    """A stand-in trajectory of two samples: the initial state, and the vehicle 20 m aft and
    3 m down, pitched up 30 deg, with the canopy moved with it."""
    st = jax.jit(initial_state)(scenario)          # jitted: op by op it takes seconds
    p0, q0 = np.asarray(st.vehicle.position_m), np.asarray(st.vehicle.quaternion)
    c0 = np.asarray(st.chute.position_m)
    half = np.radians(-15.0)                        # body y toward the left: -30 deg about y is nose up
    q1 = np.array([np.cos(half), 0.0, np.sin(half), 0.0])
    shift = np.array([-20.0, 0.0, -3.0])
    return SimpleNamespace(t_s=np.array([0.0, 1.0]), pitch_deg=np.array([5.0, 35.0]),
                           vehicle_position_m=np.stack([p0, p0 + shift]), vehicle_quaternion=np.stack([q0, q1]),
                           chute_position_m=np.stack([c0, c0 + shift]))


def test_drawn_canopy_points_along_the_riser():
    tr = _two_pose_trajectory(BASE)
    ps = rp.poses(tr, BASE, [0, 1])
    x_n = float(vehicle_body.nozzle_x(BASE.vehicle))
    rot = rp.rotations(ps.vehicle_quaternion)
    np.testing.assert_allclose(ps.nozzle_m, tr.vehicle_position_m + rot[:, :, 0] * x_n, atol=1e-12)
    axis = rp.rotations(ps.canopy_quaternion)[:, :, 0]
    to_nozzle = ps.nozzle_m - ps.canopy_position_m
    np.testing.assert_allclose(axis, to_nozzle / np.linalg.norm(to_nozzle, axis=1, keepdims=True), atol=1e-12)
    ls = float(parachute.line_length(BASE.chute))
    np.testing.assert_allclose(np.linalg.norm(ps.confluence_m - ps.canopy_position_m, axis=1), ls, rtol=1e-12)
    # at the initial state the drawn riser (nozzle to confluence) has the riser's length
    assert np.linalg.norm(ps.nozzle_m[0] - ps.confluence_m[0]) == pytest.approx(float(BASE.chute.riser_length_m),
                                                                                rel=1e-9)
    # the shortest rotation turning x onto any axis, including straight back
    for a in ([0.3, -0.2, 0.9], [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]):
        q = rp.quat_from_x_axis(np.array([a], float))
        np.testing.assert_allclose(rp.rotations(q)[0, :, 0], np.array(a) / np.linalg.norm(a), atol=1e-12)


def test_vehicle_outline_spans_the_body():
    body, cradle = vehicle_outline(BASE.vehicle)
    v = BASE.vehicle
    assert body[:, 0].min() == pytest.approx(float(vehicle_body.nozzle_x(v)))
    assert body[:, 0].max() == pytest.approx(float(vehicle_body.nose_x(v)))
    assert np.ptp(body[:, 1]) == pytest.approx(float(v.diameter_m))
    x_aft, x_fwd, _, z_rail = (float(a) for a in vehicle_body.rail_ends(v))
    assert cradle[:, 0].min() == pytest.approx(x_aft) and cradle[:, 0].max() == pytest.approx(x_fwd)
    assert cradle[:, 1].min() == pytest.approx(z_rail)


def test_cli_writes_the_2d_animation(tmp_path, capsys):
    """`airlaunch render --only 2d` at low resolution: a GIF with one frame per half second of
    flight whose frames change (the vehicle moves), and a PNG still."""
    from PIL import Image
    from airlaunch_jax.cli import main

    assert main(["render", "--only", "2d", "--out", str(tmp_path), "--fps", "2", "--size-2d", "160x80",
                 "--dpi", "40"]) == 0
    gif, png = tmp_path / "extraction_2d.gif", tmp_path / "extraction_2d.png"
    assert f"wrote {gif}, {png}" in capsys.readouterr().out
    im = Image.open(gif)
    expected = int(round(BASE.sim.duration_s * 2)) + 1
    assert im.n_frames == expected and im.size == (160, 80)
    first = np.asarray(im.convert("RGB"), dtype=int)
    im.seek(expected - 1)
    last = np.asarray(im.convert("RGB"), dtype=int)
    assert np.mean(np.any(first != last, axis=-1)) > 0.01      # more than 1 % of the pixels changed
    assert Image.open(png).size == (160, 80)


def test_cli_says_what_to_install_without_opengl(tmp_path, capsys, monkeypatch):
    """With no OpenGL back end working, `--only 3d` stops before simulating, with exit status
    3 and a message naming what to install."""
    from airlaunch_jax.pictures import render3d
    from airlaunch_jax.cli import main

    monkeypatch.setattr(render3d, "_probe", lambda backend: f"{backend} library not found")
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    assert main(["render", "--only", "3d", "--out", str(tmp_path)]) == 3
    err = capsys.readouterr().err
    assert "3-D video skipped" in err and "install_render_deps.sh" in err and "--only 2d" in err
    assert not any(tmp_path.iterdir())


_FRAMES = """
import json, sys
import numpy as np
from airlaunch_jax.pictures import render3d
try:
    backend = render3d.gl_backend()
except render3d.RenderUnavailable as e:
    print(json.dumps(dict(skip=str(e)))); sys.exit(0)
sys.path.insert(0, {tests!r})
from test_render import BASE, _two_pose_trajectory
imgs = render3d.render_frames(_two_pose_trajectory(BASE), BASE, [0.0, 1.0], width_px=64, height_px=48)
np.save({out!r}, imgs)
print(json.dumps(dict(backend=backend, shape=list(imgs.shape))))
"""


def test_3d_frames_show_the_vehicle_move(tmp_path):
    """Where an offscreen OpenGL exists: two poses rendered from both cameras differ, and the
    side view is not blank. Runs in a child process: MuJoCo fixes its OpenGL back end when first
    imported."""
    pytest.importorskip("mujoco")
    out = tmp_path / "frames.npy"
    code = _FRAMES.format(tests=os.path.dirname(__file__), out=str(out))
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    env.pop("MUJOCO_GL", None)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout.strip().splitlines()[-1])
    if "skip" in info:
        pytest.skip(f"no offscreen OpenGL here: {info['skip']}")
    imgs = np.load(out)
    assert imgs.shape == (2, 48, 128, 3)
    for view in (slice(0, 64), slice(64, 128)):
        a, b = imgs[0][:, view].astype(int), imgs[1][:, view].astype(int)
        assert np.mean(np.any(a != b, axis=-1)) > 0.01
        assert a.std() > 5.0
