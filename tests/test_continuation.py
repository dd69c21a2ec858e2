"""The generic continuation: folds of equilibria, bounds, clean failure with points kept."""

import jax.numpy as jnp
import numpy as np
import pytest

import wingrock_jax as wr
from wingrock_jax._continuation import ORDINARY, newton_corrector, unlocated_code


def parabola(z, args):
    """x² + λ − 1 = 0: a fold at λ = 1 (x = 0); λ = z[1]."""
    x, lam = z
    return jnp.stack([x**2 + lam - args])


def broken(z, args):
    """A fold of x² + λ − 1 whose residual is NaN for x > 0.5 (a model leaving its domain)."""
    x, lam = z
    return jnp.stack([x**2 + lam - 1.0 + jnp.where(x > 0.5, jnp.nan, 0.0)])


OPTIONS = wr.ContinuationOptions(ds=0.05, ds_max=0.1, max_points=200, lam_min=-2.0, lam_max=2.0)


def fold_test(z, tangent, monitor, args):
    return tangent[-1:]


def fold_and_level_test(z, tangent, monitor, args):
    """The fold's test and x − 0.5 (a zero that is no bifurcation: any smooth test is located)."""
    return jnp.stack([tangent[-1], z[0] - 0.5])


def fold_and_blind_test(z, tangent, monitor, args):
    """The fold's test and x − 0.5, undefined (NaN) within 0.005 of its zero: it cannot be located."""
    return jnp.stack([tangent[-1], jnp.where(jnp.abs(z[0] - 0.5) < 0.005, jnp.nan, z[0] - 0.5)])


def run(tests):
    z0 = jnp.array([-1.5, 1.0 - 1.5**2])
    raw = wr.continuation(parabola, z0, jnp.array([1.0, 0.0]), jnp.asarray(1.0), OPTIONS, tests=tests)
    count = int(raw.count)
    return raw, np.asarray(raw.z[:count]), np.asarray(raw.special[:count])


def test_fold_of_equilibria_located_as_a_point_and_bound_hit_exactly():
    raw, z, special = run(fold_test)
    assert wr.Status(int(raw.status)) is wr.Status.PARAMETER_BOUND
    assert z[-1, 1] == pytest.approx(-2.0, abs=1e-12)
    np.testing.assert_allclose(z[:, 0] ** 2 + z[:, 1] - 1.0, 0.0, atol=1e-10)
    (i,) = np.nonzero(special == 0)[0]  # the fold, once
    assert np.all(special[np.arange(len(special)) != i] == ORDINARY)
    assert abs(z[i, 0]) < 1e-9 and z[i, 1] == pytest.approx(1.0, abs=1e-14)  # x = 0, λ = 1
    assert np.all(np.diff(z[:, 0]) > 0)  # stored in branch order, the branch going on past it
    assert abs(float(raw.tangent[i, 1])) < 1e-9  # the tangent's λ-component vanishes there
    assert int(raw.special_index[0]) == i and int(raw.special_index[1]) == -1
    jac = np.asarray(raw.special_jacobian[0])  # ∂G/∂z at the fold: (2x, 1)
    np.testing.assert_allclose(jac, [[2.0 * z[i, 0], 1.0]], atol=1e-8)
    assert np.all(np.isnan(np.asarray(raw.z[len(z) :])))  # NaN padding past the count


def test_a_bound_nearer_than_the_smallest_step_is_reached():
    """Steps fixed at 0.3 along the line x = λ, the bound 0.86 a step's 7% past the last tangent
    point (λ = 0.849) and a zero of a test function (x = 0.855) between them: the zero is located
    as a point, and the step after it, cut where it meets the bound, ends the branch there. (The
    corrected point used to be judged against the uncut predictor, 0.2 beyond the bound: each
    step was refused, and the branch ended "step size collapsed" short of its bound.)"""

    def line(z, args):
        return z[:1] - z[1:]

    def level(z, tangent, monitor, args):
        return z[:1] - 0.855

    options = wr.ContinuationOptions(ds=0.3, ds_min=0.3, ds_max=0.3, max_points=20, lam_min=-1.0, lam_max=0.86)
    raw = wr.continuation(line, jnp.zeros(2), jnp.array([1.0, 1.0]), None, options, tests=level)
    z = np.asarray(raw.z[: int(raw.count)])
    assert wr.Status(int(raw.status)) is wr.Status.PARAMETER_BOUND
    assert z[-1] == pytest.approx([0.86, 0.86], abs=1e-12)
    (located,) = np.nonzero(np.asarray(raw.special[: int(raw.count)]) == 0)[0]
    assert z[located, 0] == pytest.approx(0.855, abs=1e-9) and located == len(z) - 2


