"""The one place for the wing-rock JSON and CSV records (hopf, branch, sweep, orbit), in user units.

Degrees and seconds, in names that say so (``alpha_deg``, ``peak_roll_deg``, ``period_s``):
radians stay inside :class:`~wingrock_jax.hopf.HopfPoint` and ``Branch.peaks``, and these
helpers convert. A quantity that failed is None in a record, never NaN.
"""

import csv
import dataclasses
import math

import numpy as np

from ..branch import Branch
from ..outputs import atomic_file
from ..records import hopf_point_record
from ..records import point_record as common_point_record
from ..records import special_point_record as common_special_point_record
from .defaults import OSCILLATOR
from .models import get_model
from .problem import WingRockHopf


def in_branch_units(branch: Branch) -> Branch:
    """``branch`` with its Hopf record carrying ``lam`` (= ``alpha_deg``), as the generic
    figures and :meth:`Branch.attractor_ends` read it."""
    hopf = branch.metadata.get("hopf")
    if hopf is None or "lam" in hopf:
        return branch
    return dataclasses.replace(branch, metadata={**branch.metadata, "hopf": {**hopf, "lam": hopf["alpha_deg"]}})


def hopf_record(hopf: WingRockHopf) -> dict:
    """The JSON record of a Hopf point."""
    return hopf_record_from_values(hopf.alpha_deg, hopf.frequency_rad_s, hopf.lyapunov_coefficient)


def hopf_record_from_values(alpha_deg, frequency, lyapunov_coefficient) -> dict:
    """The JSON record of a Hopf point at α [deg] with frequency [rad/s] and first
    Lyapunov coefficient (supercritical when negative, as :class:`HopfPoint`): the common Hopf
    record (:func:`wingrock_jax.records.hopf_point_record`: ``param`` = α [deg], ``period`` [s],
    ``frequency`` [rad/s]) with the wing-rock names ``alpha_deg``, ``frequency_rad_s`` and
    ``period_s`` beside them.

    ``"status"`` is "converged", or says what failed; a failed quantity is None (never NaN)."""
    frequency = float(frequency)
    period = 2.0 * math.pi / frequency if frequency > 0 else math.nan
    common = hopf_point_record(alpha_deg, period, frequency, lyapunov_coefficient)
    return {
        "alpha_deg": common["param"],
        "frequency_rad_s": common["frequency"],
        "period_s": common["period"],
        **common,
    }


def cycle_record(alpha_deg, period_s, peaks, model: str = "augmented") -> dict:
    """The JSON record of a cycle at α [deg] with period [s] and peaks (n,) [rad] of ``model``'s
    states: ``alpha_deg``, ``period_s``, ``peak_roll_deg``, ``peak_beta_deg``."""
    info = get_model(model)
    return {
        "alpha_deg": float(alpha_deg),
        "period_s": float(period_s),
        "peak_roll_deg": math.degrees(float(peaks[info.roll_index])),
        "peak_beta_deg": math.degrees(float(peaks[info.beta_index])),
    }


def point_record(branch: Branch, i: int, nontrivial: np.ndarray) -> dict:
    """The per-point JSON record (degrees and seconds): :func:`cycle_record` with ``stable`` and
    ``floquet_abs``, and the common point record's ``param`` (α [deg]), ``period`` [s] and
    ``max_abs_multiplier`` (``nontrivial[i]``: :func:`wingrock_jax.records.max_abs_multipliers`)."""
    return {
        **cycle_record(branch.lam[i], branch.period[i], branch.peaks[i], branch.metadata.get("model", "augmented")),
        "stable": bool(branch.stable[i]),
        "floquet_abs": [float(v) for v in np.abs(branch.multipliers[i])],
        **common_point_record(branch, i, nontrivial, amplitude=False),
    }


