"""The cycles of a :func:`~wingrock_jax.field_sweep` member continued again with the
switch to multiple shooting and branch points, and the branches switched from them.

The batch program of :mod:`wingrock_jax._field_sweep` continues every member's cycles by single
shooting. :func:`switched_cycles` takes one member's result and, for each Hopf point, restarts
its cycles from the first corrected cycle with :func:`~wingrock_jax.cycle_branches.continue_cycles`
(multiple shooting where the cycles become too unstable; branch points detected), then follows
the branches leaving its branch points and period doublings to ``depth`` levels
(:func:`~wingrock_jax.cycle_branches.switch_branches`). One member at a time, outside the batch.

:func:`~wingrock_jax.cycle_branches.continue_cycles` uses the component phase condition
x_k(0) = 0 (multiple shooting has no other), so a member's cycles computed with the integral one
are moved along their orbit onto that section first (:func:`on_section`).
"""

import dataclasses
import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._field_sweep import SHIFT, FieldPipeline, FieldResult
from .cycle_branches import SWITCH_KINDS, CycleBranch, continue_cycles, switch_branches
from .multiple_shooting import orbit_states
from .shooting import refined

SECTION_SAMPLES = 256  # samples of the orbit searched for the section's crossing


@eqx.filter_jit
def _states(problem, z, params, s):
    return orbit_states(problem, z, params, s)


def on_section(problem, params, z):
    """The orbit z (n + 2,) (any phase) with x0 moved along it to where x_k (k =
    ``problem.phase_index``) crosses 0 upwards: a start for the component phase condition (to
    the linear interpolation of the crossing between samples; the continuation's first Newton
    correction does the rest). ``ValueError`` if x_k never crosses 0."""
    k, n = problem.phase_index, problem.n
    states = np.asarray(_states(problem, jnp.asarray(z), params, jnp.arange(SECTION_SAMPLES) / SECTION_SAMPLES))
    xk, nxt = states[:, k], np.roll(states[:, k], -1)
    (up,) = np.nonzero((xk < 0) & (nxt >= 0))
    if up.size == 0:
        raise ValueError(f"the cycle never crosses x[{k}] = 0: no start for the component phase condition")
    i = int(up[0])
    theta = xk[i] / (xk[i] - nxt[i])
    x0 = states[i] + theta * (np.roll(states, -1, axis=0)[i] - states[i])  # the samples', not a second program
    return jnp.asarray(z).at[:n].set(x0)


def switched_cycles(
    pipeline: FieldPipeline,
    result: FieldResult,
    *,
    depth: int = 1,
    kinds: tuple = SWITCH_KINDS,
    max_period: float = math.inf,
    **kwargs,
) -> list[list[CycleBranch]]:
    """The cycles of one sweep member continued again in stages, and the branches switched from them.

    For each Hopf point of ``result``, its cycles restart from the first corrected cycle with
    :func:`~wingrock_jax.cycle_branches.continue_cycles` (moved onto the component phase
    condition's section first), then :func:`~wingrock_jax.cycle_branches.switch_branches`
    follows the branches leaving them. One member at a time, outside the batch.

    **Arguments:**
    - ``pipeline``: the :func:`~wingrock_jax.field_pipeline` that computed
      ``result``.
    - ``result``: one member's :class:`~wingrock_jax.FieldResult`.
    - ``depth``: how many levels of switched branches, ≥ 0.
    - ``kinds``: the special points switched at, among ``"branch_point"`` and
      ``"period_doubling"``.
    - ``max_period``: a stop, in the field's time unit.
    - ``kwargs``: passed to :func:`~wingrock_jax.cycle_branches.continue_cycles`
      (``max_growth``, ``shooting``).

    **Returns:** per Hopf point of ``result`` (in its order), a list of
    :class:`~wingrock_jax.cycle_branches.CycleBranch`: the cycles from that Hopf point first,
    then the switched ones (``branch.metadata["parent"]``: index in the same list;
    ``"origin"``: the special point left); an empty list where no small cycle converged.

    **Raises:** ``ValueError`` for a negative ``depth``, or a cycle that never crosses the
    section x_k = 0.
    """
    if depth < 0:
        raise ValueError(f"depth must be >= 0, got {depth}")
    out = []
    for hopf, branch in zip(result.hopf, result.branches):
        if branch is None or len(branch) < 2:
            out.append([])
            continue
        params = {**{k: jnp.asarray(float(v)) for k, v in result.params.items()}, SHIFT: jnp.asarray(hopf.x)}
        # at the resolution that started the branch (field_sweep's start may have refined it)
        integrator = refined(pipeline.cycles.integrator, branch.metadata.get("start", {}).get("doublings", 0))
        problem = dataclasses.replace(pipeline.cycles, integrator=integrator, phase="component", reference=None)
        z = [
            on_section(problem, params, jnp.asarray(np.concatenate([branch.x0[i], [branch.period[i], branch.lam[i]]])))
            for i in (0, 1)
        ]
        root = continue_cycles(
            problem,
            params,
            z[0],
            z[1] - z[0],
            pipeline.cycle_options,
            amplitude_index=pipeline.amplitude_index,
            max_period=max_period,
            weighted=True,
            centre=hopf.x,
            metadata=dict(branch.metadata),
            store_key=pipeline.store_key,
            **kwargs,
        )
        out.append(
            switch_branches(
                root,
                params,
                pipeline.cycle_options,
                depth=depth,
                kinds=kinds,
                max_period=max_period,
                weighted=True,
                centre=hopf.x,
                store_key=pipeline.store_key,
                **kwargs,
            )
        )
    return out


__all__ = ["on_section", "switched_cycles"]
