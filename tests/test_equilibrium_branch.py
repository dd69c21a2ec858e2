"""Equilibrium continuation with Hopf points and folds, under vmap, against closed forms: the
Brusselator, whose equilibrium (A, B/A) moves with B, and a fold of equilibria (one program)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wingrock_jax as wr
from wingrock_jax.results import Status

from .user_fields import brusselator_or_fold

PROBLEM = wr.EquilibriumProblem(brusselator_or_fold, 2, "B")
OPTIONS = wr.equilibrium_options(1.0, 4.0)
CASES = [(1.0, 1.0, (1.0, 1.0)), (1.5, 1.0, (1.5, 0.5)), (1.0, 0.0, (2.0, 0.0))]  # (A, s, x0 guess at B = 1)


@pytest.fixture(scope="module")
def branches():
    params = {
        "A": jnp.asarray([c[0] for c in CASES]),
        "B": jnp.ones(len(CASES)),
        "s": jnp.asarray([c[1] for c in CASES]),
    }
    x0 = jnp.asarray([c[2] for c in CASES])
    run = eqx.filter_jit(jax.vmap(lambda p, x: wr.equilibrium_branch(PROBLEM, p, x, OPTIONS)))
    out = jax.tree.map(np.asarray, run(params, x0))
    return [jax.tree.map(lambda a: a[i], out) for i in range(len(CASES))]


@pytest.mark.slow
@pytest.mark.parametrize("k", [0, 1])
def test_brusselator_moving_equilibrium_and_hopf(branches, k):
    a = CASES[k][0]
    br = branches[k]
    count = int(br.raw.count)
    z = br.raw.z[:count]
    np.testing.assert_allclose(z[:, 0], a, atol=1e-10)  # the equilibrium (A, B/A) at every point
    np.testing.assert_allclose(z[:, 1], z[:, 2] / a, atol=1e-10)
    assert int(br.raw.status) == Status.PARAMETER_BOUND and z[-1, 2] == pytest.approx(4.0, abs=1e-12)
    assert br.hopf_ok.tolist() == [True, False] and int(br.n_hopf_brackets) == 1
    assert float(br.hopf.lam[0]) == pytest.approx(1 + a * a, abs=1e-10)
    assert float(br.hopf.frequency[0]) == pytest.approx(a, rel=1e-10)  # period 2π/A
    np.testing.assert_allclose(br.hopf.x[0], [a, (1 + a * a) / a], atol=1e-10)
    assert float(br.hopf.lyapunov_coefficient[0]) < 0  # supercritical
    assert not br.fold_ok.any() and int(br.n_fold_brackets) == 0


@pytest.mark.slow
def test_fold_of_equilibria(branches):
    br = branches[2]
    assert int(br.n_fold_brackets) == 1 and br.fold_ok.tolist() == [True, False]
    np.testing.assert_allclose(br.fold_z[0], [1.0, 0.0, 2.0], atol=1e-9)  # (x, y, B) at the fold
    assert not br.hopf_ok.any()  # real eigenvalues only
    # the branch turns at the fold and comes back to B = 1 on x = 1 − sqrt(2 − B)
    count = int(br.raw.count)
    assert int(br.raw.status) == Status.PARAMETER_BOUND
    assert br.raw.z[count - 1].tolist() == pytest.approx([0.0, 0.0, 1.0], abs=1e-10)
