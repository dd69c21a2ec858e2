"""The batch-layout lever of the batch-sweep issue, measured: the shooting residual and its full
Jacobian (what every Newton iteration of a branch builds) for B wing-rock members, laid out
three ways, side by side in one process:

- **single**: one member, ``jit(jacfwd(G))``, called B times (what B separate branches cost);
- **batch-major**: ``jit(vmap(jacfwd(G)))`` over (B, n + 2): the layout the sweep program uses
  (``vmap`` puts the member axis first);
- **batch-minor**: the same residual, ``PeriodicOrbitProblem.residual`` as it stands, called on
  unknowns of shape (n + 2, B) (the component-wise field broadcasts over the member axis, last
  and contiguous), the n + 2 forward tangents a ``vmap`` over the unit directions:
  (n + 2, n + 1, B).

All three give the same Jacobians (checked to 1e-12 relative). Prints µs per member for each B
and the ratios; pin it to one core for the per-core figures (``taskset -c 0 python
benchmarks/experiments/batch_layout.py``). Usage: ``python benchmarks/experiments/batch_layout.py [--sizes 1,16,64,256]``.
"""

import argparse

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from timing import warm_time

from wingrock_jax.integrators import FixedStepRK
from wingrock_jax.wingrock.models import wing_rock_params
from wingrock_jax.wingrock.problem import wing_rock_problem


def members(size: int):
    """B orbits near the nominal branch's first fold (α ≈ 13.9 deg, T ≈ 2.64 s) and B values of
    ω in [4.2, 5.2] (δ = 0.2, ε = 1, as benchmarks/sweep.py): the unknowns (B, n + 2), ω (B,)."""
    problem = wing_rock_problem("augmented")
    n = problem.n
    rng = np.random.default_rng(0)
    x0 = 0.05 * rng.standard_normal((size, n))
    z = np.concatenate([x0, np.full((size, 1), 2.64), np.full((size, 1), 13.9)], axis=1)
    return jnp.asarray(z), jnp.linspace(4.2, 5.2, size)


def with_omega(omega):
    """The parameters (δ = 0.2, ε = 1) with ω set to ``omega`` (a scalar, or (B,) for the
    batch-minor layout: the field broadcasts it against states (n, B))."""
    return eqx.tree_at(lambda p: p.omega, wing_rock_params(delta=0.2, eps=1.0), omega)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1,16,64,256")
    args = parser.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    problem = wing_rock_problem("augmented")
    assert isinstance(problem.integrator, FixedStepRK) and problem.phase == "component"

    single = jax.jit(lambda z, omega: jax.jacfwd(problem.residual)(z, with_omega(omega)))
    major = jax.jit(jax.vmap(lambda z, omega: jax.jacfwd(problem.residual)(z, with_omega(omega))))

    @jax.jit
    def minor(zt, omega):
        params = with_omega(omega)
        basis = jnp.eye(zt.shape[0])[:, :, None] * jnp.ones_like(zt)[None]  # (n + 2, n + 2, B)
        return jax.vmap(lambda e: jax.jvp(lambda w: problem.residual(w, params), (zt,), (e,))[1])(basis)

    print(
        f"residual + Jacobian of the {problem.n}-state shooting map, {problem.integrator.n_steps} Dopri8 steps, "
        f"jax {jax.__version__}, {jax.devices()[0].platform}"
    )
    print(
        f"{'B':>5} {'single [us/member]':>19} {'batch-major':>12} {'batch-minor':>12} "
        f"{'single/major':>13} {'single/minor':>13} {'major/minor':>12}"
    )
    for size in sizes:
        z, omega = members(size)
        t_single = warm_time(single, z[0], omega[0])
        t_major = warm_time(major, z, omega) / size
        t_minor = warm_time(minor, z.T, omega) / size
        jac_major = np.asarray(major(z, omega))  # (B, n + 1, n + 2)
        jac_minor = np.transpose(np.asarray(minor(z.T, omega)), (2, 1, 0))
        scale = np.max(np.abs(jac_major))
        assert np.max(np.abs(jac_major - jac_minor)) <= 1e-12 * scale, "the layouts disagree"
        assert np.max(np.abs(np.asarray(single(z[0], omega[0])) - jac_major[0])) <= 1e-12 * scale
        print(
            f"{size:>5} {1e6 * t_single:>19.1f} {1e6 * t_major:>12.1f} {1e6 * t_minor:>12.1f} "
            f"{t_single / t_major:>13.2f} {t_single / t_minor:>13.2f} {t_major / t_minor:>12.2f}"
        )


if __name__ == "__main__":
    main()
