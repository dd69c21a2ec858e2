"""The paper's models: Hopf point, branches, folds against AUTO-07p, independent checks."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

import wingrock_jax as wr
from wingrock_jax.wingrock import (
    augmented,
    lateral,
    wing_rock_branch,
    wing_rock_hopf,
    wing_rock_params,
    wing_rock_problem,
)
from wingrock_jax.wingrock.orbit import simulate_cycle

# AUTO-07p, NTST=100, NCOL=4, EPSL=EPSU=1e-10 (benchmarks/auto07p/reference_output.txt); it is
# self-converged to ~1e-9 deg.
AUTO_FOLDS_48 = [(13.890320011, 2.638071013, 13.882924), (13.075179883, 2.546532012, 35.101648)]
AUTO_FOLD_45 = (13.380265043, 2.675324931, 20.269403)
HOPF_ALPHA = 13.461465877
HOPF_OMEGA = 2.313004027


@pytest.mark.slow
@pytest.mark.parametrize("model", ["lateral", "augmented"])
def test_hopf_point_same_for_both_models(model):
    hopf = wing_rock_hopf(model)
    assert bool(hopf.converged)
    assert hopf.alpha_deg == pytest.approx(HOPF_ALPHA, abs=1e-8)  # the surface: degrees
    assert math.degrees(float(hopf.point.lam)) == pytest.approx(HOPF_ALPHA, abs=1e-8)  # the core: radians
    assert hopf.frequency_rad_s == pytest.approx(HOPF_OMEGA, abs=1e-8)
    assert hopf.period_s == pytest.approx(2 * math.pi / HOPF_OMEGA, abs=1e-8)


@pytest.mark.parametrize("omega, delta, eps", [(4.2, 0.2, 1.0), (5.0, 0.5, 2.0), (4.8, 0.05, 0.3)])
def test_hopf_point_independent_of_oscillator(omega, delta, eps):
    hopf = wing_rock_hopf("augmented", omega, delta, eps)
    assert hopf.alpha_deg == pytest.approx(HOPF_ALPHA, abs=1e-8)
    assert hopf.frequency_rad_s == pytest.approx(HOPF_OMEGA, abs=1e-8)
    assert not hasattr(hopf, "lam")  # one name per quantity at the surface: alpha_deg


@pytest.mark.slow
def test_lyapunov_sign_gives_paper_criticality():
    assert float(wing_rock_hopf("augmented", 4.8).lyapunov_coefficient) < 0
    assert wing_rock_hopf("augmented", 4.5).criticality == "subcritical"
    assert wing_rock_hopf("lateral").criticality == "supercritical"


@pytest.mark.slow
def test_lateral_cycle_at_14_3_matches_paper_and_long_integration(lateral_branch):
    # Newton at fixed α = 14.3 from the nearest branch point: the shooting solution there.
    problem = wing_rock_problem("lateral")
    params = wing_rock_params(14.3)
    k = int(np.argmin(np.abs(lateral_branch.lam - 14.3)))
    from wingrock_jax.shooting import peak_abs
    from wingrock_jax.wingrock.orbit import _fixed_lam_newton

    z_guess = jnp.concatenate([jnp.asarray(lateral_branch.x0[k]), jnp.asarray([lateral_branch.period[k], 14.3])])
    z, ok, _, _ = _fixed_lam_newton(problem.residual, z_guess, jnp.zeros(6).at[-1].set(1.0), 14.3, params)
    assert bool(ok)
    peaks = np.asarray(peak_abs(problem.trajectory(z, params, 256)))
    period = float(z[4])
    # the paper: about 5 deg sideslip, 35 deg roll, period 2.6 s
    assert math.degrees(peaks[0]) == pytest.approx(5.0, abs=0.15)
    assert math.degrees(peaks[1]) == pytest.approx(35.0, abs=1.0)
    assert period == pytest.approx(2.6, abs=0.02)
    # the literal table, against AUTO-07p
    assert math.degrees(peaks[0]) == pytest.approx(4.908588, abs=2e-6)
    assert math.degrees(peaks[1]) == pytest.approx(34.258529, abs=2e-6)
    assert period == pytest.approx(2.585232381, abs=1e-9)
    # independent: long-time adaptive integration (Dopri8, rtol 1e-12), period between crossings
    x_sim, period_sim, _ = simulate_cycle(lateral, jnp.array([0.01, 0.0, 0.0, 0.0]), params, 2)
    assert abs(period_sim - period) / period < 1e-7
    # the simulation picks the upward p-crossing: the same orbit up to the symmetry x -> -x
    x_shoot = np.asarray(z[:4]) * np.sign(x_sim[1] * float(z[1]))
    np.testing.assert_allclose(x_sim, x_shoot, atol=1e-7 * np.max(np.abs(x_sim)))


@pytest.mark.slow
def test_lateral_branch_grows_gradually(lateral_branch):
    br = lateral_branch
    assert br.folds == [] and np.all(br.stable)
    assert np.all(np.diff(br.peaks[:, 1]) > 0)  # normal wing rock: amplitude grows with α
    assert np.all(np.diff(br.frequency) > 0)  # Fig. 3: frequency increases with α
    assert br.termination == "parameter bound reached" and br.lam[-1] == pytest.approx(16.5)


@pytest.mark.slow
def test_nominal_branch_two_folds_match_auto(nominal_branch):
    br = nominal_branch
    folds = br.folds
    assert [sp.status for sp in folds] == ["converged", "converged"]
    for sp, (alpha, period, roll) in zip(folds, AUTO_FOLDS_48):
        assert sp.lam == pytest.approx(alpha, abs=1e-6)
        assert sp.period == pytest.approx(period, abs=1e-7)
        assert math.degrees(sp.peaks[1]) == pytest.approx(roll, abs=1e-4)
    # stable - unstable - stable between the folds, which are points of the branch where a
    # second multiplier sits at 1; and the first fold sits where 2·ω_LC ≈ ω
    upper, lower = folds
    assert br.stable[: upper.index].all()
    assert not br.stable[upper.index + 1 : lower.index].any()
    assert br.stable[lower.index + 1 :].all()
    for sp in folds:
        assert br.lam[sp.index] == sp.lam
        assert np.sort(np.abs(br.multipliers[sp.index] - 1.0))[1] < 1e-6
    assert 2 * (2 * math.pi / upper.period) == pytest.approx(4.8, rel=0.02)
    # the orbit closes and the trivial multiplier sits at 1 along the whole branch
    assert np.max(br.trivial_multiplier_error) < 1e-9


@pytest.mark.slow
def test_folds_are_roots_of_the_minimally_augmented_system(nominal_branch):
    """The folds the continuation located (tangent λ-component = 0, first derivatives) are
    the roots of Newton on the minimally augmented fold system [G; g] (second derivatives),
    started from the midpoint of the fold's neighbours on the branch: two methods, one point."""
    from wingrock_jax.bifurcations import locate_jit

    problem = wing_rock_problem("augmented")
    params = wing_rock_params(14.3, 4.8, 0.2, 1.0)
    z = np.concatenate([nominal_branch.x0, nominal_branch.period[:, None], nominal_branch.lam[:, None]], axis=1)
    for sp in nominal_branch.folds:
        guess = 0.5 * (z[sp.index - 1] + z[sp.index + 1])
        sol = locate_jit("fold", problem, jnp.asarray(guess), params)
        assert int(sol.result) == wr.Status.CONVERGED and float(sol.residual) < 1e-10
        np.testing.assert_allclose(np.asarray(sol.value), sp.z, rtol=0, atol=1e-9)
        assert sp.residual < 1e-9  # |t_λ| at the located fold


