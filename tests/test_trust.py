"""Stops that are true, on systems built for each defect class, with closed forms.

The turning plane: the Hopf normal form r' = r(μ − r²), θ' = 1 in a plane that turns about the
x0 axis from (x0, x1) to (x0, x2) as μ grows (a rotation by φ(μ) = (π/2)(1 − exp(−(μ/μ1)²)),
with a strongly stable third direction). Its cycles are circles of radius √μ, period 2π, and
under the integral phase condition their phase point is (0, √μ cos φ, √μ sin φ): its x1
component passes the equilibrium's (0) on cycles of radius above 1.

The stiff Bautin field: r' = r·K(μ − ε(ρ² − bρ)), θ' = 1/(1 + βρ), ρ = r². Its cycles have
μ = ε(ρ² − bρ) and period 2π(1 + βρ); a fold at ρ = b/2, μ = −εb²/4 (0.0025 below the Hopf
point), with nontrivial multiplier exp(−2TKερ(2ρ − b)) (up to 5e2 on the unstable side); over
μ ∈ [−0.0025, 0.0075] the amplitude grows from 0 to 1.22.

The Z2 pitchfork of cycles: the Hopf normal form in (x, y), ρ = x² + y², with a third state
w' = (ρ − ρ_bp)w − w³ (symmetric under w -> −w). On the cycles ρ = μ, w = 0 its multiplier
is exp(2π(μ − ρ_bp)): a branch point of cycles at μ = ρ_bp exactly, where the cycles with
w = ±sqrt(μ − ρ_bp) branch off; at the equilibrium w's eigenvalue is −ρ_bp (no bifurcation).
"""

import jax.numpy as jnp
import numpy as np
import pytest

from wingrock_jax import field_pipeline, field_sweep
from wingrock_jax._continuation import ORDINARY, Past
from wingrock_jax.periodic import _turning_folds, returned_to_hopf
from wingrock_jax.results import Status

MU1 = 0.5


def _turn(mu):
    return 0.5 * jnp.pi * (1.0 - jnp.exp(-((mu / MU1) ** 2)))


def turning_plane(u, p):
    mu = p["mu"]
    c, s = jnp.cos(_turn(mu)), jnp.sin(_turn(mu))
    rotation = jnp.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    v = rotation.T @ u
    g = mu - v[0] ** 2 - v[1] ** 2
    return rotation @ jnp.stack([v[0] * g - v[1], v[1] * g + v[0], -v[2]])


STIFF = dict(K=350.0, eps=0.01, b=1.0, beta=0.5)
STIFF_RANGE = (-0.01, 0.0075)


def stiff_bautin(u, p):
    x, y = u
    rho = x * x + y * y
    g = p["K"] * (p["mu"] - p["eps"] * (rho**2 - p["b"] * rho))
    w = 1.0 / (1.0 + p["beta"] * rho)
    return jnp.stack([x * g - w * y, y * g + w * x])


@pytest.fixture(scope="module")
def stiff_branch():
    pipeline = field_pipeline(stiff_bautin, 2, "mu", *STIFF_RANGE)
    (result,) = field_sweep(pipeline, [{"mu": 0.0, **STIFF}], jnp.zeros(2))
    (branch,) = result.branches
    return pipeline, result, branch


@pytest.mark.slow
def test_a_fold_next_to_large_multipliers_within_the_default_points(stiff_branch):
    _, _, b = stiff_branch
    assert b.termination == Status.PARAMETER_BOUND.message, b.termination
    assert len(b.lam) <= 300 and b.lam[-1] == pytest.approx(STIFF_RANGE[1], abs=1e-12)
    (fold,) = [sp for sp in b.special_points if sp.kind == "fold"]
    assert fold.status == Status.CONVERGED.label
    eps, beta = STIFF["eps"], STIFF["beta"]
    assert fold.lam == pytest.approx(-eps / 4, abs=1e-9)
    assert fold.period == pytest.approx(2 * np.pi * (1 + beta / 2), rel=1e-7)
    assert b.metadata["unconfirmed"] == []
    assert np.max(np.abs(b.multipliers[:, 1])) > 1e2  # the fold sits next to large multipliers
    rho = np.sum(b.x0**2, axis=1)
    assert b.lam == pytest.approx(eps * (rho**2 - rho), abs=5e-9)
    assert b.period == pytest.approx(2 * np.pi * (1 + beta * rho), rel=1e-7)


RHO_BP = 0.5


def z2_pitchfork(u, p):
    x, y, w = u
    rho = x * x + y * y
    g = p["mu"] - rho
    return jnp.stack([x * g - y, y * g + x, (rho - RHO_BP) * w - w**3])


