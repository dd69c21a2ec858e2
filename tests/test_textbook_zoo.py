"""The textbook zoo of ``benchmarks/auto_zoo.py`` through the generic pipeline, as one batch.

Four systems with published answers run as the members of one ``field_sweep`` batch (one
compiled program). Every field of the zoo is a polynomial of degree at most 3 in the state and
affine in its continued parameter, so each is held as its coefficient tables: on the monomials
m(y) of degree ≤ 3 (20 of them, y the 3-state), f = (A_s + λ B_s) m(y), with λ ∈ [0, 1]
spanning the member's range and y = x + e_s, e_s the equilibrium at the start of its range (so
one ``x0`` serves all). The tables are fitted from the JAX fields themselves (planar systems get
a decoupled third state z' = −z), and the fit is checked to reproduce each field. The batch's
field gathers its member's row of the tables and sums the monomials any member uses, written
out as scalar products: a matrix product in every integrator stage made each shooting Jacobian
ten times slower (XLA:CPU runs a dot as its own call; docs, "Your own vector field"), where
evaluating every member's own field under ``jnp.where`` put four fields into every stage.
Langford's range ends at 2.2, before its cycles grow unstable enough to need a finer resolution
(a second compile of the batch).

Each answer is checked against its closed form or against AUTO-07p (NTST = 100, NCOL = 4,
EPSL = EPSU = 1e-10; ``python benchmarks/auto_zoo.py``):

- Brusselator, A = 1: the equilibrium (A, B/A) moves with B; Hopf at B = 1 + A², period 2π/A
  (Strogatz, ex. 8.3.1); no special point of cycles up to B = 3 (AUTO-07p neither).
- Sel'kov, a = 0.08: cycles around the nonzero equilibrium (b, b/(a + b²)), between its two
  Hopf points b² = (1 − 2a ∓ sqrt(1 − 8a))/2, of period 2π/sqrt(a + b²) (Strogatz, sec. 7.3):
  the branch from each ends at the other, where its orbit shrinks onto that equilibrium.
- Rössler, b = 2, c = 4: the first period doubling of its cascade (AUTO-07p: a = 0.3348566224;
  Kuznetsov, Elements of Applied Bifurcation Theory, sec. 10.4).
- Langford: a torus bifurcation of the cycle at λ = 2 (AUTO-07p: 2.0000000001; Kuznetsov,
  sec. 8.6), Hopf at λ = 1.6833752096, frequency 1/4.

The unbounded period (an infinite-period bifurcation, stopped by the period bound), a branch
whose default resolution is not enough, and a state shifted by a constant are the other
systems of the zoo, in ``tests/test_phase_conditions.py``; the period-doubling cascade past its
first doubling (branch switching) in ``python benchmarks/peers.py --switching rossler``.
"""

import functools
import itertools
import math
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wingrock_jax import Status, field_pipeline, field_sweep
from wingrock_jax.periodic import MAX_INTEGRATION_ERROR

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import auto_zoo  # noqa: E402  (the fields and their sources, shared with the AUTO-07p side)

SYSTEMS = {s.name: s for s in auto_zoo.SYSTEMS}
# name: range of the continued parameter
MEMBERS = {"brusselator": (1.5, 3.0), "selkov": (0.2, 1.0), "rossler": (0.05, 0.45), "langford": (1.0, 2.2)}
NAMES = tuple(MEMBERS)
AUTO_ROSSLER_PD = 0.3348566224
AUTO_LANGFORD_TR = 2.0000000001
AUTO_LANGFORD_HB = 1.6833752096


# The monomials of degree <= 3 in the 3-state, each a sorted tuple of state indices (() is 1).
MONOMIALS = tuple(t for d in range(4) for t in itertools.combinations_with_replacement(range(3), d))


def monomial_terms(y):
    """The MONOMIALS of y (..., 3), a list of 20 arrays (...,)."""
    return [functools.reduce(lambda a, k: a * y[..., k], t, jnp.ones(y.shape[:-1])) for t in MONOMIALS]


