"""The literature systems of ``benchmarks/peers.py --literature`` hold what their sources say.

No continuation here (that is the benchmark's, against AUTO-07p): each system's start state is
an equilibrium of its JAX field at the start of its range, and the Hopf points with a closed
form have a pure imaginary pair of eigenvalues there, checked on the field's own Jacobian:

- Shimizu–Morioka at (sqrt(A), 0, 1): the characteristic polynomial λ³ + (L + A) λ² + L A λ + 2A
  has a pure imaginary pair where L (L + A) = 2, with ω² = L A.
- Hastings–Powell food chain without a top predator: its prey and predator are the
  Rosenzweig–MacArthur model, whose Hopf point is where the prey's equilibrium
  x* = D1 / (A1 − D1 B1) equals (B1 − 1) / (2 B1), i.e. 0.4 B1² − 4.6 B1 + 5 = 0 at these values.
"""

import json
import math
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import auto_zoo  # noqa: E402  (the systems, their fields from benchmarks/peer_fields.py)
import peers  # noqa: E402  (start_state: the start equilibrium from its Fortran expression)

SYSTEMS = {s.name: s for s in auto_zoo.LITERATURE}


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_start_state_is_an_equilibrium(name):
    system = SYSTEMS[name]
    x0 = jnp.asarray(peers.start_state(system))
    residual = np.asarray(system.field(x0, dict(system.params)))
    assert residual.shape == (system.ndim,)
    assert np.max(np.abs(residual)) < 1e-12 * max(1.0, float(np.max(np.abs(x0))))


def _imaginary_pair(system, lam, x):
    """Eigenvalues of the field's Jacobian at ``x`` with the continued parameter at ``lam``."""
    params = dict(system.params, **{system.parameter: lam})
    return np.linalg.eigvals(np.asarray(jax.jacfwd(system.field)(jnp.asarray(x), params)))


def test_shimizu_morioka_hopf_closed_form():
    system = SYSTEMS["shimizu_morioka"]
    a = system.params["A"]
    lam = (-a + math.sqrt(a * a + 8.0)) / 2.0  # L (L + A) = 2
    eig = _imaginary_pair(system, lam, [math.sqrt(a), 0.0, 1.0])
    pair = eig[np.argsort(np.abs(eig.real))[:2]]
    assert np.max(np.abs(pair.real)) < 1e-12
    assert np.allclose(np.sort(np.abs(pair.imag)), math.sqrt(lam * a), atol=1e-12)
    assert system.range[0] < lam < system.range[1]


def test_food_chain_hopf_closed_form():
    system = SYSTEMS["food_chain"]
    p = system.params
    # x* = D1 / (A1 - D1 B1) = (B1 - 1) / (2 B1): D1 B1² + (D1 - A1) B1 + A1 = 0; its smaller root
    qa, qb, qc = p["D1"], p["D1"] - p["A1"], p["A1"]
    lam = (-qb - math.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)
    assert system.range[0] < lam < system.range[1]
    xs = p["D1"] / (p["A1"] - p["D1"] * lam)
    ys = (1 - xs) * (1 + lam * xs) / p["A1"]
    eig = _imaginary_pair(system, lam, [xs, ys, 0.0])
    pair = eig[np.abs(eig.imag) > 1e-6]
    assert pair.size == 2 and np.max(np.abs(pair.real)) < 1e-12


def _record(name, *, missed=(), extra=(), real=(), exit_code=0, worst=1e-10):
    """A per-system record of ``peers.run_literature``'s form, with what the bar reads."""
    third = [
        {
            "type": p["type"],
            "param": p["param"],
            "reported_by": "wingrock-jax",
            "fine_param": None,
            "verdict": "v",
            "real": (p["type"], p["param"]) in real,
        }
        for p in extra
    ]
    return {
        "system": name,
        "parameter": "P",
        "worst": worst,
        "exit_code": exit_code,
        "warm_result_identical": True,
        "matched": [
            {"type": "hopf", "auto": {"param": 1.0, "period": 6.0}, "ours": {"param": 1.0 + worst, "period": 6.0}}
        ],
        "missed": list(missed),
        "extra": list(extra),
        "third_method": third,
        "cycles": [{"termination": "parameter bound reached", "end": None, "unconfirmed": [], "inaccurate": []}],
        "seconds": {"ours_cold": 10.0, "ours_warm": 2.0, "auto_cold": 0.5, "auto_warm": 0.1},
        "environment": {"date": "2000-01-01T00:00:00+00:00", "load_average": [1.0, 1.0, 1.0], "commit": "abc"},
    }


def test_bar_counts_only_extra_points_shown_real():
    pd = {"type": "period_doubling", "param": 2.0, "period": 7.0}
    assert peers.bar_met(_record("a"))
    assert peers.bar_met(_record("a", extra=[pd], real={("period_doubling", 2.0)}))
    assert not peers.bar_met(_record("a", extra=[pd]))
    assert not peers.bar_met(_record("a", missed=[{"type": "fold", "param": 3.0, "period": 8.0}]))
    assert not peers.bar_met(_record("a", worst=2 * peers.TOL))
    assert not peers.bar_met(_record("a", exit_code=1))


def test_literature_results_merge_by_system(tmp_path, monkeypatch):
    """A run of one system replaces its record only; the history notes are kept; the JSON renders to
    its Markdown as ``record.py`` checks."""
    import record

    monkeypatch.setattr(peers, "RESULTS", tmp_path)
    monkeypatch.setattr(record, "RESULTS", tmp_path)
    names = [s.name for s in auto_zoo.LITERATURE]
    peers.write_results([_record(names[1]), _record(names[0])], history=["an earlier run"])
    path = peers.write_results([_record(names[1], exit_code=3)])
    doc = json.loads(path.read_text())
    assert [r["system"] for r in doc["systems"]] == names[:2]
    assert [r["exit_code"] for r in doc["systems"]] == [0, 3]
    summary = doc["tables"][0]
    assert [row[0] for row in summary["rows"]] == names[:2]
    assert [row[summary["columns"].index("bar met")] for row in summary["rows"]] == ["yes", "no"]
    assert doc["notes"][-1] == "an earlier run" and doc["history"] == ["an earlier run"]
    assert path.with_suffix(".md").read_text() == record.render(doc)
