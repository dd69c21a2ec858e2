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

TOLERANCES = dict(EPSL=1e-10, EPSU=1e-10, EPSS=1e-8)


@dataclasses.dataclass(frozen=True)
class System:
    """One textbook system.

    ``fortran``: the right-hand side as Fortran assignments to F(1..n) from U(1..n) and the
    parameter names (declared and read from PAR(1..) in the order of ``params``);
    ``params``: name -> value at the start; ``parameter``: the continued one (PAR(1) is always
    the first of ``params``); ``x0``: the equilibrium at the start, as Fortran expressions in
    the parameter names; ``range``: (lo, hi) of the continued parameter; ``max_period``: a stop
    for cycles whose period grows without bound; ``source``: where the answer is published.
    """

    name: str
    fortran: str
    params: dict
    x0: tuple[str, ...]
    range: tuple[float, float]
    source: str
    ds: float = 0.01
    dsmax: float = 0.05
    nmx: int = 2000
    max_period: float | None = None
    ntst: int = 100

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
        {"B": 1.5, "A": 1.0},
        ("A", "B/A"),
        (1.5, 3.0),
        "Prigogine & Lefever (1968); equilibrium (A, B/A) moves with B, Hopf at B = 1 + A^2 "
        "with period 2 pi / A (Strogatz, Nonlinear Dynamics and Chaos, ex. 8.3.1)",
    ),
    System(
        "selkov",
        "F(1) = -U(1) + A*U(2) + U(1)**2*U(2)\nF(2) = B - A*U(2) - U(1)**2*U(2)",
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
        {"MU": -0.5},
        ("0.d0", "0.d0"),
        (-0.5, 10.0),
        "van der Pol in the form x'' - (mu - x^2) x' + x = 0 (Strogatz, sec. 7.5): a "
        "supercritical Hopf point at mu = 0 with period 2 pi and amplitude 2 sqrt(mu); "
        "relaxation oscillations for large mu, where a fixed-step integrator's default "
        "resolution is not enough",
        ds=0.02, dsmax=0.2,
    ),
    System(
        "rossler",
        "F(1) = -U(2) - U(3)\nF(2) = U(1) + A*U(2)\nF(3) = B + U(3)*(U(1) - C)",
        {"A": 0.05, "B": 2.0, "C": 4.0},
        ("A*(C - SQRT(C**2 - 4.d0*A*B))/(2.d0*A)", "-(C - SQRT(C**2 - 4.d0*A*B))/(2.d0*A)",
         "(C - SQRT(C**2 - 4.d0*A*B))/(2.d0*A)"),
        (0.05, 0.45),
        "Rossler (1976) at b = 2, c = 4, continued in a: a Hopf point near a = 0.125, then a "
        "period-doubling cascade of its cycle (Kuznetsov, Elements of Applied Bifurcation "
        "Theory, 3rd ed., example of sec. 10.4)",
        ds=0.002, dsmax=0.01,
    ),
    System(
        "lorenz",
        "F(1) = S*(U(2) - U(1))\nF(2) = R*U(1) - U(2) - U(1)*U(3)\nF(3) = U(1)*U(2) - BB*U(3)",
        {"R": 30.0, "S": 10.0, "BB": 8.0 / 3.0},
        ("SQRT(BB*(R - 1.d0))", "SQRT(BB*(R - 1.d0))", "R - 1.d0"),
        (10.0, 30.0),
        "Lorenz (1963) at sigma = 10, b = 8/3: subcritical Hopf of C+ at r = 24.7368; the "
        "unstable cycles grow in period without bound towards the homoclinic orbit at "
        "r = 13.926 (Sparrow, The Lorenz Equations, 1982)",
        ds=-0.01, dsmax=0.2, max_period=30.0,
    ),
    System(
        "langford",
        "F(1) = (L - 3.d0)*U(1) - 0.25d0*U(2) + U(1)*(U(3) + 0.2d0*(1.d0 - U(3)**2))\n"
        "F(2) = 0.25d0*U(1) + (L - 3.d0)*U(2) + U(2)*(U(3) + 0.2d0*(1.d0 - U(3)**2))\n"
        "F(3) = L*U(3) - (U(1)**2 + U(2)**2 + U(3)**2)",
        {"L": 1.0},
        ("0.d0", "0.d0", "L"),
        (1.0, 2.5),
        "Langford (1979), a Hopf-Hopf unfolding: the equilibrium (0, 0, lambda) has a Hopf "
        "point at lambda = 1.68 (x, y plane); its cycle loses stability at a torus bifurcation "
        "(Kuznetsov, Elements of Applied Bifurcation Theory, sec. 8.6)",
        ds=0.005, dsmax=0.02,
    ),
)


def fortran_source(system: System) -> str:
    """The AUTO-07p equation file of ``system`` (FUNC, STPNT, and empty BCND/ICND/FOPT/PVLS)."""
    names = list(system.params)
    decl = ", ".join(names)
    reads = "\n".join(f"  {n} = PAR({i + 1})" for i, n in enumerate(names))
    sets = "\n".join(f"  PAR({i + 1}) = {float(v):.17e}".replace("e", "d") for i, v in enumerate(system.params.values()))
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
    text = fortran_source(system)
    folder = Path(tempfile.gettempdir()) / "wingrock_auto_zoo"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{system.name}-{hashlib.sha256(text.encode()).hexdigest()[:12]}.f90"
    if not path.exists():
        path.write_text(text)
    return ar.build_executable(path)[0]


def _constants(system: System, **overrides) -> dict:
    lo, hi = system.range
    c = dict(NDIM=system.ndim, IPS=1, IRS=0, ILP=1, ICP=[1], NTST=system.ntst, NCOL=4, IAD=3,
             ISP=2, ISW=1, IPLT=0, NBC=0, NINT=0, NMX=system.nmx, NPR=100000, MXBF=0, IID=0,
             ITMX=8, ITNW=7, NWTN=3, JAC=0, NPAR=25, IADS=1, DS=system.ds, DSMIN=1e-8,
             DSMAX=system.dsmax, UZSTOP={1: [lo, hi]})
    c.update(TOLERANCES)
    c.update(overrides)
    return c


def _points(sols: dict, types: dict, kinds) -> list[dict]:
    out = []
    for lab in sorted(sols):
        kind = types.get(lab)
        if kind in kinds:
            s = sols[lab]
            out.append({"type": kind, "param": float(s["par"][0]), "period": float(s["par"][10]), "label": lab})
    return out


def run_system(system: System) -> dict:
    """Equilibria over the range, then the cycles from each Hopf point; every labelled point.

    **Returns:** ``{"hopf": [{"param", "period"}], "cycles": [[{"type", "param", "period"}]],
    "wall_s"}``: the period at a Hopf point is 2π/ω; types are AUTO's (LP, PD, TR, BP, and
    UZ for the range ends and the period bound); ``wall_s`` counts AUTO's processes only.
    """
    exe = _executable(system)
    equilibria = ar._run_exe(exe, _constants(system))
    sols, types = ar.parse_fort8(equilibria["fort8"]), ar.labelled_types(equilibria["stdout"])
    hopf = _points(sols, types, ("HB",))
    wall = equilibria["wall_s"]
    cycles = []
    for hb in hopf:
        stop = {1: list(system.range)}
        if system.max_period is not None:
            stop[11] = system.max_period
        run = ar._run_exe(exe, _constants(system, IPS=2, IRS=hb["label"], ICP=[1, 11], DS=abs(system.ds),
                                          UZSTOP=stop), fort3=equilibria["fort8"])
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
