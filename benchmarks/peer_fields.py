"""The literature systems of ``benchmarks/peers.py`` as user fields ``f(x, p)`` for ``wingrock continue``.

Each function is what a user writes (``wingrock continue benchmarks/peer_fields.py:chua ...``):
``x`` the state array, ``p`` a dict of scalars, in the time units of the source. The Fortran
side of the same right-hand sides, their parameter values, ranges and sources are in
``benchmarks/auto_zoo.py`` (``LITERATURE``), which imports these functions.
"""

import jax.numpy as jnp


def chua(x, p):
    """Chua's circuit with the smooth nonlinearity of AUTO-07p's demo ``chu`` (Khibnik, Roose &
    Chua 1993): ``h(x) = a1 x + (a0 − a1)/2 (|x+1| − |x−1|)``, each ``|v|`` as ``2 v atan(k v)/π``.
    Odd in x: the field is Z2-symmetric under x → −x. States (x, y, z), 3."""

    def smooth_abs(v):
        return 2 * v * jnp.arctan(p["RK"] * v) / jnp.pi

    h = p["A1"] * x[0] + 0.5 * (p["A0"] - p["A1"]) * (smooth_abs(x[0] + 1) - smooth_abs(x[0] - 1))
    return jnp.stack([p["ALPHA"] * (x[1] - h), x[0] - x[1] + x[2], -p["BETA"] * x[1]])


def predator_prey(x, p):
    """The predator–prey model of AUTO-07p's demo ``pp2`` (Doedel et al., AUTO-07p manual,
    "Basic computations for continuous dynamical systems"): prey x0 with logistic growth and
    harvesting ``Q (1 − exp(−P3 x0))``, predator x1. States 2."""
    harvest = p["Q"] * (1 - jnp.exp(-p["P3"] * x[0]))
    return jnp.stack([p["P2"] * x[0] * (1 - x[0]) - x[0] * x[1] - harvest, -x[1] + p["P4"] * x[0] * x[1]])


def morris_lecar(x, p):
    """The Morris–Lecar neuron (Morris & Lecar 1981) with the "Hopf" parameter set of Rinzel &
    Ermentrout (1998, Table 7.1): membrane potential v in mV, potassium gating w; applied current
    ``I`` in µA/cm², time in ms. States 2."""
    v, w = x[0], x[1]
    m_inf = 0.5 * (1 + jnp.tanh((v + 1.2) / 18.0))
    w_inf = 0.5 * (1 + jnp.tanh((v - 2.0) / 30.0))
    current = p["I"] - 2.0 * (v + 60.0) - 4.4 * m_inf * (v - 120.0) - 8.0 * w * (v + 84.0)
    return jnp.stack([current / 20.0, p["PHI"] * (w_inf - w) * jnp.cosh((v - 2.0) / 60.0)])


def shimizu_morioka(x, p):
    """The Shimizu–Morioka system (Shimizu & Morioka 1980), a Lorenz-like Z2-symmetric model:
    ``x' = y, y' = x − L y − x z, z' = −A z + x²``. States 3."""
    return jnp.stack([x[1], x[0] - p["L"] * x[1] - x[0] * x[2], -p["A"] * x[2] + x[0] ** 2])


def food_chain(x, p):
    """The three-species food chain of Hastings & Powell (1991): prey x0, predator x1, top
    predator x2, Holling type II responses ``f_i(u) = A_i u / (1 + B_i u)``. The plane x2 = 0 is
    invariant: its predator–prey cycles meet the cycles with a top predator at a branch point.
    States 3."""
    f1 = p["A1"] * x[0] / (1 + p["B1"] * x[0])
    f2 = p["A2"] * x[1] / (1 + p["B2"] * x[1])
    return jnp.stack(
        [x[0] * (1 - x[0]) - f1 * x[1], f1 * x[1] - f2 * x[2] - p["D1"] * x[1], f2 * x[2] - p["D2"] * x[2]]
    )
