"""What the batched sweep relies on: LAPACK called member by member under vmap (no batched
kernel to deadlock), one CPU device per core. Small programs only (the branch program is lowered
here, never compiled)."""

import functools
import os
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wingrock_jax import _jax_setup, linalg
from wingrock_jax._continuation import newton_corrector
from wingrock_jax.cli import main
from wingrock_jax.wingrock import branch_program as bp
from wingrock_jax.wingrock.models import wing_rock_params


def _lapack_batch_dims(fn, *args) -> list[str]:
    """``num_batch_dims`` of every LAPACK custom call in ``fn``'s lowered program."""
    calls = jax.jit(fn).lower(*args).as_text().split("@lapack_")[1:]
    return [c.split('num_batch_dims = "')[1].split('"')[0] for c in calls]


@pytest.mark.slow
def test_batched_solves_equal_lapack_and_call_it_member_by_member():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(16, 8, 8)) + 3 * np.eye(8)
    b = rng.normal(size=(16, 8))
    x = jax.vmap(linalg.solve)(a, b)
    np.testing.assert_allclose(x, np.linalg.solve(a, b[..., None])[..., 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        jax.vmap(jax.vmap(linalg.det))(np.stack([a, a])), np.stack([np.linalg.det(a)] * 2), rtol=1e-12
    )
    dims = _lapack_batch_dims(jax.vmap(jax.vmap(linalg.solve)), np.stack([a, a]), np.stack([b, b]))
    assert dims and set(dims) == {"0"}  # one member's matrix per call
    assert set(_lapack_batch_dims(jax.vmap(jnp.linalg.solve), a, b)) == {"1"}  # what jnp.linalg does


@pytest.mark.slow
def test_eigvals_one_member_at_a_time_under_nested_vmap():
    rng = np.random.default_rng(4)
    a = rng.normal(size=(3, 2, 6, 6))
    got = jax.vmap(jax.vmap(linalg.eigvals))(a)
    want = np.linalg.eigvals(a)
    np.testing.assert_allclose(np.sort_complex(got.reshape(6, 6)), np.sort_complex(want.reshape(6, 6)), atol=1e-12)
    dims = _lapack_batch_dims(jax.vmap(jax.vmap(linalg.eigvals)), a)
    assert dims and set(dims) == {"0"}
    # Forward derivatives still work (jacfwd batches only the tangents).
    f = lambda m: jnp.real(jnp.prod(linalg.eigvals(m)))  # noqa: E731  (the determinant)
    np.testing.assert_allclose(jax.jacfwd(f)(a[0, 0]), np.linalg.det(a[0, 0]) * np.linalg.inv(a[0, 0]).T, rtol=1e-9)


@pytest.mark.slow
def test_vmapped_newton_corrector_calls_lapack_member_by_member():
    def residual(z, c):
        return jnp.stack([z[0] ** 2 + z[1] - c, z[0] - z[1] ** 3])

    w0 = np.tile([1.0, 0.5, 0.2], (8, 1))
    row = np.array([0.0, 0.0, 1.0])

    def correct(w, c):
        return newton_corrector(residual, w, row, 0.2, c, 1e-12, 20)[0]

    cs = np.linspace(1.0, 2.0, 8)
    dims = _lapack_batch_dims(jax.vmap(correct), w0, cs)
    assert dims and set(dims) == {"0"}
    w = jax.vmap(correct)(w0, cs)
    np.testing.assert_allclose(jax.vmap(residual)(w, cs), 0.0, atol=1e-12)


@pytest.mark.slow
def test_branch_program_at_32_members_has_no_batched_lapack_call():
    """32 members per device stalled (jaxlib's batched LAPACK kernels deadlocked the intra-op
    pool: benchmarks/experiments/lapack_deadlock.py). The batched branch program at that size, as the sweep
    lowers it, calls every LAPACK kernel on one member's matrix."""
    config, guess = bp.configure("augmented", "p", bp.N_STEPS, bp.default_options(), 2)
    batch = jax.tree.map(
        lambda leaf: np.broadcast_to(np.asarray(leaf), (32,) + np.shape(leaf)).copy(), wing_rock_params(14.3)
    )
    params = eqx.tree_at(lambda p: p.omega, batch, np.linspace(4.2, 5.2, 32))
    guesses = jax.tree.map(lambda a: np.broadcast_to(a, (32,) + np.shape(a)).copy(), guess)
    dims = _lapack_batch_dims(jax.vmap(functools.partial(bp.member, config)), params, guesses)
    assert len(dims) >= 3 and set(dims) == {"0"}  # solves, determinants and eigenvalues


@pytest.mark.slow
def test_use_all_cores_sets_one_device_per_core():
    code = "import wingrock_jax as wr, jax; n = wr.use_all_cores(); print(n, len(jax.devices()), wr.use_all_cores(1))"
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES")}
    out = subprocess.run(
        [sys.executable, "-c", code], env=dict(env, JAX_PLATFORMS="cpu"), capture_output=True, text=True, check=True
    ).stdout.split()
    cores = _jax_setup.core_count()
    # Once JAX's backend has started the process keeps its devices.
    assert out == [str(cores), str(cores), "0"]
    chosen = subprocess.run(
        [sys.executable, "-c", code],
        env=dict(env, JAX_PLATFORMS="cpu", JAX_NUM_CPU_DEVICES="3"),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert chosen == ["0", "3", "0"]  # the user's choice stands


@pytest.mark.parametrize("value", ["0", "x", "2.5", "5000"])
def test_bad_device_count_refused_with_one_line(capsys, value):
    assert main(["sweep", "--omega", "4.8", "--devices", value]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "devices" in err and "[1, 4096]" in err, err