def monomials(y):
    """m(y) (..., 20): the MONOMIALS of y (..., 3)."""
    return jnp.stack(monomial_terms(y), axis=-1)


def _start_state(name):
    lo, _ = MEMBERS[name]
    s = SYSTEMS[name]
    values = {**{k: float(v) for k, v in s.params.items()}, s.parameter: lo}
    x = [float(eval(e.replace("d0", "").replace("SQRT", "sqrt"), {"sqrt": math.sqrt}, values)) for e in s.x0]
    return x + [0.0] * (3 - len(x))


def member_field(name, lam):
    """Member ``name``'s field at λ (its range mapped onto [0, 1]) as a 3-state field of y."""
    s = SYSTEMS[name]
    lo, hi = MEMBERS[name]
    p = {k: float(v) for k, v in s.params.items()} | {s.parameter: lo + (hi - lo) * lam}
    return lambda y: jnp.concatenate([s.field(y[..., : s.ndim].T, p).T, -y[..., s.ndim :]], axis=-1)


@jax.jit
def _samples(points):
    """m(y) (k, 20) at ``points`` (k, 3), and every member's field there at both ends of its
    range (members, 2, k, 3): one small program, not an eager call per operation."""
    fields = jnp.stack([jnp.stack([member_field(n, lam)(points) for lam in (0.0, 1.0)]) for n in NAMES])
    return monomials(points), fields


@functools.cache
def tables():
    """(members, 2, 3, 20): A_s and B_s, fitted by least squares at 80 random points and
    rounded to zero below 1e-12 (call it outside a trace first: it runs a program and reads its
    result)."""
    points = np.random.default_rng(11).uniform(-2.0, 2.0, size=(80, 3))
    a, f = (np.asarray(v) for v in _samples(jnp.asarray(points)))
    c = np.stack([[np.linalg.lstsq(a, f[i, j], rcond=None)[0].T for j in range(2)] for i in range(len(NAMES))])
    c = np.where(np.abs(c) < 1e-12, 0.0, c)
    return np.stack([c[:, 0], c[:, 1] - c[:, 0]], axis=1)


def zoo(x, p):
    """Member ``p["system"]`` of NAMES at λ = ``p["lam"]``, in coordinates from its start state:
    for each component, the sum over the monomials some member uses there, written out as
    scalar products (a matrix product per stage costs ten times the whole field on XLA:CPU)."""
    a, b = jnp.asarray(tables())[p["system"].astype(jnp.int32)]
    c = a + p["lam"] * b
    y = x + jnp.stack([p["e0"], p["e1"], p["e2"]])
    m = monomial_terms(y)
    used = np.any(tables() != 0.0, axis=(0, 1))  # (3, 20)
    return jnp.stack([sum(c[i, t] * m[t] for t in np.nonzero(used[i])[0]) for i in range(3)])


@pytest.mark.slow
def test_the_tables_are_the_fields():
    """Each member's tables reproduce its own field at points not fitted, at both ends of its
    range and in between (the fields are cubic, and affine in the parameter)."""

    @jax.jit
    def both(y, lam):
        def ours(i):
            p = {"system": jnp.asarray(float(i)), "lam": lam} | {f"e{j}": jnp.asarray(0.0) for j in range(3)}
            return jax.vmap(lambda v: zoo(v, p))(y)

        return jnp.stack([ours(i) for i in range(len(NAMES))]), jnp.stack([member_field(n, lam)(y) for n in NAMES])

    tables()  # fitted before any trace reads them
    y = jnp.asarray(np.random.default_rng(12).uniform(-3.0, 3.0, size=(50, 3)))
    for lam in (0.0, 0.37, 1.0):
        ours, theirs = both(y, jnp.asarray(lam))
        np.testing.assert_allclose(ours, theirs, rtol=1e-11, atol=1e-11)


