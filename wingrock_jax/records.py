"""The JSON records that every command writes for the same things: a Hopf point, a special point,
a point of a cycle branch, a branch's end.

One family for ``wingrock continue`` (the units of the user's field) and ``wingrock branch`` (the
same keys, with the wing-rock names in degrees beside them: :mod:`wingrock_jax.wingrock.records`).
``param`` is the continued parameter, ``period`` the cycle's period in the field's time unit,
``kind`` a special point's kind (as :attr:`SpecialPoint.kind`), ``lyapunov_coefficient`` the
first Lyapunov coefficient. Their JSON Schemas are ``wingrock_jax/schemas/records.json``. A
quantity that failed is None, never NaN.
"""

import math

import numpy as np

from .results import Status


def finite(value) -> float | None:
    """``value`` as a float, or None where it is not finite."""
    value = float(value)
    return value if math.isfinite(value) else None


def hopf_point_record(param, period, frequency, lyapunov_coefficient, x=None) -> dict:
    """A Hopf point at ``param`` whose cycles are born with ``period`` and angular ``frequency``
    (2π/period), with first Lyapunov coefficient ``lyapunov_coefficient`` (supercritical when negative);
    ``x`` (n,): the equilibrium there, when given.

    ``"status"`` is "converged", or says what failed, every quantity then None."""
    values = [float(param), float(period), float(frequency), float(lyapunov_coefficient)]
    if not all(math.isfinite(v) for v in values) or values[2] <= 0:
        record = dict.fromkeys(("param", "period", "frequency", "lyapunov_coefficient", "criticality"))
        return record | ({} if x is None else {"x": None}) | {"status": Status.HOPF_NOT_LOCATED.message}
    return {
        "param": values[0],
        **({} if x is None else {"x": [finite(v) for v in x]}),
        "period": values[1],
        "frequency": values[2],
        "lyapunov_coefficient": values[3],
        "criticality": "supercritical" if values[3] < 0 else "subcritical",
        "status": Status.CONVERGED.label,
    }


def special_point_record(sp, amplitude: bool = True) -> dict:
    """A special point of a branch: ``kind``, ``param``, ``period``, ``status``, with
    ``amplitude`` (max_i of its peaks, in the field's units; not where ``amplitude`` is False:
    states of several units) and the accuracy estimates of its bracket where the branch has them
    (``integration_error``, ``trivial_multiplier_error``)."""
    record = {"kind": sp.kind, "param": finite(sp.lam), "period": finite(sp.period)}
    if amplitude:
        record["amplitude"] = finite(np.max(sp.peaks))
    record["status"] = sp.status
    for key in ("integration_error", "trivial_multiplier_error"):
        if key in sp.extra:
            record[key] = finite(sp.extra[key])
    return record


def max_abs_multipliers(branch) -> np.ndarray:
    """The largest nontrivial |μ| of every point of ``branch`` (N,): 1 is the stability bound."""
    return np.abs(branch.multipliers[:, 1:]).max(axis=1)


def point_record(branch, k: int, nontrivial: np.ndarray, amplitude: bool = True) -> dict:
    """Point ``k`` of a cycle branch: ``param``, ``period``, ``stable``, ``max_abs_multiplier``
    (``nontrivial[k]``, from :func:`max_abs_multipliers`), and ``amplitude`` as in
    :func:`special_point_record`."""
    record = {
        "param": finite(branch.lam[k]),
        "period": finite(branch.period[k]),
        "stable": bool(branch.stable[k]),
        "max_abs_multiplier": finite(nontrivial[k]),
    }
    if amplitude:
        record["amplitude"] = finite(np.max(branch.peaks[k]))
    return record


def ending(termination: str) -> dict:
    """``{"termination": the sentence, "termination_status": the label of its Status}``
    (:meth:`Status.of`): every branch's end names its Status."""
    return {"termination": termination, "termination_status": Status.of(termination).label}
