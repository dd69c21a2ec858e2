"""Vector fields in the form ``wingrock continue FILE.py:FUNC`` loads: ``f(x, p)``, p a dict.

``moving_bautin``: the Bautin normal form r' = r(μ + a r² − r⁴), θ' = 1 + b r², translated to an
equilibrium e(μ) = c·(1 + μ, μ²) that moves with μ (c = 0: the plain normal form at the origin).
At fixed μ the dynamics are a translated Bautin normal form, so for every c: the Hopf point at
μ = 0, x = (c, 0), frequency 1, l1 = 2a (Kuznetsov's normalisation; subcritical for a > 0); for
a > 0 a fold of cycles at μ = −a²/4, r² = a/2, period 2π/(1 + b a/2); for a < 0 none; a cycle of
radius² ρ has period 2π/(1 + bρ), so with b < 0 the period grows along the branch.
"""

from typing import NamedTuple

import jax.numpy as jnp


def moving_bautin(x, p):
    mu = p["mu"]
    y0 = x[0] - p["c"] * (1.0 + mu)
    y1 = x[1] - p["c"] * mu**2
    rho = y0**2 + y1**2
    g = mu + p["a"] * rho - rho**2
    w = 1.0 + p["b"] * rho
    return jnp.stack([y0 * g - w * y1, y1 * g + w * y0])


def wrong_shape(x, p):
    return jnp.stack([x[0], x[1], p["mu"]])


def with_numpy(x, p):
    import numpy as np

    return np.stack([np.asarray(x[1]), -np.asarray(x[0]) * p["mu"]])


def not_finite(x, p):
    return jnp.stack([x[0] / 0.0 * p["mu"], x[1]])


def brusselator_or_fold(x, p):
    """s = 1: the Brusselator x' = A − (B+1)x + x²y, y' = Bx − x²y (equilibrium (A, B/A), Hopf at
    B = 1 + A², frequency A); s = 0: x' = 2 − B − (x − 1)², y' = −y (a fold of equilibria at
    B = 2, x = (1, 0)). One field, so that one compiled program tests both."""
    a, b, s = p["A"], p["B"], p["s"]
    bru = jnp.stack([a - (b + 1) * x[0] + x[0] ** 2 * x[1], b * x[0] - x[0] ** 2 * x[1]])
    fold = jnp.stack([2.0 - b - (x[0] - 1.0) ** 2, -x[1]])
    return s * bru + (1.0 - s) * fold


class Constants(NamedTuple):
    mu: float
    a: float


def from_namedtuple(x, p):
    """Reads its parameters by unpacking the dict (``**p``), as a user with a NamedTuple would."""
    c = Constants(**p)
    return jnp.stack([c.mu * x[0] - x[1], x[0] + c.a * x[1]])


def slow_fast(x, p):
    """A FitzHugh–Nagumo-type slow–fast system with a fast third state: v' = v − v³/3 − w + u/2,
    w' = ε(v + a − w/2), u' = −k·u + v + a. With ε = 0.01 and k = 10 its Hopf point (a ≈ 0.681)
    has ω_H ≈ 0.0996 (period 63) next to the eigenvalue −10: 64 fixed steps per period cannot
    follow the fast state."""
    v, w, u = x
    a = p["a"]
    return jnp.stack([v - v**3 / 3 - w + 0.5 * u, p["eps"] * (v + a - 0.5 * w), -p["k"] * u + v + a])


def fitzhugh_nagumo(x, p):
    """FitzHugh–Nagumo, v' = v − v³/3 − w + I, w' = ε(v − b w), with ε = 0.2, b = 2: the
    equilibria w = v/2 lie on the S-curve I = v³/3 − v/2, with folds at v = ∓1/√2,
    I = ±1/(3√2), and Hopf points where the trace 1 − v² − εb vanishes, v = ±√0.6,
    I = ∓0.3·√0.6, of frequency √(ε(1 − b(1 − v²))) = 0.2."""
    v, w = x[0], x[1]
    return jnp.stack([v - v**3 / 3.0 - w + p["I"], 0.2 * (v - 2.0 * w)])
