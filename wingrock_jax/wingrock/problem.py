"""The wing-rock models wired to the generic machinery: the shooting problem in α [deg], the
Hopf point of the trivial state and the continuation settings, in user units.

Angles are degrees at this surface, in names that say so (``alpha_deg``, ``period_s``); radians
stay inside the vector fields, :class:`~wingrock_jax.hopf.HopfPoint` and ``Branch.peaks``.
Every function validates its input and raises a one-line ``ValueError`` naming the parameter
and its valid range.
"""

import dataclasses
import math

import jax.numpy as jnp

from ..continuation import ContinuationOptions
from ..hopf import HopfPoint, find_hopf
from ..integrators import FixedStepRK
from ..shooting import PeriodicOrbitProblem
from .models import get_model, wing_rock_params

DEG = math.pi / 180.0
N_STEPS = 24  # Dopri8 steps per period: fold α within 3e-9 deg of 96 steps (benchmarks/experiments/convergence.py)
HOPF_SCAN_DEG = (5.0, 19.9)


def wing_rock_problem(model: str = "augmented", phase: str = "p", n_steps: int = N_STEPS) -> PeriodicOrbitProblem:
    """Shooting problem in α (branch units: degrees) with phase condition ``phase``(0) = 0.

    ``phase``: "p" (roll rate, the paper's default) or "tau2" (augmented model only, Fig. 5).
    """
    info = get_model(model)
    if phase not in info.state_names:
        raise ValueError(f"phase must be one of {', '.join(info.state_names)}, got {phase!r}")
    return PeriodicOrbitProblem(
        vector_field=info.vector_field,
        n=info.dim,
        parameter="alpha",
        phase_index=info.index(phase),
        integrator=FixedStepRK(n_steps),
        parameter_scale=DEG,
    )


@dataclasses.dataclass(frozen=True)
class WingRockHopf:
    """The Hopf point of a wing-rock model in user units.

    ``alpha_deg`` [deg], ``frequency_rad_s``, ``period_s``, ``lyapunov`` (the first Lyapunov
    coefficient l1) and ``criticality`` are the surface. ``point`` is the generic core's
    :class:`~wingrock_jax.hopf.HopfPoint` (its ``lam`` in radians, ``x``, ``q``, ...), for
    starting the core's machinery (``start_from_hopf``, Newton guesses, sensitivities).
    """

    point: HopfPoint

    @property
    def alpha_deg(self) -> float:
        return math.degrees(float(self.point.lam))

    @property
    def frequency_rad_s(self) -> float:
        return float(self.point.frequency)

    @property
    def period_s(self) -> float:
        return 2.0 * math.pi / float(self.point.frequency)

    @property
    def lyapunov(self) -> float:
        return float(self.point.lyapunov)

    @property
    def criticality(self) -> str:
        return self.point.criticality

    @property
    def converged(self) -> bool:
        return bool(self.point.converged)


def wing_rock_hopf(model: str = "augmented", omega: float = 4.8, delta: float = 0.2, eps: float = 1.0) -> WingRockHopf:
    """The Hopf point of the trivial state: read ``alpha_deg``, ``frequency_rad_s``,
    ``lyapunov`` and ``criticality`` (see :class:`WingRockHopf`)."""
    info = get_model(model)
    params = wing_rock_params(14.3, omega, delta, eps)
    lo, hi = (v * DEG for v in HOPF_SCAN_DEG)
    point = find_hopf(info.vector_field, jnp.zeros(info.dim), params, "alpha", lo, hi)
    return WingRockHopf(point)


def default_options(alpha_min_deg: float = 12.0, alpha_max_deg: float = 16.5, **overrides) -> ContinuationOptions:
    """Continuation settings used for the wing-rock branches (ds in the norm of z)."""
    settings = dict(ds=0.01, ds_min=1e-7, ds_max=0.1, max_points=400, lam_min=alpha_min_deg, lam_max=alpha_max_deg)
    settings.update(overrides)
    return ContinuationOptions(**settings)
