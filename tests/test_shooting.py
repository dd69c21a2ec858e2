"""Shooting residual: jit, vmap, autodiff Jacobians against finite differences, integrators."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wingrock_jax as wr
from wingrock_jax.shooting import refined
from wingrock_jax.wingrock import WingRockParams, wing_rock_params, wing_rock_problem


@pytest.fixture(scope="module")
def setup(nominal_branch):
    problem = wing_rock_problem("augmented")
    params = wing_rock_params(14.3)
    k = len(nominal_branch) - 10
    z = jnp.concatenate(
        [jnp.asarray(nominal_branch.x0[k]), jnp.asarray([nominal_branch.period[k], nominal_branch.lam[k]])]
    )
    return problem, params, z


@pytest.mark.slow
def test_orbit_closes_and_jit_matches_eager(setup):
    problem, params, z = setup
    r_jit = jax.jit(problem.residual)(z, params)
    assert float(jnp.max(jnp.abs(r_jit))) < 1e-10
    np.testing.assert_allclose(problem.residual(z, params), r_jit, atol=1e-14)


@pytest.mark.slow
def test_vmap_of_residual_equals_loop(setup):
    problem, params, z = setup
    zs = z + 1e-3 * jnp.arange(5)[:, None] * jnp.ones_like(z)
    omegas = jnp.linspace(4.2, 5.2, 5)
    batch = jax.vmap(lambda zz, om: problem.residual(zz, eqx.tree_at(lambda p: p.omega, params, om)))(zs, omegas)
    for i in range(5):
        p_i = wing_rock_params(14.3, float(omegas[i]))
        np.testing.assert_allclose(batch[i], problem.residual(zs[i], p_i), atol=1e-13)


@pytest.mark.slow
def test_jacfwd_matches_central_differences(setup):
    problem, params, z = setup
    jac = np.asarray(jax.jacfwd(problem.residual)(z, params))
    h = 1e-6
    fd = np.stack(
        [
            (
                np.asarray(problem.residual(z.at[i].add(h), params))
                - np.asarray(problem.residual(z.at[i].add(-h), params))
            )
            / (2 * h)
            for i in range(z.shape[0])
        ],
        axis=1,
    )
    np.testing.assert_allclose(jac, fd, atol=1e-7 * np.max(np.abs(jac)))


@pytest.mark.slow
def test_trivial_multiplier_at_one(setup):
    problem, params, z = setup
    mu = wr.floquet_multipliers(problem.monodromy(z, params))
    assert abs(complex(mu[0]) - 1.0) < 1e-9


@pytest.mark.slow
def test_trajectory_and_error_is_the_step_doubling_estimate(setup):
    """The monitor's one refined integration: the same samples as the trajectory, and a closing
    error equal to the step-doubling difference |x̂(1) − x(1)| up to the orbit's residual and the
    refined flow's own error (1/2^8 of the coarse one for Dopri8)."""
    problem, params, z = setup
    samples, error = problem.trajectory_and_error(z, params, 64)
    np.testing.assert_allclose(samples, problem.trajectory(z, params, 64), rtol=0, atol=1e-13)
    fine = wr.PeriodicOrbitProblem(
        problem.vector_field,
        problem.n,
        problem.parameter,
        problem.phase_index,
        refined(problem.integrator),
        problem.parameter_scale,
    )
    doubling = float(jnp.max(jnp.abs(fine.flow(z, params) - problem.flow(z, params))))
    closing = float(jnp.max(jnp.abs(problem.residual(z, params))))
    assert doubling > 10 * closing  # the estimate is not just the residual
    assert abs(float(error) - doubling) <= closing + 0.02 * doubling


@pytest.mark.slow
def test_diffrax_integrator_agrees_with_fixed_step(setup):
    problem, params, z = setup
    fixed = problem.integrator.flow(problem.vector_field, z[:6], z[6], problem.params_at(params, z[7]))
    general = wr.DiffraxIntegrator(rtol=1e-12, atol=1e-13).flow(
        problem.vector_field, z[:6], z[6], problem.params_at(params, z[7])
    )
    np.testing.assert_allclose(fixed, general, atol=1e-9)
    # and through forward-mode autodiff (the monodromy matrix)
    p = problem.params_at(params, z[7])
    m_fixed = jax.jacfwd(lambda x: problem.integrator.flow(problem.vector_field, x, z[6], p))(z[:6])
    m_diffrax = jax.jacfwd(
        lambda x: wr.DiffraxIntegrator(rtol=1e-12, atol=1e-13).flow(problem.vector_field, x, z[6], p)
    )(z[:6])
    np.testing.assert_allclose(m_fixed, m_diffrax, atol=1e-8)
    # diffeqsolve with Dopri8 and the same constant steps is the same map, to rounding
    n = problem.integrator.n_steps
    constant = wr.DiffraxIntegrator(controller=diffrax.ConstantStepSize(), dt0=1.0 / n)
    np.testing.assert_allclose(constant.flow(problem.vector_field, z[:6], z[6], p), fixed, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_choose_n_steps_meets_tolerance(setup):
    """The chosen step count meets the tolerance against a tight adaptive solve, and the next
    smaller one on the ladder does not (it is the smallest); the default 24 steps close this large
    cycle to 1e-8."""
    problem, params, z = setup
    p = problem.params_at(params, z[7])
    exact = wr.DiffraxIntegrator(rtol=1e-13, atol=1e-14).flow(problem.vector_field, z[:6], z[6], p)

    def error(n):
        return float(jnp.max(jnp.abs(wr.FixedStepRK(n).flow(problem.vector_field, z[:6], z[6], p) - exact)))

    ladder = (8, 12, 16, 24, 32, 48, 64)
    n = wr.choose_n_steps(problem.vector_field, z[:6], z[6], p, tol=1e-10, ladder=ladder)
    assert error(n) < 1e-10
    assert error(ladder[ladder.index(n) - 1]) > 0.5e-10
    assert error(wr.wingrock.problem.N_STEPS) < 1e-8


def test_float32_inputs_are_converted():
    params = WingRockParams(alpha=np.float32(0.25), omega=np.float32(4.8))
    assert params.alpha.dtype == jnp.float64 and params.omega.dtype == jnp.float64
