"""Quaternion and frame helpers (scalar-first unit quaternions, body-to-carrier rotation), and
the small-vector assembly (`stack`, `cross`) the equations of motion use."""
import contextlib
import contextvars

import jax.numpy as jnp

# How a small vector is put together from its components (`Options.vector_form`): "stack"
# (jnp.stack, a concatenation in XLA) or "sum" (each component times a one-hot constant,
# added: elementwise arithmetic that XLA can fuse with its neighbours, where a concatenation
# ends a GPU kernel). Each assembled vector is exactly the stacked one in a finite run (x * 1 = x,
# x * 0 = 0 and x + 0 = x; an infinite component would turn its zeros to NaN, in a run already
# marked non-finite), but XLA fuses the neighbours differently, so a whole flight agrees to
# rounding (tests hold it to 1e-9). The form is set only by `vector_form`, which the step
# enters while it traces the equations of motion with the options its program was built with
# (`sim.integrate.step`); outside it, "stack".
_FORM = contextvars.ContextVar("airlaunch_vector_form", default="stack")


@contextlib.contextmanager
def vector_form(form):
    """Trace the enclosed code with small vectors assembled in `form` ("stack" or "sum")."""
    if form not in ("stack", "sum"):
        raise ValueError(f"vector form {form!r}: allowed 'stack' or 'sum'")
    token = _FORM.set(form)
    try:
        yield
    finally:
        _FORM.reset(token)


def stack(parts, axis=-1):
    """jnp.stack(parts, axis) in the form `vector_form` set (the same values)."""
    if _FORM.get() == "stack":
        return jnp.stack(parts, axis=axis)
    parts = jnp.broadcast_arrays(*parts)
    n, nd = len(parts), parts[0].ndim + 1
    ax = axis % nd
    eye = jnp.eye(n, dtype=jnp.result_type(*parts))
    shape = [1] * nd
    shape[ax] = n
    out = None
    for i, p in enumerate(parts):
        term = jnp.expand_dims(p, ax) * eye[i].reshape(shape)
        out = term if out is None else out + term
    return out


def cross(a, b):
    """a x b over the last axis (broadcast like jnp.cross, the same arithmetic), assembled on
    that axis by `stack` (jnp.cross stacks on a new first axis and moves it: a transpose)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], -1)


def quat_multiply(a, b):
    """Hamilton product a*b of scalar-first quaternions."""
    w1, x1, y1, z1 = a[0], a[1], a[2], a[3]
    w2, x2, y2, z2 = b[0], b[1], b[2], b[3]
    return stack([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ], 0)


def quat_to_matrix(q):
    """Rotation matrix R with v_parent = R v_body."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return stack([
        stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], 0),
        stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], 0),
        stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], 0),
    ], 0)


def quat_derivative(q, omega_body):
    """dq/dt = q * (0, omega_body) / 2 for a body-frame angular velocity."""
    w = omega_body
    return 0.5 * quat_multiply(q, stack([jnp.zeros_like(w[0]), w[0], w[1], w[2]], 0))


def quat_normalize(q):
    return q / jnp.sqrt(jnp.sum(q * q))


def quat_from_axis_angle(axis, angle_rad):
    axis = jnp.asarray(axis, dtype=jnp.result_type(float))
    half = 0.5 * angle_rad
    return jnp.concatenate([jnp.cos(half)[None], jnp.sin(half) * axis])


def quat_from_yaw_pitch(yaw_rad, pitch_rad):
    """Attitude of a body yawed about +z, then pitched nose-up (about -y) in its own frame."""
    qz = quat_from_axis_angle(jnp.array([0.0, 0.0, 1.0]), yaw_rad)
    qy = quat_from_axis_angle(jnp.array([0.0, -1.0, 0.0]), pitch_rad)
    return quat_multiply(qz, qy)


def rotate(rot, v):
    """rot @ v for v of shape (..., 3), written elementwise so that XLA fuses it with its
    neighbours instead of launching a small matrix product (a large cost on the CPU)."""
    return v[..., 0:1] * rot[:, 0] + v[..., 1:2] * rot[:, 1] + v[..., 2:3] * rot[:, 2]


def unrotate(rot, v):
    """rot.T @ v for v of shape (..., 3), elementwise (see `rotate`)."""
    return stack([jnp.sum(v * rot[:, i], axis=-1) for i in range(3)], -1)


def dot(a, b):
    """Row-wise dot product over the last axis, elementwise."""
    return jnp.sum(a * b, axis=-1)
