"""The generic machinery on problems with closed-form answers (nothing aircraft-specific)."""

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest

import wingrock_jax as wr
from wingrock_jax.periodic import continue_periodic, raw_to_branch, start_from_hopf
from wingrock_jax.wingrock.orbit import attracting_orbit

from . import helpers as h

PROBLEM = wr.PeriodicOrbitProblem(h.zoo, 4, "mu", phase_index=1, integrator=wr.FixedStepRK(48))


# One window for every case: the options are static, so each window would compile the
# continuation program again (about 10 s each).
ZOO_OPTIONS = wr.ContinuationOptions(ds=0.01, ds_max=0.05, max_points=300, lam_min=-1.0, lam_max=1.0)


def zoo_branch(case: dict):
    params = h.zoo_params(**case)
    hopf = wr.find_hopf(h.zoo, jnp.zeros(4), params, "mu", -0.5, 0.5)
    z0, direction, j = start_from_hopf(PROBLEM, params, hopf)
    options = ZOO_OPTIONS
    raw = continue_periodic(PROBLEM, params, z0, direction, options, j)
    return hopf, raw_to_branch(PROBLEM, params, raw)


@pytest.fixture(scope="module")
def hopf_nf():
    return zoo_branch(h.HOPF)


@pytest.mark.slow
def test_hopf_normal_form_radius_period_and_lyapunov(hopf_nf):
    hopf, br = hopf_nf
    assert abs(float(hopf.lam)) < 1e-12
    assert float(hopf.frequency) == pytest.approx(1.0, abs=1e-12)
    # Kuznetsov: l1 = Re(c1)/ω, and x + iy = √2·z for ⟨q, q⟩ = 1 gives c1 = 2·a1
    assert float(hopf.lyapunov_coefficient) == pytest.approx(-2.0, rel=1e-9)
    assert hopf.criticality == "supercritical"
    assert br.termination == "parameter bound reached"
    assert br.lam[-1] == pytest.approx(1.0, abs=1e-12)  # ends exactly on the bound
    radius = np.hypot(br.x0[:, 0], br.x0[:, 1])
    np.testing.assert_allclose(radius, np.sqrt(br.lam), rtol=1e-9)
    np.testing.assert_allclose(br.period, h.TWO_PI, rtol=1e-10)
    assert np.all(br.stable)
    assert br.special_points == []
    assert np.max(br.trivial_multiplier_error) < 1e-9


@pytest.mark.slow
def test_bautin_fold_of_cycles():
    hopf, br = zoo_branch(h.BAUTIN)
    assert hopf.criticality == "subcritical"
    assert float(hopf.lyapunov_coefficient) == pytest.approx(2.0, rel=1e-9)
    folds = br.folds
    assert len(folds) == 1 and folds[0].status == "converged"
    assert folds[0].lam == pytest.approx(-0.25, abs=1e-10)
    assert folds[0].x0[0] ** 2 + folds[0].x0[1] ** 2 == pytest.approx(0.5, abs=1e-8)
    # unstable small cycles below the fold, stable large ones above it
    assert not br.stable[1 : folds[0].index].any()
    assert br.stable[folds[0].index + 2 :].all()


@pytest.mark.slow
def test_two_folds_only_002_apart_are_both_found():
    mu1, mu2 = h.h_two_folds(h.RHO1), h.h_two_folds(h.RHO2)
    assert mu1 - mu2 == pytest.approx(0.02, rel=1e-12)
    _, br = zoo_branch(h.TWO_FOLDS)
    folds = sorted(sp.lam for sp in br.folds)
    assert [sp.status for sp in br.folds] == ["converged", "converged"]
    np.testing.assert_allclose(folds, [mu2, mu1], atol=1e-10)


@pytest.mark.slow
def test_period_doubling_located_at_closed_form():
    _, br = zoo_branch(h.PERIOD_DOUBLING)
    pds = br.points_of("period_doubling")
    assert len(pds) == 1 and pds[0].status == "converged"
    assert pds[0].lam == pytest.approx(0.5, abs=1e-9)
    assert br.points_of("torus") == [] and br.folds == []
    k = pds[0].index
    assert br.stable[k] and not br.stable[k + 1]
    # the multiplier leaving the unit circle is real and negative
    mu_after = br.multipliers[k + 1, 1:]
    leaving = mu_after[np.argmax(np.abs(mu_after))]
    assert leaving.real < -1 and abs(leaving.imag) < 1e-9


