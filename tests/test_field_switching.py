"""A member's cycles moved onto the component phase condition's section (closed form: the Hopf
normal form's cycle is the circle of radius sqrt(μ), run counter-clockwise at rate ω)."""

import math

import jax.numpy as jnp
import pytest

import wingrock_jax as wr
from wingrock_jax.field_switching import on_section

from . import helpers as h

MU = 0.25  # radius 1/2, period 2π


def test_on_section_moves_x0_to_the_upward_crossing_of_the_phase_component():
    problem = wr.PeriodicOrbitProblem(h.zoo, 4, "mu", phase_index=1, integrator=wr.FixedStepRK(48))
    params = h.zoo_params(**h.HOPF)
    r, theta = math.sqrt(MU), 2.0  # any phase on the circle
    z = jnp.array([r * math.cos(theta), r * math.sin(theta), 0.0, 0.0, 2 * math.pi, MU])
    moved = on_section(problem, params, z)
    # y crosses 0 upwards at θ = 0, (x, y) = (r, 0); the chord between samples 2π/256 apart is
    # within r(1 − cos(π/256)) of the circle
    assert float(moved[0]) == pytest.approx(r, abs=r * (1 - math.cos(math.pi / 256)) + 1e-12)
    assert abs(float(moved[1])) < 1e-12
    assert jnp.array_equal(moved[2:], z[2:])  # the transverse states, period and parameter kept
    with pytest.raises(ValueError, match=r"never crosses x\[1\] = 0"):  # the equilibrium at the origin
        on_section(problem, params, jnp.zeros(6).at[4].set(2 * math.pi))


def test_a_negative_depth_is_refused():
    with pytest.raises(ValueError, match="depth must be >= 0, got -1"):
        wr.switched_cycles(None, None, depth=-1)
