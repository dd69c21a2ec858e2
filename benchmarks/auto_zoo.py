"""Textbook systems with published answers, run through AUTO-07p: the peer side of the zoo.

Each :class:`System` holds one vector field twice, as Fortran for AUTO-07p and as a JAX function
``f(x, p)`` (``p`` a dict of scalars, the form ``wingrock continue FILE.py:FUNC`` takes), its
parameters, the continuation parameter and its range, and where its answer was published.
:func:`run_system` compiles the field against AUTO's library (through
:func:`auto_runner.build_executable`), continues the equilibrium over the range (IPS=1), then
the cycles from every Hopf point it finds (IPS=2), and returns every special point AUTO labels:
HB on the equilibria; LP, PD, TR, BP on the cycles; with the period there.

``python benchmarks/auto_zoo.py`` prints the table for every system.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import auto_runner as ar  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import peer_fields  # noqa: E402

import wingrock_jax  # noqa: E402,F401  (float64 on before the start equilibria below are solved)

TOLERANCES = dict(EPSL=1e-10, EPSU=1e-10, EPSS=1e-8)


@dataclasses.dataclass(frozen=True)
class System:
    """One textbook system.

    ``field``: the same right-hand side in jax.numpy; ``fortran``: the right-hand side as Fortran assignments to F(1..n) from U(1..n) and the
    parameter names (declared and read from PAR(1..) in the order of ``params``);
    ``params``: name -> value at the start; ``parameter``: the continued one (PAR(1) is always
    the first of ``params``); ``x0``: the equilibrium at the start, as Fortran expressions in
    the parameter names; ``range``: (lo, hi) of the continued parameter; ``max_period``: a stop
    for cycles whose period grows without bound; ``source``: where the answer is published;
    ``max_points``: wingrock-jax's point budget per cycle branch (AUTO's is ``nmx``);
    ``max_step``: wingrock-jax's largest continuation step of the cycles (AUTO's is ``dsmax``).
    """

    name: str
    fortran: str
    field: object  # f(x, p) -> dx/dt in jax.numpy, p a dict keyed by the names of ``params``
    params: dict
    x0: tuple[str, ...]
    range: tuple[float, float]
    source: str
    ds: float = 0.01
    dsmax: float = 0.05
    nmx: int = 2000
    max_period: float | None = None
    ntst: int = 100
    max_points: int = 300  # wingrock-jax's budget of cycles per branch (``field_sweep.cycle_options``)
    max_step: float | None = None  # wingrock-jax's ds_max for the cycles (None: cycle_options' default)

    @property
    def ndim(self) -> int:
        return len(self.x0)

    @property
    def parameter(self) -> str:
        return next(iter(self.params))


SYSTEMS = (
    System(
        "brusselator",
        "F(1) = A - (B + 1.d0)*U(1) + U(1)**2*U(2)\nF(2) = B*U(1) - U(1)**2*U(2)",
        lambda x, p: jnp.stack([p["A"] - (p["B"] + 1) * x[0] + x[0] ** 2 * x[1], p["B"] * x[0] - x[0] ** 2 * x[1]]),
        {"B": 1.5, "A": 1.0},
        ("A", "B/A"),
        (1.5, 3.0),
        "Prigogine & Lefever (1968); equilibrium (A, B/A) moves with B, Hopf at B = 1 + A^2 "
        "with period 2 pi / A (Strogatz, Nonlinear Dynamics and Chaos, ex. 8.3.1)",
    ),
    System(
        "selkov",
        "F(1) = -U(1) + A*U(2) + U(1)**2*U(2)\nF(2) = B - A*U(2) - U(1)**2*U(2)",
        lambda x, p: jnp.stack([-x[0] + p["A"] * x[1] + x[0] ** 2 * x[1], p["B"] - p["A"] * x[1] - x[0] ** 2 * x[1]]),
        {"B": 0.2, "A": 0.08},
        ("B", "B/(A + B**2)"),
        (0.2, 0.6),
        "Sel'kov (1968) glycolysis; cycles around the nonzero equilibrium (b, b/(a+b^2)); "
        "Hopf points where b^2 = (1 - 2a -+ sqrt(1 - 8a))/2 (Strogatz, sec. 7.3): "
        "b = 0.3464 and 0.8485 for a = 0.08",
    ),
    System(
        "van_der_pol",
        "F(1) = U(2)\nF(2) = (MU - U(1)**2)*U(2) - U(1)",
        lambda x, p: jnp.stack([x[1], (p["MU"] - x[0] ** 2) * x[1] - x[0]]),
        {"MU": -0.5},
        ("0.d0", "0.d0"),
        (-0.5, 10.0),
        "van der Pol in the form x'' - (mu - x^2) x' + x = 0 (Strogatz, sec. 7.5): a "
        "supercritical Hopf point at mu = 0 with period 2 pi and amplitude 2 sqrt(mu); "
        "relaxation oscillations for large mu, where a fixed-step integrator's default "
        "resolution is not enough",
        ds=0.02,
        dsmax=0.2,
    ),
    System(
        "rossler",
        "F(1) = -U(2) - U(3)\nF(2) = U(1) + A*U(2)\nF(3) = B + U(3)*(U(1) - C)",
        lambda x, p: jnp.stack([-x[1] - x[2], x[0] + p["A"] * x[1], p["B"] + x[2] * (x[0] - p["C"])]),
        {"A": 0.05, "B": 2.0, "C": 4.0},
        (
            "A*(C - SQRT(C**2 - 4.d0*A*B))/(2.d0*A)",
            "-(C - SQRT(C**2 - 4.d0*A*B))/(2.d0*A)",
            "(C - SQRT(C**2 - 4.d0*A*B))/(2.d0*A)",
        ),
        (0.05, 0.45),
        "Rossler (1976) at b = 2, c = 4, continued in a: a Hopf point near a = 0.125, then a "
        "period-doubling cascade of its cycle (Kuznetsov, Elements of Applied Bifurcation "
        "Theory, 3rd ed., example of sec. 10.4)",
        ds=0.002,
        dsmax=0.01,
    ),
    System(
        "lorenz",
        "F(1) = S*(U(2) - U(1))\nF(2) = R*U(1) - U(2) - U(1)*U(3)\nF(3) = U(1)*U(2) - BB*U(3)",
        lambda x, p: jnp.stack(
            [p["S"] * (x[1] - x[0]), p["R"] * x[0] - x[1] - x[0] * x[2], x[0] * x[1] - p["BB"] * x[2]]
        ),
        {"R": 30.0, "S": 10.0, "BB": 8.0 / 3.0},
        ("SQRT(BB*(R - 1.d0))", "SQRT(BB*(R - 1.d0))", "R - 1.d0"),
        (10.0, 30.0),
        "Lorenz (1963) at sigma = 10, b = 8/3: subcritical Hopf of C+ at r = 24.7368; the "
        "unstable cycles grow in period without bound towards the homoclinic orbit at "
        "r = 13.926 (Sparrow, The Lorenz Equations, 1982)",
        ds=-0.01,
        dsmax=0.2,
        max_period=30.0,
        max_points=3000,
        max_step=0.2,
    ),
    System(
        "langford",
        "F(1) = (L - 3.d0)*U(1) - 0.25d0*U(2) + U(1)*(U(3) + 0.2d0*(1.d0 - U(3)**2))\n"
        "F(2) = 0.25d0*U(1) + (L - 3.d0)*U(2) + U(2)*(U(3) + 0.2d0*(1.d0 - U(3)**2))\n"
        "F(3) = L*U(3) - (U(1)**2 + U(2)**2 + U(3)**2)",
        lambda x, p: jnp.stack(
            [
                (p["L"] - 3) * x[0] - 0.25 * x[1] + x[0] * (x[2] + 0.2 * (1 - x[2] ** 2)),
                0.25 * x[0] + (p["L"] - 3) * x[1] + x[1] * (x[2] + 0.2 * (1 - x[2] ** 2)),
                p["L"] * x[2] - (x[0] ** 2 + x[1] ** 2 + x[2] ** 2),
            ]
        ),
        {"L": 1.0},
        ("0.d0", "0.d0", "L"),
        (1.0, 2.5),
        "Langford (1979), a Hopf-Hopf unfolding: the equilibrium (0, 0, lambda) has a Hopf "
        "point at lambda = 1.68 (x, y plane); its cycle loses stability at a torus bifurcation "
        "(Kuznetsov, Elements of Applied Bifurcation Theory, sec. 8.6)",
        ds=0.005,
        dsmax=0.02,
    ),
)


def fortran_source(system: System) -> str:
    """The AUTO-07p equation file of ``system`` (FUNC, STPNT, and empty BCND/ICND/FOPT/PVLS)."""
    names = list(system.params)
    decl = ", ".join(names)
    reads = "\n".join(f"  {n} = PAR({i + 1})" for i, n in enumerate(names))
    sets = "\n".join(
        f"  PAR({i + 1}) = {float(v):.17e}".replace("e", "d") for i, v in enumerate(system.params.values())
    )
    body = "\n".join("  " + line for line in system.fortran.splitlines())
    x0 = "\n".join(f"  U({i + 1}) = {e}" for i, e in enumerate(system.x0))
    return f"""! {system.name}: generated by benchmarks/auto_zoo.py
