"""find_hopf follows an equilibrium that moves with the parameter, and never brackets a pair
that only appears (two real eigenvalues meeting) as a Hopf crossing."""

import jax.numpy as jnp
import numpy as np
import pytest

import wingrock_jax as wr

from .user_fields import moving_bautin


@pytest.mark.slow
def test_hopf_of_an_equilibrium_that_moves_with_the_parameter():
    """e(μ) = (1 + μ, μ²): from the equilibrium at μ = −0.5 the scan follows it to the Hopf point
    at μ = 0, x = (1, 0), frequency 1, l1 = 2a (the translated Bautin normal form)."""
    params = {"mu": jnp.asarray(-0.5), "a": jnp.asarray(-0.5), "b": jnp.asarray(0.0), "c": jnp.asarray(1.0)}
    hopf = wr.find_hopf(moving_bautin, jnp.array([0.5, 0.25]), params, "mu", -0.5, 0.4)
    assert bool(hopf.converged)
    assert float(hopf.lam) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(np.asarray(hopf.x), [1.0, 0.0], atol=1e-12)
    assert float(hopf.frequency) == pytest.approx(1.0, abs=1e-12)
    assert float(hopf.lyapunov_coefficient) == pytest.approx(-1.0, abs=1e-9)  # l1 = 2a


def _spiral(x, p):
    """x'' − μx' + x = 0 with a cubic damping: eigenvalues (μ ± sqrt(μ² − 4))/2, a Hopf point at
    μ = 0; for μ > 2 two real positive eigenvalues, which meet at μ = 2 into a pair with real
    part 1 (no crossing of the imaginary axis there)."""
    return jnp.stack([x[1], -x[0] + p["mu"] * x[1] - x[0] ** 2 * x[1]])


@pytest.mark.slow
def test_a_pair_born_from_real_eigenvalues_is_not_a_hopf_point():
    params = {"mu": jnp.asarray(0.0)}
    hopf = wr.find_hopf(_spiral, jnp.zeros(2), params, "mu", -1.0, 3.0)  # the real crossing, at 0
    assert float(hopf.lam) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="no Hopf point"):
        wr.find_hopf(_spiral, jnp.zeros(2), params, "mu", 1.0, 3.0)  # only the pair's birth at 2


@pytest.mark.slow
def test_no_equilibrium_near_the_guess_is_refused():
    params = {"mu": jnp.asarray(0.0)}
    with pytest.raises(ValueError, match="no equilibrium near x_eq"):
        wr.find_hopf(lambda x, p: x**2 + 1.0, jnp.zeros(2), params, "mu", -1.0, 1.0)
