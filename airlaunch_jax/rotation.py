"""Quaternion and frame helpers (scalar-first unit quaternions, body-to-carrier rotation)."""
import jax.numpy as jnp


def quat_multiply(a, b):
    """Hamilton product a*b of scalar-first quaternions."""
    w1, x1, y1, z1 = a[0], a[1], a[2], a[3]
    w2, x2, y2, z2 = b[0], b[1], b[2], b[3]
    return jnp.stack([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])


def quat_to_matrix(q):
    """Rotation matrix R with v_parent = R v_body."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_derivative(q, omega_body):
    """dq/dt = q * (0, omega_body) / 2 for a body-frame angular velocity."""
    return 0.5 * quat_multiply(q, jnp.concatenate([jnp.zeros(1, q.dtype), omega_body]))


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
    return jnp.stack([jnp.sum(v * rot[:, i], axis=-1) for i in range(3)], axis=-1)


def dot(a, b):
    """Row-wise dot product over the last axis, elementwise."""
    return jnp.sum(a * b, axis=-1)