SUBROUTINE FUNC(NDIM,U,ICP,PAR,IJAC,F,DFDU,DFDP)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM, ICP(*), IJAC
  DOUBLE PRECISION, INTENT(IN) :: U(NDIM), PAR(*)
  DOUBLE PRECISION, INTENT(OUT) :: F(NDIM)
  DOUBLE PRECISION, INTENT(INOUT) :: DFDU(NDIM,NDIM), DFDP(NDIM,*)
  DOUBLE PRECISION {decl}
{reads}
{body}
END SUBROUTINE FUNC

SUBROUTINE STPNT(NDIM,U,PAR,T)
  IMPLICIT NONE
  INTEGER, INTENT(IN) :: NDIM
  DOUBLE PRECISION, INTENT(INOUT) :: U(NDIM),PAR(*)
  DOUBLE PRECISION, INTENT(IN) :: T
  DOUBLE PRECISION {decl}
{sets}
{reads}
{x0}
END SUBROUTINE STPNT

SUBROUTINE BCND
END SUBROUTINE BCND

SUBROUTINE ICND
END SUBROUTINE ICND

SUBROUTINE FOPT
END SUBROUTINE FOPT

SUBROUTINE PVLS
END SUBROUTINE PVLS
"""


def _executable(system: System) -> Path:
    return _build(system)[0]


def _build(system: System, root: Path | None = None) -> tuple[Path, float]:
    """(executable, compile seconds) of ``system``'s equation file (:func:`auto_runner.build_executable`)."""
    text = fortran_source(system)
    folder = Path(tempfile.gettempdir()) / "wingrock_auto_zoo"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{system.name}-{hashlib.sha256(text.encode()).hexdigest()[:12]}.f90"
    if not path.exists():
        path.write_text(text)
    return ar.build_executable(path, root)


