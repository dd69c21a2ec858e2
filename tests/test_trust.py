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

The cycles towards a SNIC: r' = r(μ − r²), θ' = 1 − b·x. Its cycles are circles of radius √μ
with θ' = 1 − b√μ cos θ, period 2π / sqrt(1 − b²μ), which grows without bound as μ → 1/b²
(a saddle-node on the cycle): the orbit's slow and fast parts outgrow a fixed step count, and a
coarse integrator loses accuracy on the way.
"""

import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from wingrock_jax import field_pipeline, field_sweep
from wingrock_jax._continuation import ORDINARY, Past
from wingrock_jax._field_sweep import cycle_options
from wingrock_jax.cli import main
from wingrock_jax.integrators import FixedStepRK
from wingrock_jax.periodic import _turning_folds, returned_to_hopf
from wingrock_jax.results import Status

from .user_fields import slow_fast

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
@pytest.mark.parametrize(
    "amplitudes, periods, now, expected",
    [
        ((0.2, 0.1, 1.5e-3), (6.6, 6.4, 6.3), (1.2e-3, 6.3), True),  # back at the branch's first cycle
        ((0.2, 0.1, 0.05), (6.6, 6.4, 6.3), (1.2e-3, 6.3), False),  # one small point only
    ],
)
def test_a_branch_that_goes_on_from_a_later_point_returns_against_its_first_cycle(amplitudes, periods, now, expected):
    """A continuation from a point of a branch (its first cycle far from the Hopf point) tests
    the return against the whole branch's first cycle, ``origin`` = (amplitude 1e-3, period 6.3)."""
    z = jnp.asarray([0.0, 0.0, now[1], 0.0])
    origin = jnp.asarray([1e-3, 6.3])
    past = _past(amplitudes, periods)
    assert bool(returned_to_hopf(z, {"amplitude": jnp.asarray(now[0])}, past, 2, origin)) is expected
    assert not bool(returned_to_hopf(z, {"amplitude": jnp.asarray(now[0])}, past, 2))  # against its own start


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


def towards_snic(u, p):
    x, y = u
    g = p["mu"] - x * x - y * y
    w = 1.0 - p["b"] * x
    return jnp.stack([x * g - w * y, y * g + w * x])


@pytest.mark.slow
def test_accuracy_lost_goes_on_from_the_last_accurate_point_at_a_finer_resolution():
    """At 16 steps per period the cycles towards the SNIC lose accuracy (the trivial multiplier)
    mid-way; with one rung the branch goes on from its last accurate point at 32 steps: the
    points before are the coarse run's, the join is continuous, the points after close at the
    finer resolution and their trivial multiplier is back within 1e-6 of 1, and the branch
    reaches further, to where the finer resolution fails too (its termination says so)."""
    pipeline = field_pipeline(
        towards_snic, 2, "mu", -0.5, 1.0, integrator=FixedStepRK(16), options=cycle_options(-0.5, 1.0, max_points=150)
    )
    member = [{"mu": 0.0, "b": 1.0}]
    (coarse,), (joined,) = [field_sweep(pipeline, member, jnp.zeros(2), refine=k)[0].branches for k in (0, 1)]
    assert Status.of(coarse.termination) is Status.INACCURATE_MULTIPLIER
    assert coarse.termination.endswith("(after 0 doublings of the resolution)")
    assert coarse.metadata["refinements"] == 0 and coarse.metadata["refined_from"] == []
    assert Status.of(joined.termination) in (Status.INACCURATE, Status.INACCURATE_MULTIPLIER)
    assert joined.termination.endswith("(after 1 doubling of the resolution)")
    assert joined.metadata["refinements"] == 1
    (join,) = joined.metadata["refined_from"]
    assert 0 < join < len(coarse) - 1
    # the points before the join are the coarse run's
    assert joined.lam[:join] == pytest.approx(coarse.lam[:join], abs=0)
    assert joined.period[:join] == pytest.approx(coarse.period[:join], abs=0)
    # continuous: the parameter keeps growing, across the join by no more than a step may grow
    step = np.diff(joined.lam)
    assert np.all(step > 0) and step[join - 1] <= 1.5 * step[join - 2]
    assert abs(joined.lam[join] - coarse.lam[join]) < 1e-6
    # the points after the join solve the finer problem, and their monodromy is accurate again
    assert joined.problem.integrator.n_steps == 32
    for k in range(join, len(joined)):
        z = jnp.asarray(np.r_[joined.x0[k], joined.period[k], joined.lam[k]])
        assert np.max(np.abs(joined.problem.with_reference(z).residual(z, joined.params))) < 1e-8
    # the join is the coarse run's last accurate point; the finer one is accurate over the whole
    # stretch that the coarse run covered after it
    coarse_error = np.asarray(coarse.metadata["integration_error"])
    assert coarse_error[join] <= 1e-8 and coarse.trivial_multiplier_error[join] <= 1e-6
    assert coarse_error[join + 1] > 1e-8 or coarse.trivial_multiplier_error[join + 1] > 1e-6
    stretch = slice(join, len(coarse))
    assert np.all(np.asarray(joined.metadata["integration_error"])[stretch] < 1e-8)
    assert np.all(joined.trivial_multiplier_error[stretch] < 1e-6)
    # further than the first rung alone, on the closed form throughout
    assert joined.lam[-1] > coarse.lam[-1] + 0.05 and len(joined) > len(coarse)
    rho = np.sum(joined.x0**2, axis=1)
    assert rho[1:] == pytest.approx(joined.lam[1:], rel=1e-6)
    assert joined.period == pytest.approx(2 * np.pi / np.sqrt(1 - joined.lam), rel=1e-6)