def test_zeros_of_two_tests_located_in_branch_order():
    _, z, special = run(fold_and_level_test)
    (fold,) = np.nonzero(special == 0)[0]
    (level,) = np.nonzero(special == 1)[0]
    assert fold < level and z[level, 0] == pytest.approx(0.5, abs=1e-10)
    assert np.all(np.diff(z[:, 0]) > 0)


def test_a_zero_that_cannot_be_located_is_recorded_and_the_branch_goes_on():
    raw, z, special = run(fold_and_blind_test)
    assert wr.Status(int(raw.status)) is wr.Status.PARAMETER_BOUND
    assert np.count_nonzero(special == 0) == 1 and np.count_nonzero(special == 1) == 0
    (k,) = np.nonzero(special == unlocated_code(1))[0]  # on the segment k − 1 .. k
    assert z[k - 1, 0] < 0.5 < z[k, 0]


@pytest.mark.slow
def cubic(z, args):
    """x/4 − 5x²/2 + 11x³ = 0 (its one real root x = 0); Newton from x = 0.18 updates by 0.067, then
    by 0.115 while the residual falls from 0.028 to 0.012, then converges quadratically."""
    x = z[0]
    return jnp.stack([0.25 * x - 2.5 * x**2 + 11.0 * x**3])


def arctan(z, args):
    """arctan x = 0: Newton from x = 1.5 diverges, its updates and residuals both growing."""
    return jnp.stack([jnp.arctan(z[0])])


@pytest.mark.parametrize(
    "residual, x0, converges",
    [(cubic, 0.18, True), (arctan, 1.5, False)],
)
def test_a_growing_update_fails_newton_only_while_the_residual_does_not_fall(residual, x0, converges):
    row = jnp.array([0.0, 1.0])  # λ held at 0
    w, converged, iterations, finite, _ = newton_corrector(residual, jnp.array([x0, 0.0]), row, 0.0, None, 1e-12, 12)
    assert bool(converged) is converges and bool(finite)
    if converges:
        assert abs(float(w[0])) < 1e-12 and int(iterations) <= 8
    else:  # stopped at the second update, not run to the iteration limit
        assert int(iterations) == 2


def test_newton_failure_keeps_points_and_says_why():
    z0 = jnp.array([-1.5, 1.0 - 1.5**2])
    raw = wr.continuation(broken, z0, jnp.array([1.0, 0.0]), None, OPTIONS)
    status = wr.Status(int(raw.status))
    assert status in (wr.Status.NON_FINITE, wr.Status.STEP_COLLAPSE_NEWTON)
    assert "step size collapsed" in status.message
    count = int(raw.count)
    z = np.asarray(raw.z[:count])
    assert count > 10 and np.all(np.isfinite(z))
    assert z[-1, 0] <= 0.5 and z[-1, 0] > 0.5 - 0.2  # went as far as the model allows


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(ds=-1.0), "ds must be > 0"),
        (dict(ds=1.0, ds_max=0.1), "ds must lie in"),
        (dict(lam_min=2.0, lam_max=1.0), "lam_min must be < lam_max"),
        (dict(max_points=1), "max_points"),
        (dict(max_turn_deg=120.0), "max_turn_deg"),
        (dict(lam_max="16"), "lam_max must be a real number"),
        (dict(max_rel_change=0.0), "max_rel_change must be > 0"),
    ],
)
def test_options_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        wr.ContinuationOptions(**kwargs)


