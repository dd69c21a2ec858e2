"""The Python API fails visibly: a failed fold solve, or one that lands on another fold, has a
NaN gradient as well as a NaN value (or raises with throw=True), and parameter setters validate
like the CLI. The Newton iteration is stubbed (the IFT differentiation rule around it is what is
tested), so nothing compiles an integrator."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wingrock_jax import PeriodicOrbitProblem
from wingrock_jax import bifurcations as B
from wingrock_jax import roots as N
from wingrock_jax import sensitivity as S
from wingrock_jax.results import Status
from wingrock_jax.wingrock import wing_rock_params
from wingrock_jax.wingrock.sensitivity import with_values


def _stub_newton(monkeypatch, converged: bool, scale: float = 1.0):
    """Newton that returns its guess with the state scaled by ``scale``, ``converged``, and finite
    Jacobians (as a solve that stopped after max steps does): ∂F/∂z = I, ∂F/∂p = 1 per
    differentiated parameter; bordering vectors of zeros."""

    def iterate(linearise, y0, tol, max_steps):
        m = y0.shape[0]
        extra = jax.eval_shape(linearise, y0)[1].shape[1] - m  # traced, not run
        y = y0.at[: PROBLEM.n].multiply(scale)
        result = jnp.asarray(Status.CONVERGED if converged else Status.MAX_STEPS, jnp.int32)
        jac = jnp.concatenate([jnp.eye(m), jnp.ones((m, extra))], axis=1)
        return y, result, jnp.asarray(max_steps, jnp.int32), jac

    monkeypatch.setattr(N, "_iterate", iterate)
    monkeypatch.setattr(B, "bordering_vectors", lambda kind, problem, z, params: (jnp.zeros(3), jnp.zeros(3)))


PROBLEM = PeriodicOrbitProblem(vector_field=lambda x, p: -x, n=2, parameter="mu")
Z = jnp.array([0.5, 0.0, 6.0, 0.25])


def _fold_alpha(a, **kwargs):
    return S.fold_point(PROBLEM, {"a": a, "mu": jnp.asarray(0.25)}, Z, **kwargs)[-1]


@pytest.mark.slow
def test_a_failed_fold_solve_has_a_nan_gradient(monkeypatch):
    _stub_newton(monkeypatch, converged=False)
    value, grad = jax.value_and_grad(_fold_alpha)(jnp.asarray(1.0))
    assert np.isnan(value) and np.isnan(grad)
    assert np.all(np.isnan(jax.jacfwd(_fold_alpha)(jnp.asarray(1.0))))


@pytest.mark.slow
def test_a_converged_fold_solve_keeps_its_gradient(monkeypatch):
    _stub_newton(monkeypatch, converged=True)
    value, grad = jax.value_and_grad(_fold_alpha)(jnp.asarray(1.0))
    assert value == pytest.approx(0.25) and grad == pytest.approx(-1.0)  # -(I)^-1 · 1


@pytest.mark.slow
@pytest.mark.parametrize("scale, moved", [(1.25, False), (1.5, True), (0.5, True)])
def test_a_fold_solve_that_moves_to_another_root_is_refused(monkeypatch, scale, moved):
    """A converged solve whose orbit is more than max_move = 30 % larger or smaller than the
    guess's has found another fold: NaN value and gradient, and with throw=True a message."""
    _stub_newton(monkeypatch, converged=True, scale=scale)
    value, grad = jax.value_and_grad(_fold_alpha)(jnp.asarray(1.0))
    assert np.isnan(value) == moved and np.isnan(grad) == moved
    if moved:
        with pytest.raises(Exception, match="moved to another root"):
            _fold_alpha(jnp.asarray(1.0), throw=True)
        assert _fold_alpha(jnp.asarray(1.0), max_move=1.0) == pytest.approx(0.25)
    else:
        assert _fold_alpha(jnp.asarray(1.0), throw=True) == pytest.approx(0.25)


