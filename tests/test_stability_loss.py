"""The first loss of stability of the small attractor (type and α), and the quasi-static jump.

The classification runs on synthetic multipliers (no compiling); the quasi-static simulation on
the Bautin normal form of the zoo, where the rest state is stable for μ < 0 and the only other
attractor is the large cycle of radius² ρ+ = (1 + sqrt(1 + 4μ)) / 2."""

import math

import numpy as np
import pytest

from wingrock_jax import FixedStepRK, PeriodicOrbitProblem
from wingrock_jax.orbit import quasi_static_jump
from wingrock_jax.stability_loss import first_loss

from .helpers import BAUTIN, zoo, zoo_params

LAM = np.linspace(13.5, 16.5, 31)  # 0.1 deg apart


def _branch(leaving):
    """Multipliers (31, 4): trivial 1, a stable 0.5, and ``leaving(r)`` crossing the unit circle
    at α = 15.05 (r = 1 there, linear in α)."""
    r = 0.9 + (LAM - 14.05) * 0.1
    mu = np.zeros((LAM.size, 4), complex)
    mu[:, 0], mu[:, 3] = 1.0, 0.5
    mu[:, 1], mu[:, 2] = leaving(r)
    return mu


@pytest.mark.parametrize(
    "leaving, kind",
    [
        (lambda r: (r * np.exp(0.7j), r * np.exp(-0.7j)), "torus"),
        (lambda r: (-r, 0.3 + 0 * r), "period_doubling"),
        (lambda r: (r, 0.3 + 0 * r), "fold"),
    ],
)
def test_the_type_and_alpha_of_the_first_loss(leaving, kind):
    loss = first_loss(LAM, _branch(leaving), subcritical=False, hopf_alpha_deg=13.46)
    assert loss["type"] == kind and loss["alpha_deg"] == pytest.approx(15.05, abs=1e-9)
    assert LAM[loss["index"]] < 15.05 < LAM[loss["index"] + 1]


def test_no_loss_or_a_subcritical_start():
    stable = _branch(lambda r: (0.5 + 0 * r, 0.4 + 0 * r))
    assert first_loss(LAM, stable, subcritical=False, hopf_alpha_deg=13.46) is None
    unstable = _branch(lambda r: (1.5 + 0 * r, 0.4 + 0 * r))
    assert first_loss(LAM, unstable, subcritical=False, hopf_alpha_deg=13.46) is None
    assert first_loss(LAM, stable, subcritical=True, hopf_alpha_deg=13.46) == {"type": "hopf", "alpha_deg": 13.46, "index": 0}


def test_padding_past_count_is_ignored():
    mu = _branch(lambda r: (r * np.exp(0.7j), r * np.exp(-0.7j)))
    mu[20:] = np.nan  # padded buffer rows (the program's fixed capacity)
    assert first_loss(LAM, mu, subcritical=False, hopf_alpha_deg=13.46, count=20)["type"] == "torus"
    assert first_loss(LAM, mu, subcritical=False, hopf_alpha_deg=13.46, count=10) is None


def test_quasi_static_jump_past_a_subcritical_hopf_point():
    problem = PeriodicOrbitProblem(zoo, 4, "mu", phase_index=1, integrator=FixedStepRK(8))
    params = zoo_params(mu=0.0, **BAUTIN)
    lam, peak = quasi_static_jump(problem, params, -0.01, np.array([0.01, 0.0, 0.0, 0.0]), 0.01,
                                  lam_stop=0.1, step=0.005, index=0, t_settle=100.0, t_window=10.0)
    assert lam is not None and 0.0 < lam <= 0.1  # never while the rest state attracts (μ < 0)
    rho_plus = (1 + math.sqrt(1 + 4 * lam)) / 2
    assert peak == pytest.approx(math.sqrt(rho_plus), rel=1e-4)  # on the large cycle (sampled peak)
    none, _ = quasi_static_jump(problem, params, -0.03, np.array([0.01, 0.0, 0.0, 0.0]), 0.01,
                                lam_stop=-0.01, step=0.005, index=0, t_settle=100.0, t_window=10.0)
    assert none is None