def test_detuned_branches(branch_omega_45, branch_omega_42):
    folds45 = branch_omega_45.folds
    assert len(folds45) == 1 and folds45[0].lam == pytest.approx(AUTO_FOLD_45[0], abs=1e-6)
    assert folds45[0].period == pytest.approx(AUTO_FOLD_45[1], abs=1e-7)
    assert not branch_omega_45.stable[1]  # subcritical: unstable small cycles leave the Hopf point
    assert branch_omega_45.lam[1] < HOPF_ALPHA
    assert branch_omega_42.folds == [] and np.all(branch_omega_42.stable)


def test_five_percent_above_nominal_keeps_folds():
    br = wing_rock_branch("augmented", 5.04)
    lams = sorted(sp.lam for sp in br.folds)
    np.testing.assert_allclose(lams, [12.961074564, 14.773172629], atol=1e-6)


def test_new_alpha_window_reuses_the_branch_program(nominal_branch, monkeypatch):
    """The α window is an input of the stored branch program, not part of its key: a narrower
    window gets no new program, and its branch is the nominal one up to the new bound, where it
    ends exactly."""
    from wingrock_jax import program_store

    built = []
    stored_program = program_store.stored_program
    monkeypatch.setattr(program_store, "stored_program", lambda *args: built.append(args[2]) or stored_program(*args))
    narrow = wing_rock_branch("augmented", 4.8, 0.2, 1.0, 12.5, 16.0)
    assert built == []
    k = len(narrow) - 1
    assert narrow.lam[k] == 16.0 and narrow.termination == "parameter bound reached"
    assert nominal_branch.lam.max() > 16.0
    np.testing.assert_array_equal(narrow.lam[:k], nominal_branch.lam[:k])
    np.testing.assert_array_equal(narrow.x0[:k], nominal_branch.x0[:k])
    assert [sp.lam for sp in narrow.folds] == [sp.lam for sp in nominal_branch.folds]


@pytest.mark.slow
@pytest.mark.parametrize("side, expect_large", [(-0.005, False), (0.005, True)])
def test_upper_fold_confirmed_by_simulation(nominal_branch, side, expect_large):
    """Just below the first fold a small stable cycle attracts a small perturbation; just above
    it the motion jumps to the large cycle."""
    alpha = nominal_branch.folds[0].lam + side
    params = wing_rock_params(alpha)
    x_init = jnp.zeros(6).at[0].set(0.01)
    _, _, peaks = simulate_cycle(augmented, x_init, params, 2, t_settle=1500.0, rtol=1e-10)
    roll_peak = math.degrees(peaks[1])
    fold_roll = math.degrees(nominal_branch.folds[0].peaks[1])
    assert (roll_peak > 2 * fold_roll) == expect_large