def compile_seconds(system: System) -> float:
    """gfortran's time to build ``system``'s AUTO-07p executable from nothing (AUTO's cold start)."""
    with tempfile.TemporaryDirectory(prefix="wr_auto_build_") as root:
        return _build(system, Path(root))[1]


def _constants(system: System, **overrides) -> dict:
    lo, hi = system.range
    c = dict(
        NDIM=system.ndim,
        IPS=1,
        IRS=0,
        ILP=1,
        ICP=[1],
        NTST=system.ntst,
        NCOL=4,
        IAD=3,
        ISP=2,
        ISW=1,
        IPLT=0,
        NBC=0,
        NINT=0,
        NMX=system.nmx,
        NPR=100000,
        MXBF=0,
        IID=0,
        ITMX=8,
        ITNW=7,
        NWTN=3,
        JAC=0,
        NPAR=25,
        IADS=1,
        DS=system.ds,
        DSMIN=1e-8,
        DSMAX=system.dsmax,
        UZSTOP={1: [lo, hi]},
    )
    c.update(TOLERANCES)
    c.update(overrides)
    return c


def _points(sols: dict, types: dict, kinds) -> list[dict]:
    out = []
    for lab in sorted(sols):
        kind = types.get(lab)
        if kind in kinds:
            s = sols[lab]
            point = {"type": kind, "param": float(s["par"][0]), "period": float(s["par"][10]), "label": lab}
            if s["ntst"] > 0:
                point["x0"] = [float(v) for v in s["u"][0]]  # the orbit's point at t = 0
            out.append(point)
    return out


