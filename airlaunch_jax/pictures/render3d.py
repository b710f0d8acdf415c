"""The extraction in 3-D: MuJoCo's offscreen renderer on the scene of `to_mjcf`, as an MP4.

Presentation only: takes a finished `Trajectory` (from `simulate` or `mjx_simulate`) and its
scenario, poses the MJCF scene at each frame (the vehicle's free joint; the canopy's mocap
body, turned along the riser by `render_poses`; the riser tendon follows its two sites) and
renders two views side by side: the camera "side", which keeps the vehicle's CG in view
from its right, and "chase", from aft, right and above. Frames are piped to an ffmpeg
(H.264); the one of the `imageio-ffmpeg` wheel, or the system's.

Headless OpenGL: MuJoCo picks its OpenGL back end from MUJOCO_GL when it is first imported.
`gl_backend()` tries MUJOCO_GL if set, then EGL, then OSMesa, each in a short child process,
and `RenderUnavailable` says what to install when none works (`tools/install_render_deps.sh`
installs Debian's EGL and OSMesa libraries). Needs the `render` extra (`mujoco`,
`imageio-ffmpeg`).
"""
import os
import shutil
import subprocess
import sys

import numpy as np

from . import render_poses as rp
from ..crosscheck.mjcf import to_mjcf

BACKENDS = ("egl", "osmesa")
INSTALL_HINT = ("install an offscreen OpenGL: on Debian or Ubuntu `sudo sh tools/install_render_deps.sh` "
                "(libegl1, libgl1-mesa-dri and libosmesa6), then run again; or set MUJOCO_GL to a back end "
                "that works here. The 2-D animation needs no OpenGL: airlaunch render --only 2d")

_PROBE = ("import mujoco\n"
          "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>')\n"
          "r = mujoco.Renderer(m, 8, 8)\n"
          "d = mujoco.MjData(m)\n"
          "mujoco.mj_forward(m, d)\n"
          "r.update_scene(d)\n"
          "r.render()\n")


class RenderUnavailable(RuntimeError):
    """No offscreen OpenGL (or no video encoder): the message says what to install."""


def _probe(backend):
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    try:
        r = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as e:
        return str(e)
    return None if r.returncode == 0 else (r.stderr.strip().splitlines() or ["failed"])[-1]


def gl_backend():
    """The first headless OpenGL back end that renders here; sets MUJOCO_GL to it.

    Raises RenderUnavailable naming what each back end said, and what to install."""
    wanted = os.environ.get("MUJOCO_GL", "").strip().lower()
    if "mujoco" in sys.modules:
        # the back end was fixed when mujoco was imported; only check that it renders
        why = _probe(wanted) if wanted else "MUJOCO_GL was not set before mujoco was imported"
        if why is None:
            return wanted
        raise RenderUnavailable(f"no offscreen OpenGL in this process ({why}); set MUJOCO_GL=egl or "
                                f"osmesa before importing mujoco, or {INSTALL_HINT}")
    tried = []
    for backend in ([wanted] if wanted else []) + [b for b in BACKENDS if b != wanted]:
        why = _probe(backend)
        if why is None:
            os.environ["MUJOCO_GL"] = backend
            os.environ.setdefault("PYOPENGL_PLATFORM", backend)
            return backend
        tried.append(f"{backend}: {why}")
    raise RenderUnavailable("no offscreen OpenGL found (" + "; ".join(tried) + "). To render in 3-D, "
                            + INSTALL_HINT)


def ffmpeg_exe():
    """An ffmpeg executable: the `imageio-ffmpeg` wheel's, else one on PATH."""
    try:
        import imageio_ffmpeg
        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        exe = shutil.which("ffmpeg")
        if exe:
            return exe
    raise RenderUnavailable("no ffmpeg to write the MP4: pip install imageio-ffmpeg (the `render` extra)")


def _caption(img, text):
    """Write a caption in the frame's top-left corner (Pillow, which matplotlib brings)."""
    from PIL import Image, ImageDraw
    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    draw.rectangle((0, 0, 8 + 6 * len(text), 14), fill=(0, 0, 0))
    draw.text((4, 2), text, fill=(255, 255, 255))
    return np.asarray(im)


class _Scene:
    """The MJCF scene and its renderer, posed frame by frame."""

    def __init__(self, scenario, width, height):
        import mujoco
        self.mujoco = mujoco
        self.model = mujoco.MjModel.from_xml_string(to_mjcf(scenario))
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height, width)
        self.has_canopy = self.model.nmocap > 0

    def frame(self, ps, i, cameras):
        m, d, mj = self.model, self.data, self.mujoco
        d.qpos[0:3], d.qpos[3:7] = ps.vehicle_position_m[i], ps.vehicle_quaternion[i]
        if self.has_canopy and ps.has_canopy:
            d.mocap_pos[0], d.mocap_quat[0] = ps.canopy_position_m[i], ps.canopy_quaternion[i]
        mj.mj_forward(m, d)
        views = []
        for cam in cameras:
            self.renderer.update_scene(d, camera=cam)
            views.append(self.renderer.render())
        return np.concatenate(views, axis=1)

    def close(self):
        self.renderer.close()


def render_video(trajectory, scenario, path, *, fps=10, width_px=320, height_px=240,
                 cameras=("side", "chase"), still_path=None, still_t_s=None, crf=30):
    """Write the 3-D MP4 (the views side by side, each width_px x height_px) to `path`;
    returns the frame count. With `still_path`, also a PNG of the frame nearest `still_t_s`."""
    gl_backend()
    exe = ffmpeg_exe()
    idx = rp.frame_indices(trajectory, fps)
    ps = rp.poses(trajectory, scenario, idx)
    sc = _Scene(scenario, width_px, height_px)
    size = (width_px * len(cameras), height_px)
    cmd = [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{size[0]}x{size[1]}",
           "-r", str(fps), "-i", "-", "-an", "-vcodec", "libx264", "-pix_fmt", "yuv420p", "-crf", str(crf),
           "-preset", "slow", "-movflags", "+faststart", str(path)]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    j_still = None if still_t_s is None else int(np.argmin(np.abs(ps.t_s - still_t_s)))
    try:
        for i in range(len(idx)):
            img = _caption(sc.frame(ps, i, cameras), f"t = {ps.t_s[i]:5.2f} s   pitch {ps.pitch_deg[i]:6.1f} deg")
            proc.stdin.write(np.ascontiguousarray(img).tobytes())
            if still_path is not None and i == j_still:
                from PIL import Image
                Image.fromarray(img).save(str(still_path))
    finally:
        proc.stdin.close()
        err = proc.stderr.read().decode(errors="replace")
        proc.wait()
        sc.close()
    if proc.returncode != 0:
        raise RenderUnavailable(f"ffmpeg failed ({proc.returncode}): {err.strip()}")
    return len(idx)


def render_frames(trajectory, scenario, times_s, *, width_px=160, height_px=120, cameras=("side", "chase")):
    """The rendered views at the samples nearest `times_s`, shape (n, height, width * views, 3)."""
    gl_backend()
    t = np.asarray(trajectory.t_s, dtype=float)
    idx = np.array([int(np.argmin(np.abs(t - x))) for x in times_s])
    ps = rp.poses(trajectory, scenario, idx)
    sc = _Scene(scenario, width_px, height_px)
    try:
        return np.stack([sc.frame(ps, i, cameras) for i in range(len(idx))])
    finally:
        sc.close()
