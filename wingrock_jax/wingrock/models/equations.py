"""The wing-rock vector fields: basic model, Eq. (1), and augmented model, Eqs. (6)-(9).

Table 1 is read literally (factors 2 and 0.5·b included); ``docs/model.md`` explains why
only that reading reproduces the paper's Hopf point and its 14.3 deg limit cycle.
"""

import jax.numpy as jnp
from jaxtyping import Array, Float

from .params import WingRockParams


def _poly(coeffs, alpha):
    return coeffs[0] + coeffs[1] * alpha + coeffs[2] * alpha**2


def _lateral_rates(beta, phi, p, r, par: WingRockParams):
    """Right-hand side of Eq. (1) for the states (β, φ, p, r); returns a tuple of four rates."""
    a = par.alpha
    k1 = par.rho * par.area * par.speed / par.mass
    k2 = k1 * par.span / (2.0 * par.speed)
    q = 0.5 * par.rho * par.speed**2
    i1 = par.ixz / par.ix
    i2 = par.ixz / par.iz
    e = 1.0 - i1 * i2
    k3 = q * par.area * par.span / e
    k4 = k3 * par.span / (2.0 * par.speed)
    y1, yp, yr = _poly(par.y1, a), _poly(par.yp, a), _poly(par.yr, a)
    l1, lp, lr = _poly(par.l1, a), _poly(par.lp, a), _poly(par.lr, a)
    n1, np_, nr = _poly(par.n1, a), _poly(par.np_, a), _poly(par.nr, a)
    beta3 = beta**3
    dbeta = (
        2.0 * k1 * y1 * beta
        + (par.gravity / par.speed) * jnp.cos(a) * phi
        + 2.0 * k2 * yp * p
        + (-1.0 + 2.0 * k2 * yr) * r
        + 0.5 * par.span * k1 * par.y3 * beta3
    )
    dphi = p
    dp = (
        (k3 / par.ix) * (l1 + i2 * n1) * beta
        + (k4 / par.ix) * ((lp + i2 * np_) * p + (lr + i2 * nr) * r)
        + (k3 / par.ix) * (par.l3 + i2 * par.n3) * beta3
    )
    dr = (
        (k3 / par.iz) * (n1 + i1 * l1) * beta
        + (k4 / par.iz) * ((np_ + i1 * lp) * p + (nr + i1 * lr) * r)
        + (k3 / par.iz) * (par.n3 + i1 * par.l3) * beta3
    )
    return dbeta, dphi, dp, dr


def lateral(x: Float[Array, "4"], params: WingRockParams) -> Float[Array, "4"]:
    """The basic wing-rock model, Eq. (1): sideslip, roll and yaw with cubic aerodynamics in β.

    **Arguments:**
    - ``x``: (4,) the state (β, φ, p, r) in (rad, rad, rad/s, rad/s).
    - ``params``: :class:`~wingrock_jax.wingrock.models.WingRockParams` (``omega``, ``delta``,
      ``eps`` unused).

    **Returns:** dx/dt, shape (4,), in the state's units per second.
    """
    return jnp.stack(_lateral_rates(x[0], x[1], x[2], x[3], params))


def augmented(x: Float[Array, "6"], params: WingRockParams) -> Float[Array, "6"]:
    """The augmented wing-rock model, Eqs. (6)-(9): the basic model with an oscillator.

    The oscillator τ̈ + δτ̇ + ω²τ = −εβp parametrically excites the sideslip equation
    through the term τ1·p.

    **Arguments:**
    - ``x``: (6,) the state (β, φ, p, r, τ1, τ2) in (rad, rad, rad/s, rad/s, rad, rad/s).
    - ``params``: :class:`~wingrock_jax.wingrock.models.WingRockParams`.

    **Returns:** dx/dt, shape (6,), in the state's units per second.
    """
    beta, phi, p, r, tau1, tau2 = x
    dbeta, dphi, dp, dr = _lateral_rates(beta, phi, p, r, params)
    dtau1 = tau2
    dtau2 = -params.delta * tau2 - params.omega**2 * tau1 - params.eps * beta * p
    return jnp.stack([dbeta + tau1 * p, dphi, dp, dr, dtau1, dtau2])
