"""The first loss of stability of the small attractor (type and α), and the quasi-static jump.

The classification runs on synthetic multipliers (no compiling); the quasi-static simulation on
the Bautin normal form of the zoo, where the rest state is stable for μ < 0 and the only other
attractor is the large cycle of radius² ρ+ = (1 + sqrt(1 + 4μ)) / 2, and on the augmented
wing-rock model at ω = 5.1 and 5.2, against the issue's and a long simulation."""

import math

import jax
import numpy as np
import pytest

from wingrock_jax import FixedStepRK, PeriodicOrbitProblem
from wingrock_jax.bifurcations import KINDS
from wingrock_jax.wingrock import sweep
from wingrock_jax.wingrock.models import wing_rock_params
from wingrock_jax.wingrock.orbit import quasi_static_jumps
from wingrock_jax.wingrock.stability_loss import first_loss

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
    assert first_loss(LAM, stable, subcritical=True, hopf_alpha_deg=13.46) == {
        "type": "hopf",
        "alpha_deg": 13.46,
        "index": 0,
    }


def test_padding_past_count_is_ignored():
    mu = _branch(lambda r: (r * np.exp(0.7j), r * np.exp(-0.7j)))
    mu[20:] = np.nan  # padded buffer rows (the program's fixed capacity)
    assert first_loss(LAM, mu, subcritical=False, hopf_alpha_deg=13.46, count=20)["type"] == "torus"
    assert first_loss(LAM, mu, subcritical=False, hopf_alpha_deg=13.46, count=10) is None


@pytest.mark.slow
def test_quasi_static_jumps_past_a_subcritical_hopf_point():
    """Two members in one batch: one ramped across μ = 0 lands on the large cycle (closed form),
    one that stops before μ = 0 never leaves the stable rest state."""
    problem = PeriodicOrbitProblem(zoo, 4, "mu", phase_index=1, integrator=FixedStepRK(8))
    params = jax.tree.map(lambda a: np.full(2, a), zoo_params(mu=0.0, **BAUTIN))
    out = quasi_static_jumps(
        problem,
        params,
        [-0.01, -0.03],
        np.array([[0.01, 0.0, 0.0, 0.0]] * 2),
        [0.01, 0.01],
        [0.1, -0.01],
        index=0,
        coarse_step=0.02,
        fine_step=0.005,
        t_settle=100.0,
        t_window=10.0,
    )
    lam = out["lam_jump"][0]
    assert 0.0 < lam <= 0.1  # never while the rest state attracts (μ < 0)
    assert round((lam + 0.01) / 0.005, 9).is_integer()  # on the fine grid from the start
    rho_plus = (1 + math.sqrt(1 + 4 * lam)) / 2
    assert out["peak_after"][0] == pytest.approx(math.sqrt(rho_plus), abs=1e-7)  # on the large cycle
    assert np.isnan(out["lam_jump"][1]) and np.isnan(out["peak_after"][1])


@pytest.fixture(scope="module")
def loss_sweep():
    """δ = 0.2, ε = 1: ω = 4.345, just past the Bautin point (4.3426); ω = 5.1 and 5.2, where the
    small cycle is lost at a torus point before its fold."""
    return sweep([4.345, 5.1, 5.2], 0.2, 1.0, chunk_size=1)


@pytest.mark.slow
def test_just_past_the_bautin_point_the_jump_lands_next_to_the_fold(loss_sweep):
    """The rest state is lost at the subcritical Hopf point; the stable large cycle there lies
    1.7e-5 deg past its fold. By the Bautin normal form ρ(μ + l1ρ + l2ρ²) (ρ = r²) the fold's
    ρ is −l1/(2 l2) and the cycle at the Hopf point (μ = 0) has ρ = −l1/l2: √2 times the fold's
    roll, to leading order as ω -> ω_Bautin."""
    rec = loss_sweep.record(0)
    (fold,) = rec["folds"]
    assert rec["jump"] and rec["jump_from"] == "hopf" and "missing_reason" not in rec
    assert rec["hysteresis_width_deg"] == pytest.approx(rec["jump_alpha_deg"] - fold["alpha_deg"], rel=1e-12)
    assert 1e-5 < rec["hysteresis_width_deg"] < 3e-5
    assert rec["jump_size_deg"] / fold["peak_roll_deg"] == pytest.approx(math.sqrt(2), rel=1e-3)