def test_branch_save_load_and_csv(tmp_path, nominal_branch):
    path = tmp_path / "nominal"
    nominal_branch.save(path)
    loaded = wr.Branch.load(path)
    np.testing.assert_array_equal(loaded.lam, nominal_branch.lam)
    np.testing.assert_array_equal(loaded.multipliers, nominal_branch.multipliers)
    assert [sp.lam for sp in loaded.folds] == [sp.lam for sp in nominal_branch.folds]
    assert loaded.termination == nominal_branch.termination
    with pytest.raises(ValueError, match="carries no problem"):  # not saved: a clear error where needed
        loaded.computed_with()
    problem, params = nominal_branch.computed_with()  # what it was computed with: its points solve it
    k = len(nominal_branch) // 2
    z = np.concatenate([nominal_branch.x0[k], [nominal_branch.period[k], nominal_branch.lam[k]]])
    assert float(jnp.max(jnp.abs(problem.residual(jnp.asarray(z), params)))) < 1e-9
    nominal_branch.to_csv(tmp_path / "b.csv", lam_name="alpha_deg")
    rows = (tmp_path / "b.csv").read_text().splitlines()
    assert rows[0].startswith("alpha_deg,period,beta_0") and len(rows) == len(nominal_branch) + 1
    assert float(rows[1].split(",")[0]) == nominal_branch.lam[0]


def test_large_relative_change_is_refused_by_step_control():
    """With a huge ds_max the relative-change guard still keeps steps short on the parabola."""
    z0 = jnp.array([-1.5, 1.0 - 1.5**2])
    options = wr.ContinuationOptions(ds=0.5, ds_max=5.0, max_points=200, lam_min=-2.0, lam_max=2.0, max_rel_change=0.05)
    raw = wr.continuation(parabola, z0, jnp.array([1.0, 0.0]), jnp.asarray(1.0), options)
    z = np.asarray(raw.z[: int(raw.count)])
    assert np.max(np.abs(np.diff(z, axis=0)) / (np.abs(z[:-1]) + 1.0)) <= 0.05 + 1e-12


def test_new_window_and_step_size_run_through_the_compiled_program():
    """The float options are runtime values: a second window and step size reuse the program
    the first call compiled (the residual is not traced again), and give exactly what a fresh
    trace of the same settings gives."""
    traces = []

    def counted(z, args):
        traces.append(None)
        return parabola(z, args)

    z0, direction, one = jnp.array([-1.5, 1.0 - 1.5**2]), jnp.array([1.0, 0.0]), jnp.asarray(1.0)
    first = wr.continuation(counted, z0, direction, one, OPTIONS)
    traced = len(traces)
    other = wr.ContinuationOptions(ds=0.02, ds_max=0.05, max_points=200, lam_min=-1.5, lam_max=2.0, newton_tol=1e-11)
    second = wr.continuation(counted, z0, direction, one, other)
    assert traced > 0 and len(traces) == traced
    fresh = wr.continuation(lambda z, args: parabola(z, args), z0, direction, one, other)  # a new function: traced
    np.testing.assert_array_equal(np.asarray(second.z), np.asarray(fresh.z))
    assert int(second.count) == int(fresh.count) > int(first.count)  # the smaller steps took effect
    assert float(second.z[int(second.count) - 1, 1]) == -1.5  # ended on the new bound


@pytest.mark.slow
def test_a_batch_of_branches_equals_single_branches_and_a_nan_start_ends_at_once():
    """``vmap`` of the continuation (its carries batched from the first pass,
    ``continuation.batched_zero``) gives each member's single branch, and a member that starts
    from NaN (an empty slot of a batch program) ends at once without touching the others."""
    import jax

    from wingrock_jax.results import Status

    z0s = jnp.array([[-1.5, 1.0 - 1.5**2], [-1.5, 2.0 - 1.5**2], [jnp.nan, 0.0]])
    args = jnp.array([1.0, 2.0, 1.0])
    direction = jnp.array([1.0, 0.0])
    batch = jax.vmap(lambda z, a: wr.continuation(parabola, z, direction, a, OPTIONS))(z0s, args)
    for i in range(2):
        single = wr.continuation(parabola, z0s[i], direction, args[i], OPTIONS)
        count = int(single.count)
        assert int(batch.count[i]) == count > 10
        assert int(batch.status[i]) == int(single.status) == Status.PARAMETER_BOUND
        np.testing.assert_allclose(batch.z[i, :count], single.z[:count], rtol=0, atol=1e-13)
    assert int(batch.count[2]) == 0 and int(batch.status[2]) == Status.NON_FINITE
