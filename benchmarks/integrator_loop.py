"""The integrator's loop, chosen by measurement: how the Dopri8 steps are looped sets the cost of
compiling and running the shooting residual with its full forward Jacobian.

    python benchmarks/integrator_loop.py [--rounds 3] [--calls 30] [--systems wingrock,langford]

The program measured is what every Newton iteration of the corrector builds: ``G(z)`` and
``jax.jacfwd`` of it (``newton_corrector``'s ``jacfwd(full, has_aux=True)``), for

- **wingrock**: the 6-state augmented wing-rock model at α = 14.3 deg, ω = 4.8, 24 Dopri8 steps,
  phase condition p(0) = 0 (what ``wingrock branch`` corrects);
- **langford**: Langford's 3-state cubic field of the textbook zoo (``auto_zoo.py``, scalar
  arithmetic) at λ = 1.9, on its cycle's scale (T = 25), 64 steps (the default of a user's
  field), phase condition x(0) = 0.

Variants of the loop (same tableau, same arithmetic order within a stage):

- ``fori, stages unrolled``: ``lax.fori_loop`` over the steps, the 12 stages written out at trace
  time (:class:`~wingrock_jax.integrators.FixedStepRK` today);
- ``scan, unroll=k``: ``lax.scan`` over the steps with ``unroll`` = k, stages written out;
- ``stage loop``: ``fori_loop`` over the steps and, inside each, a ``fori_loop`` over the 12
  stages reading rows of the coefficient matrix (one field evaluation in the program):
  ``FixedStepRK(loop="stages")``.

Per variant: trace s (``jax.jit(f).trace``), lowering s (``.lower()``), XLA compile s
(``.compile()``), executable MB (``Compiled.runtime_executable().serialize()``: the CPU object
code with its HLO; XLA's CPU client reports no generated-code size), run µs (median of warm
calls), and the max difference of (G, ∂G/∂z) against today's variant. Every variant is compiled
afresh in every round (a new field function, so nothing is reused from a trace cache; the
persistent cache is off), the variants interleaved within a round, and the table holds the
medians over the rounds, with ratios to today's variant.
"""

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ["WINGROCK_JAX_CACHE"] = "off"  # before the package sets up JAX: every compile is timed

import equinox as eqx  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import auto_zoo  # noqa: E402
import record  # noqa: E402

from wingrock_jax.integrators import FixedStepRK, traced_once  # noqa: E402
from wingrock_jax.shooting import PeriodicOrbitProblem  # noqa: E402
from wingrock_jax.wingrock.models import get_model, wing_rock_params  # noqa: E402
from wingrock_jax.wingrock.problem import DEG, N_STEPS  # noqa: E402

VARIANTS = (("fori", 1), ("scan", 1), ("scan", 2), ("scan", 4), ("scan", 8), ("stages", 1))


def variant_name(loop: str, unroll: int) -> str:
    return {"fori": "fori, stages unrolled", "stages": "stage loop"}.get(loop, f"scan, unroll={unroll}")


class LoopVariant(eqx.Module):
    """A :class:`FixedStepRK`'s flow with its steps looped one of the ways measured here."""

    rk: FixedStepRK = eqx.field(static=True)
    loop: str = eqx.field(static=True)
    unroll: int = eqx.field(static=True, default=1)

    def flow(self, vector_field, x0, period, params):
        h = 1.0 / self.rk.n_steps
        field = traced_once(vector_field)

        def rate(x):
            return period * field(x, params)

        if self.loop == "fori":
            return self.rk.flow(vector_field, x0, period, params)
        if self.loop == "stages":
            return FixedStepRK(self.rk.n_steps, self.rk.tableau, loop="stages").flow(vector_field, x0, period, params)
        end, _ = jax.lax.scan(
            lambda x, _: (self.rk._step(rate, x, h), None), x0, None, length=self.rk.n_steps, unroll=self.unroll
        )
        return end


def systems():
    """name -> (field, n, parameter, phase index, steps, parameter scale, z (n + 2,), params)."""
    info = get_model("augmented")
    x_wr = jnp.asarray([0.05, 0.1, 0.0, 0.02, 0.01, -0.01])
    lf = next(s for s in auto_zoo.SYSTEMS if s.name == "langford")
    return {
        "wingrock": (
            info.vector_field,
            info.dim,
            "alpha",
            info.index("p"),
            N_STEPS,
            DEG,
            jnp.concatenate([x_wr, jnp.asarray([1.6, 14.3])]),
            wing_rock_params(14.3, 4.8),
        ),
        "langford": (lf.field, 3, "L", 0, 64, 1.0, jnp.asarray([0.0, 0.5, 1.5, 25.0, 1.9]), {"L": 1.9}),
    }


