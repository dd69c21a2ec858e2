"""Multiple shooting, the automatic switch to it, branch points of cycles and branch switching,
on one small field whose answers are known in closed form (one set of compiled programs).

The field (x, y, w): r' = r(λ − r² − c w²), θ' = 1, w' = (a0 + k r²) w + w³ − w⁵. On w = 0 the
cycle has r² = λ, period 2π, and the Floquet multipliers exp(−4πλ) (radial) and
exp(2π(a0 + kλ)) (transverse). With a0 = 0.5, k = 3 the transverse one grows from 60 to 1e10
along the branch: single shooting must hand over to multiple shooting. With a0 = −1/2, k = 1 it
passes +1 at λ = 1/2: a symmetry-breaking branch point (w → −w), from which the asymmetric cycles
r² = λ − c w², λ = 1/2 − (1 − c) w² + w⁴ leave, with a fold at λ = 1/2 − (1 − c)²/4.
"""

import dataclasses
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wingrock_jax import ContinuationOptions, continuation, schemas
from wingrock_jax._continuation import ORDINARY
from wingrock_jax._field_sweep import needs_multiple_shooting
from wingrock_jax.branch import Branch, SpecialPoint
from wingrock_jax.branch_points import branch_point_vector, period_doubling_start, residual_and_jacobian
from wingrock_jax.cycle_branches import ShootingMonitor, StageStop, _restart_index, continue_cycles, switch_branches
from wingrock_jax.integrators import FixedStepRK
from wingrock_jax.linalg import scaled_det
from wingrock_jax.multiple_shooting import (
    MAX_SEGMENT_GROWTH,
    MultipleShootingProblem,
    in_units,
    multiple_shooting_problem,
    segment_cuts,
)
from wingrock_jax.periodic import _with_accuracy, cycle_weights
from wingrock_jax.results import Status
from wingrock_jax.shooting import PeriodicOrbitProblem, floquet_multipliers

from .helpers import PERIOD_DOUBLING, zoo, zoo_params


def oscillator(s, p):
    x, y, w = s
    rho = x * x + y * y
    g = p["lam"] - rho - p["c"] * w * w
    return jnp.stack([x * g - y, y * g + x, (p["a0"] + p["k"] * rho) * w + w**3 - w**5])


PROBLEM = PeriodicOrbitProblem(oscillator, 3, "lam", phase_index=0, integrator=FixedStepRK(48))
PROBLEM_4 = PeriodicOrbitProblem(
    lambda s, p: -s, 4, "lam", integrator=FixedStepRK(8)
)  # a 4-state layout, never integrated
OPTIONS = ContinuationOptions(ds=0.02, ds_max=0.05, max_points=60, lam_min=0.05, lam_max=1.1)
LAM0 = 0.1


def params(a0, k, c=0.5):
    return {"lam": jnp.asarray(LAM0), "c": jnp.asarray(c), "a0": jnp.asarray(a0), "k": jnp.asarray(k)}


def start():
    """The exact cycle at λ = LAM0 (x(0) = 0 on the phase condition) and the direction of λ."""
    z0 = jnp.array([0.0, math.sqrt(LAM0), 0.0, 2 * math.pi, LAM0])
    return z0, jnp.zeros(5).at[-1].set(1.0)


@pytest.fixture(scope="module")
def unstable():
    """The branch whose transverse multiplier grows to 1e10: it must switch shooting."""
    p = params(0.5, 3.0)
    return p, continue_cycles(PROBLEM, p, *start(), OPTIONS)


@pytest.fixture(scope="module")
def symmetric():
    """The branch with a branch point at λ = 1/2, and the branch switched there."""
    p = params(-0.5, 1.0)
    root = continue_cycles(PROBLEM, p, *start(), OPTIONS)
    return p, switch_branches(root, p, OPTIONS, depth=1)


@pytest.mark.slow
def test_switch_to_multiple_shooting_is_automatic_and_recorded(unstable):
    _, cycle = unstable
    b = cycle.branch
    stages = b.metadata["shooting"]
    assert [s["method"] for s in stages[:2]] == ["single", "multiple"]
    assert stages[0]["first_point"] == 0 and stages[1]["first_point"] == stages[0]["last_point"]
    # single shooting is kept for as long as ‖M‖ stays within the bound, and no segment of the
    # multiple-shooting stages passes it
    single = slice(0, stages[0]["last_point"])
    growth_single = np.abs(b.multipliers[single]).max(axis=1)
    assert growth_single.max() < MAX_SEGMENT_GROWTH
    assert all(s["max_growth"] <= MAX_SEGMENT_GROWTH for s in stages[1:])
    assert b.termination == "parameter bound reached" and b.lam[-1] == pytest.approx(OPTIONS.lam_max, abs=1e-12)