def run_system(system: System, periods: tuple = ()) -> dict:
    """Equilibria over the range, then the cycles from each Hopf point; every labelled point.
    ``periods``: more labels (UZ) wherever the cycles pass one of these periods.

    **Returns:** ``{"hopf": [{"param", "period"}], "cycles": [[{"type", "param", "period",
    "x0"}]], "wall_s"}``: the period at a Hopf point is 2π/ω; types are AUTO's (LP, PD, TR, BP,
    and UZ for the range ends, the period bound and ``periods``); ``x0`` the orbit's point at
    t = 0; ``wall_s`` counts AUTO's processes only.
    """
    exe = _executable(system)
    equilibria = ar._run_exe(exe, _constants(system))
    sols, types = ar.parse_fort8(equilibria["fort8"]), ar.labelled_types(equilibria["stdout"])
    hopf = _points(sols, types, ("HB",))
    wall = equilibria["wall_s"]
    cycles = []
    labels = {"UZR": {11: list(periods)}} if periods else {}
    for hb in hopf:
        stop = {1: list(system.range)}
        if system.max_period is not None:
            stop[11] = system.max_period
        run = ar._run_exe(
            exe,
            _constants(system, IPS=2, IRS=hb["label"], ICP=[1, 11], DS=abs(system.ds), UZSTOP=stop, **labels),
            fort3=equilibria["fort8"],
        )
        wall += run["wall_s"]
        s2, t2 = ar.parse_fort8(run["fort8"]), ar.labelled_types(run["stdout"])
        cycles.append(_points(s2, t2, ("LP", "PD", "TR", "BP", "UZ")))
    return {"hopf": [{"param": h["param"], "period": h["period"]} for h in hopf], "cycles": cycles, "wall_s": wall}


