"""Elastic, tension-only riser between the vehicle's nozzle and the canopy's confluence point.

Stiffness from the rated load and the strain at that load, k = F_rated / (strain L)
(nylon 20-25 % at rated load, Knacke, Parachute Recovery Systems Design Manual), plus linear damping at a fraction
of the critical value of the canopy bouncing on the riser. Tension is never negative: the
stretch and the total are passed through smooth ramps of small width.
"""
import jax.numpy as jnp

from .smooth import safe_norm, sigmoid, soft_relu


def stiffness(chute):
    return chute.riser_rated_load_n / (chute.riser_rated_strain * chute.riser_length_m)


def damping(chute):
    return 2.0 * chute.riser_damping_ratio * jnp.sqrt(stiffness(chute) * chute.mass_kg)


def tension(stretch_m, stretch_rate_mps, chute):
    """Riser tension (N) for a stretch beyond the unstretched length and its rate."""
    return line_tension(stretch_m, stretch_rate_mps, stiffness(chute), damping(chute), 1e-3 * chute.riser_length_m)


def line_tension(stretch_m, stretch_rate_mps, k, c, width):
    """Tension (N) of an elastic, tension-only line of stiffness k and damping c for a stretch
    beyond its unstretched length and its rate; both pass through smooth ramps of `width`."""
    raw = k * soft_relu(stretch_m, width) + c * stretch_rate_mps * sigmoid(stretch_m, width)
    return sigmoid(stretch_m, width) * soft_relu(raw, k * width)


def riser_force(p_nozzle, v_nozzle, p_conf, v_conf, chute):
    """Force on the nozzle (toward the canopy) and the tension; the canopy gets minus it."""
    d = p_conf - p_nozzle
    length = safe_norm(d, eps=1e-9)
    u = d / length
    t = tension(length - chute.riser_length_m, jnp.sum(u * (v_conf - v_nozzle)), chute)
    return t * u, t
