"""AUTO-07p as an independent reference for the wing-rock continuation results.

Plain Python + numpy; no JAX and no AUTO Python front end (the 0.9.2 front end breaks under
numpy >= 2).  The equation file ``benchmarks/auto07p/wingrock.f90`` is compiled once against
AUTO's object files (Debian package ``auto-07p``: ``/usr/lib/auto-07p/lib/*.o``), cached in a
build directory keyed on the source hash, and the executable is run in a fresh temporary
directory with a keyword constants file ``fort.2`` and, for restarts, the previous run's
``fort.8`` copied to ``fort.3``.  This is exactly what AUTO's own ``@r`` script does.

Runs (all with the same equation file; the model is chosen by NDIM = 4 or 6):

1. equilibrium x = 0 continued in alpha (IPS=1), from 12 deg: Hopf point HB;
2. periodic orbits from HB (IPS=2) in alpha up to ``alpha_max_deg``: LP, PD, TR;
3. (optional) fold of cycles continued in (alpha, omega) (IPS=2, ISW=2), both directions,
   and the Hopf line continued in (alpha, omega) (IPS=1, ISW=2) to locate the Bautin (GH)
   points where the fold curves end.

Angles are reported in degrees, frequencies in rad/s, periods in s.

``python benchmarks/auto_runner.py`` prints the reference table.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
EQUATION_FILE = HERE / "auto07p" / "wingrock.f90"
AUTO_DIR = Path(os.environ.get("AUTO_DIR", "/usr/lib/auto-07p"))
RAD2DEG = 180.0 / math.pi
DEG2RAD = math.pi / 180.0

NOT_AVAILABLE_MESSAGE = (
    "AUTO-07p is not available: need gfortran and AUTO's compiled library "
    "(Debian/Ubuntu: `apt-get install -y auto-07p gfortran`, which provides "
    "/usr/lib/auto-07p/lib/*.o; or set AUTO_DIR to an AUTO-07p build). "
    "The AUTO reference benchmark is skipped."
)

# Reference settings, chosen by the self-convergence study in __main__ (see module report):
# NTST=100, NCOL=4 changes the fold alpha by < 1e-9 deg against NTST=200.
DEFAULT_NTST = 100
DEFAULT_NCOL = 4
TOLERANCES = dict(EPSL=1e-10, EPSU=1e-10, EPSS=1e-8)

# AUTO's type codes (sign and the tens digit stripped), see AUTO-07p support.f90 ATYPES
_TYPE_NAMES = {1: "BP", 2: "LP", 3: "HB", 4: "", -4: "UZ", 5: "LP", 6: "BP", 7: "PD", 8: "TR", 9: "EP", -9: "MX"}


class AutoNotAvailable(RuntimeError):
    pass


class AutoRunError(RuntimeError):
    pass


# ----------------------------------------------------------------------------------------
# Build
# ----------------------------------------------------------------------------------------


def _auto_objects() -> list[str]:
    lib = AUTO_DIR / "lib"
    if not lib.is_dir():
        return []
    return sorted(str(p) for p in lib.glob("*.o"))


def auto_available() -> bool:
    """True when gfortran and AUTO-07p's compiled library objects are present."""
    return shutil.which("gfortran") is not None and len(_auto_objects()) > 0 and EQUATION_FILE.is_file()


def _require_auto():
    if not auto_available():
        raise AutoNotAvailable(NOT_AVAILABLE_MESSAGE)


_BUILD_CACHE: dict[str, Path] = {}


