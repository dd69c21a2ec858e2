"""Where the small attractor is first lost as α increases, and of which type.

Along a periodic branch from a supercritical Hopf point the small cycle is stable at first; it
loses stability where a Floquet multiplier leaves the unit circle: through +1 (a fold of
cycles), through −1 (a period doubling) or as a complex pair (a torus, Neimark–Sacker, point).
Only at a fold does the small cycle itself disappear; past a torus or period-doubling point the
motion may stay near it for a while (a small torus) before it jumps, so the fold α is then only
an upper bound of the jump (at ω = 5.1 the jump comes at α ≈ 14.9, the fold is at 15.02).
With a subcritical Hopf point the small attractor is the rest state, lost at the Hopf
point.

Pure NumPy on a branch's arrays (no compiling).
"""

import numpy as np

from ..periodic import STABILITY_TOL

KINDS = ("fold", "torus", "period_doubling")


def first_loss(lam, multipliers, *, subcritical: bool, hopf_alpha_deg: float, count: int | None = None) -> dict | None:
    """The first loss of stability of the small attractor along a branch from its Hopf point.

    **Arguments:**
    - ``lam``: (k,) α [deg] of the branch points, from the Hopf point on.
    - ``multipliers``: (k, n) Floquet multipliers per point, the trivial one first.
    - ``subcritical``: the Hopf point's criticality (then the rest state is the small attractor).
    - ``hopf_alpha_deg``: the Hopf point's α.
    - ``count``: the number of valid points (default all).

    **Returns:** ``{"type": "hopf" | "fold" | "torus" | "period_doubling", "alpha_deg", "index"}``,
    α interpolated linearly where the largest non-trivial |μ| crosses 1 between points ``index``
    and ``index + 1`` (the Hopf α for "hopf"); None when the small cycle is unstable from the
    start or never loses stability on the branch.
    """
    if subcritical:
        return {"type": "hopf", "alpha_deg": float(hopf_alpha_deg), "index": 0}
    count = len(lam) if count is None else int(count)
    lam = np.asarray(lam)[:count]
    mu = np.asarray(multipliers)[:count, 1:]
    size = np.abs(mu).max(axis=1)
    unstable = size >= 1.0 + STABILITY_TOL
    if count == 0 or unstable[0] or not unstable.any():
        return None
    k = int(np.argmax(unstable))  # first unstable point; k - 1 is stable
    leaving = mu[k, np.argmax(np.abs(mu[k]))]
    if abs(leaving.imag) > 1e-6 * abs(leaving):
        kind = "torus"
    elif leaving.real < 0:
        kind = "period_doubling"
    else:
        kind = "fold"
    s = (1.0 - size[k - 1]) / (size[k] - size[k - 1])
    alpha = lam[k - 1] + s * (lam[k] - lam[k - 1])
    return {"type": kind, "alpha_deg": float(alpha), "index": k - 1}


def branch_first_loss(branch) -> dict | None:
    """:func:`first_loss` of a :class:`~wingrock_jax.branch.Branch` from its Hopf point, with α
    taken from the located special point of that type where the branch has one at that segment
    (``"located": True``), else interpolated (``"located": False``)."""
    hopf = branch.metadata["hopf"]
    loss = first_loss(
        branch.lam,
        branch.multipliers,
        subcritical=hopf["criticality"] == "subcritical",
        hopf_alpha_deg=hopf["alpha_deg"],
    )
    if loss is None or loss["type"] == "hopf":
        return loss if loss is None else loss | {"located": True}
    for sp in branch.points_of(loss["type"]):
        if abs(sp.index - loss["index"]) <= 1 and sp.status == "converged":
            return loss | {"alpha_deg": float(sp.lam), "located": True}
    return loss | {"located": False}
