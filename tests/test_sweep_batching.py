"""What the batched sweep relies on: small solves without batched LAPACK calls, one CPU device
per core, block order and padding. Small programs only (no branch program is compiled here)."""

import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wingrock_jax import _jax_setup, linalg
from wingrock_jax.cli import main
from wingrock_jax.continuation import newton_corrector


def _lapack_calls(fn, *args) -> int:
    return jax.jit(fn).lower(*args).as_text().count("lapack")


def test_batched_solves_equal_lapack_and_call_none():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(16, 8, 8)) + 3 * np.eye(8)
    b = rng.normal(size=(16, 8))
    x = jax.vmap(linalg.solve)(a, b)
    np.testing.assert_allclose(x, np.linalg.solve(a, b[..., None])[..., 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(jax.vmap(linalg.det)(a), np.linalg.det(a), rtol=1e-12)
    assert _lapack_calls(jax.vmap(linalg.solve), a, b) == 0 and _lapack_calls(jax.vmap(linalg.det), a) == 0
    # One system (not batched) keeps LAPACK, the fastest there.
    assert _lapack_calls(linalg.solve, a[0], b[0]) > 0
    # A row swap is needed (zero pivot without pivoting) and a singular matrix gives non-finite values.
    perm = np.array([[0.0, 1.0], [1.0, 0.0]])
    np.testing.assert_allclose(jax.vmap(linalg.solve)(perm[None], np.array([[2.0, 3.0]])), [[3.0, 2.0]])
    assert not np.all(np.isfinite(jax.vmap(linalg.solve)(np.zeros((1, 3, 3)), np.ones((1, 3)))))


def test_eigvals_one_member_at_a_time_under_nested_vmap():
    rng = np.random.default_rng(4)
    a = rng.normal(size=(3, 2, 6, 6))
    got = jax.vmap(jax.vmap(linalg.eigvals))(a)
    want = np.linalg.eigvals(a)
    np.testing.assert_allclose(np.sort_complex(got.reshape(6, 6)), np.sort_complex(want.reshape(6, 6)), atol=1e-12)
    hlo = jax.jit(jax.vmap(jax.vmap(linalg.eigvals))).lower(a).as_text()
    assert "geev" in hlo and "tensor<6x6xf64>" in hlo and "tensor<2x6x6xf64>" not in hlo.split("geev")[1][:400]
    # Forward derivatives still work (jacfwd batches only the tangents).
    f = lambda m: jnp.real(jnp.prod(linalg.eigvals(m)))  # noqa: E731  (the determinant)
    np.testing.assert_allclose(jax.jacfwd(f)(a[0, 0]), np.linalg.det(a[0, 0]) * np.linalg.inv(a[0, 0]).T, rtol=1e-9)


def test_vmapped_newton_corrector_has_no_batched_lapack_call():
    def residual(z, c):
        return jnp.stack([z[0] ** 2 + z[1] - c, z[0] - z[1] ** 3])

    w0 = np.tile([1.0, 0.5, 0.2], (8, 1))
    row = np.array([0.0, 0.0, 1.0])

    def correct(w, c):
        return newton_corrector(residual, w, row, 0.2, c, 1e-12, 20)[0]

    cs = np.linspace(1.0, 2.0, 8)
    assert _lapack_calls(jax.vmap(correct), w0, cs) == 0
    w = jax.vmap(correct)(w0, cs)
    np.testing.assert_allclose(jax.vmap(residual)(w, cs), 0.0, atol=1e-12)


def test_use_all_cores_sets_one_device_per_core():
    code = "import wingrock_jax as wr, jax; n = wr.use_all_cores(); print(n, len(jax.devices()), wr.use_all_cores(1))"
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES")}
    out = subprocess.run([sys.executable, "-c", code], env=dict(env, JAX_PLATFORMS="cpu"), capture_output=True,
                         text=True, check=True).stdout.split()
    cores = _jax_setup.core_count()
    # Once JAX's backend has started the process keeps its devices.
    assert out == [str(cores), str(cores), "0"]
    chosen = subprocess.run([sys.executable, "-c", code], env=dict(env, JAX_PLATFORMS="cpu", JAX_NUM_CPU_DEVICES="3"),
                            capture_output=True, text=True, check=True).stdout.split()
    assert chosen == ["0", "3", "0"]  # the user's choice stands


@pytest.mark.parametrize("value", ["0", "x", "2.5", "5000"])
def test_bad_device_count_refused_with_one_line(capsys, value):
    assert main(["sweep", "--omega", "4.8", "--devices", value]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "devices" in err and "[1, 4096]" in err, err