@pytest.mark.slow
def test_a_failed_fold_solve_raises_with_throw(monkeypatch):
    _stub_newton(monkeypatch, converged=False)
    with pytest.raises(Exception, match="did not converge"):
        _fold_alpha(jnp.asarray(1.0), throw=True)


@pytest.mark.parametrize(
    "values", [dict(omega=-4.8), dict(delta=-0.1), dict(eps=1e308), dict(omega=np.array([4.8, 0.0]))]
)
def test_with_values_validates_like_the_cli(values):
    with pytest.raises(ValueError, match=next(iter(values))) as err:
        with_values(wing_rock_params(), **values)
    assert "\n" not in str(err.value) and "must lie in" in str(err.value)


def test_with_values_accepts_good_and_traced_values():
    params = wing_rock_params()
    assert float(with_values(params, omega=4.5).omega) == 4.5
    # a traced value cannot be checked (and need not be: it comes from a transformation)
    assert float(jax.jit(lambda w: with_values(params, omega=w).omega)(4.6)) == 4.6
    assert float(jax.grad(lambda w: with_values(params, omega=w).omega)(4.6)) == 1.0


@pytest.mark.parametrize(
    "values, says",
    [
        (dict(omega="4.8"), "omega must be a real number, got the text '4.8'"),
        (dict(delta=0.2 + 0.1j), "delta must be a real number, got a complex number"),
        (dict(eps=np.complex128(1.0)), "eps must be a real number, got a complex number"),
        (dict(omega=True), "omega must be a real number, got bool"),
        (dict(omega=None), "omega must be a real number, got NoneType"),
        (dict(omega=np.array([4.8, 4.5])), "omega must have shape (), got an array of shape (2,)"),
    ],
)
def test_with_values_refuses_what_is_not_a_real_number(values, says):
    with pytest.raises(ValueError) as err:
        with_values(wing_rock_params(), **values)
    assert str(err.value).startswith(says) and "\n" not in str(err.value)


def test_with_values_checks_the_type_of_any_leaf():
    """A leaf without a physical range (here of a plain dict) is still refused as text or of
    another shape, and accepted as a real number of its shape."""
    params = {"mu": jnp.zeros(3)}
    with pytest.raises(ValueError, match="mu must be a real number"):
        with_values(params, mu="0,0,0")
    with pytest.raises(ValueError, match=r"mu must have shape \(3,\)"):
        with_values(params, mu=1.0)
    np.testing.assert_array_equal(with_values(params, mu=np.arange(3.0))["mu"], [0.0, 1.0, 2.0])


@pytest.mark.parametrize("name", ["omega", "delta", "eps", "alpha_deg"])
def test_wing_rock_params_refuse_text(name):
    with pytest.raises(ValueError, match=f"^{name} must be a real number"):
        wing_rock_params(**{name: "1.0"})


@pytest.mark.parametrize(
    "kwargs, says",
    [
        (dict(devices=[]), "devices must name at least one"),
        (dict(devices=()), "devices must name at least one"),
        (dict(omega="4.8"), "omega must be a real number"),
        (dict(omega=[4.8, 4.5], delta=[0.2 + 0.0j]), "delta must be a real number"),
    ],
)
def test_sweep_refuses_bad_arguments_before_computing(monkeypatch, kwargs, says):
    from wingrock_jax.wingrock import _sweep as sw

    def configure(*args, **kw):
        raise AssertionError("the sweep was configured: the arguments passed")

    monkeypatch.setattr(sw, "configure", configure)
    with pytest.raises(ValueError, match=says):
        sw.sweep(**({"omega": 4.8} | kwargs))


@pytest.mark.parametrize("max_move", [float("nan"), -1.0, 0.0, float("inf"), "0.3", 0.3 + 0j])
def test_max_move_must_be_a_positive_finite_number(monkeypatch, max_move):
    _stub_newton(monkeypatch, converged=True, scale=1.5)
    with pytest.raises(ValueError, match="^max_move must be a (positive finite|real) number"):
        _fold_alpha(jnp.asarray(1.0), max_move=max_move)
