"""The cycles of a :func:`~wingrock_jax.field_sweep.field_sweep` member continued again with the
switch to multiple shooting and branch points, and the branches switched from them.

The batch program of :mod:`wingrock_jax.field_sweep` continues every member's cycles by single
shooting. :func:`switched_cycles` takes one member's result and, for each Hopf point, restarts
its cycles from the first corrected cycle with :func:`~wingrock_jax.cycle_branches.continue_cycles`
(multiple shooting where the cycles become too unstable; branch points detected), then follows
the branches leaving its branch points and period doublings to ``depth`` levels
(:func:`~wingrock_jax.cycle_branches.switch_branches`). One member at a time, outside the batch.
"""

import math

import jax.numpy as jnp
import numpy as np

from .cycle_branches import SWITCH_KINDS, CycleBranch, continue_cycles, switch_branches
from .field_sweep import MAX_PERIOD, SHIFT, FieldPipeline, FieldResult


def switched_cycles(pipeline: FieldPipeline, result: FieldResult, *, depth: int = 1, kinds: tuple = SWITCH_KINDS,
                    max_period: float = math.inf, **kwargs) -> list[list[CycleBranch]]:
    """Per Hopf point of ``result`` (in its order), the list of branches: the cycles from that
    Hopf point first, then the switched ones (``branch.metadata["parent"]``: index in the same
    list; ``"origin"``: the special point left), switching at the special points of ``kinds``. An empty list where no small cycle converged.
    ``kwargs`` go to :func:`~wingrock_jax.cycle_branches.continue_cycles` (``max_growth``,
    ``shooting``)."""
    if depth < 0:
        raise ValueError(f"depth must be >= 0, got {depth}")
    out = []
    for hopf, branch in zip(result.hopf, result.branches):
        if branch is None or len(branch) < 2:
            out.append([])
            continue
        params = {**{k: jnp.asarray(float(v)) for k, v in result.params.items()}, SHIFT: jnp.asarray(hopf.x),
                  MAX_PERIOD: jnp.asarray(float(max_period))}
        z = np.column_stack([branch.x0[:2], branch.period[:2], branch.lam[:2]])
        root = continue_cycles(pipeline.cycles, params, jnp.asarray(z[0]), jnp.asarray(z[1] - z[0]),
                               pipeline.cycle_options, amplitude_index=pipeline.amplitude_index,
                               max_period=max_period, metadata=dict(branch.metadata), **kwargs)
        out.append(switch_branches(root, params, pipeline.cycle_options, depth=depth, kinds=kinds, max_period=max_period,
                                   **kwargs))
    return out


__all__ = ["switched_cycles"]