def residual_and_jacobian(system, loop, unroll):
    """The corrector's call (G, ∂G/∂z) for ``system`` with the loop variant, on a fresh field
    function (so that its trace is not reused from an earlier variant)."""
    field, n, parameter, phase_index, steps, scale, _, _ = system

    def fresh_field(x, p):
        return field(x, p)

    problem = PeriodicOrbitProblem(
        fresh_field, n, parameter, phase_index, LoopVariant(FixedStepRK(steps), loop, unroll), parameter_scale=scale
    )

    def full(z, params):
        def both(w):
            g = problem.residual(w, params)
            return g, g

        jac, g = jax.jacfwd(both, has_aux=True)(z)
        return g, jac

    return full


def measure_once(system, loop, unroll, calls):
    """(trace s, lowering s, compile s, executable MB, run µs, (G, ∂G/∂z)) of one fresh compile."""
    z, params = system[6], system[7]
    jitted = jax.jit(residual_and_jacobian(system, loop, unroll))
    t0 = time.perf_counter()
    traced = jitted.trace(z, params)
    t1 = time.perf_counter()
    lowered = traced.lower()
    t2 = time.perf_counter()
    compiled = lowered.compile()
    t3 = time.perf_counter()
    size_mb = len(compiled.runtime_executable().serialize()) / 1e6
    out = jax.block_until_ready(compiled(z, params))
    runs = []
    for _ in range(calls):
        start = time.perf_counter()
        jax.block_until_ready(compiled(z, params))
        runs.append(time.perf_counter() - start)
    return t1 - t0, t2 - t1, t3 - t2, size_mb, statistics.median(runs) * 1e6, out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=3, help="fresh compiles of every variant (interleaved)")
    parser.add_argument("--calls", type=int, default=30, help="warm calls per compile (their median is run µs)")
    parser.add_argument("--systems", default="wingrock,langford", help="comma-separated: wingrock, langford")
    parser.add_argument("--no-record", action="store_true", help="print only, do not write results/")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.calls < 1:
        raise SystemExit("--rounds and --calls must be >= 1")
    table = systems()
    names = [s for s in args.systems.split(",") if s]
    unknown = [s for s in names if s not in table]
    if unknown:
        raise SystemExit(f"--systems must be among {', '.join(table)}, got {', '.join(unknown)}")
    load_before = os.getloadavg()
    samples = {(s, v): [] for s in names for v in VARIANTS}
    results = {}
    for r in range(args.rounds):
        for s in names:
            for v in VARIANTS:
                *timing, out = measure_once(table[s], *v, args.calls)
                samples[(s, v)].append(timing)
                results.setdefault((s, v), out)
                print(
                    f"round {r + 1} {s:9s} {variant_name(*v):22s} " + " ".join(f"{t:9.3f}" for t in timing), flush=True
                )
    load_after = os.getloadavg()
    rows = []
    for s in names:
        ref = {k: statistics.median(t[k] for t in samples[(s, VARIANTS[0])]) for k in range(5)}
        g0, j0 = results[(s, VARIANTS[0])]
        for v in VARIANTS:
            med = [statistics.median(t[k] for t in samples[(s, v)]) for k in range(5)]
            g, j = results[(s, v)]
            diff = max(float(jnp.max(jnp.abs(g - g0))), float(jnp.max(jnp.abs(j - j0))))
            rows.append(
                [
                    s,
                    variant_name(*v),
                    med[0],
                    med[1],
                    med[2],
                    f"{med[2] / ref[2]:.2f}×",
                    med[3],
                    med[4],
                    f"{med[4] / ref[4]:.2f}×",
                    f"{diff:.1e}",
                ]
            )
            print(" | ".join(str(c) for c in rows[-1]))
    notes = [
        f"Load average (1, 5, 15 min) {', '.join(f'{x:.1f}' for x in load_before)} before and "
        f"{', '.join(f'{x:.1f}' for x in load_after)} after, on a machine shared with other jobs: "
        "compare within a column of this run only.",
        f"Medians over {args.rounds} rounds; in each round every variant is traced and compiled afresh, "
        f"interleaved; run time is the median of {args.calls} warm calls.",
        "Executable MB: `Compiled.runtime_executable().serialize()`, the CPU object code with its HLO.",
        "Max diff: of G and ∂G/∂z against the fori variant, same inputs.",
    ]
    if not args.no_record:
        record.write(
            "integrator_loop",
            [
                {
                    "title": "Shooting residual with its forward Jacobian (jacfwd, as the corrector calls it), "
                    "by the loop of the Dopri8 steps",
                    "columns": [
                        "system",
                        "loop",
                        "trace [s]",
                        "lowering [s]",
                        "XLA compile [s]",
                        "compile / fori",
                        "executable [MB]",
                        "run [µs]",
                        "run / fori",
                        "max diff",
                    ],
                    "rows": rows,
                }
            ],
            notes,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