def build_executable(source: Path = EQUATION_FILE, root: Path | None = None) -> tuple[Path, float]:
    """Compile ``source`` against AUTO's library once; return (executable, compile seconds).

    The executable is cached under ``$WINGROCK_AUTO_BUILD`` (default: a directory in the
    system temp dir) keyed on the hash of the source and of the library file list, so the
    compile time is paid once per source version (the second return value is then 0.0).
    An explicit ``root`` folder is used instead, bypassing the in-process cache: an empty one
    times AUTO's cold start (the compile a user pays first).
    """
    _require_auto()
    src = Path(source).read_bytes()
    objs = _auto_objects()
    key = hashlib.sha256(src + "\n".join(objs).encode()).hexdigest()[:16]
    if root is None and key in _BUILD_CACHE and _BUILD_CACHE[key].exists():
        return _BUILD_CACHE[key], 0.0
    if root is None:
        root = Path(os.environ.get("WINGROCK_AUTO_BUILD", Path(tempfile.gettempdir()) / "wingrock_auto07p_build"))
    bdir = Path(root) / key
    exe = bdir / "wingrock.exe"
    if exe.exists():
        _BUILD_CACHE[key] = exe
        return exe, 0.0
    bdir.mkdir(parents=True, exist_ok=True)
    (bdir / "wingrock.f90").write_bytes(src)
    t0 = time.perf_counter()
    # Same flags as AUTO's cmds.make (Debian build), minus the build-path mapping.
    fflags = ["-O2", "-fPIC", "-std=legacy", "-fopenmp"]
    for cmd in (
        ["gfortran", *fflags, "-c", "wingrock.f90", "-o", "wingrock.o"],
        ["gfortran", *fflags, "wingrock.o", "-o", "wingrock.exe.tmp", *objs],
    ):
        r = subprocess.run(cmd, cwd=bdir, capture_output=True, text=True)
        if r.returncode != 0:
            raise AutoRunError(f"compiling the AUTO equation file failed:\n{' '.join(cmd)}\n{r.stdout}\n{r.stderr}")
    os.replace(bdir / "wingrock.exe.tmp", exe)
    dt = time.perf_counter() - t0
    _BUILD_CACHE[key] = exe
    return exe, dt


# ----------------------------------------------------------------------------------------
# Running AUTO and reading its output
# ----------------------------------------------------------------------------------------


def _fmt(v):
    if isinstance(v, str):
        return f"'{v}'"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_fmt(x)}" for k, x in v.items()) + "}"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def constants_text(c: dict) -> str:
    """AUTO-07p keyword constants file (the ``c.NAME`` / ``fort.2`` format)."""
    return "e = 'wingrock'\n" + "".join(f"{k} = {_fmt(v)}\n" for k, v in c.items())