@pytest.mark.slow
def test_the_jump_past_a_torus_point_against_a_long_simulation(loss_sweep):
    """The records' simulated jump α against the issue's long simulations (ω = 5.1: on the large
    cycle by 14.934 deg, fold 15.0205; ω = 5.2: a small torus up to about 15.02, the jump by
    15.12, fold 15.4478), against a quasi-static march on another α grid (it jumps within one
    step of the records), and against a long simulation at fixed α (11 settling times, 7040 s)
    started near the small cycle: at the jump it lands on the large cycle of the record. (One
    step below the jump a fixed-α start on the unstable cycle at the nearest branch point, a few
    hundredths of a degree back, can already leave the small torus of ω = 5.2: which of the two
    happens depends on that start, so the march is the check below the jump.) The runs reuse
    the records' compiled program."""
    records = loss_sweep.records()[1:]
    issue = {5.1: (0.0, 14.934), 5.2: (15.02, 15.12)}  # the jump lies in (low, high]
    for rec in records:
        low, high = issue[rec["params"]["omega"]]
        loss, fold = rec["first_loss"], rec["folds"][0]["alpha_deg"]
        assert loss["type"] == "torus" and rec["jump_from"] == "simulation" and rec["jump_resolution_deg"] == 0.005
        assert loss["alpha_deg"] < rec["jump_alpha_deg"] < fold and low < rec["jump_alpha_deg"] <= high
        assert rec["hysteresis_width_deg"] == pytest.approx(rec["jump_alpha_deg"] - rec["folds"][1]["alpha_deg"])
        assert rec["upper_peak_roll_deg"] > 2 * rec["folds"][0]["peak_roll_deg"]  # a large cycle
    raw, n = loss_sweep.raw, loss_sweep.problem.n
    params = jax.tree.map(lambda *leaves: np.stack(leaves), *(wing_rock_params(14.3, w, 0.2, 1.0) for w in (5.1, 5.2)))

    def simulate(starts, stops, step):
        """Quasi-static runs of both members from the small cycle at the last branch point below
        each start α, up to each stop α in steps of ``step``."""
        ks = [_small_cycle_below(loss_sweep, i, a) for i, a in zip((1, 2), starts)]
        x0 = [raw.z[i][k, :n] for i, k in zip((1, 2), ks)]
        peaks = [raw.monitor["peaks"][i][k, 1] for i, k in zip((1, 2), ks)]
        return quasi_static_jumps(
            loss_sweep.problem, params, starts, x0, peaks, stops, index=1, coarse_step=step, fine_step=step
        )

    # a quasi-static march on another α grid (from just below the loss of stability) finds the
    # jump within one step (0.005) of the records' (the jump lies in both grids' last step),
    # landing on the record's large cycle
    below = [rec["first_loss"]["alpha_deg"] - 0.005 for rec in records]
    march = simulate(below, [rec["jump_alpha_deg"] + 0.01 for rec in records], 0.005)
    for rec, lam_jump, peak in zip(records, march["lam_jump"], np.degrees(march["peak_after"])):
        assert abs(lam_jump - rec["jump_alpha_deg"]) < 0.005
        assert peak == pytest.approx(rec["upper_peak_roll_deg"], abs=0.05)  # at an α up to 0.005 away
    # at the jump α itself, a long simulation at fixed α from near the small cycle jumps there
    alphas = [rec["jump_alpha_deg"] for rec in records]
    out = simulate(alphas, [a + 10e-9 for a in alphas], 1e-9)
    np.testing.assert_allclose(out["lam_jump"], alphas, atol=1e-7)
    np.testing.assert_allclose(np.degrees(out["peak_after"]), [r["upper_peak_roll_deg"] for r in records], atol=1e-3)


def _small_cycle_below(result, i, alpha):
    """The last branch point of member ``i`` at or below ``alpha`` before its first fold."""
    lam = result.raw.z[i][:, -1]
    fold_slots = [
        s
        for s in range(result.points.index.shape[1])
        if result.points.index[i, s] >= 0 and KINDS[int(result.points.kind[i, s])] == "fold"
    ]
    first_fold = int(result.points.index[i, fold_slots[0]])
    return int(np.nonzero(lam[: first_fold + 1] <= alpha)[0][-1])
