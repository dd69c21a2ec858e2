"""Branch results: points, stability, special points; saved as .npz + JSON, exported to CSV."""

import csv
import dataclasses
import io
import json
from pathlib import Path

import numpy as np

from .outputs import atomic_file, write_bytes, write_text


def trivial_multiplier_error(multipliers, double=False):
    """|μ_trivial − 1|: how far the trivial multiplier is from 1, the accuracy check of a cycle
    (0 for an exact monodromy). Where ``double`` (a fold of cycles, whose monodromy has the double
    multiplier 1 in a Jordan block, which round-off splits into 1 ± O(√ε)): |the mean of the two
    multipliers nearest 1 − 1|, the same check for the pair.

    **Arguments:** ``multipliers`` (..., n), the trivial one first (:func:`floquet_multipliers`);
    ``double``: bool, or bool (...).

    **Returns:** (...) float. NumPy in, NumPy out.
    """
    mu = np.asarray(multipliers)
    if mu.shape[-1] < 2:
        return np.abs(mu[..., 0] - 1.0)
    nearest = np.take_along_axis(mu, np.argsort(np.abs(mu - 1.0), axis=-1)[..., :2], axis=-1)
    return np.where(double, np.abs(nearest.mean(axis=-1) - 1.0), np.abs(mu[..., 0] - 1.0))


