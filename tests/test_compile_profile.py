"""The compile-budget profile of ``benchmarks/startup.py``: a compile of a tiny jitted function
is read into (name, trace s, compile s, MB), and ``--check``'s comparison flags a program that
grew by more than 20 % and only such a program."""

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import compile_profile  # noqa: E402
import startup  # noqa: E402


def test_a_compile_is_read_into_name_trace_compile_and_size():
    @jax.jit
    def nested_cube(x):
        return x**3

    def tiny_profiled_cubic(x):
        return jnp.sum(nested_cube(x) - 2.0 * x)

    def tiny_exported_double(x):
        return 2.0 * x

    original = compile_profile.compiler.compile_or_get_cached
    with compile_profile.CompileProfile() as profile:
        value = jax.jit(tiny_profiled_cubic)(jnp.arange(4.0))
        jax.export.export(jax.jit(tiny_exported_double))(jnp.ones(2))  # traced, not compiled
    assert float(value) == sum(v**3 - 2 * v for v in range(4))
    rows = {r["name"]: r for r in profile.programs()}
    row = rows["jit_tiny_profiled_cubic"]
    assert row["count"] == 1
    assert row["trace_s"] > 0 and row["compile_cpu_s"] > 0 and row["compile_wall_s"] > 0
    assert 0 < row["mb"] < 1  # a serialized CPU executable of a few kB
    assert "nested_cube" not in rows and "jit_nested_cube" not in rows  # its trace is inside the outer one
    exported = rows["tiny_exported_double"]
    assert exported["count"] == 0 and exported["trace_s"] > 0 and exported["mb"] == 0
    # Uninstalled: a later compile is not counted, and JAX's compile step is JAX's own again.
    jax.jit(lambda x: x * 3.0)(jnp.ones(2))
    assert {r["name"] for r in profile.programs()} == set(rows)
    assert compile_profile.compiler.compile_or_get_cached is original


def test_check_flags_growth_over_20_percent_above_the_noise_floor():
    columns = ["command", "program", "count", "trace [s]", "XLA compile CPU [s]", "executable [MB]"]
    old = [["branch", "jit_loop", 1, 1.0, 10.0, 4.0], ["branch", "jit_small", 1, 0.01, 0.05, 0.01]]
    assert startup.grown(old, old, columns) == []
    same_within_noise = [["branch", "jit_loop", 1, 1.1, 11.5, 4.7], ["branch", "jit_small", 1, 0.02, 0.1, 0.02]]
    assert startup.grown(old, same_within_noise, columns) == []  # +15 %, and doubled under the floor
    lines = startup.grown(old, [["branch", "jit_loop", 1, 1.0, 12.5, 5.0]], columns)
    assert lines == [
        "branch jit_loop: XLA compile CPU [s] 10 -> 12.5 (+25 %)",
        "branch jit_loop: executable [MB] 4 -> 5 (+25 %)",
    ]
    assert startup.grown(old, [["hopf", "jit_loop", 1, 9.0, 99.0, 9.0]], columns) == []  # not recorded


@pytest.mark.slow
def test_the_stage_loop_gives_the_unrolled_residual_and_jacobian():
    from wingrock_jax.integrators import FixedStepRK
    from wingrock_jax.shooting import PeriodicOrbitProblem

    def hopf_normal_form(x, p):  # r' = r(mu - r²), θ' = 1: the cycle r = √mu, period 2π
        g = p["mu"] - x[0] ** 2 - x[1] ** 2
        return jnp.stack([x[0] * g - x[1], x[1] * g + x[0]])

    z = jnp.asarray([0.0, 0.5, 2 * jnp.pi, 0.25])  # on the cycle: G(z) = 0 to the integration error
    params = {"mu": 0.25}
    out = {}
    for loop in ("unrolled", "stages"):
        problem = PeriodicOrbitProblem(hopf_normal_form, 2, "mu", 0, FixedStepRK(8, loop=loop), phase="integral")
        problem = problem.with_reference(z)
        out[loop] = jax.jit(lambda w, p, problem=problem: (problem.residual(w, p), jax.jacfwd(problem.residual)(w, p)))(
            z, params
        )
    (g0, j0), (g1, j1) = out["unrolled"], out["stages"]
    assert float(jnp.max(jnp.abs(g0))) < 1e-6  # a cycle indeed, so the comparison is of a real Jacobian
    assert float(jnp.max(jnp.abs(j0))) > 0.1
    assert float(jnp.max(jnp.abs(g1 - g0))) < 1e-12 and float(jnp.max(jnp.abs(j1 - j0))) < 1e-12
    with pytest.raises(ValueError, match="loop must be one of unrolled, stages, got 'scan'"):
        FixedStepRK(8, loop="scan")
