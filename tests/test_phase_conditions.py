"""The integral phase condition, a start from a user's orbit, the period bound and accuracy control.

Two planar fields with closed-form answers, each one compiled continuation:

- the Bautin normal form of ``tests/user_fields.py`` translated by a constant s: its Hopf point
  sits at x = s ≠ 0, where the plane x_0 = 0 of the "component" phase condition cuts no small
  cycle (the issue's defect 2). With the integral phase condition the translated branch is the
  plain one moved by s, point for point, with its one fold at μ = −a²/4 and nothing else;
- Strogatz's infinite-period bifurcation (Nonlinear Dynamics and Chaos, sec. 8.4)
  r' = r(1 − r²), θ' = μ − sin θ, written with y = r sin θ in place of sin θ (the same on the
  cycle r = 1): a stable cycle for μ > 1 with period T = 2π/√(μ² − 1), unbounded as μ → 1
  (a saddle-node on the invariant circle), transverse multiplier exp(−2T). It is started from a
  rough orbit guess and stops on the period bound; asked for more, the fixed-step integrator
  loses accuracy and the branch ends saying so, never with a silently wrong point.
"""

import math

import jax.numpy as jnp
import numpy as np
import pytest

import wingrock_jax as wr
from wingrock_jax.periodic import (
    INTEGRATION_TOL,
    MAX_INTEGRATION_ERROR,
    MAX_TRIVIAL_ERROR,
    continue_periodic,
    raw_to_branch,
    start_from_hopf,
    start_from_orbit,
)

from .user_fields import moving_bautin

A = 1.0  # Bautin: subcritical, fold of cycles at μ = −A²/4


def translated(x, p):
    return moving_bautin(x - jnp.stack([p["sx"], p["sy"]]), p)


def snic(x, p):
    rho = x[0] ** 2 + x[1] ** 2
    w = p["mu"] - x[1]
    return jnp.stack([x[0] * (1.0 - rho) - w * x[1], x[1] * (1.0 - rho) + w * x[0]])


BAUTIN = wr.PeriodicOrbitProblem(translated, 2, "mu", integrator=wr.FixedStepRK(32), phase="integral")
SNIC = wr.PeriodicOrbitProblem(snic, 2, "mu", integrator=wr.FixedStepRK(64), phase="integral")
SNIC_OPTIONS = wr.ContinuationOptions(ds=0.02, ds_max=1.0, max_points=200, lam_min=0.5, lam_max=3.0)


def bautin_branch(shift):
    params = {k: jnp.asarray(v) for k, v in dict(mu=-0.5, a=A, b=0.0, c=0.0, sx=shift[0], sy=shift[1]).items()}
    hopf = wr.find_hopf(translated, jnp.asarray(shift), params, "mu", -0.5, 0.5)
    z0, direction, j = start_from_hopf(BAUTIN, params, hopf)
    options = wr.ContinuationOptions(ds=0.01, ds_max=0.05, max_points=120, lam_min=-1.0, lam_max=0.5)
    raw = continue_periodic(BAUTIN, params, z0, direction, options, j, centre=hopf.x)
    return hopf, raw_to_branch(BAUTIN, params, raw)


@pytest.mark.slow
def test_a_translated_state_gives_the_same_branch_and_fold():
    shift = np.array([3.0, -2.0])
    _, plain = bautin_branch((0.0, 0.0))
    hopf, moved = bautin_branch(shift)
    assert np.asarray(hopf.x) == pytest.approx(shift, abs=1e-12)  # cycles around a nonzero equilibrium start
    for br in (plain, moved):
        assert br.termination == "parameter bound reached"
        (fold,) = br.special_points  # one fold, nothing spurious, no retracing
        assert fold.kind == "fold" and fold.status == "converged"
        assert fold.lam == pytest.approx(-(A**2) / 4, abs=1e-9)
        assert fold.period == pytest.approx(2 * math.pi, rel=1e-9)
        assert br.metadata["unconfirmed"] == []
        assert np.sum(np.diff(np.sign(br.tangent_lam)) != 0) == 1  # λ turns once: the branch does not retrace
    assert len(moved) == len(plain)
    assert moved.x0 - shift == pytest.approx(plain.x0, abs=1e-9)  # point for point
    assert moved.lam == pytest.approx(plain.lam, abs=1e-9)


@pytest.fixture(scope="module")
def snic_start():
    params = {"mu": jnp.asarray(2.0)}
    z0, direction = start_from_orbit(SNIC, params, [1.05, 0.1], 3.4, 2.0, direction=-1.0)  # rough guess
    return params, z0, direction


@pytest.mark.slow
def test_start_from_an_orbit_and_the_period_bound(snic_start):
    params, z0, direction = snic_start
    assert float(z0[2]) == pytest.approx(2 * math.pi / math.sqrt(3.0), rel=1e-10)
    assert float(z0[3]) == 2.0 and float(jnp.hypot(z0[0], z0[1])) == pytest.approx(1.0, abs=1e-10)
    br = raw_to_branch(
        SNIC, params, continue_periodic(SNIC, params, z0, direction, SNIC_OPTIONS, None, max_period=30.0)
    )
    assert br.termination == "period bound reached"
    assert br.period[-1] == pytest.approx(30.0, rel=1e-12) and br.period[-2] < 30.0  # the bound hit exactly
    assert np.all(np.diff(br.lam) < 0)
    exact = 2 * math.pi / np.sqrt(br.lam**2 - 1.0)
    error = np.array(br.metadata["integration_error"])
    assert np.max(error) < 1e-6
    # the step-doubling estimate bounds the true error of the period
    assert np.all(np.abs(br.period - exact) / exact <= 10 * error + 1e-11)
    accurate = error < INTEGRATION_TOL
    assert np.abs(br.period - exact)[accurate] / exact[accurate] == pytest.approx(0.0, abs=1e-8)
    assert np.abs(br.multipliers[accurate, 1]) == pytest.approx(np.exp(-2 * br.period[accurate]), abs=1e-8)
    assert br.special_points == [] and np.all(br.stable)


@pytest.mark.slow
def test_a_branch_that_loses_accuracy_ends_saying_so(snic_start):
    params, z0, direction = snic_start  # the same program: max_period is a runtime value
    br = raw_to_branch(SNIC, params, continue_periodic(SNIC, params, z0, direction, SNIC_OPTIONS, None, max_period=1e4))
    assert br.termination.startswith("accuracy lost")
    error = np.array(br.metadata["integration_error"])
    trivial = np.abs(br.multipliers[:, 0] - 1.0)
    # the last point passed one of the two tolerances (the flow's error, the trivial multiplier's)
    assert (error[-1] > MAX_INTEGRATION_ERROR) or (trivial[-1] > MAX_TRIVIAL_ERROR)
    assert np.max(error[:-1]) <= MAX_INTEGRATION_ERROR and np.max(trivial[:-1]) <= MAX_TRIVIAL_ERROR
    exact = 2 * math.pi / np.sqrt(br.lam**2 - 1.0)
    assert np.all(np.abs(br.period - exact)[:-1] / exact[:-1] < 1e-5)  # every point kept is right to 1e-5
    assert br.period[-1] > 30.0
