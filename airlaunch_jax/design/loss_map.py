"""The loss map: the design loss and the ignition pitch on a grid of two design variables."""
import jax
import jax.numpy as jnp
import numpy as np

from ..sim.metrics import metrics_of_running
from ..sim.trajectory import run_to_end
from .optimise import loss

CHUNK = 256          # grid cells per call of the compiled program


def loss_map(problem, xs, ys, chunk_size=CHUNK):
    """The loss over a grid of designs of a two-variable problem, one full run per cell.

    problem: a `Problem` with two design variables (its paths and bounds; only its scenario,
        paths and objective are used, never its dispersions: every cell is the nominal run).
    xs, ys: 1-D arrays of values of the first and of the second variable.
    chunk_size: cells per call of the compiled program (jit of vmap over the cells, whose
        batch axis is named "cells"); the last chunk is the remainder, a second compilation.

    Returns (L, P), two numpy arrays of shape (len(xs), len(ys)) indexed [i, j] as
    (xs[i], ys[j]): L the loss (`optimise.loss` with the problem's objective and the
    scenario's carrier altitude) and P the ignition pitch, deg.
    """
    if len(problem.paths) != 2:
        raise ValueError(f"loss_map: expected two design variables, got {len(problem.paths)}")
    scenario = problem.scenario

    def cell(xy):
        m = metrics_of_running(run_to_end(problem.design(xy), jax.random.key(0), axis_name="cells"))
        return loss(m, problem.objective, scenario.carrier.altitude_m), m.ignition_pitch_deg
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    pts = jnp.asarray(np.stack([X.ravel(), Y.ravel()], axis=1))
    f = jax.jit(jax.vmap(cell, axis_name="cells"))
    chunks = [f(pts[i:i + chunk_size]) for i in range(0, pts.shape[0], chunk_size)]
    L = np.concatenate([np.asarray(c[0]) for c in chunks]).reshape(X.shape)
    P = np.concatenate([np.asarray(c[1]) for c in chunks]).reshape(X.shape)
    return L, P