def main() -> int:
    if not ar.auto_available():
        print(ar.NOT_AVAILABLE_MESSAGE)
        return 0
    for system in SYSTEMS:
        res = run_system(system)
        print(f"{system.name}: {len(res['hopf'])} Hopf point(s), AUTO {res['wall_s']:.2f} s")
        for h, branch in zip(res["hopf"], res["cycles"]):
            print(f"  HB {system.parameter} = {h['param']:.10f}  period {h['period']:.8f}")
            for sp in branch:
                print(f"    {sp['type']:3s} {system.parameter} = {sp['param']:.10f}  period {sp['period']:.8f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


# Unstable cycles and branch switching: systems and AUTO-07p runs that follow branch points and
# period doublings (README, "Unstable cycles and branch switching"; ``benchmarks/peers.py``).

_C45 = 0.5**0.5  # cos 45 deg = sin 45 deg: the rotation Q of "unstable_bautin"


def _rotated_bautin(u, p):
    v1, v2, v3 = u[0], _C45 * (u[1] + u[2]), _C45 * (u[2] - u[1])
    r2 = v1**2 + v2**2
    g = p["MU"] + r2 - r2**2
    d1, d2, d3 = v1 * g - v2, v2 * g + v1, (p["A0"] + p["K"] * r2) * v3
    return jnp.stack([d1, _C45 * (d2 - d3), _C45 * (d2 + d3)])


def _rotated_fortran() -> str:
    c = f"{_C45:.17f}d0"
    v = {"V1": "U(1)", "V2": f"({c}*(U(2) + U(3)))", "V3": f"({c}*(U(3) - U(2)))"}
    r2 = f"({v['V1']}**2 + {v['V2']}**2)"
    g = f"(MU + {r2} - {r2}**2)"
    d1, d2, d3 = f"({v['V1']}*{g} - {v['V2']})", f"({v['V2']}*{g} + {v['V1']})", f"((A0 + K*{r2})*{v['V3']})"
    lines = [f"F(1) = {d1}", f"F(2) = {c}*({d2} - {d3})", f"F(3) = {c}*({d2} + {d3})"]
    return "\n".join(_wrap(line) for line in lines)


def _wrap(line: str, width: int = 100) -> str:
    """A Fortran statement in free-form lines of at most ``width`` characters (``&`` continues)."""
    out, rest = [], line
    while len(rest) > width:
        cut = rest.rindex(" ", 0, width)
        out.append(rest[:cut] + " &")
        rest = "    " + rest[cut + 1 :]
    return "\n".join(out + [rest])


UNSTABLE_SYSTEMS = (
    System(
        "unstable_bautin",
        _rotated_fortran(),
        _rotated_bautin,
        {"MU": -0.3, "A0": 0.5, "K": 6.0},
        ("0.d0", "0.d0", "0.d0"),
        (-0.3, 0.05),
        "the Bautin normal form r' = r(mu + r^2 - r^4), theta' = 1 (Kuznetsov, Elements of Applied "
        "Bifurcation Theory, sec. 8.3) in (v1, v2), with a transverse direction v3' = (a0 + k r^2) v3, "
        "written in coordinates u = Q v rotated by 45 degrees in the (v2, v3) plane (so that rounding "
        "errors feed the unstable direction, as in any real system): a subcritical Hopf point at "
        "mu = 0, a fold of cycles at mu = -1/4, r^2 = 1/2, period 2 pi; the transverse multiplier "
        "exp(2 pi (a0 + k r^2)) grows from 23 at the Hopf point to 3.6e9 at the fold and 3e18 at the end of the range",
        ds=0.005,
        dsmax=0.01,
    ),
    System(
        "symmetric_pitchfork",
        "F(1) = U(1)*(L - (U(1)**2 + U(2)**2) - C*U(3)**2) - U(2)\n"
        "F(2) = U(2)*(L - (U(1)**2 + U(2)**2) - C*U(3)**2) + U(1)\n"
        "F(3) = ((U(1)**2 + U(2)**2) - NU)*U(3) + U(3)**3 - U(3)**5",
        lambda x, p: jnp.stack(
            [
                x[0] * (p["L"] - (x[0] ** 2 + x[1] ** 2) - p["C"] * x[2] ** 2) - x[1],
                x[1] * (p["L"] - (x[0] ** 2 + x[1] ** 2) - p["C"] * x[2] ** 2) + x[0],
                ((x[0] ** 2 + x[1] ** 2) - p["NU"]) * x[2] + x[2] ** 3 - x[2] ** 5,
            ]
        ),
        {"L": -0.2, "C": 0.5, "NU": 0.5},
        ("0.d0", "0.d0", "0.d0"),
        (-0.2, 1.0),
        "a Z2-symmetric oscillator (w -> -w): the cycle r^2 = L, w = 0 born at the Hopf point L = 0 "
        "has the transverse multiplier exp(2 pi (L - NU)), so a symmetry-breaking branch point at "
        "L = NU; the asymmetric cycles r^2 = L - C w^2, L = NU - (1 - C) w^2 + w^4 have a fold at "
        "L = NU - (1 - C)^2 / 4 (0.5 and 0.4375 here)",
        ds=0.01,
        dsmax=0.02,
    ),
)


def run_switching(system: System, depth: int = 1, kinds: tuple = ("BP", "PD")) -> dict:
    """Like :func:`run_system`, then the branches leaving every BP and PD of the cycles (AUTO's
    ``ISW=-1`` restart at the label), recursively to ``depth`` levels, NTST doubling with the period.

    **Returns:** ``{"hopf", "branches": [{"parent", "origin", "points"}], "wall_s"}``:
    ``parent`` the index of the branch it left (None for the cycles of a Hopf point), ``origin``
    the point it left (``{"type", "param", "period"}``), ``points`` as in :func:`run_system`.
    """
    exe = _executable(system)
    equilibria = ar._run_exe(exe, _constants(system))
    sols, types = ar.parse_fort8(equilibria["fort8"]), ar.labelled_types(equilibria["stdout"])
    hopf = _points(sols, types, ("HB",))
    wall = equilibria["wall_s"]
    stop = {1: list(system.range)}
    if system.max_period is not None:
        stop[11] = system.max_period
    branches, frontier = [], []
    for hb in hopf:
        run = ar._run_exe(
            exe,
            _constants(system, IPS=2, IRS=hb["label"], ICP=[1, 11], DS=abs(system.ds), UZSTOP=stop),
            fort3=equilibria["fort8"],
        )
        wall += run["wall_s"]
        branches.append(_switch_record(run, None, None))
        frontier.append((len(branches) - 1, run, system.ntst))
    for _ in range(depth):
        next_frontier = []
        for parent, run, ntst in frontier:
            for p in branches[parent]["points"]:
                if p["type"] not in kinds:
                    continue
                child_ntst = 2 * ntst if p["type"] == "PD" else ntst
                child = ar._run_exe(
                    exe,
                    _constants(
                        system, IPS=2, IRS=p["label"], ISW=-1, ICP=[1, 11], NTST=child_ntst, DS=system.ds, UZSTOP=stop
                    ),
                    fort3=run["fort8"],
                )
                wall += child["wall_s"]
                origin = {"type": p["type"], "param": p["param"], "period": p["period"]}
                branches.append(_switch_record(child, parent, origin))
                next_frontier.append((len(branches) - 1, child, child_ntst))
        frontier = next_frontier
    return {"hopf": [{"param": h["param"], "period": h["period"]} for h in hopf], "branches": branches, "wall_s": wall}


def _switch_record(run: dict, parent, origin) -> dict:
    sols, types = ar.parse_fort8(run["fort8"]), ar.labelled_types(run["stdout"])
    points = [
        p
        for p in _points(sols, types, ("LP", "PD", "TR", "BP"))
        if origin is None or abs(p["param"] - origin["param"]) > 1e-6
    ]  # not the point it left
    return {"parent": parent, "origin": origin, "points": points}


# Systems from the literature for ``benchmarks/peers.py``: their fields are the user files of
# ``benchmarks/peer_fields.py`` (what ``wingrock continue`` runs), their Fortran is below.


def _bisect(g, a: float, b: float) -> float:
    """The root of ``g`` in [a, b] (a sign change) to rounding: the start equilibria below that
    have no closed form."""
    ga = g(a)
    for _ in range(200):
        m = 0.5 * (a + b)
        if m in (a, b):
            break
        gm = g(m)
        if (gm > 0) == (ga > 0):
            a, ga = m, gm
        else:
            b = m
    return 0.5 * (a + b)


def _fortran_float(v: float) -> str:
    """``v`` as a Fortran double literal that ``peers.start_state`` reads back exactly."""
    return f"{v!r}d0"


_CHUA = {"ALPHA": 6.0, "BETA": 14.3, "RK": 10.0, "A0": -1.0 / 7.0, "A1": 2.0 / 7.0}
# the outer equilibrium (x*, 0, -x*) with h(x*) = 0, the same for every ALPHA
_CHUA_X = _bisect(lambda v: float(peer_fields.chua(jnp.array([v, 0.0, -v]), _CHUA)[0]), 0.5, 3.0)
_ML = {"I": 60.0, "PHI": 0.04}
# the resting state at I = 60: v with w = w_inf(v) and zero current
_ML_V = _bisect(
    lambda v: float(peer_fields.morris_lecar(jnp.array([v, 0.5 * (1 + math.tanh((v - 2.0) / 30.0))]), _ML)[0]),
    -80.0,
    40.0,
)

LITERATURE = (
    System(
        "chua",
        _wrap(
            "F(1) = ALPHA*(U(2) - (A1*U(1) + 0.5d0*(A0 - A1)*((U(1) + 1.d0)*DATAN(RK*(U(1) + 1.d0))"
            " - (U(1) - 1.d0)*DATAN(RK*(U(1) - 1.d0)))*2.d0/(4.d0*DATAN(1.d0))))"
        )
        + "\nF(2) = U(1) - U(2) + U(3)\nF(3) = -BETA*U(2)",
        peer_fields.chua,
        _CHUA,
        (_fortran_float(_CHUA_X), "0.d0", _fortran_float(-_CHUA_X)),
        (6.0, 15.0),
        "Chua's circuit with a smooth nonlinearity, AUTO-07p demo chu (beta = 14.3, k = 10, "
        "a0 = -1/7, a1 = 2/7; Khibnik, Roose & Chua, Int. J. Bifurcation and Chaos 3 (1993) 363): "
        "the cycles of the outer equilibrium double their period, then fold again and again as "
        "their period grows towards a Shil'nikov homoclinic orbit near alpha = 11.0784; they grow "
        "across the equilibrium's coordinates. Stopped at period 9, before the folds that AUTO-07p "
        "locates only to 1e-6 (NTST 100 against 200); DSMAX 0.02, since at 0.1 AUTO-07p steps over "
        "the folds at alpha = 10.90 and 11.12",
        ds=0.01,
        dsmax=0.02,
        max_period=9.0,
    ),
    System(
        "predator_prey",
        "F(1) = P2*U(1)*(1.d0 - U(1)) - U(1)*U(2) - Q*(1.d0 - EXP(-P3*U(1)))\nF(2) = -U(2) + P4*U(1)*U(2)",
        peer_fields.predator_prey,
        {"Q": 0.0, "P2": 3.0, "P3": 5.0, "P4": 3.0},
        ("1.d0/P4", "P2*(1.d0 - 1.d0/P4) - Q*(1.d0 - EXP(-P3/P4))*P4"),
        (0.0, 1.0),
        "the predator-prey model of AUTO-07p demo pp2 (AUTO-07p manual, ch. 'Basic computations'), "
        "on its coexistence equilibrium x0 = 1/P4: a Hopf point near Q = 0.6716 whose cycles end "
        "at a homoclinic orbit; the demo stops them at period 36",
        ds=0.02,
        dsmax=0.06,
        max_period=36.0,
    ),
    System(
        "morris_lecar",
        "F(1) = (I - 2.d0*(U(1) + 60.d0) - 4.4d0*0.5d0*(1.d0 + TANH((U(1) + 1.2d0)/18.d0))*(U(1) - 120.d0) &\n"
        "    - 8.d0*U(2)*(U(1) + 84.d0))/20.d0\n"
        "F(2) = PHI*(0.5d0*(1.d0 + TANH((U(1) - 2.d0)/30.d0)) - U(2))*COSH((U(1) - 2.d0)/60.d0)",
        peer_fields.morris_lecar,
        _ML,
        (_fortran_float(_ML_V), _fortran_float(0.5 * (1 + math.tanh((_ML_V - 2.0) / 30.0)))),
        (60.0, 120.0),
        "the Morris-Lecar neuron with the Hopf parameter set of Rinzel & Ermentrout (Methods in "
        "Neuronal Modeling, 2nd ed., 1998, ch. 7): a subcritical Hopf point near I = 93.86 "
        "(period 78.8 ms); its unstable cycles fold near I = 88.29 at period 135, within 0.005 of a "
        "turning of the period (a canard-like fold), then grow stable to the end of the range. "
        "NTST 200: at NTST 100 (DSMAX 0.5 or 0.25) AUTO-07p passes this fold without a label",
        ds=0.5,
        dsmax=0.5,
        ntst=200,
    ),
    System(
        "shimizu_morioka",
        "F(1) = U(2)\nF(2) = U(1) - L*U(2) - U(1)*U(3)\nF(3) = -A*U(3) + U(1)**2",
        peer_fields.shimizu_morioka,
        {"L": 0.5, "A": 0.375},
        ("SQRT(A)", "0.d0", "1.d0"),
        (0.5, 1.5),
        "the Shimizu-Morioka system (Prog. Theor. Phys. 1980; Shil'nikov, Int. J. Bifurcation and "
        "Chaos 3 (1993) 1123) at A = 0.375, on the equilibrium (sqrt(A), 0, 1): a Hopf point where "
        "L (L + A) = 2 (L = 1.2391, period 9.22), a fold of its cycles, and their period growing "
        "without bound towards a homoclinic orbit of the origin",
        ds=0.01,
        dsmax=0.05,
        max_period=60.0,
    ),
    System(
        "food_chain",
        "F(1) = U(1)*(1.d0 - U(1)) - A1*U(1)*U(2)/(1.d0 + B1*U(1))\n"
        "F(2) = A1*U(1)*U(2)/(1.d0 + B1*U(1)) - A2*U(2)*U(3)/(1.d0 + B2*U(2)) - D1*U(2)\n"
        "F(3) = A2*U(2)*U(3)/(1.d0 + B2*U(2)) - D2*U(3)",
        peer_fields.food_chain,
        {"B1": 1.0, "A1": 5.0, "A2": 0.1, "B2": 2.0, "D1": 0.4, "D2": 0.013},
        ("D1/(A1 - D1*B1)", "(1.d0 - D1/(A1 - D1*B1))*(1.d0 + B1*D1/(A1 - D1*B1))/A1", "0.d0"),
        (1.0, 2.0),
        "the food chain of Hastings & Powell (Ecology 72, 1991, 896) with their a1 = 5, a2 = 0.1, "
        "b2 = 2, d1 = 0.4, and d2 = 0.013 (theirs 0.01, where the top predator invades already at "
        "the equilibrium), from the predator-prey equilibrium without a top predator: its Hopf "
        "point where 0.4 b1^2 - 4.6 b1 + 5 = 0 (b1 = 1.21541), and a branch point of its cycles "
        "where the top predator's mean growth rate over the cycle, f2(y) - d2, averages to zero",
        ds=0.01,
        dsmax=0.05,
    ),
)