@pytest.mark.slow
def test_multipliers_up_to_1e10_match_the_closed_form(unstable):
    p, cycle = unstable
    b = cycle.branch
    transverse = np.exp(2 * math.pi * (0.5 + 3.0 * b.lam))
    radial = np.exp(-4 * math.pi * b.lam)
    mu = np.sort(np.abs(b.multipliers[:, 1:]), axis=1)
    assert transverse.max() > 1e10
    np.testing.assert_allclose(mu[:, 1], transverse, rtol=1e-8)
    np.testing.assert_allclose(mu[:, 0], radial, rtol=1e-6)
    assert b.trivial_multiplier_error.max() < 1e-8
    np.testing.assert_allclose(b.peaks[:, 1], np.sqrt(b.lam), rtol=1e-10)  # r² = λ
    np.testing.assert_allclose(b.period, 2 * math.pi, rtol=1e-10)


@pytest.mark.slow
def test_multiple_and_single_shooting_give_the_same_multipliers(unstable):
    """At the first multiple-shooting points (‖M‖ from 1e3 to 1e5, where single shooting still
    works), single shooting's residual and monodromy at the same orbit (x0, T, λ)."""
    p, cycle = unstable
    b = cycle.branch
    first = b.metadata["shooting"][1]["first_point"]
    ks = [k for k in range(first + 1, len(b)) if np.abs(b.multipliers[k]).max() < 1e5][:3]
    assert len(ks) == 3 and isinstance(cycle.stages[cycle.stage_of[ks[0]]], MultipleShootingProblem)
    for k in ks:
        z = jnp.concatenate([jnp.asarray(b.x0[k]), jnp.asarray([b.period[k], b.lam[k]])])
        residual, jac = residual_and_jacobian(PROBLEM, z, p)  # the program switching compiles
        assert float(jnp.max(jnp.abs(residual))) < 1e-9
        mu_single = np.sort(np.abs(np.asarray(floquet_multipliers(PROBLEM.monodromy_from_jacobian(jac)))))
        np.testing.assert_allclose(np.sort(np.abs(b.multipliers[k])), mu_single, rtol=1e-8)


@pytest.mark.slow
def test_branch_point_is_located_and_the_switched_branch_has_its_fold(symmetric):
    _, (root, child) = symmetric
    (bp,) = [sp for sp in root.branch.special_points if sp.kind == "branch_point"]
    assert bp.status == "converged" and bp.lam == pytest.approx(0.5, abs=1e-10)
    assert not root.branch.folds  # the symmetric branch has none
    b = child.branch
    assert b.metadata["parent"] == 0
    assert b.metadata["origin"]["type"] == "branch_point" and b.metadata["origin"]["param"] == bp.lam
    (fold,) = b.folds
    assert fold.status == "converged" and fold.lam == pytest.approx(0.5 - 0.25**2, abs=1e-10)
    # every switched cycle is asymmetric (w ≠ 0) and on the closed-form curve
    w = b.x0[:, 2]
    assert np.all(np.abs(w) > 1e-3)
    np.testing.assert_allclose(b.lam, 0.5 - 0.5 * w**2 + w**4, atol=1e-10)
    assert b.trivial_multiplier_error.max() < 1e-9


@pytest.mark.slow
def test_branch_point_test_is_the_located_scalar_and_changes_sign_only_at_the_point(symmetric):
    """The monitor's t·c at a point, the test the continuation locates, equals the scaled
    det([∂G/∂z; tᵀ]) on both sides of the branch point, and changes sign only across λ = 1/2."""
    p, (root, _) = symmetric
    lam = np.array([float(z[-1]) for z in root.z])
    ks = [int(np.argmin(np.abs(lam - target))) for target in (0.3, 0.7)]
    values = []
    for k in ks:
        stage = root.stages[root.stage_of[k]]
        z, t = jnp.asarray(root.z[k]), jnp.asarray(root.tangent[k])
        _, jac = residual_and_jacobian(stage, z, p)
        monitored = float(t @ branch_point_vector(jac))
        assert monitored == pytest.approx(float(scaled_det(jnp.concatenate([jac, t[None]]))), rel=1e-6)
        assert 1e-8 < abs(monitored) <= 1.0  # Hadamard's bound
        values.append(monitored)
    assert values[0] * values[1] < 0


