"""Vector fields that are wrong in one way each, for the errors of ``wingrock continue``
(tests/test_field_errors.py): every message must speak of the field, its line, or the flag.

``noisy_bautin`` is right, but prints: at import and whenever it is called or traced; and it is
defined only inside a disc of a given size.
"""

import jax
import jax.numpy as jnp

TABLE = {"gain": 2.0}

print("bad_fields: imported")  # what the user's file prints must go to stderr


def raises_own(x, p):
    raise ValueError("boom")


def reads_attribute(x, p):
    return jnp.stack([p.mu * x[0] - x[1], x[0]])


def one_argument(x):
    return jnp.stack([x[1], -x[0]])


def returns_list(x, p):
    return [p["mu"] * x[0] - x[1], x[0]]


def returns_complex(x, p):
    return jnp.stack([p["mu"] * x[0] - x[1], x[0]]) * (1.0 + 0.0j)


def table_lookup(x, p):
    return jnp.stack([TABLE["missing_table_entry"] * x[0] - x[1], p["mu"] * x[0]])


def reads_index(x, p):
    return jnp.stack([p[0] * x[0] - x[1], x[0]])


def with_callback(x, p):
    rhs = jax.pure_callback(lambda y: -y, jax.ShapeDtypeStruct(x.shape, x.dtype), x)
    return rhs * p["mu"]


def noisy_bautin(x, p):
    """The Bautin normal form r' = r(μ + a r² − r⁴), θ' = 1 (a Hopf point at μ = 0), defined only
    inside the disc r² < p["shell"] (NaN outside): with shell below the smallest first cycle's r²
    (1e-10), no cycle can start from the Hopf point."""
    print("noisy_bautin: called")
    rho = x[0] ** 2 + x[1] ** 2
    g = p["mu"] + p["a"] * rho - rho**2
    return jnp.where(rho < p["shell"], jnp.stack([x[0] * g - x[1], x[1] * g + x[0]]), jnp.nan)