def _run_exe(exe: Path, constants: dict, fort3: str | None = None, keep_dir=None):
    """Run AUTO once; return dict with stdout, fort7, fort8, wall_s."""
    with tempfile.TemporaryDirectory(prefix="wr_auto_") as d:
        d = Path(d)
        (d / "fort.2").write_text(constants_text(constants))
        if fort3 is not None:
            (d / "fort.3").write_text(fort3)
        env = dict(os.environ, OMP_NUM_THREADS=os.environ.get("WINGROCK_AUTO_THREADS", "1"))
        t0 = time.perf_counter()
        r = subprocess.run([str(exe)], cwd=d, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
        out = {
            "stdout": r.stdout,
            "wall_s": wall,
            "fort7": (d / "fort.7").read_text() if (d / "fort.7").exists() else "",
            "fort8": (d / "fort.8").read_text() if (d / "fort.8").exists() else "",
            "fort9": (d / "fort.9").read_text() if (d / "fort.9").exists() else "",
        }
        if keep_dir is not None:
            Path(keep_dir).mkdir(parents=True, exist_ok=True)
            (Path(keep_dir) / "fort.2").write_text(constants_text(constants))
            for k in ("fort7", "fort8", "fort9"):
                (Path(keep_dir) / k.replace("fort", "fort.")).write_text(out[k])
        if r.returncode != 0:
            raise AutoRunError(f"AUTO exited with {r.returncode}:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    return out


def _floats(line: str):
    # Fortran may drop the 'E' in 3-digit exponents (1.0-100); AUTO-07p writes E-001 style.
    return [float(x) for x in line.split()]


def parse_fort7(text: str):
    """Branch table: list of rows {br, pt, ty, lab, stable, cols: {name: value}}."""
    rows, names = [], None
    for line in text.splitlines():
        if not line.strip():
            continue
        toks = line.split()
        if toks[0] == "0":
            if len(toks) > 1 and toks[1] == "PT":
                # column names; "MAX U(1)" etc. come as two tokens
                hdr = toks[4:]
                names, i = [], 0
                while i < len(hdr):
                    if hdr[i] in ("MAX", "MIN", "INTEGRAL") and i + 1 < len(hdr):
                        names.append(hdr[i] + " " + hdr[i + 1])
                        i += 2
                    else:
                        names.append(hdr[i])
                        i += 1
            continue
        vals = _floats(line)
        br, pt, ty, lab = (int(v) for v in vals[:4])
        data = vals[4:]
        rows.append({"br": br, "pt": abs(pt), "stable": pt < 0, "ty": ty, "lab": lab, "cols": dict(zip(names, data))})
    return rows


def parse_fort8(text: str):
    """Labelled solutions: dict lab -> {itp, ntst, ncol, t, u (ntpl, nd), par (npar,), icp}."""
    sols = {}
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        if not lines[i].strip():
            i += 1
            continue
        h = [int(x) for x in lines[i].split()]
        ibr, ntot, itp, lab, nfpr, isw, ntpl, nar, nrowpr, ntst, ncol, npar = h[:12]
        block = lines[i + 1 : i + 1 + nrowpr]
        i += 1 + nrowpr
        nums = []
        for ln in block:
            nums.extend(_floats(ln))
        nums = np.array(nums)
        sol = nums[: ntpl * nar].reshape(ntpl, nar)
        icp = nums[ntpl * nar : ntpl * nar + nfpr].astype(int)
        par = nums[-npar:]
        sols[lab] = {
            "itp": itp,
            "br": ibr,
            "pt": ntot,
            "isw": isw,
            "ntst": ntst,
            "ncol": ncol,
            "t": sol[:, 0],
            "u": sol[:, 1:],
            "par": par,
            "icp": icp,
            "header": lines[i - 1 - nrowpr],
            "nrowpr": nrowpr,
        }
    return sols


def _fort8_blocks(text: str) -> dict:
    """Raw text of each labelled solution (for restarts)."""
    out, lines, i = {}, text.splitlines(keepends=True), 0
    while i < len(lines):
        if not lines[i].strip():
            i += 1
            continue
        h = [int(x) for x in lines[i].split()]
        nrowpr, lab = h[8], h[3]
        out[lab] = "".join(lines[i : i + 1 + nrowpr])
        i += 1 + nrowpr
    return out


_LABEL_RE = re.compile(r"^\s*(\d+)\s+(-?\d+)\s+([A-Z]{2,3})\s+(\d+)\s")


def labelled_types(stdout: str) -> dict:
    """lab -> type name (EP, HB, LP, PD, TR, UZ, MX, GH, BT, ZH, CP, ...), from AUTO's screen
    output (the only place where codes >= 10 such as GH are spelled out unambiguously)."""
    out = {}
    for line in stdout.splitlines():
        m = _LABEL_RE.match(line)
        if m:
            out[int(m.group(4))] = m.group(3)
    return out


def peak_abs(sol: dict, comp: int) -> float:
    """max_t |u_comp(t)| of a periodic solution from fort.8, maximising AUTO's own
    collocation polynomial on each mesh interval (NCOL+1 equally spaced points per
    interval), not just the stored points."""
    t, u, ncol = sol["t"], sol["u"][:, comp], sol["ncol"]
    best = float(np.max(np.abs(u)))
    n = (len(t) - 1) // ncol
    for j in range(n):
        sl = slice(j * ncol, j * ncol + ncol + 1)
        tt, uu = t[sl], u[sl]
        k = int(np.argmax(np.abs(uu)))
        if abs(uu[k]) < best - 1e-3 * max(best, 1e-30):
            continue
        t0, h = tt[0], tt[-1] - tt[0]
        if h <= 0:
            continue
        c = np.polyfit((tt - t0) / h, uu, ncol)
        r = np.roots(np.polyder(c))
        r = r[np.isreal(r)].real
        r = r[(r >= 0) & (r <= 1)]
        if r.size:
            best = max(best, float(np.max(np.abs(np.polyval(c, r)))))
    return best


# ----------------------------------------------------------------------------------------
# The runs
# ----------------------------------------------------------------------------------------


def _base_constants(ndim, ntst, ncol, tol=None):
    c = dict(
        NDIM=ndim,
        IPS=1,
        IRS=0,
        ILP=1,
        ICP=[1, 21],
        NTST=ntst,
        NCOL=ncol,
        IAD=3,
        ISP=2,
        ISW=1,
        IPLT=0,
        NBC=0,
        NINT=0,
        NMX=400,
        NPR=100000,
        MXBF=0,
        IID=0,
        ITMX=8,
        ITNW=7,
        NWTN=3,
        JAC=0,
        NPAR=25,
        IADS=1,
    )
    c.update(tol or TOLERANCES)
    return c


def _model_ndim(model: str) -> int:
    m = model.lower()
    if m in ("basic", "lateral", "4"):
        return 4
    if m in ("augmented", "6"):
        return 6
    raise ValueError(f"model must be 'basic' or 'augmented', not {model!r}")


def _special(sols, types, name, comps=(1, 0)):
    out = []
    for lab in sorted(sols):
        if types.get(lab) != name:
            continue
        s = sols[lab]
        par = s["par"]
        d = {"alpha_deg": par[0] * RAD2DEG, "period_s": par[10], "label": lab}
        if s["ntst"] > 0:
            d["peak_roll_deg"] = peak_abs(s, comps[0]) * RAD2DEG
            d["peak_beta_deg"] = peak_abs(s, comps[1]) * RAD2DEG
        out.append(d)
    return out


def run_hopf(model="augmented", omega=4.8, delta=0.2, eps=1.0, ntst=DEFAULT_NTST, ncol=DEFAULT_NCOL, tol=None):
    """Equilibrium continuation in alpha from 12 deg; returns (hopf dict, fort.8 text, wall)."""
    exe, _ = build_executable()
    ndim = _model_ndim(model)
    c = _base_constants(ndim, ntst, ncol, tol)
    c.update(
        IPS=1,
        ISP=1,
        DS=0.002,
        DSMIN=1e-8,
        DSMAX=0.002,
        NMX=100,
        PAR={2: omega, 3: delta, 4: eps},
        UZSTOP={1: 16.5 * DEG2RAD},
    )
    r = _run_exe(exe, c)
    sols, types = parse_fort8(r["fort8"]), labelled_types(r["stdout"])
    hb = [lab for lab in sorted(sols) if types.get(lab) == "HB"]
    if not hb:
        raise AutoRunError("no Hopf point found on the equilibrium branch:\n" + r["stdout"])
    s = sols[hb[0]]
    hopf = {"alpha_deg": s["par"][0] * RAD2DEG, "frequency_rad_s": 2 * math.pi / s["par"][10], "label": hb[0]}
    return hopf, r["fort8"], r["wall_s"]


def run_auto_branch(
    model: str = "augmented",
    omega=4.8,
    delta=0.2,
    eps=1.0,
    alpha_max_deg=16.5,
    ntst=DEFAULT_NTST,
    ncol=DEFAULT_NCOL,
    tol=None,
    dsmax=0.01,
    nmx=3000,
    keep_fort8=False,
) -> dict:
    """Hopf point and periodic branch from it (alpha up to ``alpha_max_deg``) with AUTO-07p.

    **Returns** a dict: ``hopf`` {alpha_deg, frequency_rad_s}; ``folds``, ``period_doubling``,
    ``torus``: lists of {alpha_deg, period_s, peak_roll_deg, peak_beta_deg}; ``points``: arrays
    along the branch (alpha_deg, period_s, max_beta_deg, max_roll_deg (mesh maxima), stable);
    ``end``: last point; ``wall_s``: wall time of the AUTO processes (both runs);
    ``compile_s``: compile time (0.0 when the cached executable was used); ``settings``.
    """
    exe, compile_s = build_executable()
    ndim = _model_ndim(model)
    hopf, f8, wall_h = run_hopf(model, omega, delta, eps, ntst, ncol, tol)
    c = _base_constants(ndim, ntst, ncol, tol)
    c.update(
        IPS=2,
        IRS=hopf["label"],
        ICP=[1, 11, 21],
        ILP=1,
        ISP=2,
        DS=0.0005,
        DSMIN=1e-8,
        DSMAX=dsmax,
        NMX=nmx,
        PAR={2: omega, 3: delta, 4: eps},
        UZSTOP={1: [12.0 * DEG2RAD, alpha_max_deg * DEG2RAD]},
    )
    r = _run_exe(exe, c, fort3=f8)
    rows = parse_fort7(r["fort7"])
    sols, types = parse_fort8(r["fort8"]), labelled_types(r["stdout"])
    pts = {"alpha_deg": [], "period_s": [], "max_beta_deg": [], "max_roll_deg": [], "stable": []}
    for row in rows:
        cc = row["cols"]
        pts["alpha_deg"].append(cc["PAR(1)"] * RAD2DEG)
        pts["period_s"].append(cc.get("PAR(11)", np.nan))
        pts["max_beta_deg"].append(cc.get("MAX U(1)", np.nan) * RAD2DEG)
        pts["max_roll_deg"].append(cc.get("MAX U(2)", np.nan) * RAD2DEG)
        pts["stable"].append(row["stable"])
    pts = {k: np.asarray(v) for k, v in pts.items()}
    res = {
        "model": model,
        "omega": omega,
        "delta": delta,
        "eps": eps,
        "hopf": {k: hopf[k] for k in ("alpha_deg", "frequency_rad_s")},
        "folds": _special(sols, types, "LP"),
        "period_doubling": _special(sols, types, "PD"),
        "torus": _special(sols, types, "TR"),
        "user_points": _special(sols, types, "UZ"),
        "points": pts,
        "end": types.get(max(sols)) if sols else None,
        "wall_s": wall_h + r["wall_s"],
        "compile_s": compile_s,
        "settings": {"NTST": ntst, "NCOL": ncol, "IAD": 3, **(tol or TOLERANCES), "DSMAX": dsmax, "NMX": nmx},
    }
    if keep_fort8:
        res["_fort8"] = r["fort8"]
        res["_types"] = types
    return res


def run_auto_cycle_at(
    model="basic", alpha_deg=14.3, omega=4.8, delta=0.2, eps=1.0, ntst=DEFAULT_NTST, ncol=DEFAULT_NCOL
):
    """The cycle at one alpha on the branch from the Hopf point (UZ label at ``alpha_deg``);
    for the basic model this is the stable wing-rock cycle."""
    exe, _ = build_executable()
    ndim = _model_ndim(model)
    hopf, f8, _ = run_hopf(model, omega, delta, eps, ntst, ncol)
    c = _base_constants(ndim, ntst, ncol)
    c.update(
        IPS=2,
        IRS=hopf["label"],
        ICP=[1, 11, 21],
        ILP=1,
        ISP=2,
        DS=0.0005,
        DSMIN=1e-8,
        DSMAX=0.01,
        NMX=3000,
        PAR={2: omega, 3: delta, 4: eps},
        UZR={1: alpha_deg * DEG2RAD},
        UZSTOP={1: [12.0 * DEG2RAD, 16.5 * DEG2RAD]},
    )
    r = _run_exe(exe, c, fort3=f8)
    sols, types = parse_fort8(r["fort8"]), labelled_types(r["stdout"])
    rows = {row["lab"]: row for row in parse_fort7(r["fort7"]) if row["lab"]}
    out = []
    for d in _special(sols, types, "UZ"):
        if abs(d["alpha_deg"] - alpha_deg) < 1e-6:
            d["stable"] = rows[d["label"]]["stable"]
            d["frequency_rad_s"] = 2 * math.pi / d["period_s"]
            out.append(d)
    return out


def run_auto_sweep(omegas, delta=0.2, eps=1.0, **kw):
    """One AUTO branch after another (sequential, as a user would run them).
    Returns (list of results, total wall seconds of the loop, AUTO processes + parsing)."""
    t0 = time.perf_counter()
    results = [run_auto_branch("augmented", float(w), delta, eps, **kw) for w in omegas]
    return results, time.perf_counter() - t0


def run_auto_hopf_line(omega_min=3.5, omega_max=6.5, delta=0.2, eps=1.0):
    """Hopf line continued in (alpha, omega) (IPS=1, ISW=2) from the nominal HB, both
    directions; returns the GH (Bautin) points {alpha_deg, omega} and wall_s."""
    exe, _ = build_executable()
    hopf, f8, wall = run_hopf("augmented", 4.8, delta, eps)
    ghs = []
    for ds in (0.002, -0.002):
        c = _base_constants(6, DEFAULT_NTST, DEFAULT_NCOL)
        c.update(
            IPS=1,
            IRS=hopf["label"],
            ISW=2,
            ICP=[1, 2, 11],
            ISP=2,
            ILP=1,
            DS=ds,
            DSMIN=1e-8,
            DSMAX=0.01,
            NMX=2000,
            PAR={3: delta, 4: eps},
            UZSTOP={2: [omega_min, omega_max]},
        )
        r = _run_exe(exe, c, fort3=f8)
        wall += r["wall_s"]
        sols, types = parse_fort8(r["fort8"]), labelled_types(r["stdout"])
        for lab in sorted(sols):
            if types.get(lab) == "GH":
                p = sols[lab]["par"]
                ghs.append({"alpha_deg": p[0] * RAD2DEG, "omega": p[1]})
    # the two directions may both report the same GH if started on one
    uniq = []
    for g in sorted(ghs, key=lambda g: g["omega"]):
        if not uniq or abs(uniq[-1]["omega"] - g["omega"]) > 1e-6:
            uniq.append(g)
    return {"gh": uniq, "wall_s": wall}


def run_auto_fold_curve(
    omega_max=6.5,
    omega_min=3.5,
    delta=0.2,
    eps=1.0,
    ntst=DEFAULT_NTST,
    ncol=DEFAULT_NCOL,
    start_omega=4.8,
    amp_stop_deg=0.05,
) -> dict:
    """Two-parameter continuation of the folds of cycles in (alpha, omega) with AUTO
    (IPS=2, ISW=2 from each LP label of the branch at ``start_omega``; ICP alpha, omega,
    period), in both directions, up to ``omega_max`` and down to where a fold curve meets
    the Hopf line (a Bautin point: cycle amplitude -> 0; AUTO's collocation problem becomes
    singular there, so the run ends with MX or at a tiny amplitude, and the end point is
    reported together with the GH points from the Hopf-line continuation).

    **Returns** {"curves": [{"start_label", "direction", "alpha_deg", "omega", "period_s",
    "max_roll_deg", "end_type"}], "ends": [...], "gh": [...], "wall_s"}.
    """
    exe, _ = build_executable()
    br = run_auto_branch("augmented", start_omega, delta, eps, ntst=ntst, ncol=ncol, keep_fort8=True)
    wall = br["wall_s"]
    f8 = br["_fort8"]
    blocks = _fort8_blocks(f8)
    hl = run_auto_hopf_line(omega_min, omega_max, delta, eps)
    hl_alpha = br["hopf"]["alpha_deg"]
    wall += hl["wall_s"]
    curves, ends = [], []
    for lp in br["folds"]:
        for ds in (0.002, -0.002):
            c = _base_constants(6, ntst, ncol)
            c.update(
                IPS=2,
                IRS=lp["label"],
                ISW=2,
                ICP=[1, 2, 11, 21],
                ILP=1,
                ISP=2,
                DS=ds,
                DSMIN=1e-8,
                DSMAX=0.02,
                NMX=3000,
                NPR=100000,
                PAR={3: delta, 4: eps},
                # the aerodynamic data are valid for alpha < 20 deg only
                UZSTOP={2: [omega_min, omega_max], 1: [12.0 * DEG2RAD, 20 * DEG2RAD]},
            )
            try:
                # AUTO-07p does fold-of-cycles continuation in two runs: from the LP
                # label it first generates the extended system's starting data (null
                # vector; 5 steps at fixed omega, ends with an EP label), then the
                # continuation proper restarts from that EP label with ISW=2 again.
                r0 = _run_exe(exe, c, fort3=blocks[lp["label"]])
                wall += r0["wall_s"]
                s0 = _fort8_blocks(r0["fort8"])
                c1 = dict(c, IRS=max(s0))
                r = _run_exe(exe, c1, fort3=s0[max(s0)])
            except AutoRunError as e:  # keep going: report what we have
                curves.append({"start_label": lp["label"], "direction": np.sign(ds), "error": str(e)[:500]})
                continue
            wall += r["wall_s"]
            rows = parse_fort7(r["fort7"])
            types = labelled_types(r["stdout"])
            a = np.array([row["cols"]["PAR(1)"] * RAD2DEG for row in rows])
            w = np.array([row["cols"]["PAR(2)"] for row in rows])
            T = np.array([row["cols"].get("PAR(11)", np.nan) for row in rows])
            amp = np.array([row["cols"].get("MAX U(2)", np.nan) * RAD2DEG for row in rows])
            # points where the amplitude has collapsed belong to the Bautin end; cut there
            small = np.nonzero(amp < amp_stop_deg)[0]
            cut = small[0] + 1 if small.size else len(a)
            last_lab = max((row["lab"] for row in rows if row["lab"]), default=None)
            end_type = types.get(last_lab, "?") if last_lab else "?"
            if small.size:
                end_type = f"amplitude->0 (Bautin), AUTO end {end_type}"
            elif len(a) and abs(a[-1] - hl_alpha) < 1e-3 and hl["gh"]:
                g = min(hl["gh"], key=lambda g: abs(g["omega"] - w[-1]))
                end_type = (
                    f"at the Hopf line next to GH omega={g['omega']:.6f} "
                    f"(d omega={w[-1] - g['omega']:.1e}), AUTO end {end_type}"
                )
            curve = {
                "start_label": lp["label"],
                "start_alpha_deg": lp["alpha_deg"],
                "direction": int(np.sign(ds)),
                "alpha_deg": a[:cut],
                "omega": w[:cut],
                "period_s": T[:cut],
                "max_roll_deg": amp[:cut],
                "end_type": end_type,
                "special": [
                    (types[row["lab"]], row["cols"]["PAR(1)"] * RAD2DEG, row["cols"]["PAR(2)"])
                    for row in rows
                    if row["lab"] and types.get(row["lab"]) not in (None, "EP")
                ],
                "wall_s": r["wall_s"],
            }
            curves.append(curve)
            if cut:
                ends.append(
                    {
                        "alpha_deg": float(a[cut - 1]),
                        "omega": float(w[cut - 1]),
                        "max_roll_deg": float(amp[cut - 1]),
                        "end_type": end_type,
                    }
                )
    return {
        "curves": curves,
        "ends": ends,
        "gh": hl["gh"],
        "wall_s": wall,
        "start_branch": {k: br[k] for k in ("hopf", "folds")},
    }


# ----------------------------------------------------------------------------------------
# Script: the reference table
# ----------------------------------------------------------------------------------------


def _fmt_sp(d):
    s = f"alpha={d['alpha_deg']:.9f} deg  T={d['period_s']:.9f} s"
    if "peak_roll_deg" in d:
        s += f"  peak roll={d['peak_roll_deg']:.6f} deg  peak beta={d['peak_beta_deg']:.6f} deg"
    return s


def main(argv=None):
    if not auto_available():
        print(NOT_AVAILABLE_MESSAGE)
        return 0
    exe, cs = build_executable()
    print(f"AUTO-07p executable: {exe} (compile {cs:.2f} s)")
    print(f"settings: NTST={DEFAULT_NTST} NCOL={DEFAULT_NCOL} IAD=3 {TOLERANCES}\n")

    print("== basic (4-state) model ==")
    b = run_auto_branch("basic")
    print(
        f"Hopf: alpha={b['hopf']['alpha_deg']:.9f} deg  "
        f"omega_H={b['hopf']['frequency_rad_s']:.9f} rad/s   (AUTO {b['wall_s']:.3f} s)"
    )
    for name in ("folds", "period_doubling", "torus"):
        for d in b[name]:
            print(f"  {name}: {_fmt_sp(d)}")
    for d in run_auto_cycle_at("basic", 14.3):
        print(
            f"  cycle at 14.3 deg: T={d['period_s']:.9f} s  peak beta={d['peak_beta_deg']:.6f}"
            f" deg  peak roll={d['peak_roll_deg']:.6f} deg  stable={d['stable']}"
        )

    print("\n== augmented (6-state) model, delta=0.2, eps=1.0 ==")
    for w in (4.2, 4.5, 4.8, 5.04):
        r = run_auto_branch("augmented", w)
        print(
            f"omega={w}: Hopf alpha={r['hopf']['alpha_deg']:.9f} deg "
            f"omega_H={r['hopf']['frequency_rad_s']:.9f} rad/s; {len(r['folds'])} LP, "
            f"{len(r['period_doubling'])} PD, {len(r['torus'])} TR; end {r['end']}; "
            f"AUTO wall {r['wall_s']:.3f} s"
        )
        for name in ("folds", "period_doubling", "torus"):
            for d in r[name]:
                print(f"    {name[:4]}: {_fmt_sp(d)}")

    print("\n== self-convergence of the fold alpha (omega=4.8) ==")
    ref = run_auto_branch("augmented", 4.8, ntst=2 * DEFAULT_NTST)
    for ntst in (25, 50, DEFAULT_NTST):
        r = run_auto_branch("augmented", 4.8, ntst=ntst)
        diffs = [abs(a["alpha_deg"] - c["alpha_deg"]) for a, c in zip(r["folds"], ref["folds"])]
        dT = [abs(a["period_s"] - c["period_s"]) for a, c in zip(r["folds"], ref["folds"])]
        print(
            f"  NTST={ntst:4d} vs {2 * DEFAULT_NTST}: |d alpha_LP| = "
            + ", ".join(f"{x:.2e}" for x in diffs)
            + " deg;  |d T_LP| = "
            + ", ".join(f"{x:.2e}" for x in dT)
            + f" s   (wall {r['wall_s']:.3f} s)"
        )
    tight = run_auto_branch("augmented", 4.8, tol=dict(EPSL=1e-12, EPSU=1e-12, EPSS=1e-10))
    diffs = [abs(a["alpha_deg"] - c["alpha_deg"]) for a, c in zip(tight["folds"], ref["folds"])]
    print(
        f"  NTST={DEFAULT_NTST}, EPSL=EPSU=1e-12, EPSS=1e-10 vs NTST={2 * DEFAULT_NTST}: |d alpha_LP| = "
        + ", ".join(f"{x:.2e}" for x in diffs)
        + " deg"
    )

    print("\n== sweep, 64 omegas in [4.2, 5.2] ==")
    res, wall = run_auto_sweep(np.linspace(4.2, 5.2, 64))
    nf = [len(r["folds"]) for r in res]
    print(
        f"  total {wall:.2f} s ({sum(r['wall_s'] for r in res):.2f} s inside AUTO), "
        f"{wall / 64 * 1e3:.1f} ms per branch; fold counts: {nf}"
    )

    print("\n== fold-of-cycles curve in (alpha, omega) ==")
    fc = run_auto_fold_curve()
    for c in fc["curves"]:
        if "error" in c:
            print(f"  from LP{c['start_label']} dir {c['direction']}: AUTO error")
            continue
        print(
            f"  from LP{c['start_label']} (alpha={c['start_alpha_deg']:.6f}) dir "
            f"{c['direction']:+d}: {len(c['omega'])} points, omega "
            f"{c['omega'].min():.4f}..{c['omega'].max():.4f}, alpha "
            f"{c['alpha_deg'].min():.4f}..{c['alpha_deg'].max():.4f} deg, "
            f"end: {c['end_type']} at alpha={c['alpha_deg'][-1]:.6f} omega="
            f"{c['omega'][-1]:.6f} (roll {c['max_roll_deg'][-1]:.3g} deg); {c['special']}"
        )
    for g in fc["gh"]:
        print(f"  GH (Bautin) on the Hopf line: alpha={g['alpha_deg']:.9f} deg omega={g['omega']:.9f}")
    print(f"  fold curve wall (AUTO processes): {fc['wall_s']:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
