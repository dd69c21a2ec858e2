"""What a user without wingrock_jax would write: SciPy shooting + pseudo-arclength continuation.

Augmented (6-state) wing-rock model (docs/model.md, Table 1 read literally).
- Periodic orbit by single shooting: unknowns y = (beta0, phi0, r0, tau1_0, tau2_0, T) with the
  paper's phase condition p(0) = 0 (so p0 is not an unknown), residual x(T; x0) - x0 from
  ``scipy.integrate.solve_ivp`` (DOP853, rtol = atol = 1e-10).
- Jacobian of the residual with respect to (y, alpha) by forward finite differences.
- Start: the attracting cycle found by long-time simulation at alpha = 14.3 deg.
- Pseudo-arclength continuation in alpha, both directions from 14.3 deg: upward to
  16.5 deg, downward through the folds until the cycle has shrunk onto the Hopf point
  (peak roll below 1 deg, or phi(0) changes sign: the branch passed through zero
  amplitude) or alpha leaves [12, 16.5] deg.
- Folds: sign change of d alpha/ds along the branch, refined by the secant method on
  d alpha/ds as a function of arclength (each iterate is a corrected branch point).
- Peak roll / sideslip at a fold from events: phi is extremal where p = 0, beta where
  d beta/dt = 0.

``run_scipy_branch(omega=4.8, delta=0.2, eps=1.0) -> dict`` (keys as in auto_runner:
``folds`` [{alpha_deg, period_s, peak_roll_deg, peak_beta_deg}], ``wall_s``, ...).
``python benchmarks/scipy_baseline.py`` prints the folds and the time.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.integrate import solve_ivp

DEG = math.pi / 180.0

# Table 2 and derived constants
_m, _b, _S, _V, _rho, _g = 2154.0, 6.10, 40.18, 71.25, 1.2256, 9.81
_ix, _iz, _ixz = 2182.0, 25430.0, 1615.0
_k1 = _rho * _S * _V / _m
_k2 = _k1 * _b / (2 * _V)
_q = 0.5 * _rho * _V**2
_i1, _i2 = _ixz / _ix, _ixz / _iz
_e = 1 - _i1 * _i2
_k3 = _q * _S * _b / _e
_k4 = _k3 * _b / (2 * _V)
_y1, _yr, _y3, _l3, _n3 = -0.382, 0.0, -1.958, 0.0, 2.492

RTOL = ATOL = 1e-10


def coefficients(alpha):
    """Rows of F and the cubic coefficients at alpha (rad)."""
    yp = 0.014 + 0.505 * alpha - 0.47 * alpha**2
    l1, lp, lr = 0.0371 - 0.7367 * alpha, -0.132 + 0.08 * alpha, 0.006 + 0.54 * alpha
    n1, np_, nr = 0.0657 + 0.3274 * alpha, 0.0125 * alpha - 0.938 * alpha**2, -0.351 - 0.089 * alpha
    F = np.array(
        [
            [2 * _k1 * _y1, (_g / _V) * math.cos(alpha), 2 * _k2 * yp, -1 + 2 * _k2 * _yr],
            [0.0, 0.0, 1.0, 0.0],
            [(_k3 / _ix) * (l1 + _i2 * n1), 0.0, (_k4 / _ix) * (lp + _i2 * np_), (_k4 / _ix) * (lr + _i2 * nr)],
            [(_k3 / _iz) * (n1 + _i1 * l1), 0.0, (_k4 / _iz) * (np_ + _i1 * lp), (_k4 / _iz) * (nr + _i1 * lr)],
        ]
    )
    c3 = np.array([0.5 * _b * _k1 * _y3, 0.0, (_k3 / _ix) * (_l3 + _i2 * _n3), (_k3 / _iz) * (_n3 + _i1 * _l3)])
    return F, c3


def make_rhs(alpha, omega, delta, eps):
    F, c3 = coefficients(alpha)
    (a11, a12, a13, a14), _, (a31, _, a33, a34), (a41, _, a43, a44) = F.tolist()
    g1, _, g3, g4 = c3.tolist()
    w2 = omega * omega

    def rhs(t, x):
        be, ph, p, r, t1, t2 = x
        b3 = be * be * be
        return [
            a11 * be + a12 * ph + a13 * p + a14 * r + g1 * b3 + t1 * p,
            p,
            a31 * be + a33 * p + a34 * r + g3 * b3,
            a41 * be + a43 * p + a44 * r + g4 * b3,
            t2,
            -delta * t2 - w2 * t1 - eps * be * p,
        ]

    return rhs


def _x0(y):
    # y = (beta, phi, r, tau1, tau2, T); phase condition p(0) = 0
    return np.array([y[0], y[1], 0.0, y[2], y[3], y[4]])


def residual(z, omega, delta, eps):
    """z = (beta0, phi0, r0, tau1_0, tau2_0, T, alpha) -> x(T) - x(0) (6 components)."""
    y, alpha = z[:6], z[6]
    x0 = _x0(y)
    sol = solve_ivp(make_rhs(alpha, omega, delta, eps), (0.0, y[5]), x0, method="DOP853", rtol=RTOL, atol=ATOL)
    return sol.y[:, -1] - x0


def jacobian(z, G0, omega, delta, eps, h=1e-7):
    J = np.empty((6, 7))
    for j in range(7):
        zp = z.copy()
        dz = h * max(1.0, abs(z[j]))
        zp[j] += dz
        J[:, j] = (residual(zp, omega, delta, eps) - G0) / dz
    return J


def tangent(J, t_prev=None):
    """Unit null vector of the 6x7 Jacobian, oriented along t_prev."""
    _, _, vt = np.linalg.svd(J)
    t = vt[-1]
    if t_prev is not None and t @ t_prev < 0:
        t = -t
    return t


def correct(z_pred, z_base, t_base, ds, omega, delta, eps, tol=1e-9, maxit=8):
    """Newton on [G(z); t_base.(z - z_base) - ds] = 0. Returns (z, J, iterations) or None."""
    z = z_pred.copy()
    for it in range(1, maxit + 1):
        G = residual(z, omega, delta, eps)
        J = jacobian(z, G, omega, delta, eps)
        A = np.vstack([J, t_base])
        rhs = np.concatenate([G, [t_base @ (z - z_base) - ds]])
        dz = np.linalg.solve(A, -rhs)
        z = z + dz
        if np.linalg.norm(dz) < tol * (1 + np.linalg.norm(z)):
            G = residual(z, omega, delta, eps)
            return z, jacobian(z, G, omega, delta, eps), it
    return None


def peaks(z, omega, delta, eps):
    """Peak |phi| and |beta| (deg) over one period from event location."""
    y, alpha = z[:6], z[6]
    rhs = make_rhs(alpha, omega, delta, eps)

    def ev_p(t, x):
        return x[2]

    def ev_bdot(t, x):
        return rhs(t, x)[0]

    sol = solve_ivp(rhs, (0.0, y[5]), _x0(y), method="DOP853", rtol=RTOL, atol=ATOL, events=(ev_p, ev_bdot))
    ph = [abs(_x0(y)[1])] + [abs(x[1]) for x in sol.y_events[0]]
    be = [abs(x[0]) for x in sol.y_events[1]] or [0.0]
    return max(ph) / DEG, max(be) / DEG


def find_cycle(alpha_deg, omega, delta, eps, t_settle=600.0):
    """Attracting cycle by long-time simulation, then trimmed to a p = 0 crossing."""
    rhs = make_rhs(alpha_deg * DEG, omega, delta, eps)
    x = np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
    x = solve_ivp(rhs, (0, t_settle), x, method="DOP853", rtol=1e-8, atol=1e-8).y[:, -1]

    def ev(t, x):
        return x[2]

    ev.direction = -1.0
    sol = solve_ivp(rhs, (0, 20.0), x, method="DOP853", rtol=RTOL, atol=ATOL, events=ev)
    t_e, x_e = sol.t_events[0], sol.y_events[0]
    # p = 0 downward crossings recur once per period (phi maximum)
    T = t_e[2] - t_e[1]
    xs = x_e[1]
    return np.array([xs[0], xs[1], xs[3], xs[4], xs[5], T, alpha_deg * DEG])


def continue_branch(
    z0,
    direction,
    omega,
    delta,
    eps,
    alpha_min_deg=12.0,
    alpha_max_deg=16.5,
    min_roll_deg=1.0,
    ds0=0.01,
    ds_max=0.05,
    ds_min=1e-5,
    max_steps=400,
):
    """Pseudo-arclength continuation from the cycle z0; direction = +1 (alpha up) or -1."""
    e_alpha = np.eye(7)[6]
    z, J, _ = correct(z0, z0, e_alpha, 0.0, omega, delta, eps)  # Newton at fixed alpha
    t = tangent(J)
    if np.sign(t[6]) != direction:
        t = -t
    pts, tans, folds = [z], [t], []
    ds = ds0
    for _ in range(max_steps):
        res = correct(z + ds * t, z, t, ds, omega, delta, eps)
        if res is None:
            ds *= 0.5
            if ds < ds_min:
                break
            continue
        z_new, J_new, it = res
        if z_new[1] * z[1] < 0:
            # phi(0) changed sign: the branch went through zero amplitude, i.e. through
            # the Hopf point, onto the same cycles shifted by half a period.  Stop here
            # (the turn of alpha(s) at the Hopf point is not a fold of cycles).
            break
        t_new = tangent(J_new, t)
        if t_new[6] * t[6] < 0:  # fold between z and z_new: secant on d alpha/ds
            folds.append(refine_fold(z, t, ds, t_new[6], omega, delta, eps))
        z, t = z_new, t_new
        pts.append(z)
        tans.append(t)
        if it <= 3:
            ds = min(ds * 1.5, ds_max)
        a = z[6] / DEG
        if a > alpha_max_deg or a < alpha_min_deg:
            break
        if abs(z[1]) / DEG < min_roll_deg:  # |phi(0)| is the roll peak (p(0) = 0)
            break
    return np.array(pts), folds


def refine_fold(z, t, ds_hi, ta_hi, omega, delta, eps, tol=1e-10, maxit=20):
    """Secant iteration for d alpha/ds = 0 on s in (0, ds_hi) from the point z, tangent t."""
    s0, f0 = 0.0, t[6]
    s1, f1 = ds_hi, ta_hi
    best = None
    for _ in range(maxit):
        s = s1 - f1 * (s1 - s0) / (f1 - f0)
        if not (min(0.0, ds_hi) <= s <= max(0.0, ds_hi)):
            s = 0.5 * (s0 + s1)
        res = correct(z + s * t, z, t, s, omega, delta, eps)
        if res is None:
            break
        zf, Jf, _ = res
        f = tangent(Jf, t)[6]
        best = zf
        s0, f0, s1, f1 = s1, f1, s, f
        if abs(s1 - s0) < tol:
            break
    zf = best
    roll, beta = peaks(zf, omega, delta, eps)
    return {"alpha_deg": zf[6] / DEG, "period_s": zf[5], "peak_roll_deg": roll, "peak_beta_deg": beta}


def run_scipy_branch(omega=4.8, delta=0.2, eps=1.0, alpha_start_deg=14.3, alpha_max_deg=16.5) -> dict:
    """The augmented model's periodic branch through alpha_start_deg, both directions."""
    t0 = time.perf_counter()
    z0 = find_cycle(alpha_start_deg, omega, delta, eps)
    t1 = time.perf_counter()
    up, f_up = continue_branch(z0, +1, omega, delta, eps, alpha_max_deg=alpha_max_deg)
    down, f_down = continue_branch(z0, -1, omega, delta, eps, alpha_max_deg=alpha_max_deg)
    wall = time.perf_counter() - t0
    folds = sorted(f_up + f_down, key=lambda f: f["alpha_deg"])
    pts = np.vstack([down[::-1], up[1:]])
    return {
        "omega": omega,
        "delta": delta,
        "eps": eps,
        "folds": folds,
        "points": {"alpha_deg": pts[:, 6] / DEG, "period_s": pts[:, 5], "phi0_deg": np.abs(pts[:, 1]) / DEG},
        "end_down_alpha_deg": down[-1, 6] / DEG,
        "end_up_alpha_deg": up[-1, 6] / DEG,
        "wall_s": wall,
        "start_s": t1 - t0,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description="The nominal wing-rock branch by SciPy shooting, as a baseline.")
    parser.add_argument("omega", nargs="*", type=float, default=[4.8], help="oscillator ω [rad/s] (default 4.8)")
    for omega in parser.parse_args(argv).omega:
        r = run_scipy_branch(omega)
        print(
            f"SciPy baseline (DOP853 rtol=atol={RTOL:g}, FD Jacobian, pseudo-arclength), "
            f"omega={omega}: {len(r['points']['alpha_deg'])} points, "
            f"alpha {r['end_down_alpha_deg']:.4f} .. {r['end_up_alpha_deg']:.4f} deg, "
            f"wall {r['wall_s']:.2f} s (of which start by simulation {r['start_s']:.2f} s)"
        )
        for f in r["folds"]:
            print(
                f"  LP: alpha={f['alpha_deg']:.9f} deg  T={f['period_s']:.9f} s  "
                f"peak roll={f['peak_roll_deg']:.6f} deg  peak beta={f['peak_beta_deg']:.6f}"
                " deg"
            )


if __name__ == "__main__":
    main()