SLOW_FAST = {"eps": 0.01, "k": 10.0}
SLOW_FAST_X0 = [-0.8274977984715801, -0.6549955969431602, -0.03274977984715801]  # the equilibrium at a = 0.5


def _started_slow_fast(period_h, periods, count):
    """The slow–fast cycles started next to their Hopf point (period 2π/ω_H ≥ 50) and went on."""
    assert period_h > 50
    assert periods[0] == pytest.approx(period_h, rel=1e-2)
    assert count > 10


@pytest.mark.slow
def test_a_slow_fast_hopf_cycle_of_period_above_50_starts_and_continues():
    """At the default 64 steps per period no first cycle converges (the fast state's step is
    h·10 ≈ 10); the start goes again at the resolution that the period and the stiffness ask
    for (h·max|λ| ≤ 2: three doublings, 512 steps) and the branch continues from there."""
    pipeline = field_pipeline(slow_fast, 3, "a", 0.5, 1.5)
    (result,) = field_sweep(pipeline, [{"a": 0.5, **SLOW_FAST}], np.asarray(SLOW_FAST_X0))
    (hopf,), (b,) = result.hopf, result.branches
    assert b is not None and b.metadata["start"]["doublings"] == 3
    assert b.problem.integrator.n_steps == 512
    _started_slow_fast(2 * np.pi / float(hopf.frequency), b.period, len(b))
    assert b.lam[0] == pytest.approx(float(hopf.lam), abs=1e-4)


@pytest.mark.slow
def test_wingrock_continue_starts_the_slow_fast_cycles(tmp_path, monkeypatch):
    monkeypatch.chdir(Path(__file__).parent)
    out = tmp_path / "slow_fast.json"
    params = [arg for k, v in SLOW_FAST.items() for arg in ("--param", f"{k}={v}")]
    x0 = ",".join(repr(v) for v in SLOW_FAST_X0)
    argv = ["continue", "user_fields.py:slow_fast", "--parameter", "a", "--range=0.5:1.5", *params, f"--x0={x0}"]
    assert main([*argv, "--json", str(out)]) == 0
    record = json.loads(out.read_text())
    (hopf,), (branch,) = record["hopf"], record["periodic"]
    assert record["no_cycles"] is None
    periods = [p["period"] for p in branch["points"]]
    _started_slow_fast(hopf["period"], periods, len(periods))
    # the record says how the start held: three doublings of the batch's resolution
    assert branch["start"] == {"doublings": 3, "amplitude": 1e-3}
    assert branch["refinements"] == len(branch["refined_from"])
