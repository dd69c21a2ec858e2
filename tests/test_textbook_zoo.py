"""The textbook zoo of ``benchmarks/auto_zoo.py`` through the generic pipeline, as one batch.

Four systems with published answers run as the members of one ``field_sweep`` batch (one
compiled program): the member's index selects its field, its
parameter is mapped from λ ∈ [0, 1] onto its range, and its state is shifted so that the
equilibrium at the start of the range sits at the origin (so one ``x0`` serves all); planar
systems get a decoupled third state z' = −z. Each answer is checked against its closed form or
against AUTO-07p (NTST = 100, NCOL = 4, EPSL = EPSU = 1e-10; ``python benchmarks/auto_zoo.py``):

- Brusselator, A = 1: the equilibrium (A, B/A) moves with B; Hopf at B = 1 + A², period 2π/A
  (Strogatz, ex. 8.3.1); no special point of cycles up to B = 3 (AUTO-07p neither).
- Sel'kov, a = 0.08: cycles around the nonzero equilibrium (b, b/(a + b²)); Hopf where
  b² = (1 − 2a − sqrt(1 − 8a))/2 (Strogatz, sec. 7.3).
- Rössler, b = 2, c = 4: the first period doubling of its cascade (AUTO-07p: a = 0.3348566224;
  Kuznetsov, Elements of Applied Bifurcation Theory, sec. 10.4).
- Langford: a torus bifurcation of the cycle at λ = 2 (AUTO-07p: 2.0000000001; Kuznetsov,
  sec. 8.6), Hopf at λ = 1.6833752096, frequency 1/4.

The unbounded period (an infinite-period bifurcation, stopped by the period bound), a branch
whose default resolution is not enough, and a state shifted by a constant are the other
systems of the zoo, in ``tests/test_phase_conditions.py``.
"""

import math
import sys
from pathlib import Path

import os

import jax.numpy as jnp
import numpy as np
import pytest

from wingrock_jax.field_sweep import field_pipeline, field_sweep

# One program of four fields (compiled twice when a refinement is needed): 227 s from an empty
# cache at load 2-4 on the 2-core machine, far beyond the suite's budget, so it runs only when
# asked for.
pytestmark = pytest.mark.skipif(os.environ.get("WINGROCK_ZOO") != "1", reason="set WINGROCK_ZOO=1 (slow: one "
                                "compile of four fields)")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import auto_zoo  # noqa: E402  (the fields and their sources, shared with the AUTO-07p side)

SYSTEMS = {s.name: s for s in auto_zoo.SYSTEMS}
# name: (parameter overrides, range of the continued parameter)
MEMBERS = {
    "brusselator": ({}, (1.5, 3.0)),
    "selkov": ({}, (0.2, 0.6)),
    "rossler": ({}, (0.05, 0.45)),
    "langford": ({}, (1.0, 2.5)),
}
NAMES = tuple(MEMBERS)
KEYS = sorted({k for s in SYSTEMS.values() for k in s.params})
AUTO_ROSSLER_PD = 0.3348566224
AUTO_LANGFORD_TR = 2.0000000001
AUTO_LANGFORD_HB = 1.6833752096


def _start_state(name):
    overrides, (lo, _) = MEMBERS[name]
    s = SYSTEMS[name]
    values = {**{k: float(v) for k, v in s.params.items()}, **overrides, s.parameter: lo}
    x = [float(eval(e.replace("d0", "").replace("SQRT", "sqrt"), {"sqrt": math.sqrt}, values)) for e in s.x0]
    return x + [0.0] * (3 - len(x))


def zoo(x, p):
    """Member ``p["system"]`` of NAMES at λ = ``p["lam"]``, in coordinates from its start state."""
    out = jnp.zeros(3)
    for i, name in enumerate(NAMES):
        s = SYSTEMS[name]
        lo, hi = p[f"lo{i}"], p[f"hi{i}"]
        q = {**{k: p[k] for k in s.params}, s.parameter: lo + (hi - lo) * p["lam"]}
        y = x + jnp.stack([p["e0"], p["e1"], p["e2"]])
        f = s.field(y[: s.ndim], q)
        f = jnp.concatenate([f, -x[s.ndim:]])
        out = jnp.where(p["system"] == i, f, out)
    return out


@pytest.fixture(scope="module")
def results():
    batch = []
    for i, name in enumerate(NAMES):
        s = SYSTEMS[name]
        overrides, _ = MEMBERS[name]
        row = {k: 1.0 for k in KEYS} | {k: float(v) for k, v in s.params.items()} | overrides
        row |= {f"lo{j}": MEMBERS[m][1][0] for j, m in enumerate(NAMES)} | {f"hi{j}": MEMBERS[m][1][1] for j, m in enumerate(NAMES)}
        e = _start_state(name)
        row |= {"system": float(i), "lam": 0.0, "e0": e[0], "e1": e[1], "e2": e[2]}
        batch.append(row)
    pipeline = field_pipeline(zoo, 3, "lam", 0.0, 1.0)
    return dict(zip(NAMES, field_sweep(pipeline, batch, np.zeros(3))))


def _param(name, lam):
    lo, hi = MEMBERS[name][1]
    return lo + (hi - lo) * lam


def test_hopf_points(results):
    a = 1.0
    b_selkov = math.sqrt((1 - 2 * 0.08 - math.sqrt(1 - 8 * 0.08)) / 2)
    expected = {"brusselator": (1 + a**2, 2 * math.pi / a), "selkov": (b_selkov, None),
                "langford": (AUTO_LANGFORD_HB, 8 * math.pi)}
    for name, (param, period) in expected.items():
        (hopf,) = results[name].hopf
        assert _param(name, float(hopf.lam)) == pytest.approx(param, abs=1e-9)
        if period is not None:
            assert float(hopf.period) == pytest.approx(period, rel=1e-9)


def test_special_points_and_nothing_else(results):
    found = {name: [(sp.kind, _param(name, sp.lam), sp.status) for b in r.branches if b is not None
                    for sp in b.special_points] for name, r in results.items()}
    assert found["brusselator"] == found["selkov"] == []
    ((kind, a_pd, status),) = found["rossler"]
    assert kind == "period_doubling" and status == "converged"
    assert a_pd == pytest.approx(AUTO_ROSSLER_PD, abs=1e-7)
    ((kind, l_tr, status),) = found["langford"]
    assert kind == "torus" and status == "converged"
    assert l_tr == pytest.approx(AUTO_LANGFORD_TR, abs=1e-7)


def test_branches_end_where_auto_says(results):
    """Every branch reaches the end of its range (Langford's cycles circle the torus point at
    constant period 8π until the point budget), accurate throughout after at most one
    refinement of the batch."""
    ends = {name: [b.termination for b in r.branches] for name, r in results.items()}
    assert ends == {"brusselator": ["parameter bound reached"], "selkov": ["parameter bound reached"],
                    "rossler": ["parameter bound reached"], "langford": ["maximum number of points reached"]}
    for r in results.values():
        (branch,) = r.branches
        assert branch.metadata["refinements"] <= 1 and max(branch.metadata["integration_error"]) < 1e-6
