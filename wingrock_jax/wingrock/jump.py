"""The one jump and hysteresis analysis of a wing-rock branch, in degrees.

With α increasing slowly, the small-amplitude attractor disappears at the **jump α**: the Hopf
point when it is subcritical (the small cycles born there are unstable), else the first fold
along the branch (where the small stable cycles end). The motion jumps to the stable large
cycle at that α, on the branch after its last fold, and stays on the large cycles as α
decreases down to that last fold: the **hysteresis** is [last fold α, jump α].

Used by the branch program (:func:`jump_alpha`, traced), the sweep records
(:func:`hysteresis_width`) and the paper's summary (:func:`hysteresis_window`). Where the
small attractor is lost earlier (a torus or period-doubling point), the sweep records replace
the jump α by a simulation's (:mod:`wingrock_jax.wingrock._sweep`).
"""

import jax.numpy as jnp

from ..branch import Branch


def jump_alpha(subcritical, hopf_alpha_deg, first_fold_alpha_deg, n_folds):
    """``(jump α [deg], has_jump)``: the Hopf α when ``subcritical``, else the first fold's α
    (meaningless without folds, when ``has_jump`` is False). Traceable (jit, vmap)."""
    return jnp.where(subcritical, hopf_alpha_deg, first_fold_alpha_deg), subcritical | (n_folds > 0)


def hysteresis_width(jump_alpha_deg: float, fold_alphas_deg) -> float:
    """Width [deg] of the hysteresis: the jump α minus the α of the last fold along the branch
    (``fold_alphas_deg`` in branch order), never negative; 0 without folds."""
    if len(fold_alphas_deg) == 0:
        return 0.0
    return max(float(jump_alpha_deg) - float(fold_alphas_deg[-1]), 0.0)


def hysteresis_window(branch: Branch) -> list[float] | None:
    """[α_lo, α_hi] [deg] of a wing-rock branch (λ = α [deg], its Hopf record in
    ``metadata["hopf"]``) where the small and the large attractor coexist: between the last fold
    and the jump α; None without a jump or without a fold below it (the large cycles leave the
    window: no lower end inside it)."""
    folds = [sp.lam for sp in branch.folds]
    hopf = branch.metadata["hopf"]
    subcritical = hopf["criticality"] == "subcritical"
    if len(folds) < (1 if subcritical else 2):
        return None
    alpha, _ = jump_alpha(subcritical, hopf["alpha_deg"], folds[0], len(folds))
    return sorted([float(folds[-1]), float(alpha)])
