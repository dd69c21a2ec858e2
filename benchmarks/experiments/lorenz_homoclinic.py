"""The Lorenz cycles' homoclinic end by multiple shooting: the third method for ``peers.py lorenz``.

The cycles born at Lorenz's subcritical Hopf point (σ = 10, b = 8/3, r_H = 24.7368) grow in period
without bound towards the homoclinic orbit of the origin at r_h = 13.926557 (Sparrow, The Lorenz
Equations, 1982). Single shooting stops near T = 3.4 (|μ| ≈ 1.6e4: ``peers.py lorenz``); AUTO-07p
(collocation) reaches the period bound T = 30 and labels a fold (LP) on the way, at the same r to
1e-9. This script follows the same branch by multiple shooting: the generic pipeline's cycles
(``field_sweep``, component phase condition) to 300 points, then stages of
:class:`~wingrock_jax.multiple_shooting.MultipleShootingProblem` partitioned by
:func:`~wingrock_jax.multiple_shooting.partition` whenever a segment's ‖J_i‖ passes 1e3, each
stage one :func:`~wingrock_jax.continuation`, until the period passes ``T_MAX`` or
no partition of at most 64 segments meets the bound. It prints r where the period first passes
each of ``PERIODS``, for each integrator resolution given (Dopri8 steps per period), so that the
resolution's effect is measured, not assumed.

The staging is :func:`wingrock_jax.cycle_branches.continue_cycles`'s without its resolution
ladder, written out so that each run holds one resolution and its effect is measured
(``peers.py lorenz`` runs ``continue_cycles`` itself).

``python benchmarks/experiments/lorenz_homoclinic.py [STEPS ...]`` (default 512 1024).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # auto_zoo, peers

import auto_zoo  # noqa: E402
import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import peers  # noqa: E402

from wingrock_jax import continuation, field_pipeline, field_sweep  # noqa: E402
from wingrock_jax._field_sweep import SHIFT  # noqa: E402
from wingrock_jax.integrators import FixedStepRK  # noqa: E402
from wingrock_jax.multiple_shooting import MAX_SEGMENT_GROWTH, partition  # noqa: E402
from wingrock_jax.results import Status  # noqa: E402

T_MAX = 30.0  # AUTO-07p's period bound in auto_zoo
PERIODS = (3.37, 5.0, 8.0, 10.0, 13.0, 15.0, 20.0, 25.0)


class Growth(eqx.Module):
    """The worst segment's ‖J_i‖_F at every point."""

    problem: object

    def __call__(self, z, jac, params):
        return {"growth": self.problem.segment_growth(jac)}


class GrowthOrPeriod(eqx.Module):
    """End a stage once a segment grows past ``max_growth`` or the period passes ``max_period``."""

    n: int = eqx.field(static=True)
    max_growth: float = eqx.field(static=True)
    max_period: float = eqx.field(static=True)

    def __call__(self, z, monitor, params, z_start):
        return (monitor["growth"] > self.max_growth) | (z[self.n] > self.max_period)


@eqx.filter_jit
def _stage(problem, z, direction, params, options):
    stop = GrowthOrPeriod(problem.n, MAX_SEGMENT_GROWTH, T_MAX)
    return continuation(problem.residual, z, direction, params, options, Growth(problem), stop)


def homoclinic_end(steps: int) -> dict:
    """{"stages": [(m, points, r, T, why)], "r_at": {T: r}, "seconds"} at ``steps`` Dopri8 steps per period."""
    system = next(s for s in auto_zoo.SYSTEMS if s.name == "lorenz")
    lo, hi = system.range
    pipeline = field_pipeline(system.field, system.ndim, system.parameter, lo, hi, phase="component")
    (member,) = field_sweep(pipeline, [dict(system.params)], peers.start_state(system))
    branch, hopf = member.branches[0], member.hopf[0]
    single = dataclasses.replace(pipeline.cycles, integrator=FixedStepRK(steps))
    params = {**{k: jnp.asarray(float(v)) for k, v in member.params.items()}, SHIFT: jnp.asarray(hopf.x)}
    zs = np.column_stack([branch.x0[-2:], branch.period[-2:], branch.lam[-2:]])
    z, direction = jnp.asarray(zs[1]), jnp.asarray(zs[1] - zs[0])
    options = dataclasses.replace(pipeline.cycle_options, ds=0.01, ds_max=0.2, max_points=3000)
    n, source, stages, lam, period = system.ndim, single, [], [], []
    t0 = time.perf_counter()
    while True:
        try:
            problem, z_ms = partition(single, source, z, params)
        except ValueError as err:  # no partition of <= 64 segments meets the growth bound
            stages.append((None, 0, float(z[-1]), float(z[n]), str(err)))
            break
        x0_dir, _, lam_dir = source.split(direction)
        d_ms = jnp.zeros_like(z_ms).at[:n].set(x0_dir).at[n].set(direction[n]).at[-1].set(lam_dir)
        raw = _stage(problem, z_ms, d_ms, params, options)
        count, status = int(raw.count), Status(int(raw.status))
        points = np.asarray(raw.z[:count])
        lam += list(points[:, -1])
        period += list(points[:, n])
        stages.append((problem.segments, count, float(points[-1, -1]), float(points[-1, n]), status.message))
        if points[-1, n] > T_MAX or status != Status.USER_STOP or count < 2:
            break
        source, z, direction = problem, raw.z[count - 1], raw.tangent[count - 1]
    lam, period = np.asarray(lam), np.asarray(period)
    r_at = {t: float(lam[np.argmax(period >= t)]) for t in PERIODS if period.max() >= t}
    return {"stages": stages, "r_at": r_at, "seconds": time.perf_counter() - t0}


def main(argv=None) -> int:
    steps_list = [int(a) for a in (argv if argv is not None else sys.argv[1:])] or [512, 1024]
    auto = auto_zoo.run_system(next(s for s in auto_zoo.SYSTEMS if s.name == "lorenz"))
    a_points = {p["type"]: p["param"] for p in auto["cycles"][0]}
    print(
        f"AUTO-07p: LP at r = {a_points['LP']:.10f}, period bound {T_MAX:g} at r = {a_points['UZ']:.10f}; "
        f"Sparrow (1982): r_h = 13.926557"
    )
    for steps in steps_list:
        out = homoclinic_end(steps)
        print(f"\n{steps} Dopri8 steps per period ({out['seconds']:.0f} s, compiling included):")
        for m, count, r, t, why in out["stages"]:
            print(
                f"  stage of {m} segments: {count} points, to r = {r:.12f}, T = {t:.6f}: {why}"
                if m
                else f"  ended at r = {r:.12f}, T = {t:.6f}: {why}"
            )
        for t, r in out["r_at"].items():
            print(f"  T >= {t:5.2f}: r = {r:.12f}  r - AUTO's LP = {r - a_points['LP']:+.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
