"""fold_curve and the exact sensitivities on a problem that is not wing rock: the zoo's Bautin
normal form (tests/helpers.py), g = μ + a1ρ + a2ρ², against its closed forms.

The fold of cycles lies where ∂g/∂ρ = 0: ρ = −a1/(2a2), μ = a1²/(4a2), period 2π/ω; the Hopf point
at μ = 0 with l1 = 2a1/ω (Kuznetsov's normalisation), so the fold curve in (μ, a1) ends at the
Bautin point a1 = 0.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wingrock_jax as wr
from wingrock_jax import fold_curve
from wingrock_jax.branch import SpecialPoint
from wingrock_jax.sensitivity import fold_point, fold_sensitivity, hopf_sensitivity

from . import helpers as h

PROBLEM = wr.PeriodicOrbitProblem(h.zoo, 4, "mu", phase_index=1, integrator=wr.FixedStepRK(48))
PARAMS = h.zoo_params(**h.BAUTIN)  # a1 = 1, a2 = −1, ω = 1: fold at μ = −1/4, ρ = 1/2


@pytest.fixture(scope="module")
def fold():
    """The fold from its closed form (x0 = (√ρ, 0, 0, 0): y(0) = 0, on the cycle's x-axis)."""
    z = np.array([math.sqrt(0.5), 0.0, 0.0, 0.0, 2 * math.pi, -0.25])
    return SpecialPoint(
        kind="fold", index=0, lam=-0.25, period=2 * math.pi, x0=z[:4], peaks=np.abs(z[:4]), status="converged", z=z
    )


@pytest.fixture(scope="module")
def hopf():
    return wr.find_hopf(h.zoo, jnp.zeros(4), PARAMS, "mu", -0.5, 0.5)


@pytest.mark.slow
def test_fold_curve_in_a1_down_to_the_bautin_point(fold, hopf):
    curve = fold_curve(fold, PARAMS, "a1", -1, problem=PROBLEM, hopf_guess=hopf)
    a1 = curve.p2
    assert len(curve) > 10 and a1[0] == 1.0 and np.all(np.diff(a1) < 0)
    np.testing.assert_allclose(curve.lam, -(a1**2) / 4, atol=1e-9)  # μ = a1²/(4a2), a2 = −1
    np.testing.assert_allclose(curve.x0[:, 0] ** 2, a1 / 2, atol=1e-9)  # ρ = a1/2
    np.testing.assert_allclose(curve.period, 2 * math.pi, rtol=1e-9)
    np.testing.assert_allclose(curve.amplitude, np.sqrt(a1 / 2), atol=1e-9)
    end = curve.end
    assert end["kind"] == "bautin" and end["converged"]
    assert end["a1"] == pytest.approx(0.0, abs=1e-10)  # l1 = 2a1/ω = 0
    assert end["lam"] == pytest.approx(0.0, abs=1e-10) and end["frequency"] == pytest.approx(1.0, abs=1e-10)
    assert end["dl1_dp2"] == pytest.approx(2.0, rel=1e-8)
    assert end["p2_extrapolated"] == pytest.approx(0.0, abs=1e-3)


@pytest.mark.slow
def test_fold_sensitivity_closed_form(fold):
    s = fold_sensitivity(fold, PROBLEM, PARAMS, ("a1", "a2", "omega"))
    value, jac = s["value"], s["jacobian"]
    assert value["lam"] == pytest.approx(-0.25, abs=1e-11)
    assert value["period"] == pytest.approx(2 * math.pi, rel=1e-10)
    assert value["amplitude"] == pytest.approx(math.sqrt(0.5), abs=1e-10)
    # μ = a1²/(4a2): dμ/da1 = a1/(2a2) = −1/2, dμ/da2 = −a1²/(4a2²) = −1/4; ω moves only the period
    assert jac["lam"]["a1"] == pytest.approx(-0.5, abs=1e-8)
    assert jac["lam"]["a2"] == pytest.approx(-0.25, abs=1e-8)
    assert jac["lam"]["omega"] == pytest.approx(0.0, abs=1e-8)
    assert jac["period"]["omega"] == pytest.approx(-2 * math.pi, rel=1e-8)  # T = 2π/ω
    assert jac["period"]["a1"] == pytest.approx(0.0, abs=1e-8)
    # amplitude √ρ, ρ = −a1/(2a2): d√ρ/da1 = d√ρ/da2 = 1/(2√2)·... = √2/4 at a1 = 1, a2 = −1
    assert jac["amplitude"]["a1"] == pytest.approx(math.sqrt(2) / 4, abs=1e-7)
    assert jac["amplitude"]["a2"] == pytest.approx(math.sqrt(2) / 4, abs=1e-7)


@pytest.mark.slow
def test_vmap_of_grad_of_the_located_fold(fold):
    """``jax.vmap(jax.value_and_grad)`` through the fold locator (its derivative from the implicit
    function theorem, a custom JVP transposed by ``grad``), over a batch of a1 from one guess:
    μ = −a1²/4 and dμ/da1 = −a1/2 (a2 = −1), member by member (a batch, not a broadcast)."""
    a1 = jnp.array([0.98, 1.0, 1.02])

    def mu(a):
        return fold_point(PROBLEM, eqx.tree_at(lambda p: p.a1, PARAMS, a), fold.z)[-1]

    values, grads = jax.jit(jax.vmap(jax.value_and_grad(mu)))(a1)
    np.testing.assert_allclose(values, -(a1**2) / 4, rtol=0, atol=1e-10)
    np.testing.assert_allclose(grads, -a1 / 2, rtol=0, atol=1e-8)


@pytest.mark.slow
def test_hopf_sensitivity_closed_form(hopf):
    s = hopf_sensitivity(h.zoo, PARAMS, "mu", hopf, ("a1", "omega"))
    assert s["value"]["lam"] == pytest.approx(0.0, abs=1e-12)
    assert s["value"]["lyapunov_coefficient"] == pytest.approx(2.0, rel=1e-9)
    jac = s["jacobian"]
    assert jac["lam"]["a1"] == pytest.approx(0.0, abs=1e-10)  # the Hopf point stays at μ = 0
    assert jac["frequency"]["omega"] == pytest.approx(1.0, rel=1e-10)
    assert jac["lyapunov_coefficient"]["a1"] == pytest.approx(2.0, rel=1e-8)  # l1 = 2a1/ω
    assert jac["lyapunov_coefficient"]["omega"] == pytest.approx(-2.0, rel=1e-8)
