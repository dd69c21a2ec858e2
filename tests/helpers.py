"""A zoo of small problems whose periodic orbits and bifurcations are known in closed form.

``zoo``: one 4-state field covering several textbook cases by its parameters (one compiled
continuation serves them all). In polar form the planar part is r' = r·g(r², μ), θ' = ω, so
cycles have radius² ρ with g(ρ, μ) = 0 and period exactly 2π/ω; the transverse part
w' = (a0 − κμ)w + c·[[x, y], [y, −x]]w + ω2·[[0, −1], [1, 0]]w vanishes on w = 0, and on a
cycle of radius r its Floquet exponents are (a0 − κμ) ± sqrt(c²ρ − (ω/2)²) (the matrix rotates
at half the cycle rate: multipliers −exp(T·(...)), a period doubling when one reaches −1) or,
with c = 0, (a0 − κμ) ± iω2 (a torus bifurcation when a0 − κμ = 0).
"""

import math
from typing import NamedTuple

import jax.numpy as jnp


class ZooParams(NamedTuple):
    mu: float = 0.1
    omega: float = 1.0
    a1: float = -1.0
    a2: float = 0.0
    a3: float = 0.0
    a0: float = -1.0
    kappa: float = 0.0
    c: float = 0.0
    omega2: float = 0.3


def zoo_params(**kw) -> ZooParams:
    return ZooParams(**{k: jnp.asarray(v, dtype=jnp.float64) for k, v in ZooParams(**kw)._asdict().items()})


def zoo(state, p: ZooParams):
    x, y, w1, w2 = state
    rho = x**2 + y**2
    g = p.mu + p.a1 * rho + p.a2 * rho**2 + p.a3 * rho**3
    a = p.a0 - p.kappa * p.mu
    dw1 = a * w1 + p.c * (x * w1 + y * w2) - p.omega2 * w2
    dw2 = a * w2 + p.c * (y * w1 - x * w2) + p.omega2 * w1
    return jnp.stack([x * g - p.omega * y, y * g + p.omega * x, dw1, dw2])


# Hopf normal form: ρ = μ, radius sqrt(μ), supercritical with l1 = −1/ω.
HOPF = dict(a1=-1.0)
# Bautin normal form: μ = ρ² − ρ, a subcritical Hopf point and a fold of cycles at μ = −1/4, ρ = 1/2.
BAUTIN = dict(a1=1.0, a2=-1.0)
# Two folds 0.02 apart: μ = h(ρ) = ρ³/3 − (ρ1+ρ2)ρ²/2 + ρ1ρ2ρ, folds at ρ1, ρ2, Δμ = (ρ2−ρ1)³/6.
RHO1 = 0.5
RHO2 = RHO1 + (6 * 0.02) ** (1 / 3)
TWO_FOLDS = dict(a1=-RHO1 * RHO2, a2=(RHO1 + RHO2) / 2, a3=-1.0 / 3.0)


def h_two_folds(rho):
    return rho**3 / 3 - (RHO1 + RHO2) * rho**2 / 2 + RHO1 * RHO2 * rho


# Period doubling: ρ = μ, ω = 1, c = 1, a0 = −1/2: a multiplier reaches −1 at μ = 1/2.
PERIOD_DOUBLING = dict(a1=-1.0, c=1.0, a0=-0.5, omega2=0.0)
# Torus: ρ = μ, a0 − κμ = −1/2 + μ, ω2 = 0.7: a complex pair crosses the unit circle at μ = 1/2.
TORUS = dict(a1=-1.0, a0=-0.5, kappa=-1.0, omega2=0.7)


class VdpParams(NamedTuple):
    mu: float = 0.1


def van_der_pol(state, p: VdpParams):
    """x'' − μ(1 − x²)x' + x = 0; Hopf at μ = 0; period 6.6632868593 at μ = 1."""
    x, v = state
    return jnp.stack([v, p.mu * (1.0 - x**2) * v - x])


VDP_PERIOD_MU1 = 6.663286859323130  # e.g. Strogatz; computed to 1e-12 by many authors
TWO_PI = 2 * math.pi
