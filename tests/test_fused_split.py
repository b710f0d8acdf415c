"""The step cut into several kernels (benchmarks/fused_split.py), on the CPU: the pieces in
Pallas' interpret mode against the uncut function, the real step's pieces op by op against
XLA's step in float64, their balance, and their Triton lowering."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from benchmarks import fused_split as sp
from benchmarks import fused_step as fs

BLOCK = 8


def _toy(t_row, a, b, c):
    """Rows in, rows out, with what a step holds: a scalar from the clock used far from where
    it is made, a branch taken once a block, a loop, an input passed through unchanged."""
    t = jnp.max(t_row)
    s = 2.0 * t + 1.0
    x = a * s + jnp.sin(b)
    x = jax.lax.cond(jnp.max(x) > 0.0, lambda v: 2.0 * v, lambda v: v - 1.0, x)
    y = jax.lax.fori_loop(0, 3, lambda i, v: 0.5 * v + c * i, x)
    w = jnp.exp(-b * b) * s
    return y + s, c, x * b + w, jnp.zeros_like(a)


def _toy_inputs(n=16, seed=0):
    rng = np.random.default_rng(seed)
    t = jnp.full((1, n), 0.3)
    rows = jnp.asarray(rng.standard_normal((4, n)))           # 3 rows used, one of padding
    return t, rows


@pytest.mark.parametrize("k", [1, 3, 100])
def test_the_pieces_in_interpret_mode_give_the_uncut_function_s_values(k):
    t, rows = _toy_inputs()
    row = jnp.zeros((BLOCK,))
    closed = jax.make_jaxpr(_toy)(row, row, row, row)
    chunks, consts = sp.split(closed, (1, 3), k)
    assert sum(c.weight for c in chunks) == sp.weight(closed.jaxpr)
    if k == 100:                   # every equation its own piece where it can be: a scalar crosses
        assert len(chunks) > 5
        assert any(v.aval.ndim == 0 and s >= 2 for c in chunks for s, _, v in c.reads)
    def uncut(block):              # the branch is taken once a block, as a Triton program takes it
        return jnp.stack([jnp.concatenate([jax.jit(_toy)(t[0, j:j + block], *rows[:3, j:j + block])[i]
                                           for j in range(0, 16, block)]) for i in range(4)])
    got = sp.run_chunks(chunks, consts, [t, rows[:3]], rows.dtype, BLOCK, interpret=True)
    assert got.shape == (4, 16)
    np.testing.assert_allclose(np.asarray(got), np.asarray(uncut(BLOCK)), rtol=0, atol=1e-14)
    row16 = jnp.zeros((16,))       # op by op: the whole batch one block
    ch16, cs16 = sp.split(jax.make_jaxpr(_toy)(row16, row16, row16, row16), (1, 3), k)
    got = sp.run_chunks(ch16, cs16, [t, rows[:3]], rows.dtype, 16, eager=True)
    np.testing.assert_allclose(np.asarray(got), np.asarray(uncut(16)), rtol=0, atol=1e-14)


def test_a_piece_reads_only_what_is_defined_before_it():
    row = jnp.zeros((BLOCK,))
    chunks, _ = sp.split(jax.make_jaxpr(_toy)(row, row, row, row), (1, 3), 100)
    for j, c in enumerate(chunks):
        assert all(s < 2 + j for s, _, _ in c.reads), j           # inputs, or earlier pieces


def test_an_array_constant_is_refused():
    closed = jax.make_jaxpr(lambda x: x + jnp.asarray(np.arange(4.0)))(jnp.zeros(4))
    with pytest.raises(ValueError, match="scalar constants"):
        sp.split(closed, (1,), 2)


@pytest.fixture(scope="module")
def free_step_cut():
    step, st, dt = fs.free_flight()
    chunks, consts = sp.step_chunks(step, st, jnp.float64, BLOCK, 8)
    return step, st, dt, chunks, consts


def test_the_free_step_cut_in_eight_is_balanced_and_equals_xla_s_step_in_float64(free_step_cut):
    step, st, dt, chunks, consts = free_step_cut
    weights = [c.weight for c in chunks]
    total = sum(weights)
    assert len(chunks) == 8 and total > 15_000               # written out: no loop left whole
    assert max(weights) <= 1.25 * total / 8 and min(weights) >= 0.75 * total / 8
    assert 0 < sp.crossing_rows(chunks) < 8 * 200
    states = jax.tree_util.tree_map(jnp.asarray, fs.batch_of_states(st, BLOCK))
    want = fs.pack(fs.xla_flight(step, states, 2, dt))
    rows = fs.pack(states)
    got = sp.split_flight(chunks, consts, rows, 2, dt, BLOCK, eager=True)
    assert fs.relative_difference(want, rows, st) > 1e-3      # the two steps change the state
    assert fs.relative_difference(want, got, st) < 1e-12


def test_the_cut_step_lowers_for_triton_one_kernel_a_piece_and_the_command_stops_without_a_gpu(capsys):
    step, st, dt = fs.free_flight()
    chunks, consts = sp.step_chunks(step, st, jnp.float64, 128, 4)
    rows = fs.pack(jax.tree_util.tree_map(jnp.asarray, fs.batch_of_states(st, 256)))
    text = jax.jit(lambda r: sp.split_flight(chunks, consts, r, 3, dt, 128)).trace(rows).lower(
        lowering_platforms=("cuda",)).as_text()
    assert text.count("__gpu$xla.gpu.triton") == 4
    assert sp.main(["--out", "unused"]) == 1
    assert "no GPU here" in capsys.readouterr().out
