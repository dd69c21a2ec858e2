"""A Z2-symmetric oscillator (w -> -w) with a symmetry-breaking branch point of cycles.

r' = r(L - r² - C w²), θ' = 1, w' = (r² - NU) w + w³ - w⁵. The cycle r² = L, w = 0 (period 2π)
born at the Hopf point L = 0 has the transverse multiplier exp(2π(L - NU)): a branch point at
L = NU. The asymmetric cycles leaving it have r² = L - C w², L = NU - (1 - C) w² + w⁴, with a fold
at L = NU - (1 - C)²/4 (0.5 and 0.4375 for C = NU = 0.5).

    wingrock continue examples/symmetric.py:oscillator --parameter L --range=-0.2:1 \\
        --param C=0.5 --param NU=0.5 --switch 1
"""

import jax.numpy as jnp


def oscillator(x, p):
    rho = x[0] ** 2 + x[1] ** 2
    g = p["L"] - rho - p["C"] * x[2] ** 2
    return jnp.stack([x[0] * g - x[1], x[1] * g + x[0], (rho - p["NU"]) * x[2] + x[2] ** 3 - x[2] ** 5])