@pytest.mark.slow
def test_a_branch_point_of_cycles_found_by_default():
    pipeline = field_pipeline(z2_pitchfork, 3, "mu", -0.5, 1.0)
    (result,) = field_sweep(pipeline, [{"mu": 0.0}], jnp.zeros(3))
    (b,) = result.branches
    assert b.termination == Status.PARAMETER_BOUND.message
    (bp,) = [sp for sp in b.special_points if sp.kind == "branch_point"]
    assert bp.status == Status.CONVERGED.label
    assert bp.lam == pytest.approx(RHO_BP, abs=1e-7)
    assert bp.period == pytest.approx(2 * np.pi, rel=1e-7)
    assert [sp.kind for sp in b.special_points] == ["branch_point"]
    assert b.metadata["unconfirmed"] == []


@pytest.fixture(scope="module")
def plane_branch():
    pipeline = field_pipeline(turning_plane, 3, "mu", -0.5, 3.0)
    (result,) = field_sweep(pipeline, [{"mu": 0.0}], jnp.zeros(3))
    (branch,) = result.branches
    return branch


@pytest.mark.slow
def test_a_phase_point_on_the_equilibrium_coordinate_is_no_return(plane_branch):
    b = plane_branch
    assert b.termination == Status.PARAMETER_BOUND.message
    assert b.lam[-1] == pytest.approx(3.0, abs=1e-12)
    # the defect's setting was met: the phase point's x1 passed the equilibrium's on a large cycle
    assert np.min(np.abs(b.x0[:, 1])) < 1e-3
    big = b.lam > 1.0
    assert np.all(np.abs(b.x0[big, 1]) < 0.5 * np.sqrt(b.lam[big]))
    # closed forms: radius √μ (the phase point's distance from the equilibrium), period 2π
    assert np.linalg.norm(b.x0[big], axis=1) == pytest.approx(np.sqrt(b.lam[big]), rel=1e-7)
    assert b.period[big] == pytest.approx(2 * np.pi, rel=1e-7)


def _past(amplitudes, periods):
    """A Past of len(amplitudes) accepted points of a 2-state branch (capacity one more)."""
    count = len(amplitudes)
    z = np.full((count + 1, 4), np.nan)
    z[:count, 2] = periods
    amp = np.full(count + 1, np.nan)
    amp[:count] = amplitudes
    special = jnp.full(count + 1, ORDINARY)
    return Past(jnp.asarray(z), {"amplitude": jnp.asarray(amp)}, special, jnp.asarray(count))


@pytest.mark.slow
@pytest.mark.parametrize(
    "amplitudes, periods, now, expected",
    [
        ((1e-3, 0.05, 0.2, 1.5e-3), (6.3, 6.4, 6.6, 6.3), (1.2e-3, 6.3), True),  # shrank back, twice
        ((1e-3, 0.05, 0.2, 0.1), (6.3, 6.4, 6.6, 6.3), (1.2e-3, 6.3), False),  # one small point only
        ((1e-3, 0.05, 0.2, 1.5e-3), (6.3, 6.4, 6.6, 6.3), (1.2e-3, 9.0), False),  # another period
        ((1e-3, 1.1e-3, 1.2e-3), (6.3, 6.3, 6.3), (1.3e-3, 6.3), False),  # has not left the start
    ],
)
def test_returned_needs_the_orbit_small_at_the_hopf_period_over_two_points(amplitudes, periods, now, expected):
    z = jnp.asarray([0.0, 0.0, now[1], 0.0])
    assert bool(returned_to_hopf(z, {"amplitude": jnp.asarray(now[0])}, _past(amplitudes, periods), 2)) is expected


@pytest.mark.slow
def test_a_parameter_turn_without_a_tangent_bracket_is_still_a_fold(stiff_branch):
    """The second fold trigger on the stiff branch, its tangent brackets withheld: the turn of
    the parameter alone finds the fold, located from the turning point to the closed form."""
    _, _, b = stiff_branch
    z = np.column_stack([b.x0, b.period, b.lam])
    (fold,) = [sp for sp in b.special_points if sp.kind == "fold"]
    points, missed = _turning_folds(b.problem, b.params, z, ())
    assert missed == []
    (point,) = points
    assert point.index in (fold.index - 1, fold.index, fold.index + 1)
    assert point.extra["trigger"] == "parameter turn"
    assert point.lam == pytest.approx(-STIFF["eps"] / 4, abs=1e-9)
    assert point.period == pytest.approx(2 * np.pi * (1 + STIFF["beta"] / 2), rel=1e-7)