@dataclasses.dataclass
class SpecialPoint:
    """A bifurcation on a branch.

    Saved with its branch (:meth:`Branch.save`) as the dict of :meth:`to_dict`.

    **Attributes:**
    - ``kind``: ``"fold"``, ``"period_doubling"``, ``"torus"``, ``"branch_point"`` or ``"hopf"``.
    - ``index``: the point of the branch just before it.
    - ``lam``: the parameter value, in branch units.
    - ``period``: the period, in the field's time unit (s for the wing-rock models).
    - ``x0``: (n,) the phase point.
    - ``peaks``: (n,) peak |x_i| over the orbit.
    - ``status``: the label of a :class:`~wingrock_jax.results.Status`: ``"converged"``
      (located: its test function's zero on the branch), ``"guess"`` (bracket only) or
      ``"inaccurate"`` (located, but the integration error or |μ_trivial − 1| at its bracket is
      above tolerance).
    - ``residual``: |test function| at the located point (for a fold t_λ, the λ-component of
      the unit tangent), or the max-norm residual of the augmented system when located from a
      point; NaN where not located.
    - ``z``: (n + 2,) the located unknowns (x0, T, λ), or ``None``.
    - ``extra``: a JSON-ready dict of further facts (e.g. the integration error at its bracket).
    """

    kind: str
    index: int
    lam: float
    period: float
    x0: np.ndarray
    peaks: np.ndarray
    status: str
    residual: float = float("nan")
    z: np.ndarray | None = None
    extra: dict = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict:
        """The point as JSON-ready values.

        **Returns:** a dict of the attributes, arrays as lists of floats.
        """
        return {
            "kind": self.kind,
            "index": int(self.index),
            "lam": float(self.lam),
            "period": float(self.period),
            "x0": [float(v) for v in self.x0],
            "peaks": [float(v) for v in self.peaks],
            "status": self.status,
            "residual": float(self.residual),
            "z": None if self.z is None else [float(v) for v in self.z],
            "extra": self.extra,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "SpecialPoint":
        """The point back from :meth:`to_dict`'s dict.

        **Arguments:**
        - ``d``: the dict; ``residual``, ``z`` and ``extra`` may be missing.

        **Returns:** a :class:`SpecialPoint`.
        """
        return cls(
            kind=d["kind"],
            index=d["index"],
            lam=d["lam"],
            period=d["period"],
            x0=np.asarray(d["x0"]),
            peaks=np.asarray(d["peaks"]),
            status=d["status"],
            residual=d.get("residual", float("nan")),
            z=None if d.get("z") is None else np.asarray(d["z"]),
            extra=d.get("extra", {}),
        )


@dataclasses.dataclass
class Branch:
    """A branch of periodic orbits (N accepted points, n states).

    ``len(branch)`` is N; ``frequency`` (N,) is 2π/T, ``trivial_multiplier_error`` (N,)
    |μ_trivial − 1|, ``folds`` its special points of kind ``"fold"``. Saved with :meth:`save`,
    read back with :meth:`load`.

    **Attributes:**
    - ``lam``: (N,) parameter values in branch units (the problem's λ divided by its scale).
    - ``period``: (N,) periods, in the field's time unit (s for the wing-rock models).
    - ``x0``: (N, n) phase points.
    - ``peaks``: (N, n) peak |x_i| over each orbit.
    - ``multipliers``: (N, n) complex Floquet multipliers, the trivial one first.
    - ``stable``: (N,) bool, the orbit is stable (its nontrivial multipliers inside the unit circle).
    - ``tangent_lam``: (N,) the λ-component of the unit tangent (its sign changes at folds).
    - ``special_points``: the located :class:`SpecialPoint` s, in branch order.
    - ``termination``: why the branch ended (a :class:`~wingrock_jax.results.Status` message).
    - ``state_names``: (n,) the names of the states.
    - ``metadata``: a JSON-ready dict (model, parameters, the Hopf point, ...).
    - ``problem``, ``params``: the problem (with its λ in branch units times its scale) and the
      parameter pytree the branch was computed with, for the code that works on it further
      (orbits, sensitivities, switching); not saved: a loaded branch has ``None``.
    """

    lam: np.ndarray
    period: np.ndarray
    x0: np.ndarray
    peaks: np.ndarray
    multipliers: np.ndarray
    stable: np.ndarray
    tangent_lam: np.ndarray
    special_points: list[SpecialPoint]
    termination: str
    state_names: tuple[str, ...]
    metadata: dict = dataclasses.field(default_factory=dict)
    problem: object = dataclasses.field(default=None, repr=False, compare=False)
    params: object = dataclasses.field(default=None, repr=False, compare=False)

    def computed_with(self) -> tuple:
        """The problem and parameters the branch was computed with.

        **Returns:** ``(problem, params)``.

        **Raises:** ``ValueError`` for a branch that carries none (one loaded from files: pass
        the problem and parameters explicitly).
        """
        if self.problem is None or self.params is None:
            raise ValueError("branch carries no problem and params (a branch loaded from files): pass them explicitly")
        return self.problem, self.params

    def __len__(self) -> int:
        return int(self.lam.shape[0])

    @property
    def frequency(self) -> np.ndarray:
        """Cycle frequency 2π/T [rad/s], (N,)."""
        return 2.0 * np.pi / self.period

    @property
    def trivial_multiplier_error(self) -> np.ndarray:
        """|μ_trivial − 1| per point (N,): an accuracy diagnostic (exactly 0 for an exact orbit);
        at a fold that is a point of the branch, the same check for its double multiplier 1
        (:func:`trivial_multiplier_error`)."""
        at_fold = np.zeros(len(self), dtype=bool)
        for sp in self.folds:
            if self.is_point(sp):
                at_fold[sp.index] = True
        return trivial_multiplier_error(self.multipliers, at_fold)

    def is_point(self, sp: SpecialPoint) -> bool:
        """Whether ``sp`` is a point of the branch (located by the continuation, at its own
        ``index``), rather than a point between ``index`` and ``index + 1`` (a fold of the
        parameter-turn trigger).

        **Arguments:** ``sp``: one of this branch's special points.

        **Returns:** bool."""
        return 0 <= sp.index < len(self) and self.lam[sp.index] == sp.lam

    def sides(self, sp: SpecialPoint) -> tuple[int, int]:
        """The indices of the branch points just before and just after ``sp``.

        **Arguments:** ``sp``: one of this branch's special points.

        **Returns:** ``(before, after)``, clipped to the branch."""
        last = len(self) - 1
        before = sp.index - 1 if self.is_point(sp) else sp.index
        return max(before, 0), min(sp.index + 1, last)

    def points_of(self, kind: str) -> list[SpecialPoint]:
        """The special points of one kind.

        **Arguments:**
        - ``kind``: ``"fold"``, ``"period_doubling"``, ``"torus"``, ``"branch_point"`` or
          ``"hopf"``.

        **Returns:** a list of :class:`SpecialPoint`, in branch order.
        """
        return [sp for sp in self.special_points if sp.kind == kind]

    @property
    def folds(self) -> list[SpecialPoint]:
        """The folds of cycles, in branch order."""
        return self.points_of("fold")

    def attractor_ends(self) -> list[tuple[float, SpecialPoint | None]]:
        """Where a stable state ends as λ moves, so that a slow sweep jumps.

        **Returns:** a list of ``(λ, fold)`` for each fold between a stable and an unstable part
        of the branch, then ``(λ_H, None)`` for a subcritical Hopf point (from
        ``metadata["hopf"]``: its ``lam`` and ``criticality``); λ in branch units.
        """
        ends = []
        for sp in self.folds:
            before, after = self.sides(sp)
            if self.stable[before] != self.stable[after]:
                ends.append((sp.lam, sp))
        hopf = self.metadata.get("hopf")
        if hopf is not None and hopf["criticality"] == "subcritical":
            ends.append((hopf["lam"], None))
        return ends

    def save(self, path) -> None:
        """Write the branch to two files, each atomically (:mod:`wingrock_jax.outputs`).

        ``problem`` and ``params`` are not saved.

        **Arguments:**
        - ``path``: the path; the arrays go to it with suffix ``.npz``, the metadata and special
          points to it with suffix ``.json``.
        """
        path = Path(path)
        buffer = io.BytesIO()
        np.savez(
            buffer,
            lam=self.lam,
            period=self.period,
            x0=self.x0,
            peaks=self.peaks,
            multipliers=self.multipliers,
            stable=self.stable,
            tangent_lam=self.tangent_lam,
        )
        write_bytes(path.with_suffix(".npz"), buffer.getvalue())
        meta = {
            "termination": self.termination,
            "state_names": list(self.state_names),
            "metadata": self.metadata,
            "special_points": [sp.to_dict() for sp in self.special_points],
        }
        write_text(path.with_suffix(".json"), json.dumps(meta, indent=2))

    @classmethod
    def load(cls, path) -> "Branch":
        """A branch written by :meth:`save`.

        **Arguments:**
        - ``path``: the path given to :meth:`save` (its ``.npz`` and ``.json`` are read).

        **Returns:** the :class:`Branch`, with ``problem`` and ``params`` ``None``.
        """
        path = Path(path)
        arrays = np.load(path.with_suffix(".npz"))
        meta = json.loads(path.with_suffix(".json").read_text())
        return cls(
            **{k: arrays[k] for k in arrays.files},
            special_points=[SpecialPoint.from_dict(d) for d in meta["special_points"]],
            termination=meta["termination"],
            state_names=tuple(meta["state_names"]),
            metadata=meta["metadata"],
        )

    def to_csv(self, path, lam_name: str = "lam") -> None:
        """Write one CSV row per point: parameter, period, phase point, peaks, |multipliers|, stability.

        Written atomically (:func:`wingrock_jax.outputs.atomic_file`). The columns: ``lam_name``,
        ``period``, ``NAME_0`` and ``peak_NAME`` for each state, ``floquet_abs_i`` for each
        multiplier, ``stable`` (0 or 1).

        **Arguments:**
        - ``path``: the CSV file.
        - ``lam_name``: the header of the parameter column.
        """
        n = self.x0.shape[1]
        header = (
            [lam_name, "period"]
            + [f"{s}_0" for s in self.state_names]
            + [f"peak_{s}" for s in self.state_names]
            + [f"floquet_abs_{i}" for i in range(n)]
            + ["stable"]
        )
        with atomic_file(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for i in range(len(self)):
                w.writerow(
                    [repr(float(self.lam[i])), repr(float(self.period[i]))]
                    + [repr(float(v)) for v in self.x0[i]]
                    + [repr(float(v)) for v in self.peaks[i]]
                    + [repr(float(v)) for v in np.abs(self.multipliers[i])]
                    + [int(self.stable[i])]
                )