@pytest.fixture(scope="module")
def results():
    batch = []
    for i, name in enumerate(NAMES):
        e = _start_state(name)
        batch.append({"system": float(i), "lam": 0.0, "e0": e[0], "e1": e[1], "e2": e[2]})
    tables()  # fitted before the batch's trace reads them
    pipeline = field_pipeline(zoo, 3, "lam", 0.0, 1.0)
    return dict(zip(NAMES, field_sweep(pipeline, batch, np.zeros(3))))


def _param(name, lam):
    lo, hi = MEMBERS[name]
    return lo + (hi - lo) * lam


@pytest.mark.slow
def test_hopf_points(results):
    a = 1.0
    expected = {
        "brusselator": (1 + a**2, 2 * math.pi / a),
        "langford": (AUTO_LANGFORD_HB, 8 * math.pi),
    }
    for name, (param, period) in expected.items():
        (hopf,) = results[name].hopf
        assert _param(name, float(hopf.lam)) == pytest.approx(param, abs=1e-9)
        if period is not None:
            assert float(hopf.period) == pytest.approx(period, rel=1e-9)


@pytest.mark.slow
def test_special_points_and_nothing_else(results):
    found = {
        name: [
            (sp.kind, _param(name, sp.lam), sp.status) for b in r.branches if b is not None for sp in b.special_points
        ]
        for name, r in results.items()
    }
    assert found["brusselator"] == found["selkov"] == []
    ((kind, a_pd, status),) = found["rossler"]
    assert kind == "period_doubling" and status == "converged"
    assert a_pd == pytest.approx(AUTO_ROSSLER_PD, abs=1e-7)
    ((kind, l_tr, status),) = found["langford"]
    assert kind == "torus" and status == "converged"
    assert l_tr == pytest.approx(AUTO_LANGFORD_TR, abs=1e-7)


def _selkov_hopf(sign: float):
    """Sel'kov's Hopf point (a = 0.08): ``(b, period)``, the lower one for ``sign`` −1."""
    a = 0.08
    b = math.sqrt((1 - 2 * a + sign * math.sqrt(1 - 8 * a)) / 2)
    return b, 2 * math.pi / math.sqrt(a + b**2)


@pytest.mark.slow
def test_selkov_cycles_run_from_one_hopf_point_to_the_other(results):
    """Each branch ends where its orbit shrinks onto the other Hopf point's equilibrium, said so
    (before, it went on through that point and back along its own cycles, reporting branch
    points and folds that are none, until it ran out of points), accurate throughout."""
    r = results["selkov"]
    ends = [_selkov_hopf(-1.0), _selkov_hopf(+1.0)]
    assert [_param("selkov", float(h.lam)) for h in r.hopf] == pytest.approx([b for b, _ in ends], abs=1e-9)
    assert [float(h.period) for h in r.hopf] == pytest.approx([t for _, t in ends], rel=1e-9)
    for branch, (b_other, period_other) in zip(r.branches, ends[::-1]):
        assert Status.of(branch.termination) is Status.REACHED_HOPF
        assert _param("selkov", branch.lam[-1]) == pytest.approx(b_other, abs=1e-3)
        assert branch.period[-1] == pytest.approx(period_other, rel=1e-2)
        assert branch.special_points == [] and branch.metadata["unconfirmed"] == []
        assert branch.metadata["refinements"] == 0
        assert max(branch.metadata["integration_error"]) < MAX_INTEGRATION_ERROR


@pytest.mark.slow
def test_branches_end_where_auto_says(results):
    """Every branch but Sel'kov's (above) reaches the end of its range, accurate throughout at
    the default resolution (no refinement, so no second program)."""
    for name, r in results.items():
        if name == "selkov":
            continue
        (branch,) = r.branches
        assert branch.termination == "parameter bound reached", name
        assert _param(name, branch.lam[-1]) == pytest.approx(MEMBERS[name][1], abs=1e-12)
        assert branch.metadata["refinements"] == 0, name
        assert max(branch.metadata["integration_error"]) < MAX_INTEGRATION_ERROR, name