@pytest.mark.slow
def test_torus_located_at_closed_form():
    _, br = zoo_branch(h.TORUS)
    tr = br.points_of("torus")
    assert len(tr) == 1 and tr[0].status == "converged"
    assert tr[0].lam == pytest.approx(0.5, abs=1e-9)
    k = tr[0].index
    mu_after = br.multipliers[k + 1, 1:]
    leaving = mu_after[np.argmax(np.abs(mu_after))]
    assert abs(leaving) > 1 and abs(leaving.imag) > 1e-3


@pytest.fixture(scope="module")
def vdp_start():
    """The attracting van der Pol cycle at μ = 1 by simulation and Newton: (problem, params, z0)."""
    problem = wr.PeriodicOrbitProblem(h.van_der_pol, 2, "mu", phase_index=1, integrator=wr.FixedStepRK(64))
    params = h.VdpParams(mu=jnp.asarray(1.0))
    z0 = attracting_orbit(problem, params, 1.0, jnp.array([0.1, 0.0]), t_settle=200.0, t_window=30.0)
    return problem, params, jnp.asarray(z0)


@pytest.mark.slow
def test_van_der_pol_from_simulation_period_and_amplitude(vdp_start):
    """vdP's Hopf point is degenerate (a linear centre at μ = 0), so its branch is started from
    the simulated attracting cycle at μ = 1 and continued down towards μ = 0."""
    problem, params, z0 = vdp_start
    assert z0[2] == pytest.approx(h.VDP_PERIOD_MU1, rel=1e-10)
    direction = jnp.zeros(4).at[-1].set(-1.0)
    options = wr.ContinuationOptions(ds=0.01, ds_max=0.1, max_points=300, lam_min=0.02, lam_max=1.5)
    raw = continue_periodic(problem, params, z0, direction, options, None)
    br = raw_to_branch(problem, params, raw)
    assert br.termination == "parameter bound reached"
    assert br.lam[-1] == pytest.approx(0.02, abs=1e-12)
    # averaging: amplitude 2 + O(μ²) and period 2π(1 + μ²/16) as μ -> 0
    assert br.peaks[-1, 0] == pytest.approx(2.0, abs=1e-3)
    assert br.period[-1] == pytest.approx(h.TWO_PI * (1 + 0.02**2 / 16), rel=1e-6)
    assert np.all(br.stable)
    assert float(np.max(br.trivial_multiplier_error)) < 1e-8


@pytest.mark.slow
def test_integrator_failure_ends_the_branch_and_keeps_its_points(vdp_start):
    """An adaptive solve that runs out of steps (van der Pol needs ~150 Tsit5 steps a period at
    μ = 1 and ~290 at μ = 2 for rtol 1e-8) ends the branch with its reason; the points before it
    stay, each a closed orbit, instead of diffrax's error losing them all."""
    fixed, params, z0 = vdp_start
    integrator = wr.DiffraxIntegrator(diffrax.Tsit5(), rtol=1e-8, atol=1e-10, max_steps=200)
    problem = wr.PeriodicOrbitProblem(h.van_der_pol, 2, "mu", phase_index=1, integrator=integrator)
    options = wr.ContinuationOptions(ds=0.05, ds_max=0.2, max_points=60, lam_min=0.5, lam_max=4.0)
    raw = wr.continuation(problem.residual, z0, jnp.zeros(4).at[-1].set(1.0), params, options)
    count = int(raw.count)
    assert wr.Status(int(raw.status)) == wr.Status.NON_FINITE
    assert "integrator" in wr.Status(int(raw.status)).message
    z = np.asarray(raw.z[:count])
    assert count >= 3 and np.all(np.isfinite(z))
    assert 1.05 < z[-1, -1] < 2.0  # it got past the start, and stopped where 200 steps run out
    for zk in z:  # every kept point closes, checked with the fine fixed-step integrator
        assert float(jnp.max(jnp.abs(fixed.residual(jnp.asarray(zk), params)[:2]))) < 1e-6