@pytest.mark.slow
def test_bad_switching_arguments_are_refused(symmetric):
    p, (root, _) = symmetric
    with pytest.raises(ValueError, match="depth must be >= 0"):
        switch_branches(root, p, OPTIONS, depth=-1)
    with pytest.raises(ValueError, match="kinds must be among"):
        switch_branches(root, p, OPTIONS, kinds=("hopf",))
    with pytest.raises(ValueError, match="shooting must be"):
        continue_cycles(PROBLEM, p, *start(), OPTIONS, shooting="double")


@pytest.mark.slow
def test_period_doubling_start_is_the_eigenvector_of_minus_one_at_twice_the_period():
    """The zoo's period doubling at μ = 1/2 (tests/helpers.py: the multiplier −1 lives in the
    transverse w-plane): the doubled problem's start is the T-cycle traversed twice, a zero of
    the 2T residual, and the new direction is a null vector of its Jacobian orthogonal to the
    doubled branch, pointing into the w-plane (the −1 eigenvector), with no change of T or μ."""
    p = zoo_params(**PERIOD_DOUBLING)
    problem = PeriodicOrbitProblem(zoo, 4, "mu", integrator=FixedStepRK(32))
    z_pd = jnp.array([0.0, math.sqrt(0.5), 0.0, 0.0, 2 * math.pi, 0.5])
    t_branch = jnp.array([0.0, 0.5 / math.sqrt(0.5), 0.0, 0.0, 0.0, 1.0])  # d(x0, T, μ)/dμ along r² = μ
    doubled, z2, direction = period_doubling_start(problem, p, z_pd, t_branch / jnp.linalg.norm(t_branch))
    assert doubled.integrator.n_steps == 64 and float(z2[4]) == pytest.approx(4 * math.pi)
    residual, jac = residual_and_jacobian(doubled, z2, p)
    assert float(jnp.max(jnp.abs(residual))) < 1e-10
    assert float(jnp.max(jnp.abs(jac @ direction))) < 1e-9
    assert abs(float(direction @ t_branch)) < 1e-9
    assert np.linalg.norm(direction[2:4]) == pytest.approx(1.0, abs=1e-9)


# `wingrock continue` of the symmetric oscillator (examples/symmetric.py), as both command-line tests run it
SYMMETRIC_ARGV = [
    "continue",
    "examples/symmetric.py:oscillator",
    "--parameter",
    "L",
    "--range=-0.2:1",
    "--param",
    "C=0.5",
    "--param",
    "NU=0.5",
]


