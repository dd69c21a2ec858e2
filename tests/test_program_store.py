"""Stored programs: traced once, then loaded by a fresh process without tracing.

The Python body of a jitted function runs only while it is traced, so a counter in it counts
traces; a fresh process is imitated by emptying the in-process table of loaded programs. The
end-to-end test runs the commands in fresh processes and reads JAX's own trace events.
"""

import json
import subprocess
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from wingrock_jax import program_store

ROOT = Path(__file__).resolve().parent.parent


def _counted(calls):
    def fn(x, scale):
        calls.append(1)  # runs only while traced
        return {"y": jnp.sin(x) * scale, "sum": jnp.sum(x)}

    return fn


def test_a_stored_program_is_loaded_without_tracing(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(program_store, "_CALLS", {})
    args = (jnp.linspace(0.0, 1.0, 5), jnp.asarray(2.0))
    first = program_store.stored_call("unit", "v1", _counted(calls), args, tmp_path)
    assert len(calls) == 1 and len(list(tmp_path.glob("unit-*.jxp"))) == 1
    monkeypatch.setattr(program_store, "_CALLS", {})  # a fresh process: nothing loaded yet
    again = program_store.stored_call("unit", "v1", _counted(calls), args, tmp_path)
    assert len(calls) == 1  # loaded from the store: not traced again
    np.testing.assert_array_equal(np.asarray(again["y"]), np.asarray(first["y"]))
    assert float(again["sum"]) == pytest.approx(2.5, rel=1e-15)
    # another fingerprint or other shapes: another program
    program_store.stored_call("unit", "v2", _counted(calls), args, tmp_path)
    program_store.stored_call("unit", "v1", _counted(calls), (jnp.zeros(3), jnp.asarray(1.0)), tmp_path)
    assert len(calls) == 3 and len(list(tmp_path.glob("unit-*.jxp"))) == 3


PROFILE = [sys.executable, str(ROOT / "benchmarks" / "compile_profile.py")]


def _traced_programs(tmp_path, argv) -> tuple[list[dict], dict]:
    """The programs a fresh ``wingrock`` process traced and compiled, and its JSON output."""
    out, rows = tmp_path / "out.json", tmp_path / "rows.json"
    cmd = [*PROFILE, "--out", str(rows), "--", *argv, "--json", str(out), "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(rows.read_text()), json.loads(out.read_text())


@pytest.mark.slow
@pytest.mark.parametrize(
    "argv",
    [
        ["orbit", "--model", "lateral", "--alpha", "14.3"],
        ["continue", "examples/bautin.py:bautin", "--parameter", "mu", "--range=-1:0.5", "--param", "a=1"],
    ],
    ids=["orbit", "continue"],
)
def test_a_second_run_in_a_fresh_process_traces_nothing(tmp_path, argv):
    _, first = _traced_programs(tmp_path, argv)
    rows, second = _traced_programs(tmp_path, argv)
    assert second == first
    stored = [r for r in rows if r["name"] == "jit_call_exported"]
    assert len(stored) == 1 and stored[0]["cached"]  # the stored program, its executable from the cache
    # what is left is JAX's op-by-op dispatch of the results (jnp.add, ...): no program of ours
    assert all(r["mb"] < 0.1 for r in rows if r["name"] != "jit_call_exported")
    assert sum(r["trace_s"] for r in rows) < 0.5
