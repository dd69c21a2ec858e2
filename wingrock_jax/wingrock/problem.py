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

from .._continuation import ContinuationOptions
from ..hopf import HopfPoint, find_hopf
from ..integrators import FixedStepRK
from ..program_store import keyed_call
from ..shooting import PeriodicOrbitProblem
from .models import MODELS, get_model, wing_rock_params

DEG = math.pi / 180.0
N_STEPS = 24  # Dopri8 steps per period: fold α within 3e-9 deg of 96 steps (benchmarks/experiments/convergence.py)
HOPF_SCAN_DEG = (5.0, 19.9)


def wing_rock_problem(model: str = "augmented", phase: str = "p", n_steps: int = N_STEPS) -> PeriodicOrbitProblem:
    """The shooting problem of a wing-rock model in α, in degrees, with the phase condition ``phase``(0) = 0.

    Its λ is α in degrees (``parameter_scale`` π/180); the field sees radians.

    **Arguments:**
    - ``model``: ``"augmented"`` or ``"lateral"``.
    - ``phase``: the state whose value at s = 0 is pinned to 0: ``"p"`` (roll rate, the paper's
      default) or another state name of the model (``"tau2"`` for the augmented model's Fig. 5).
    - ``n_steps``: Dopri8 steps per period of the fixed-step integrator.

    **Returns:** a :class:`~wingrock_jax.shooting.PeriodicOrbitProblem`.

    **Raises:** ``ValueError`` for an unknown model or a ``phase`` that is not one of its states.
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

    ``alpha_deg`` [deg], ``frequency_rad_s``, ``period_s``, ``lyapunov_coefficient`` (the first Lyapunov
    coefficient l1), ``criticality`` and ``converged`` are the surface.

    **Attributes:**
    - ``point``: the generic core's :class:`~wingrock_jax.hopf.HopfPoint` (its ``lam`` in
      radians, ``x``, ``q``, ...), for starting the core's machinery (``start_from_hopf``,
      Newton guesses, sensitivities).
    """

    point: HopfPoint

    @property
    def alpha_deg(self) -> float:
        """α at the Hopf point [deg]."""
        return math.degrees(float(self.point.lam))

    @property
    def frequency_rad_s(self) -> float:
        """The frequency of the cycles born there [rad/s]."""
        return float(self.point.frequency)

    @property
    def period_s(self) -> float:
        """Their period 2π/ω [s]."""
        return 2.0 * math.pi / float(self.point.frequency)

    @property
    def lyapunov_coefficient(self) -> float:
        """The first Lyapunov coefficient l1 (< 0 supercritical)."""
        return float(self.point.lyapunov_coefficient)

    @property
    def criticality(self) -> str:
        """``"supercritical"`` or ``"subcritical"``."""
        return self.point.criticality

    @property
    def converged(self) -> bool:
        """Whether the Hopf system's Newton converged."""
        return bool(self.point.converged)


def wing_rock_hopf(model: str = "augmented", omega: float = 4.8, delta: float = 0.2, eps: float = 1.0) -> WingRockHopf:
    """The Hopf point of the trivial state of a wing-rock model.

    The first Hopf point with α increasing over 5 to 19.9 deg (:func:`~wingrock_jax.hopf.find_hopf`).

    **Arguments:**
    - ``model``: ``"augmented"`` or ``"lateral"``.
    - ``omega``: oscillator frequency ω [rad/s], in [0.1, 20].
    - ``delta``: oscillator damping δ [1/s], in [0, 10].
    - ``eps``: coupling ε [1/(rad·s)], in [0, 100].

    **Returns:** a :class:`WingRockHopf`: read ``alpha_deg``, ``frequency_rad_s``,
    ``lyapunov_coefficient`` and ``criticality``.

    **Raises:** ``ValueError`` (one line) for an unknown model or a parameter out of its range,
    or where no Hopf point lies in the scanned window.
    """
    info = get_model(model)
    params = wing_rock_params(14.3, omega, delta, eps)
    lo, hi = (v * DEG for v in HOPF_SCAN_DEG)
    point = find_hopf(info.vector_field, jnp.zeros(info.dim), params, "alpha", lo, hi)
    return WingRockHopf(point)


MODELS_KEY = "wingrock-models"  # the stored programs' key of the package's own models


def model_program(name: str, fn, problem: PeriodicOrbitProblem, *args):
    """``fn(problem, *args)``: a stored program (:func:`~wingrock_jax.program_store.keyed_call`,
    traced once per version of this package, then loaded by every process) when ``problem``'s
    vector field is one of this package's models, whose code the package's digest covers; else
    jitted and traced in this process (a field of the user's own).

    **Arguments:**
    - ``name``: the stored entry's name.
    - ``fn``: the traceable function.
    - ``problem``: a :class:`~wingrock_jax.shooting.PeriodicOrbitProblem`.
    - ``args``: the rest of ``fn``'s arguments.

    **Returns:** ``fn``'s output.
    """
    ours = any(problem.vector_field is info.vector_field for info in MODELS.values())
    return keyed_call(name, MODELS_KEY if ours else None, fn, (problem, *args))


def default_options(alpha_min_deg: float = 12.0, alpha_max_deg: float = 16.5, **overrides) -> ContinuationOptions:
    """Continuation settings used for the wing-rock branches (ds in the norm of z = (x0, T, α [deg])).

    **Arguments:**
    - ``alpha_min_deg``, ``alpha_max_deg``: the α window [deg], ``alpha_min_deg < alpha_max_deg``.
    - ``overrides``: any other field of :class:`~wingrock_jax.ContinuationOptions`
      (defaults ``ds=0.01``, ``ds_min=1e-7``, ``ds_max=0.1``, ``max_points=400``).

    **Returns:** the :class:`~wingrock_jax.ContinuationOptions`.

    **Raises:** ``ValueError`` (one line) for a setting out of its range (see
    :class:`~wingrock_jax.ContinuationOptions`).
    """
    settings = dict(ds=0.01, ds_min=1e-7, ds_max=0.1, max_points=400, lam_min=alpha_min_deg, lam_max=alpha_max_deg)
    settings.update(overrides)
    return ContinuationOptions(**settings)