def test_switch_depth_on_the_command_line_is_checked(capsys, monkeypatch):
    from wingrock_jax.cli import main

    monkeypatch.chdir(Path(__file__).resolve().parent.parent)
    argv = SYMMETRIC_ARGV
    for bad in ("-1", "x", "9"):
        assert main([*argv, "--switch", bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--switch must be an integer DEPTH from 0 to 8" in err[0], err


@pytest.mark.slow
def test_switch_on_the_command_line_follows_the_branch_point(tmp_path, monkeypatch):
    """`wingrock continue --switch 1` end to end (examples/symmetric.py): the cycles of the Hopf
    point have the branch point at L = NU = 0.5, and the branch switched there (its parent and
    origin recorded) has the fold at L = NU − (1 − C)²/4 = 0.4375, both from closed forms."""
    import json

    from wingrock_jax.cli import main

    monkeypatch.chdir(Path(__file__).resolve().parent.parent)
    out = tmp_path / "s.json"
    assert (
        main(
            [
                *SYMMETRIC_ARGV,
                "--switch",
                "1",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    doc = json.loads(out.read_text())
    schemas.validator("continue").validate(doc)  # one parameter set: its record at the top level and in members
    assert doc["members"] == [{k: doc[k] for k in ("params", "equilibrium", "hopf", "hopf_not_located", "periodic")}]
    root, child = doc["periodic"]
    assert root["parent"] is None and root["from"] is None
    assert [(p["kind"], p["status"]) for p in root["special_points"]] == [("branch_point", "converged")]
    assert root["special_points"][0]["param"] == pytest.approx(0.5, abs=1e-9)
    assert child["parent"] == 0 and child["from"]["kind"] == "branch_point"
    assert child["from"]["param"] == pytest.approx(0.5, abs=1e-9)
    folds = [p for p in child["special_points"] if p["kind"] == "fold"]
    assert len(folds) == 1 and folds[0]["status"] == "converged"
    assert folds[0]["param"] == pytest.approx(0.4375, abs=1e-9)


# Batching: multiple shooting under ``vmap`` is the same map as member by member. One partition
# (8 equal segments) and a short branch: two small programs, the batched and the single one.
BATCH_OPTIONS = ContinuationOptions(ds=0.05, ds_max=0.1, max_points=6, lam_min=0.05, lam_max=1.1)


@pytest.fixture(scope="module")
def batch():
    """An 8-segment problem, its exact start at λ = LAM0 (x_i on r² = λ at θ_i = 2πi/8) and
    parameters varying over 3 members (the start is a cycle for every a0, k, c)."""
    problem = multiple_shooting_problem(PROBLEM, np.full(8, 1 / 8))
    theta = 2 * math.pi * np.arange(8) / 8
    starts = math.sqrt(LAM0) * np.stack([-np.sin(theta), np.cos(theta), np.zeros(8)], axis=1)
    z0 = problem.pack(jnp.asarray(starts), 2 * math.pi, LAM0)
    members = [params(a0, k, c) for a0, k, c in ((0.5, 3.0, 0.5), (-0.5, 1.0, 0.5), (0.2, 2.0, 0.3))]
    stacked = {key: jnp.stack([m[key] for m in members]) for key in members[0]}
    return problem, z0, members, stacked


def _branch(problem, z0, p):
    direction = jnp.zeros_like(z0).at[-1].set(1.0)
    return continuation(
        problem.residual,
        z0,
        direction,
        p,
        BATCH_OPTIONS,
        ShootingMonitor(problem),
        StageStop(problem.n, MAX_SEGMENT_GROWTH, math.inf),
    )


@pytest.mark.slow
def test_vmap_of_multiple_shooting_residual_and_jacobian_equals_loop(batch):
    problem, z0, members, stacked = batch
    zs = z0 + 1e-3 * jnp.arange(3)[:, None] * jnp.ones_like(z0)
    g_batch, jac_batch = jax.vmap(lambda z, p: residual_and_jacobian(problem, z, p))(zs, stacked)
    for i, p in enumerate(members):
        g, jac = residual_and_jacobian(problem, zs[i], p)
        np.testing.assert_allclose(g_batch[i], g, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jac_batch[i], jac, rtol=0, atol=1e-12)
    assert float(jnp.max(jnp.abs(residual_and_jacobian(problem, z0, members[0])[0]))) < 1e-8  # a cycle


@pytest.mark.slow
def test_vmap_of_a_multiple_shooting_branch_equals_loop(batch):
    """One continuation (Newton, tangents, the whole monitor: multipliers, branch-point vector,
    period-doubling test) vmapped over the parameters is each member's branch, to 1e-12."""
    problem, z0, members, stacked = batch
    batched = jax.vmap(lambda p: _branch(problem, z0, p))(stacked)
    for i, p in enumerate(members):
        single = _branch(problem, z0, p)
        assert int(single.count) == BATCH_OPTIONS.max_points and int(batched.count[i]) == int(single.count)
        assert int(batched.status[i]) == int(single.status)
        np.testing.assert_allclose(batched.z[i], single.z, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(batched.tangent[i], single.tangent, rtol=1e-12, atol=1e-12)
        for key, leaf in single.monitor.items():
            np.testing.assert_allclose(batched.monitor[key][i], leaf, rtol=1e-12, atol=1e-12, err_msg=key)
        # the branch is the closed-form one: r² = λ, T = 2π
        np.testing.assert_allclose(single.z[:, 1], np.sqrt(single.z[:, -1]), rtol=1e-8)
        np.testing.assert_allclose(single.z[:, 3], 2 * math.pi, rtol=1e-10)


@pytest.mark.slow
def test_block_bordered_solve_equals_dense_lu(batch):
    """The block elimination solves the bordered Newton system as dense LU does, at the start and
    where the transverse multiplier is 1e10 (λ = 1.055), vmapped over rows as member by member."""
    problem, _, members, _ = batch
    block = multiple_shooting_problem(PROBLEM, np.full(8, 1 / 8), newton_solve="block")
    rng = np.random.default_rng(0)
    for lam in (LAM0, 1.055):
        theta = 2 * math.pi * np.arange(8) / 8
        starts = math.sqrt(lam) * np.stack([-np.sin(theta), np.cos(theta), np.zeros(8)], axis=1)
        _, jac = residual_and_jacobian(problem, problem.pack(jnp.asarray(starts), 2 * math.pi, lam), members[0])
        rows, rhs = jnp.asarray(rng.normal(size=(2, 26))), jnp.asarray(rng.normal(size=26))
        batched = jax.vmap(lambda r: block.bordered_solve(jac, r, rhs))(rows)
        for i in range(2):
            dense = problem.bordered_solve(jac, rows[i], rhs)
            np.testing.assert_allclose(block.bordered_solve(jac, rows[i], rhs), dense, rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(batched[i], dense, rtol=1e-10, atol=1e-12)


def _rotation(angle):
    return np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])


def test_segments_are_cut_by_the_growth_of_the_flow_not_of_its_pieces():
    """A flow that only rotates, written in units 30 to 1 (S R S⁻¹ per piece): every piece's norm
    is 1.43, so a partition by the pieces' norms (their product e^92 over the period) would need
    27 segments; the flow itself grows at most 30 over the period, so the fewest segments serve,
    and in the states' own units the pieces are rotations."""
    pieces = 256
    scale = np.array([30.0, 1.0])
    piece = np.diag(scale) @ _rotation(2 * math.pi / pieces) @ np.diag(1 / scale)
    jacobians = np.stack([piece] * pieces)
    assert pieces * math.log(np.linalg.norm(piece, 2)) > 92
    cuts = segment_cuts(jacobians, math.sqrt(MAX_SEGMENT_GROWTH))
    np.testing.assert_array_equal(cuts, np.arange(0, pieces + 1, 32))  # 8 equal segments
    np.testing.assert_allclose(
        np.asarray(in_units(jnp.asarray(piece), jnp.asarray(scale))), _rotation(2 * math.pi / pieces)
    )


def test_each_segment_of_a_growing_flow_keeps_its_growth_under_the_bound():
    """A flow that stretches by 1.1 per piece: a segment may hold 36 pieces (1.1^36 = 31 <= sqrt(1e3)),
    so 256 pieces need 8 segments; past 64 segments' worth the partition is refused, naming the count."""
    bound = math.sqrt(MAX_SEGMENT_GROWTH)
    jacobians = np.stack([np.diag([1.1, 0.9])] * 256)
    cuts = segment_cuts(jacobians, bound)
    assert len(cuts) == 9 and cuts[0] == 0 and cuts[-1] == 256
    for a, b in zip(cuts[:-1], cuts[1:]):
        assert 1.1 ** (b - a) <= bound
    with pytest.raises(ValueError, match="needs 128 segments of growth <= 31.6: more than 64"):
        segment_cuts(np.stack([np.diag([4.0, 1.0])] * 256), bound)


def test_multipliers_from_the_segments_keep_the_trivial_one_at_a_multiplier_of_1e12():
    """Eight segment Jacobians R_{i+1} D R_iᵀ (R_i random rotations, R_8 = R_0) whose product has
    the multipliers 1e12, 1 and a pair at −0.25: the product's eigenvalues put the trivial one
    off 1 by rounding times 1e12; the lifted matrix's roots keep it to 1e-12, and the pair at
    −0.25 (a real negative multiplier, twice) is found once per copy."""
    m, n = 8, 4
    rng = np.random.default_rng(3)
    rotations = [np.linalg.qr(rng.normal(size=(n, n)))[0] for _ in range(m)]
    angle = math.pi / m
    d = np.zeros((n, n))
    d[0, 0], d[1, 1] = 1e12 ** (1 / m), 1.0
    d[2:, 2:] = 0.25 ** (1 / m) * np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    blocks = [rotations[(i + 1) % m] @ d @ rotations[i].T for i in range(m)]
    problem = multiple_shooting_problem(PROBLEM_4, np.full(m, 1 / m))
    jac = np.zeros((m * n + 1, m * n + 2))
    cols = [0] + [n + 1 + (i - 1) * n for i in range(1, m)]
    for i, c in enumerate(cols):
        jac[i * n : (i + 1) * n, c : c + n] = blocks[i]
    mu = np.asarray(problem.multipliers_from_jacobian(jnp.asarray(jac)))
    assert abs(mu[0] - 1) < 1e-12
    np.testing.assert_allclose(mu[1], 1e12, rtol=1e-12)
    np.testing.assert_allclose(mu[2:], [-0.25, -0.25], atol=1e-13)
    by_product = np.asarray(floquet_multipliers(problem.monodromy_from_jacobian(jnp.asarray(jac))))
    assert abs(by_product[0] - 1) > 1e-6  # what the product's rounding leaves


def test_the_step_norm_weighs_the_period_and_the_orbit_alike_in_either_layout():
    """The same orbit in single shooting (x_0, T, λ) and in three segments (x_0, T, x_1, x_2, λ):
    a step of the period alone, of λ alone, or of every phase point by the same δ has the same
    length in both layouts (T weighs 1/T0², wherever its layout puts it; the segments' states
    weigh as one orbit). A weight read from the end of z would take x_2's last state for T."""
    n, period, width = 2, 80.0, 60.0
    centre = jnp.array([-27.0, 0.2])
    x = [np.array([1.0, 0.03]), np.array([-3.0, 0.05]), np.array([2.0, -0.04])]
    single = jnp.asarray(np.concatenate([x[0], [period, 90.0]]))
    multiple = jnp.asarray(np.concatenate([x[0], [period], x[1], x[2], [90.0]]))
    w1 = np.asarray(cycle_weights(single, n, width, centre))
    w3 = np.asarray(cycle_weights(multiple, n, width, centre))

    def length(w, dz):
        return math.sqrt(float(np.sum(w * dz**2)))

    delta = np.array([0.5, 0.01])
    steps = {
        "period": (np.r_[0, 0, 2.0, 0], np.r_[0, 0, 2.0, 0, 0, 0, 0, 0]),
        "parameter": (np.r_[0, 0, 0, 0.3], np.r_[0, 0, 0, 0, 0, 0, 0, 0.3]),
        "orbit": (np.r_[delta, 0, 0], np.r_[delta, 0, delta, delta, 0]),
    }
    for name, (d1, d3) in steps.items():
        assert length(w1, d1) == pytest.approx(length(w3, d3), rel=1e-14), name
    assert length(w1, steps["period"][0]) == pytest.approx(2.0 / period, rel=1e-14)
    assert length(w1, steps["parameter"][0]) == pytest.approx(0.3 / width, rel=1e-14)


def _ended(termination: str, largest: float) -> Branch:
    """A two-point cycle branch that ended with ``termination``, its last nontrivial multiplier ``largest``."""
    multipliers = np.array([[1.0, 0.5], [1.0, largest]], dtype=complex)
    two = np.zeros(2)
    return Branch(
        two,
        two + 6.0,
        np.zeros((2, 2)),
        np.ones((2, 2)),
        multipliers,
        np.zeros(2, bool),
        two,
        [],
        termination,
        ("x", "y"),
    )


def test_single_shooting_hands_over_where_it_runs_out_of_steps_on_an_ill_conditioned_map():
    """A branch goes on by multiple shooting where it lost accuracy, or where it ran out of points
    or steps with its largest multiplier past the segments' bound; not where it reached an end,
    nor where it ran out of points on a well-conditioned map (there more points are the cure)."""
    past, within = 2 * MAX_SEGMENT_GROWTH, 0.5 * MAX_SEGMENT_GROWTH
    for status in (Status.MAX_POINTS, Status.MAX_ATTEMPTS, Status.STEP_COLLAPSE_NEWTON, Status.STEP_COLLAPSE_TURN):
        assert needs_multiple_shooting(_ended(status.message, past)), status
        assert not needs_multiple_shooting(_ended(status.message, within)), status
    for status in (Status.INACCURATE, Status.INACCURATE_MULTIPLIER):
        assert needs_multiple_shooting(_ended(status.message, within)), status
    for status in (Status.PARAMETER_BOUND, Status.PERIOD_BOUND, Status.RETURNED, Status.REACHED_HOPF):
        assert not needs_multiple_shooting(_ended(status.message, past)), status
    assert not needs_multiple_shooting(None)


def test_a_fold_is_checked_by_the_better_conditioned_of_its_two_trivial_multiplier_checks():
    """A fold located at point 5: its own double multiplier reads 1.1e-6 (a Jordan pair next to a
    multiplier of 1e5), its neighbours' trivial multipliers 4e-8: converged, with the better
    estimate recorded. Where both read above 1e-6 the monodromy is inaccurate whichever is read,
    and a period doubling (a simple multiplier) still reads its whole window."""
    integration = np.full(10, 1e-12)
    trivial = np.full(10, 1e-9)
    trivial[4], trivial[5], trivial[6] = 4e-8, 1.1e-6, 2e-8

    def checked(kind, errors, fold_point):
        point = SpecialPoint(kind, 5, 1.0, 3.0, np.zeros(4), np.ones(2), Status.CONVERGED.label, 0.0)
        return _with_accuracy(point, 5, integration, errors, fold_point=fold_point)

    fold = checked("fold", trivial, True)
    assert fold.status == Status.CONVERGED.label and fold.extra["trivial_multiplier_error"] == 4e-8
    assert checked("fold", trivial, False).status == Status.INACCURATE.label  # the window's worst
    both = trivial.copy()
    both[4] = 2e-6
    assert checked("fold", both, True).status == Status.INACCURATE.label
    assert checked("period_doubling", trivial, False).extra["trivial_multiplier_error"] == 1.1e-6


class _Stage:
    """A stage's points as :func:`_restart_index` reads them: their special-point codes."""

    def __init__(self, codes):
        self.special = np.asarray(codes)


def test_a_stage_refined_next_to_a_special_point_goes_on_from_before_it():
    """A stage that stops at point 9 to be refined goes on from point 9 where no special point is
    near; where one lies at point 8 or 9 (its accuracy window holds the coarse orbit of the
    stop) it goes on from the last ordinary point before, point 7, so that the finer stage
    locates it again; a special point further back stays where it was."""
    ordinary = [ORDINARY] * 10
    assert _restart_index(_Stage(ordinary), 9) == 9
    for at in (8, 9):
        codes = list(ordinary)
        codes[at] = 1
        assert _restart_index(_Stage(codes), 9) == at - 1
    codes = list(ordinary)
    codes[6] = 0
    assert _restart_index(_Stage(codes), 9) == 9
    codes[8] = 1
    assert _restart_index(_Stage(codes), 9) == 5  # points 6 and 8 are both located again
    assert _restart_index(_Stage([ORDINARY, 2]), 1) == 0


@pytest.mark.slow
def test_max_points_bounds_the_joined_branch_whatever_its_stages(unstable, monkeypatch):
    """A budget of points smaller than the unstable branch's: the branch stops at that many
    points in all, single and multiple shooting together, saying so, and its points are the
    first ones of the whole branch. (Each stage runs the module's compiled program, whose
    capacity is OPTIONS'; only the budget that joins them is smaller.)"""
    import wingrock_jax.cycle_branches as cycle_branches

    p, whole = unstable
    stages = whole.branch.metadata["shooting"]
    budget = stages[0]["last_point"] + 4  # four points into the multiple-shooting stage
    real = cycle_branches.keyed_call

    def with_the_compiled_capacity(name, key, fn, args):
        return real(name, key, fn, (*args[:4], OPTIONS, *args[5:]))

    monkeypatch.setattr(cycle_branches, "keyed_call", with_the_compiled_capacity)
    b = continue_cycles(PROBLEM, p, *start(), dataclasses.replace(OPTIONS, max_points=budget)).branch
    assert len(b) == budget and b.termination == f"maximum number of points reached ({budget} points used)"
    assert [s["method"] for s in b.metadata["shooting"]] == ["single", "multiple"]
    np.testing.assert_array_equal(b.lam, whole.branch.lam[:budget])
    np.testing.assert_array_equal(b.period, whole.branch.period[:budget])


def test_a_branch_that_reached_another_hopf_point_covered_its_family():
    """``continue --json``'s ``incomplete``: a cycle branch that ended on another Hopf point is
    complete (its family of cycles ends there), one that ran out of points is not."""
    from wingrock_jax.commands.continue_ import incomplete_branches

    point = {"param": 0.8, "period": 7.0}
    ended = [Status.REACHED_HOPF.message, Status.MAX_POINTS.ended(300)]
    member = {
        "equilibrium": {"termination": Status.PARAMETER_BOUND.message},
        "periodic": [{"termination": t, "points": [point]} for t in ended],
    }
    assert incomplete_branches([member]) == [
        {"member": 0, "branch": "periodic", "index": 1, "param": 0.8, "termination": ended[1]}
    ]
