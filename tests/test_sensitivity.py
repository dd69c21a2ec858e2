"""Exact sensitivities of folds of cycles and of the Hopf point against central differences of
separately located points, and vmap of grad of the Hopf point's l1. (vmap of grad through the
fold locator, the same code for any problem, is checked on a normal form against its closed form
in tests/test_generic_gradients.py: a batched wing-rock fold program costs 40 s to compile.)"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wingrock_jax as wr
from wingrock_jax._fold_curve import l1_value_and_slope
from wingrock_jax.sensitivity import hopf_point
from wingrock_jax.wingrock import get_model, wing_rock_hopf, wing_rock_params, wing_rock_problem
from wingrock_jax.wingrock import sensitivity as S
from wingrock_jax.wingrock.defaults import OSCILLATOR

H = 1e-4  # central-difference step for the folds (their Newton tolerance is 1e-12)
H_HOPF = 1e-5  # the Hopf system is algebraic: a smaller step, FD error ~ h²
REL = 1e-5
AUTO_FOLDS_DEG = (13.890320011, 13.075179883)


def _shifted(params, leaf, h):
    return S.with_values(params, **{leaf: getattr(params, leaf) + h})


@pytest.fixture(scope="module")
def setting(nominal_branch):
    return wing_rock_problem("augmented"), wing_rock_params(14.3, 4.8, 0.2, 1.0)


@pytest.mark.slow
@pytest.mark.parametrize("k", [0, 1])
def test_fold_sensitivities_match_central_differences(nominal_branch, setting, k):
    problem, params = setting
    fold = nominal_branch.folds[k]
    exact = S.fold_jacobian(fold, problem, params)
    value = exact["value"]
    assert value["alpha_deg"] == pytest.approx(AUTO_FOLDS_DEG[k], abs=1e-8)
    # the phase-point peak roll equals the branch's refined sampled peak
    assert value["peak_roll_deg"] == pytest.approx(np.degrees(fold.peaks[1]), rel=1e-8)
    for leaf in OSCILLATOR:
        up = S.fold_jacobian(fold, problem, _shifted(params, leaf, H))["value"]
        down = S.fold_jacobian(fold, problem, _shifted(params, leaf, -H))["value"]
        for quantity in ("alpha_deg", "period_s", "peak_roll_deg"):
            fd = (up[quantity] - down[quantity]) / (2 * H)
            d = exact["jacobian"][quantity][leaf]
            assert abs(d - fd) <= REL * abs(fd), (k, leaf, quantity, d, fd)


@pytest.mark.slow
def test_branch_sensitivities_record(nominal_branch):
    sens = wr.wingrock.records.branch_sensitivities(nominal_branch)
    assert set(sens["hopf"]) == {"omega", "delta", "eps"}
    # the trivial state's Jacobian does not contain ω, δ, ε: the Hopf α cannot move with them
    assert all(v == 0.0 for v in sens["hopf"].values())
    assert len(sens["folds"]) == 2
    # raising ω moves the lower-amplitude fold up (3.14 deg per rad/s) and the other one down
    assert sens["folds"][0]["omega"] == pytest.approx(3.1423011817, rel=1e-8)
    assert sens["folds"][1]["omega"] < 0


@pytest.mark.slow
def test_hopf_sensitivities_match_central_differences():
    params = wing_rock_params(14.3, 4.8, 0.2, 1.0)
    leaves = ("omega", "delta", "eps", "lp")
    guess = wing_rock_hopf("augmented", 4.8, 0.2, 1.0).point
    exact = S.hopf_jacobian("augmented", params, leaves, guess)
    for leaf in leaves:
        size = np.size(getattr(params, leaf))
        for i in range(size):
            e = jnp.zeros(size).at[i].set(H_HOPF).reshape(np.shape(getattr(params, leaf)))
            up = S.hopf_jacobian("augmented", _shifted(params, leaf, e), leaves, guess)["value"]
            down = S.hopf_jacobian("augmented", _shifted(params, leaf, -e), leaves, guess)["value"]
            for quantity in ("alpha_deg", "frequency_rad_s", "lyapunov_coefficient"):
                fd = (up[quantity] - down[quantity]) / (2 * H_HOPF)
                d = np.ravel(exact["jacobian"][quantity][leaf])[i]
                assert abs(d - fd) <= REL * abs(fd) + 1e-11, (leaf, i, quantity, d, fd)
    # the aircraft data move the Hopf point; the oscillator moves only its criticality
    assert abs(exact["jacobian"]["alpha_deg"]["lp"][0]) > 1.0
    assert exact["jacobian"]["lyapunov_coefficient"]["omega"] > 0


@pytest.mark.slow
def test_vmap_of_grad_equals_loop_of_grads_hopf_l1():
    """dl1/dω by vmap(grad) over a batch of ω equals a Python loop of grads."""
    info = get_model("augmented")
    params = wing_rock_params(14.3, 4.8, 0.2, 1.0)
    guess = wing_rock_hopf("augmented", 4.8, 0.2, 1.0).point
    omegas = jnp.array([4.3, 4.6, 4.9, 5.2])

    def l1(w):
        return hopf_point(info.vector_field, S.with_values(params, omega=w), guess, "alpha").lyapunov_coefficient

    batched = jax.jit(jax.vmap(jax.grad(l1)))(omegas)
    looped = [float(l1_value_and_slope(info.vector_field, params, guess, "omega", w, "alpha")[1]) for w in omegas]
    np.testing.assert_allclose(np.asarray(batched), looped, rtol=1e-10)


@pytest.mark.slow
def test_bad_input_is_one_line_value_error(nominal_branch):
    with pytest.raises(ValueError, match="quantity must be one of"):
        S.fold_sensitivities(nominal_branch, quantity="speed")
    with pytest.raises(ValueError, match="params must be given"):
        S.fold_sensitivities(nominal_branch.folds[0])