def branch_sensitivities(branch: Branch, leaves: tuple[str, ...] = OSCILLATOR) -> dict:
    """dα/d(leaf) of the Hopf point and of each fold of a branch from :func:`wing_rock_branch`,
    in degrees of α per unit parameter (ω in rad/s, δ in 1/s, ε in 1/(rad·s)).

    Exact: the branch program computes them by the implicit function theorem at the located
    points (:mod:`wingrock_jax.parameter_derivatives`). **Returns:** ``{"hopf": {leaf: value},
    "folds": [{leaf: value} or None, ...]}``, folds in ``branch.folds`` order (None for a fold
    that is only a bracket guess).
    """
    hopf = branch.metadata.get("hopf_dlam_dparams")
    if hopf is None:
        raise ValueError("branch carries no parameter derivatives: compute it with wing_rock_branch")
    for leaf in leaves:
        if leaf not in hopf:
            raise ValueError(f"leaves must name parameters of the branch ({', '.join(hopf)}), got {leaf!r}")
    folds = [sp.extra.get("dlam_dparams") for sp in branch.folds]
    return {
        "hopf": {leaf: hopf[leaf] for leaf in leaves},
        "folds": [None if d is None else {leaf: d[leaf] for leaf in leaves} for d in folds],
    }


def special_record(sp, model: str = "augmented") -> dict:
    """The JSON record of a special point of a wing-rock branch, in degrees and seconds.

    **Arguments:**
    - ``sp``: a :class:`~wingrock_jax.SpecialPoint` of the branch (``lam`` = α [deg]).
    - ``model``: the model the branch belongs to (``"augmented"`` or ``"lateral"``).

    **Returns:** ``{"alpha_deg", "period_s", "peak_roll_deg", "peak_beta_deg", "status"}``: α
    [deg], the period [s], the peak roll and sideslip angles [deg] and the point's status."""
    return {**cycle_record(sp.lam, sp.period, sp.peaks, model), "status": sp.status}


def loss_record(loss: dict | None) -> dict | None:
    """The JSON record of a first loss of stability (:func:`~wingrock_jax.wingrock.stability_loss.first_loss`):
    its ``kind``, the name of every special point's kind in JSON, beside ``type``, which
    documented scripts read."""
    return None if loss is None else {**loss, "kind": loss["type"]}


def special_point_record(sp, model: str = "augmented") -> dict:
    """A special point as the common record of ``special_points[]``
    (:func:`wingrock_jax.records.special_point_record`: ``kind``, ``param`` = α [deg], ``period``
    [s], ``status``), with the wing-rock names of :func:`special_record` beside them."""
    return {**common_special_point_record(sp, amplitude=False), **special_record(sp, model)}


# Column unit suffix of a state in the unit it is written in (radians are written as degrees).
_CSV_UNITS = {"rad": ("deg", 180.0 / math.pi), "rad/s": ("deg_s", 180.0 / math.pi)}
_CSV_STATE_NAMES = {"phi": "roll"}  # the JSON records' name for φ


def csv_columns(state_names, state_units) -> list[str]:
    """Column names of :func:`write_branch_csv`, each with its unit: ``alpha_deg``, ``period_s``,
    the phase point (``beta0_deg``, ``roll0_deg``, ``p0_deg_s``, ...), the peaks
    (``peak_beta_deg``, ``peak_roll_deg``, ...), ``floquet_abs_0`` ... (trivial first) and
    ``stable`` (1 or 0)."""
    units = [_CSV_UNITS[u][0] for u in state_units]
    names = [_CSV_STATE_NAMES.get(s, s) for s in state_names]
    return (
        ["alpha_deg", "period_s"]
        + [f"{s}0_{u}" for s, u in zip(names, units)]
        + [f"peak_{s}_{u}" for s, u in zip(names, units)]
        + [f"floquet_abs_{i}" for i in range(len(names))]
        + ["stable"]
    )


def write_branch_csv(branch: Branch, path, model: str | None = None) -> None:
    """One row per branch point in user units (the columns of :func:`csv_columns`).

    ``model``: the model whose state units apply (default ``branch.metadata["model"]``). Written
    atomically (:func:`wingrock_jax.outputs.atomic_file`): an interrupted write leaves the file
    as it was.
    """
    info = get_model(model or branch.metadata["model"])
    scale = np.array([_CSV_UNITS[u][1] for u in info.state_units])
    with atomic_file(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(csv_columns(info.state_names, info.state_units))
        for i in range(len(branch)):
            values = (
                [branch.lam[i], branch.period[i]]
                + list(branch.x0[i] * scale)
                + list(branch.peaks[i] * scale)
                + list(np.abs(branch.multipliers[i]))
            )
            writer.writerow([repr(float(v)) for v in values] + [int(branch.stable[i])])
