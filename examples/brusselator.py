"""The Brusselator x' = A − (B + 1)x + x²y, y' = Bx − x²y.

For ``wingrock continue examples/brusselator.py:brusselator``: the equilibrium (A, B/A) moves
with B; a supercritical Hopf point at B = 1 + A² with period 2π/A.
"""

import jax.numpy as jnp


def brusselator(x, p):
    a, b = p["A"], p["B"]
    return jnp.stack([a - (b + 1) * x[0] + x[0] ** 2 * x[1], b * x[0] - x[0] ** 2 * x[1]])
