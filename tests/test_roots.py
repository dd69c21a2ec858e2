"""The one Newton solver (roots.newton): roots and their IFT derivatives against closed forms, under jit, vmap,
shard_map and grad; failures as result codes, NaN derivatives and one-line errors. An algebraic
system (no integrator): nothing large compiles."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.sharding import Mesh, PartitionSpec

from wingrock_jax import EquilibriumProblem
from wingrock_jax.bifurcations import locate
from wingrock_jax.results import Status
from wingrock_jax.roots import implicit_root, newton


def _system(y, args):
    """Root y = (√a, b√a) for a > 0; no real root for a < 0."""
    return jnp.stack([y[0] ** 2 - args["a"], y[1] - args["b"] * y[0]])


def _root(a, b, **kwargs):
    return newton(_system, jnp.array([1.0, 1.0]), {"a": a, "b": b, "name": "static"}, **kwargs)


@pytest.mark.slow
def test_root_and_its_derivatives_match_the_closed_form():
    sol = jax.jit(_root)(4.0, 3.0)
    assert int(sol.result) == Status.CONVERGED and float(sol.residual) < 1e-14
    np.testing.assert_allclose(sol.value, [2.0, 6.0], rtol=1e-15)
    # d√a/da = 1/(2√a), d(b√a)/da = b/(2√a), d(b√a)/db = √a
    jac_a, jac_b = jax.jacfwd(lambda a, b: _root(a, b).value, argnums=(0, 1))(4.0, 3.0)
    np.testing.assert_allclose(jac_a, [0.25, 0.75], rtol=1e-14)
    np.testing.assert_allclose(jac_b, [0.0, 2.0], atol=1e-14)
    grads = jax.vmap(jax.grad(lambda a: _root(a, 3.0).value[1]))(jnp.array([4.0, 9.0]))
    np.testing.assert_allclose(grads, [0.75, 0.5], rtol=1e-14)
    found = jnp.array([2.0, 6.0])  # a root from elsewhere gets the same derivative
    assert float(jax.grad(lambda a: implicit_root(_system, found, {"a": a, "b": 3.0})[1])(4.0)) == pytest.approx(0.75)


@pytest.mark.slow
def test_under_shard_map_as_under_vmap():
    """The reason for a hand-written Newton: it traces inside shard_map (optimistix/lineax did not).
    Without the varying-axes check: the loop's initial carry does not carry the batch axis."""
    mesh = Mesh(np.array(jax.devices()[:1]), ("batch",))
    a = jnp.array([4.0, 9.0, 16.0, 25.0])
    batched = jax.vmap(lambda a: _root(a, 3.0).value)
    spec = PartitionSpec("batch")
    sharded = jax.jit(jax.shard_map(batched, mesh=mesh, in_specs=spec, out_specs=spec, check_vma=False))
    np.testing.assert_array_equal(sharded(a), batched(a))
    np.testing.assert_allclose(sharded(a)[:, 0], jnp.sqrt(a), rtol=1e-15)


@pytest.mark.slow
def test_a_fold_located_from_a_point_has_its_ift_derivative():
    """The fold locator on the fold of x' = μ + a − x² (at x = 0, μ = −a: dμ/da = −1)."""
    problem = EquilibriumProblem(lambda x, p: p["mu"] + p["a"] - x**2, 1, "mu")

    def fold(a):
        sol = locate("fold", problem, jnp.stack([-0.1, 0.01 - a]), {"mu": 0.0, "a": a})
        return sol.value, sol.result

    z, result = fold(0.5)
    assert int(result) == Status.CONVERGED
    np.testing.assert_allclose(z, [0.0, -0.5], atol=1e-10)
    np.testing.assert_allclose(jax.jacfwd(lambda a: fold(a)[0])(0.5), [0.0, -1.0], atol=1e-8)


@pytest.mark.slow
def test_failures_are_result_codes_with_nan_derivatives_or_one_line_errors():
    sol = _root(-1.0, 1.0, max_steps=5)
    assert int(sol.result) in (Status.MAX_STEPS, Status.SOLVE_NON_FINITE)
    slow = _root(4.0, 3.0, max_steps=1)
    assert int(slow.result) == Status.MAX_STEPS
    assert np.isnan(jax.grad(lambda a: _root(a, 3.0, max_steps=1).value[1])(4.0))
    with pytest.raises(Exception, match=Status.MAX_STEPS.message):
        jax.block_until_ready(_root(4.0, 3.0, max_steps=1, throw=True).value)
    assert "\n" not in Status.MAX_STEPS.message
    assert [Status(c).label for c in (Status.CONVERGED, Status.GUESS, Status.INACCURATE)] == [
        "converged",
        "guess",
        "inaccurate",
    ]
