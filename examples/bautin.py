"""The Bautin normal form r' = r(μ + a r² − r⁴), θ' = 1, in Cartesian coordinates.

For ``wingrock continue examples/bautin.py:bautin``: a Hopf point at μ = 0 (l1 = 2a in
Kuznetsov's normalisation), and for a > 0 a fold of cycles at μ = −a²/4, r² = a/2.
"""

import jax.numpy as jnp


def bautin(x, p):
    rho = x[0] ** 2 + x[1] ** 2
    g = p["mu"] + p["a"] * rho - rho**2
    return jnp.stack([x[0] * g - x[1], x[1] * g + x[0]])
