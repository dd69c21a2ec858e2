"""Two-parameter fold curves in (α, ω) from the nominal folds, against AUTO-07p, and their ends
at the Bautin points of the Hopf line."""

import jax.numpy as jnp
import numpy as np
import pytest

from wingrock_jax.bifurcations import locate_jit
from wingrock_jax.results import Status
from wingrock_jax.wingrock import wing_rock_params, wing_rock_problem
from wingrock_jax.wingrock.fold_curve import locate_bautin, wing_rock_fold_curve

AUTO_BAUTIN = (4.342632998, 4.571883314)
AUTO_HOPF_DEG = 13.461465877


@pytest.fixture(scope="module")
def params():
    return wing_rock_params(14.3, 4.8, 0.2, 1.0)


@pytest.fixture(scope="module")
def curves_down(nominal_branch, params):
    """Both nominal folds continued towards smaller ω: (small-amplitude fold, large fold)."""
    return [wing_rock_fold_curve(sp, params, "omega", -1) for sp in nominal_branch.folds]


@pytest.mark.slow
def test_bautin_points_on_the_hopf_line(params):
    for expected, guess in zip(AUTO_BAUTIN, (4.3, 4.6)):
        b = locate_bautin("augmented", params, "omega", guess)
        assert b["omega"] == pytest.approx(expected, abs=1e-6)
        assert b["alpha_deg"] == pytest.approx(AUTO_HOPF_DEG, abs=1e-8)
        assert b["iterations"] <= 8  # Newton with the exact derivative: quadratic convergence


@pytest.mark.slow
@pytest.mark.parametrize("k, bautin", [(0, AUTO_BAUTIN[1]), (1, AUTO_BAUTIN[0])])
def test_fold_curves_end_at_bautin_points(curves_down, k, bautin):
    curve = curves_down[k]
    end = curve.end
    assert end["kind"] == "bautin"
    assert end["omega"] == pytest.approx(bautin, abs=1e-6)
    # the traced curve itself heads there: its zero-amplitude extrapolation and its last point
    assert end["p2_extrapolated"] == pytest.approx(bautin, abs=2e-4)
    assert curve.alpha_deg[-1] == pytest.approx(AUTO_HOPF_DEG, abs=1e-4)
    assert curve.peak_roll_deg[-1] < 1.0 < curve.peak_roll_deg[0]
    # amplitude shrinks steadily on the way in (no jump to another branch)
    assert np.all(np.diff(curve.peak_roll_deg[-8:]) < 0)


@pytest.mark.slow
def test_curve_points_are_one_parameter_folds(curves_down, params):
    """Every few points: the fold located at fixed ω from the curve point is that point."""
    problem = wing_rock_problem("augmented")
    curve = curves_down[1]
    for i in range(0, len(curve) - 3, 6):
        p = wing_rock_params(14.3, float(curve.p2[i]), 0.2, 1.0)
        z = np.concatenate([curve.x0[i], [curve.period_s[i], curve.alpha_deg[i]]])
        sol = locate_jit("fold", problem, jnp.asarray(z), p)
        assert int(sol.result) == Status.CONVERGED
        np.testing.assert_allclose(np.asarray(sol.value), z, atol=1e-8)


@pytest.mark.slow
def test_large_fold_curve_up_to_omega_6_5_matches_auto(nominal_branch, params):
    curve = wing_rock_fold_curve(nominal_branch.folds[1], params, "omega", +1)
    assert curve.end["kind"] == "parameter_bound"  # the default ω window is [1, 6.5]
    assert curve.p2[-1] == pytest.approx(6.5, abs=1e-12)
    # AUTO-07p: alpha = 13.708816288 deg at omega = 6.5000031382; slope d alpha/d omega there
    slope = (curve.alpha_deg[-1] - curve.alpha_deg[-2]) / (curve.p2[-1] - curve.p2[-2])
    assert curve.alpha_deg[-1] + slope * (6.5000031382 - 6.5) == pytest.approx(13.708816288, abs=1e-6)
    i = int(np.argmin(curve.alpha_deg))
    assert curve.alpha_deg[i] == pytest.approx(12.943024768, abs=2e-4)  # AUTO's LP on the curve
    assert curve.p2[i] == pytest.approx(5.1945255913, abs=0.03)
    assert not curve.cusps


@pytest.mark.slow
def test_small_fold_curve_leaves_the_data_range_where_auto_does(nominal_branch, params):
    curve = wing_rock_fold_curve(nominal_branch.folds[0], params, "omega", +1)
    assert curve.end["kind"] == "alpha_bound"
    assert curve.alpha_deg[-1] == pytest.approx(20.0, abs=1e-12)
    assert curve.p2[-1] == pytest.approx(6.1471259793, abs=1e-8)  # AUTO-07p's UZ at α = 20 deg


@pytest.mark.slow
def test_bad_input_is_one_line_value_error(nominal_branch, params):
    with pytest.raises(ValueError, match="direction must be"):
        wing_rock_fold_curve(nominal_branch.folds[0], params, "omega", 0)
    with pytest.raises(ValueError, match="parameter must be one of"):
        wing_rock_fold_curve(nominal_branch.folds[0], params, "speedx", 1)


@pytest.mark.slow
def test_alpha_eps_fold_curves_meet_at_one_cusp(nominal_branch, params):
    """Lowering the coupling ε at ω = 4.8: the two folds approach each other and annihilate in
    a cusp (ε turns along the curve); followed from either fold, the same point is located."""
    ends = [wing_rock_fold_curve(sp, params, "eps", -1).end for sp in nominal_branch.folds]
    for end in ends:
        assert end["kind"] == "cusp" and end["converged"]
        assert 0.0 < end["eps"] < 1.0
    assert ends[0]["eps"] == pytest.approx(ends[1]["eps"], abs=1e-9)
    assert ends[0]["alpha_deg"] == pytest.approx(ends[1]["alpha_deg"], abs=1e-8)
    assert ends[0]["period_s"] == pytest.approx(ends[1]["period_s"], abs=1e-8)
    # the cusp cycle is a finite-amplitude one, not the Hopf point (Hopf stays supercritical)
    assert ends[0]["peak_roll_deg"] > 5.0
