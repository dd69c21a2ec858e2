"""Parameters of the wing-rock models: Table 2 of Ananthkrishnan & Sudhakar (1996).

Every field is a float64 leaf of an ``equinox.Module`` pytree, so any of them (α, the oscillator's
ω, δ, ε, and the aircraft data) can be vmapped over and differentiated. Angles are radians here;
users speak degrees at the surface (see :func:`wing_rock_params`).
"""

import math

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ...validation import as_real
from ..defaults import NOMINAL_DELTA, NOMINAL_EPS, NOMINAL_OMEGA
from ..ranges import check_alpha_deg, check_parameter


def _f64(value):
    return jnp.asarray(value, dtype=jnp.float64)


def _field(default):
    return eqx.field(default=default, converter=_f64)


class WingRockParams(eqx.Module):
    """All parameters of the basic (``lateral``) and ``augmented`` models.

    Table 2 of Ananthkrishnan & Sudhakar (1996); every field is a float64 leaf, so any of them
    can be vmapped over and differentiated. Build it in user units with
    :func:`wing_rock_params`. The inertias are the paper's values at α = 14.3 deg, held fixed.

    **Arguments:** (SI units, angles in radians)
    - ``alpha``: angle of attack measured from zero lift [rad].
    - ``omega`` [rad/s], ``delta`` [1/s], ``eps`` [1/(rad·s)]: the oscillator of Eqs. (6)-(7),
      ignored by the basic model.
    - ``mass`` [kg], ``span`` b [m], ``area`` S [m²], ``speed`` V [m/s], ``rho`` air density
      [kg/m³], ``gravity`` g [m/s²].
    - ``ix``, ``iz``, ``ixz``: moments and product of inertia [kg·m²].
    - ``y1``, ``yp``, ``yr``, ``l1``, ``lp``, ``lr``, ``n1``, ``np_``, ``nr``: the side-force,
      rolling- and yawing-moment derivatives (in β, p, r), each a (3,) coefficient triple
      (c0, c1, c2) meaning c0 + c1·α + c2·α² (α in rad).
    - ``y3``, ``l3``, ``n3``: the cubic-in-β coefficients of side force, rolling and yawing
      moment.
    """

    alpha: Float[Array, ""] = _field(math.radians(14.3))
    omega: Float[Array, ""] = _field(4.8)
    delta: Float[Array, ""] = _field(0.2)
    eps: Float[Array, ""] = _field(1.0)
    mass: Float[Array, ""] = _field(2154.0)
    span: Float[Array, ""] = _field(6.10)
    area: Float[Array, ""] = _field(40.18)
    speed: Float[Array, ""] = _field(71.25)
    rho: Float[Array, ""] = _field(1.2256)
    gravity: Float[Array, ""] = _field(9.81)
    ix: Float[Array, ""] = _field(2182.0)
    iz: Float[Array, ""] = _field(25430.0)
    ixz: Float[Array, ""] = _field(1615.0)
    y1: Float[Array, "3"] = _field((-0.382, 0.0, 0.0))
    yp: Float[Array, "3"] = _field((0.014, 0.505, -0.47))
    yr: Float[Array, "3"] = _field((0.0, 0.0, 0.0))
    l1: Float[Array, "3"] = _field((0.0371, -0.7367, 0.0))
    lp: Float[Array, "3"] = _field((-0.132, 0.08, 0.0))
    lr: Float[Array, "3"] = _field((0.006, 0.54, 0.0))
    n1: Float[Array, "3"] = _field((0.0657, 0.3274, 0.0))
    np_: Float[Array, "3"] = _field((0.0, 0.0125, -0.938))
    nr: Float[Array, "3"] = _field((-0.351, -0.089, 0.0))
    y3: Float[Array, ""] = _field(-1.958)
    l3: Float[Array, ""] = _field(0.0)
    n3: Float[Array, ""] = _field(2.492)


def wing_rock_params(
    alpha_deg: float = 14.3,
    omega: float = NOMINAL_OMEGA,
    delta: float = NOMINAL_DELTA,
    eps: float = NOMINAL_EPS,
) -> WingRockParams:
    """Validated parameters from user units (α in degrees).

    **Arguments:**
    - ``alpha_deg``: angle of attack [deg], in (−20, 20) (the data's validity limit).
    - ``omega``: oscillator frequency ω [rad/s], in [0.1, 20].
    - ``delta``: oscillator damping δ [1/s], in [0, 10].
    - ``eps``: coupling ε [1/(rad·s)], in [0, 100].

    **Returns:** :class:`WingRockParams` with α in radians and the aircraft data of Table 2.

    **Raises:** ``ValueError`` with a one-line message naming the parameter and its valid range
    for a value that is not a real number (text such as ``"4.8"``, a complex number, an array)
    or not finite, or is outside its range
    (:data:`wingrock_jax.wingrock.ranges.PARAMETER_RANGES`).
    """
    return WingRockParams(
        alpha=math.radians(check_alpha_deg(as_real("alpha_deg", alpha_deg, ()), "alpha_deg")),
        omega=check_parameter("omega", as_real("omega", omega, ())),
        delta=check_parameter("delta", as_real("delta", delta, ())),
        eps=check_parameter("eps", as_real("eps", eps, ())),
    )
