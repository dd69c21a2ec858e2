"""wingrock-jax beside AUTO-07p on the textbook zoo (``benchmarks/auto_zoo.py``), in one run.

For every system: AUTO-07p's Hopf points and the special points of their cycles (LP, PD, TR)
against wingrock-jax by the path a user takes, ``wingrock continue --switch 0``: the generic
pipeline (:func:`wingrock_jax.field_sweep`: the equilibrium continued over the
range, its Hopf points, the cycles from each, with its defaults: the integral phase condition,
64 Dopri8 steps refined where a branch loses accuracy), then each Hopf point's cycles continued
again by :func:`wingrock_jax.field_switching.switched_cycles` (single shooting while it is well
conditioned, then multiple shooting re-partitioned as the cycles grow more unstable, the
resolution doubled wherever a point's error estimate asks for it). Points are matched by type
within ``TOL`` in the parameter; what either finds that the other does not is listed, and where
each branch of cycles ended (with the parameter its period grows without bound towards, where it
does: :func:`infinite_period_limit`). A branch that ends on the period bound has a homoclinic
end: ours is its last point, AUTO's the LP it labels at the parameter of its own period bound
(:func:`auto_points`). ``System.max_points`` is the point budget per branch (per stage of
``continue_cycles``). Times: AUTO's processes; wingrock-jax's first call (tracing and compiling
included) and a second call of the same programs, in this process.

``python benchmarks/peers.py [NAME ...]`` prints a table per system and a summary line;
``--switching`` runs the branch-switching comparison, ``--literature`` the systems from the
literature (``auto_zoo.LITERATURE``) through the ``wingrock continue`` command, cold and warm,
with a finer AUTO-07p run as the third method wherever the two disagree, and writes
``benchmarks/results/peers_literature.json`` and ``.md`` (sections at the end of this file).
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import auto_runner as ar  # noqa: E402
import auto_zoo  # noqa: E402
import record  # noqa: E402

import wingrock_jax  # noqa: E402,F401  (switches float64 on before auto_zoo builds its fields)
from wingrock_jax import field_pipeline, field_sweep  # noqa: E402
from wingrock_jax._field_sweep import cycle_options  # noqa: E402
from wingrock_jax.cycle_branches import PERIOD_BOUND  # noqa: E402
from wingrock_jax.field_switching import switched_cycles  # noqa: E402

TOL = 1e-7  # parameter agreement required of every special point
KINDS = {"LP": "fold", "PD": "period_doubling", "TR": "torus", "BP": "branch_point"}
HOMOCLINIC = "homoclinic_end"  # a branch of cycles ending on the period bound, its parameter converged


def start_state(system: auto_zoo.System) -> list[float]:
    """The equilibrium at the start of the range, from the Fortran expressions of ``x0``."""
    names = {k: float(v) for k, v in system.params.items()}
    functions = {"SQRT": math.sqrt, "EXP": math.exp}
    return [float(eval(e.replace("d0", ""), functions, names)) for e in system.x0]


def run_wingrock(system: auto_zoo.System) -> tuple[dict, float, float]:
    """(result, first-call s, second-call s): Hopf points and special points of their cycles, by
    the path of ``wingrock continue --switch 0``: the pipeline's batch (equilibria, Hopf points,
    cycles by single shooting), then each Hopf point's cycles again by
    :func:`~wingrock_jax.cycle_branches.continue_cycles` (multiple shooting where they grow too
    unstable, the resolution raised where they need it; ``switched_cycles`` at depth 0)."""
    lo, hi = system.range
    steps = {} if system.max_step is None else {"ds_max": system.max_step}
    pipeline = field_pipeline(
        system.field,
        system.ndim,
        system.parameter,
        lo,
        hi,
        options=cycle_options(lo, hi, max_points=system.max_points, **steps),
    )
    max_period = system.max_period or math.inf
    x0 = start_state(system)
    times = []
    for _ in range(2):
        t0 = time.perf_counter()
        (member,) = field_sweep(pipeline, [dict(system.params)], x0, max_period=max_period)
        trees = switched_cycles(pipeline, member, depth=0, max_period=max_period)
        times.append(time.perf_counter() - t0)
    cycles = []
    for tree in trees:
        branch = tree[0].branch if tree else None
        found = (
            []
            if branch is None
            else [
                {"type": sp.kind, "param": float(sp.lam), "period": float(sp.period), "status": sp.status}
                for sp in branch.special_points
                if sp.kind in KINDS.values()
            ]
        )
        end = None
        if branch is not None:
            end = branch_end(branch.lam, branch.period, float(np.abs(branch.multipliers[:, 1:]).max()))
        cycles.append(
            cycle_record(found, None if branch is None else branch.termination, end)
            | {
                "shooting": [] if branch is None else branch.metadata["shooting"],
                "unconfirmed": [] if branch is None else branch.metadata["unconfirmed"],
            }
        )
    hopf = [{"param": float(h.lam), "period": 2 * math.pi / float(h.frequency)} for h in member.hopf]
    return {"hopf": hopf, "cycles": cycles}, times[0], times[1]


def auto_points(system: auto_zoo.System, points: list[dict]) -> list[dict]:
    """AUTO-07p's special points of one branch of cycles in our kinds. Where the branch ends on
    the period bound, that end is the homoclinic one (``HOMOCLINIC``), and an LP at its
    parameter (within ``TOL``: the parameter constant to AUTO's digits while the period grows,
    its last digits turning over) is that end, not a fold: it is reported as the end."""
    bound = [
        p
        for p in points
        if p["type"] == "UZ" and system.max_period and abs(p["period"] - system.max_period) <= 1e-6 * system.max_period
    ]
    out = []
    for p in points:
        if p["type"] == "LP" and any(abs(p["param"] - b["param"]) <= TOL for b in bound):
            out.append(p | {"type": HOMOCLINIC, "auto_label": "LP"})
        elif p["type"] in KINDS:
            out.append(p | {"type": KINDS[p["type"]]})
    if bound and not any(p["type"] == HOMOCLINIC for p in out):
        out.append(bound[-1] | {"type": HOMOCLINIC, "auto_label": "UZ"})
    return out


def cycle_record(found: list[dict], termination: str | None, end: dict | None) -> dict:
    """One branch of cycles as :func:`compare` takes it: ``{"points", "inaccurate",
    "termination", "end"}``. A point flagged "inaccurate" (its bracket's accuracy estimates above
    tolerance) makes no claim: listed apart, not matched. A branch that ended on the period bound
    claims a homoclinic end (``HOMOCLINIC``) at its last point."""
    points = [p for p in found if p["status"] != "inaccurate"]
    if termination == PERIOD_BOUND and end is not None:
        points.append({"type": HOMOCLINIC, "param": end["param"], "period": end["period"], "status": PERIOD_BOUND})
    return {
        "points": points,
        "inaccurate": [p for p in found if p["status"] == "inaccurate"],
        "termination": termination,
        "end": end,
    }


def branch_end(lam, period, max_multiplier: float) -> dict:
    """Where a cycle branch ended, from its parameters and periods (arrays along the branch):
    ``{"param", "period", "max_multiplier", "limit"}``, ``limit`` the parameter its period grows
    without bound towards (:func:`infinite_period_limit`), or None."""
    lam, period = np.asarray(lam, dtype=float), np.asarray(period, dtype=float)
    return {
        "param": float(lam[-1]),
        "period": float(period[-1]),
        "max_multiplier": max_multiplier,
        "limit": infinite_period_limit(period, lam),
    }


def infinite_period_limit(period, lam, kappas=np.geomspace(0.05, 50.0, 2000)):
    """The parameter a branch approaches as its period grows without bound, from its own points:
    near a homoclinic orbit to a saddle, λ − λ_h ≈ C·exp(−κ T) (κ the saddle's leading stable
    eigenvalue; Shil'nikov), fitted by least squares in (λ_h, C) on a grid of κ to the points
    past the middle of the branch's period range; an independent check of a homoclinic end
    found by a period bound. ``{"param", "kappa", "spread"}`` (``spread``: the change of
    λ_h when only the last quarter of that range is fitted), or None where the period did not
    grow to at least 3 times its start.
    """
    if len(period) < 8 or not period.max() > 3 * period[0]:
        return None

    def fit(t_min):
        keep = period >= t_min
        t, y = period[keep], lam[keep]
        best = None
        for kappa in kappas:
            a = np.column_stack([np.ones_like(t), np.exp(-kappa * (t - t[0]))])
            coef, res, *_ = np.linalg.lstsq(a, y, rcond=None)
            r = float(np.sum((a @ coef - y) ** 2))
            if best is None or r < best[0]:
                best = (r, float(coef[0]), float(kappa))
        return best[1], best[2]

    lo, hi = float(period[0]), float(period.max())
    lam_h, kappa = fit(lo + 0.5 * (hi - lo))
    lam_q, _ = fit(lo + 0.75 * (hi - lo))
    return {"param": lam_h, "kappa": kappa, "spread": abs(lam_q - lam_h)}


def compare(system: auto_zoo.System, auto: dict, ours: dict) -> dict:
    """Matched, missed (AUTO only) and extra (wingrock-jax only) points, and the worst |Δparam|."""
    pairs = [("hopf", a, o) for a, o in _pair(auto["hopf"], ours["hopf"])]
    extra = [o | {"type": "hopf"} for o in ours["hopf"] if not any(o is q for _, _, q in pairs)]
    for k, a_hopf in enumerate(auto["hopf"]):
        j = _nearest(a_hopf, ours["hopf"])
        a_points = auto_points(system, auto["cycles"][k])
        o_points = ours["cycles"][j]["points"] if j is not None else []
        found = [(p["type"], p, q) for p, q in _pair(a_points, o_points, typed=True)]
        extra += [q | {"branch": k} for q in o_points if not any(q is o for _, _, o in found)]
        pairs += found
    matched = [(kind, a, o) for kind, a, o in pairs if o is not None]
    missed = [a | {"type": kind} for kind, a, o in pairs if o is None]
    worst = max((abs(a["param"] - o["param"]) for _, a, o in matched), default=0.0)
    return {"matched": matched, "missed": missed, "extra": extra, "worst": worst}


def _nearest(point, candidates):
    if not candidates:
        return None
    return min(range(len(candidates)), key=lambda i: abs(candidates[i]["param"] - point["param"]))


def _pair(a_points, o_points, typed=False):
    """Each AUTO point with the nearest unused wingrock-jax point of its type within 1e-3, or None."""
    used, out = set(), []
    for a in a_points:
        best = None
        for i, o in enumerate(o_points):
            if i in used or (typed and o["type"] != a["type"]) or abs(o["param"] - a["param"]) > 1e-3:
                continue
            if best is None or abs(o["param"] - a["param"]) < abs(o_points[best]["param"] - a["param"]):
                best = i
        if best is not None:
            used.add(best)
        out.append((a, None if best is None else o_points[best]))
    return out


def print_comparison(system: auto_zoo.System, auto: dict, ours: dict, result: dict, ok: bool) -> None:
    """The table of one system: matched points with their differences, what either side alone
    found, and where each branch of cycles ended."""
    print(
        f"\n{system.name} ({system.parameter} in {system.range}): "
        f"{'agrees' if ok else 'DISAGREES'} with AUTO-07p; worst |d{system.parameter}| = {result['worst']:.1e}"
    )
    for kind, a, o in result["matched"]:
        print(
            f"  {kind:16s} AUTO {a['param']:.10f}  wingrock {o['param']:.10f}  "
            f"d = {o['param'] - a['param']:+.1e}  {o.get('status', '')}"
            + (f" (AUTO labels it {a['auto_label']}, at period {a['period']:.2f})" if "auto_label" in a else "")
        )
    for a in result["missed"]:
        print(f"  {a['type']:16s} AUTO {a['param']:.10f}  not found by wingrock-jax")
    for o in result["extra"]:
        print(f"  {o['type']:16s} wingrock {o['param']:.10f} ({o.get('status', '')}): not found by AUTO-07p")
    for k, c in enumerate(ours["cycles"]):
        stages = " + ".join(f"{st['method']}({st['segments']})" for st in c.get("shooting", ()))
        print(
            f"  cycles from Hopf point {k}: {c['termination']} (stages {stages}; "
            f"{len(c['unconfirmed'])} unconfirmed brackets)"
        )
        for p in c["inaccurate"]:
            print(
                f"    {p['type']} at {system.parameter} = {p['param']:.10f}, period {p['period']:.4f}: flagged "
                f"inaccurate (not a claim; not matched)"
            )
        end = c["end"]
        if end is not None:
            print(
                f"    last point {system.parameter} = {end['param']:.10f}, period {end['period']:.6f}, "
                f"max |mu| {end['max_multiplier']:.1e}"
            )
        if end is not None and end["limit"] is not None:
            lim = end["limit"]
            a_end = [p["param"] for p in auto["cycles"][k] if p["type"] == "UZ"] if k < len(auto["cycles"]) else []
            versus = f"; AUTO's period bound at {a_end[-1]:.10f}" if a_end else ""
            print(
                f"    period growing without bound towards {system.parameter} = {lim['param']:.10f} "
                f"(fit of exp(-{lim['kappa']:.3f} T), last-quarter spread {lim['spread']:.1e}){versus}"
            )


def main(argv=None) -> int:
    names = set(argv if argv is not None else sys.argv[1:])
    if not ar.auto_available():
        print(ar.NOT_AVAILABLE_MESSAGE)
        return 0
    agree = 0
    systems = [s for s in auto_zoo.SYSTEMS if not names or s.name in names]
    for system in systems:
        auto = auto_zoo.run_system(system)
        ours, first, second = run_wingrock(system)
        result = compare(system, auto, ours)
        ok = not result["missed"] and not result["extra"] and result["worst"] <= TOL
        agree += ok
        print_comparison(system, auto, ours, result, ok)
        print(
            f"  AUTO-07p {auto['wall_s']:.3f} s | wingrock-jax first call {first:.2f} s, "
            f"second {second:.3f} s ({auto['wall_s'] / second:.1f}x AUTO's speed)"
        )
    print(f"\n{agree} of {len(systems)} systems agree with AUTO-07p within {TOL:g} in every special point")
    return 0


# Unstable cycles and branch switching: the cycles of every Hopf point continued with the switch
# to multiple shooting (``wingrock_jax.field_switching.switched_cycles``), and the branches
# leaving their branch points and period doublings, against AUTO-07p's ISW=-1 restarts
# (``auto_zoo.run_switching``). ``python benchmarks/peers.py --switching [NAME ...]``.
SWITCH_KINDS = {"BP": "branch_point", "LP": "fold", "PD": "period_doubling", "TR": "torus"}
SWITCHING = (
    ("unstable_bautin", 0, ("BP", "PD")),
    ("symmetric_pitchfork", 1, ("BP", "PD")),
    ("rossler", 3, ("PD",)),
)  # (system, depth, kinds switched at)


def run_switched(system: auto_zoo.System, depth: int, kinds) -> tuple[list, float, dict]:
    """(branches as ``[{"parent", "origin", "points", "shooting", "termination"}]``, seconds,
    the single-shooting batch's own special points and end) for one system."""
    lo, hi = system.range
    pipeline = field_pipeline(system.field, system.ndim, system.parameter, lo, hi)
    t0 = time.perf_counter()
    (member,) = field_sweep(pipeline, [dict(system.params)], start_state(system))
    trees = switched_cycles(pipeline, member, depth=depth, kinds=tuple(SWITCH_KINDS[k] for k in kinds))
    seconds = time.perf_counter() - t0
    single = [
        {
            "points": [(sp.kind, float(sp.lam)) for sp in b.special_points],
            "termination": b.termination,
            "last": float(b.lam[-1]),
            "max_multiplier": float(abs(b.multipliers[:, 1:]).max()),
        }
        for b in member.branches
        if b is not None
    ]
    out = []
    for tree in trees:
        base = len(out)
        for cycle in tree:
            b = cycle.branch
            parent = b.metadata.get("parent")
            out.append(
                {
                    "parent": None if parent is None else base + parent,
                    "origin": b.metadata.get("origin"),
                    "points": [
                        {"type": sp.kind, "param": float(sp.lam), "period": float(sp.period), "status": sp.status}
                        for sp in b.special_points
                    ],
                    "shooting": [(r["method"], r["segments"]) for r in b.metadata["shooting"]],
                    "max_multiplier": float(abs(b.multipliers[:, 1:]).max()),
                    "termination": b.termination,
                }
            )
    return out, seconds, single


def compare_switched(auto_branches: list, ours: list) -> dict:
    """Every special point of every AUTO branch against ours (by type, nearest within 1e-3)."""
    a_points = [
        p | {"type": SWITCH_KINDS[p["type"]]} for b in auto_branches for p in b["points"] if p["type"] in SWITCH_KINDS
    ]
    o_points = [p for b in ours for p in b["points"]]
    pairs = _pair(a_points, o_points, typed=True)
    matched = [(a["type"], a, o) for a, o in pairs if o is not None]
    missed = [a for a, o in pairs if o is None]
    extra = [o for o in o_points if not any(o is q for _, q in pairs)]
    worst = max((abs(a["param"] - o["param"]) for _, a, o in matched), default=0.0)
    return {"matched": matched, "missed": missed, "extra": extra, "worst": worst}


def main_switching(names) -> int:
    if not ar.auto_available():
        print(ar.NOT_AVAILABLE_MESSAGE)
        return 0
    systems = {s.name: s for s in (*auto_zoo.SYSTEMS, *auto_zoo.UNSTABLE_SYSTEMS)}
    agree, runs = 0, [r for r in SWITCHING if not names or r[0] in names]
    for name, depth, kinds in runs:
        system = systems[name]
        auto = auto_zoo.run_switching(system, depth=depth, kinds=kinds)
        ours, seconds, single = run_switched(system, depth, kinds)
        result = compare_switched(auto["branches"], ours)
        ok = not result["missed"] and not result["extra"] and result["worst"] <= TOL
        agree += ok
        print(
            f"\n{name} ({system.parameter} in {system.range}, switching at {'/'.join(kinds)} to depth {depth}): "
            f"{'agrees' if ok else 'DISAGREES'} with AUTO-07p; worst |d{system.parameter}| = {result['worst']:.1e}"
        )
        print(f"  AUTO-07p {auto['wall_s']:.3f} s | wingrock-jax {seconds:.1f} s (first call, compiling included)")
        for kind, a, o in result["matched"]:
            print(
                f"  {kind:16s} AUTO {a['param']:.10f}  wingrock {o['param']:.10f}  d = {o['param'] - a['param']:+.1e}"
                f"  period {o['period']:.6f}  {o['status']}"
            )
        for a in result["missed"]:
            print(f"  {a['type']:16s} AUTO {a['param']:.10f}  not found by wingrock-jax")
        for o in result["extra"]:
            print(f"  {o['type']:16s} wingrock {o['param']:.10f} ({o['status']}): not found by AUTO-07p")
        for k, b in enumerate(ours):
            came = (
                ""
                if b["parent"] is None
                else f" from branch {b['parent']}'s {b['origin']['type']} at {b['origin']['param']:.8f}"
            )
            print(
                f"  branch {k}{came}: shooting {b['shooting']}, max |mu| {b['max_multiplier']:.1e}, {b['termination']}"
            )
        for b in single:
            print(
                f"  single shooting alone (the batch program): {b['points']}, {b['termination']} at "
                f"{system.parameter} = {b['last']:.6f}, max |mu| {b['max_multiplier']:.1e}"
            )
        pds = sorted(o["param"] for _, _, o in result["matched"] if o["type"] == "period_doubling")
        if len(pds) >= 3:
            ratios = [(pds[i + 1] - pds[i]) / (pds[i + 2] - pds[i + 1]) for i in range(len(pds) - 2)]
            a_pds = sorted(a["param"] for _, a, _ in result["matched"] if a["type"] == "period_doubling")
            a_ratios = [(a_pds[i + 1] - a_pds[i]) / (a_pds[i + 2] - a_pds[i + 1]) for i in range(len(a_pds) - 2)]
            print(
                "  Feigenbaum ratios (4.669...): wingrock "
                + ", ".join(f"{r:.4f}" for r in ratios)
                + " | AUTO "
                + ", ".join(f"{r:.4f}" for r in a_ratios)
            )
    print(f"\n{agree} of {len(runs)} switching runs agree with AUTO-07p within {TOL:g} in every special point")
    return 0


# Systems from the literature (``auto_zoo.LITERATURE``, their fields the user file
# ``benchmarks/peer_fields.py``) through the command a user runs, ``wingrock continue
# FILE.py:FUNC`` with its defaults (``--max-period`` where the system has one), each as a fresh
# process: cold (an empty compilation cache) and warm (a second process on the cache the first
# filled). AUTO-07p cold is gfortran's build of the equation file plus its runs; warm, its runs.
# Where the two disagree (a point one side alone reports, or a parameter apart by more than
# ``TOL``), AUTO-07p again at a finer discretisation (:func:`fine_system`: NTST doubled, DSMAX / 4) is the
# third method. ``python benchmarks/peers.py --literature [NAME ...]`` prints the tables and
# writes ``benchmarks/results/peers_literature.json`` and ``.md`` through ``record.write``.
FIELDS = HERE / "peer_fields.py"
RESULTS = HERE / "results"
CLI_TIMEOUT_S = 1800.0  # a cold run compiles for minutes on a loaded 2-core machine


def cli_command(system: auto_zoo.System, json_path: Path) -> list[str]:
    """``wingrock continue`` on ``system``'s field in ``peer_fields.py`` over its range, every
    other parameter by ``--param``, its start equilibrium by ``--x0``."""
    lo, hi = system.range
    command = [
        "wingrock",
        "continue",
        f"{FIELDS}:{system.field.__name__}",
        "--parameter",
        system.parameter,
        f"--range={lo!r}:{hi!r}",
    ]
    for name, value in system.params.items():
        if name != system.parameter:
            command += ["--param", f"{name}={float(value)!r}"]
    command.append("--x0=" + ",".join(repr(v) for v in start_state(system)))  # "=": a negative first value
    if system.max_period is not None:
        command += ["--max-period", repr(float(system.max_period))]
    return command + ["--json", str(json_path)]


def run_cli(system: auto_zoo.System, cache: Path) -> dict:
    """One fresh ``wingrock continue`` process on the compilation cache folder ``cache``:
    ``{"doc" (its JSON, or None), "seconds", "exit_code", "stderr" (the last lines)}``."""
    with tempfile.TemporaryDirectory(prefix="wr_peers_") as folder:
        out = Path(folder) / "result.json"
        env = dict(os.environ, WINGROCK_JAX_CACHE=str(cache))
        t0 = time.perf_counter()
        run = subprocess.run(cli_command(system, out), capture_output=True, text=True, env=env, timeout=CLI_TIMEOUT_S)
        seconds = time.perf_counter() - t0
        doc = json.loads(out.read_text()) if out.exists() else None
    return {"doc": doc, "seconds": seconds, "exit_code": run.returncode, "stderr": run.stderr[-2000:]}


def cli_result(doc: dict | None) -> dict:
    """``wingrock continue``'s JSON as :func:`compare` takes it (the form of :func:`run_wingrock`)."""
    if doc is None:
        return {"hopf": [], "cycles": []}
    cycles = []
    for branch in doc["periodic"]:
        found = [
            {"type": sp["kind"], "param": sp["param"], "period": sp["period"], "status": sp["status"]}
            for sp in branch["special_points"]
            if sp["kind"] in KINDS.values() and sp["param"] is not None
        ]
        rows = branch["points"]
        end = None
        if rows:
            largest = max((r["max_abs_multiplier"] or math.inf) for r in rows)  # null: not finite
            end = branch_end([r["param"] for r in rows], [r["period"] for r in rows], largest)
        cycles.append(cycle_record(found, branch["termination"], end) | {"unconfirmed": branch.get("unconfirmed", [])})
    hopf = [{"param": h["param"], "period": h["period"]} for h in doc["hopf"]]
    return {"hopf": hopf, "cycles": cycles}


def fine_system(system: auto_zoo.System) -> auto_zoo.System:
    """``system`` for AUTO-07p at the finer discretisation of the third method."""
    return dataclasses.replace(system, ntst=2 * system.ntst, dsmax=system.dsmax / 4, nmx=4 * system.nmx)


def third_method(system: auto_zoo.System, result: dict, fine: dict) -> list[dict]:
    """Each disagreement of ``result`` (missed, extra, or matched but apart by more than
    ``TOL``) against the finer AUTO-07p run ``fine``: ``{"type", "param", "reported_by",
    "fine_param" (the nearest point of its type there, within 1e-3, or None), "verdict", "real"
    (for a point of ours alone, whether long-time integration shows its crossing; else None)}``."""
    fine_points = [{"type": "hopf", **h} for h in fine["hopf"]] + [
        p for k in range(len(fine["hopf"])) for p in auto_points(system, fine["cycles"][k])
    ]

    def nearest(point):
        same = [q for q in fine_points if q["type"] == point["type"] and abs(q["param"] - point["param"]) <= 1e-3]
        return min(same, key=lambda q: abs(q["param"] - point["param"]), default=None)

    out = []
    cases = [(a, "AUTO-07p") for a in result["missed"]] + [(o, "wingrock-jax") for o in result["extra"]]
    cases += [(o, "both, apart") for _, a, o in result["matched"] if abs(o["param"] - a["param"]) > TOL]
    for point, side in cases:
        q = nearest(point)
        if q is None:
            verdict = "absent from the finer AUTO-07p run"
        elif abs(q["param"] - point["param"]) <= TOL:
            verdict = "confirmed by the finer AUTO-07p run"
        else:
            verdict = f"the finer AUTO-07p run has it {q['param'] - point['param']:+.1e} away"
        real = None
        if q is None and "branch" in point:  # a point of ours alone: its multipliers decide
            extra, real = integration_verdict(system, point, point["branch"])
            verdict += f"; {extra}" if extra else ""
        out.append(
            {
                "type": point["type"],
                "param": point["param"],
                "reported_by": side,
                "fine_param": None if q is None else q["param"],
                "verdict": verdict,
                "real": real,
            }
        )
    # what the finer run finds and neither side reported
    reported = [(kind, a["param"]) for kind, a, _ in result["matched"]]
    reported += [(p["type"], p["param"]) for p in result["missed"] + result["extra"]]
    for q in fine_points:
        if q["type"] != "hopf" and not any(
            kind == q["type"] and abs(param - q["param"]) <= 1e-3 for kind, param in reported
        ):
            out.append(
                {
                    "type": q["type"],
                    "param": q["param"],
                    "reported_by": "neither",
                    "fine_param": q["param"],
                    "verdict": "found only by the finer AUTO-07p run",
                    "real": None,
                }
            )
    return out


def multipliers(system: auto_zoo.System, lam: float, x0, period: float) -> np.ndarray:
    """The nontrivial Floquet multipliers of the orbit through ``x0`` by long-time integration of
    the variational equations (SciPy DOP853, rtol 1e-12; the field's Jacobian by ``jax.jacfwd``):
    an integrator independent of both continuations. The trivial multiplier (nearest 1) is dropped."""
    import jax
    from scipy.integrate import solve_ivp

    params = dict(system.params, **{system.parameter: lam})
    n = system.ndim
    field = jax.jit(lambda x: system.field(x, params))
    jacobian = jax.jit(jax.jacfwd(lambda x: system.field(x, params)))

    def rhs(_, z):
        x, m = z[:n], z[n:].reshape(n, n)
        return np.concatenate([np.asarray(field(x)), (np.asarray(jacobian(x)) @ m).ravel()])

    z0 = np.concatenate([np.asarray(x0, dtype=float), np.eye(n).ravel()])
    out = solve_ivp(rhs, (0.0, period), z0, method="DOP853", rtol=1e-12, atol=1e-13)
    mu = np.linalg.eigvals(out.y[n:, -1].reshape(n, n))
    return np.delete(mu, np.argmin(np.abs(mu - 1)))


def _unstable_count(kind: str, mu: np.ndarray) -> int:
    """How many multipliers lie beyond the crossing ``kind`` is about: below −1 on the real line
    (period doubling), above +1 on it (fold, branch point), off it outside the unit circle (torus)."""
    real = np.abs(mu.imag) <= 1e-9 * np.maximum(1.0, np.abs(mu))
    if kind == "period_doubling":
        return int(np.sum(real & (mu.real < -1)))
    if kind == "torus":
        return int(np.sum(~real & (np.abs(mu) > 1)))
    return int(np.sum(real & (mu.real > 1)))


def integration_verdict(system: auto_zoo.System, point: dict, k: int) -> tuple[str | None, bool | None]:
    """Whether a special point of the cycles of Hopf point ``k`` is there, by long-time
    integration: AUTO-07p's own orbits at periods 0.1 % either side of the point's (the UZ labels
    nearest it in the parameter), their multipliers by :func:`multipliers`, and whether the
    crossing of ``point["type"]`` lies between them: ``(what it found, crossed)``; ``(None, None)``
    for a kind without a multiplier crossing, crossed None where there is no orbit to start from."""
    if point["type"] not in ("period_doubling", "torus", "fold", "branch_point"):
        return None, None
    delta = 1e-3 * point["period"]
    sides = (point["period"] - delta, point["period"] + delta)
    run = auto_zoo.run_system(system, periods=sides)
    labelled = [p for p in run["cycles"][k] if p["type"] == "UZ"] if k < len(run["cycles"]) else []
    found = []
    for t in sides:
        near = [p for p in labelled if abs(p["period"] - t) <= 1e-6 * t]
        if not near:
            return "long-time integration: AUTO-07p has no orbit either side of the point to start from", None
        found.append(min(near, key=lambda p: abs(p["param"] - point["param"])))
    mus = [multipliers(system, p["param"], p["x0"], p["period"]) for p in found]
    counts = [_unstable_count(point["type"], mu) for mu in mus]
    shown = "; ".join(
        f"T = {p['period']:.6g} ({system.parameter} = {p['param']:.10g}): "
        + ", ".join(f"{m:.4g}" if abs(m.imag) < 1e-9 else f"{m:.3g}" for m in mu)
        for p, mu in zip(found, mus)
    )
    crossed = counts[0] != counts[1]
    return (
        f"long-time integration: multipliers {shown}: the test {'crosses' if crossed else 'does not cross'} between them",
        crossed,
    )


def _json_point(p: dict) -> dict:
    return {k: p[k] for k in ("type", "param", "period", "status", "auto_label") if k in p}


def run_literature(system: auto_zoo.System) -> dict:
    """One literature system both ways, compared; its record kept in ``peers_literature.json``."""
    compile_s = auto_zoo.compile_seconds(system)
    auto = auto_zoo.run_system(system)
    auto_warm = auto_zoo.run_system(system)["wall_s"]
    with tempfile.TemporaryDirectory(prefix="wr_peers_cache_") as cache:
        cold = run_cli(system, Path(cache))
        warm = run_cli(system, Path(cache))
    ours = cli_result(cold["doc"])
    result = compare(system, auto, ours)
    fine = auto_zoo.run_system(fine_system(system))
    verdicts = third_method(system, result, fine)
    return {
        "system": system.name,
        "source": system.source,
        "parameter": system.parameter,
        "range": list(system.range),
        "params": dict(system.params),
        "max_period": system.max_period,
        "command": " ".join(cli_command(system, Path("OUT.json"))).replace(str(HERE.parent) + "/", ""),
        "auto_settings": {
            "NTST": system.ntst,
            "NCOL": 4,
            "DS": system.ds,
            "DSMAX": system.dsmax,
            **auto_zoo.TOLERANCES,
        },
        "worst": result["worst"],
        "matched": [{"type": kind, "auto": _json_point(a), "ours": _json_point(o)} for kind, a, o in result["matched"]],
        "missed": [_json_point(a) for a in result["missed"]],
        "extra": [_json_point(o) for o in result["extra"]],
        "third_method": verdicts,
        "cycles": [
            {k: c[k] for k in ("termination", "end", "unconfirmed")}
            | {"inaccurate": [_json_point(p) for p in c["inaccurate"]]}
            for c in ours["cycles"]
        ],
        "exit_code": cold["exit_code"],
        "stderr": cold["stderr"] if cold["exit_code"] else "",
        "warm_result_identical": cold["doc"] == warm["doc"],
        "seconds": {
            "auto_cold": compile_s + auto["wall_s"],
            "auto_warm": auto_warm,
            "auto_compile": compile_s,
            "ours_cold": cold["seconds"],
            "ours_warm": warm["seconds"],
        },
        "_auto": auto,
        "_ours": ours,
        "_result": result,
    }


def environment() -> dict:
    """What a system's record needs beyond the run's machine and versions (``record.write``): its
    own date and load (a run of some systems keeps the others' records), the code's commit and
    AUTO-07p's and gfortran's Debian versions."""

    def dpkg(package):
        run = subprocess.run(["dpkg-query", "-W", "-f", "${Version}", package], capture_output=True, text=True)
        return run.stdout.strip() or None

    commit = subprocess.run(["git", "-C", str(HERE), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    return {
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "load_average": list(os.getloadavg()),
        "commit": commit.stdout.strip() or None,
        "auto-07p": dpkg("auto-07p"),
        "gfortran": dpkg("gfortran"),
    }


LABELS = {"hopf": "HB", HOMOCLINIC: "end"} | {kind: label for label, kind in KINDS.items()}
LITERATURE_RESULT = "peers_literature"
LITERATURE_COMMAND = "python benchmarks/peers.py --literature"


def _label(point: dict) -> str:
    return f"{LABELS.get(point['type'], point['type'])} {point['param']:.10g}"


def bar_met(r: dict) -> bool:
    """The bar: every AUTO-07p point found within ``TOL``, exit code 0, and nothing extra but the
    points long-time integration shows real."""
    real = {(v["type"], v["param"]) for v in r["third_method"] if v.get("real")}
    return (
        not r["missed"]
        and r["worst"] <= TOL
        and r["exit_code"] == 0
        and all((o["type"], o["param"]) in real for o in r["extra"])
    )


def _third_summary(r: dict) -> str:
    """The third method's verdicts of one system in a few words (in full in the notes)."""
    parts = []
    for side, name in (("AUTO-07p", "AUTO-07p only"), ("wingrock-jax", "ours only"), ("neither", "finer run only")):
        found = [v for v in r["third_method"] if v["reported_by"] == side]
        if found:
            confirmed = sum(v["verdict"].startswith("confirmed") for v in found)
            real = sum(bool(v.get("real")) for v in found)
            parts.append(
                f"{name}: {confirmed} of {len(found)} confirmed by the finer AUTO-07p run"
                + (f", {real} shown real by long-time integration" if side == "wingrock-jax" else "")
            )
    apart = [v for v in r["third_method"] if v["reported_by"] == "both, apart"]
    if apart:
        parts.append(f"apart by more than {TOL:g}: {len(apart)}")
    return "; ".join(parts) or "no disagreement"


def literature_tables(systems: list[dict]) -> list[dict]:
    """The summary per system and every compared point, as ``record.write`` takes them."""
    summary = []
    for r in systems:
        t, env = r["seconds"], r["environment"]
        summary.append(
            [
                r["system"],
                "yes" if bar_met(r) else "no",
                len(r["matched"]),
                f"{r['worst']:.1e}",
                ", ".join(_label(a) for a in r["missed"]) or "-",
                ", ".join(_label(o) for o in r["extra"]) or "-",
                _third_summary(r),
                r["exit_code"],
                round(t["ours_cold"], 1),
                round(t["ours_warm"], 1),
                round(t["auto_cold"], 2),
                round(t["auto_warm"], 2),
                round(t["ours_cold"] / t["auto_cold"]),
                round(t["ours_warm"] / t["auto_warm"]),
                f"{env['date'][:16].replace('T', ' ')}, load {env['load_average'][0]:.1f}",
            ]
        )
    points = []
    for r in systems:
        for m in r["matched"]:
            a, o = m["auto"], m["ours"]
            points.append(
                [
                    r["system"],
                    LABELS.get(m["type"], m["type"]),
                    f"{a['param']:.10f}",
                    f"{o['param']:.10f}",
                    f"{o['param'] - a['param']:+.1e}",
                    f"{a['period']:.6g}",
                    o.get("status"),
                ]
            )
        for a in r["missed"]:
            points.append(
                [
                    r["system"],
                    LABELS.get(a["type"], a["type"]),
                    f"{a['param']:.10f}",
                    "not found",
                    None,
                    f"{a['period']:.6g}",
                    None,
                ]
            )
        for o in r["extra"]:
            points.append(
                [
                    r["system"],
                    LABELS.get(o["type"], o["type"]),
                    "not found",
                    f"{o['param']:.10f}",
                    None,
                    f"{o['period']:.6g}",
                    o.get("status"),
                ]
            )
    return [
        {
            "title": f"Per system: the bar is every AUTO-07p point within {TOL:g}, nothing extra but points "
            "long-time integration shows real, exit code 0. Times in seconds; ratios ours / AUTO-07p",
            "columns": [
                "system",
                "bar met",
                "matched",
                "worst |Δ|",
                "AUTO-07p only",
                "wingrock-jax only",
                "third method",
                "exit code",
                "ours cold",
                "ours warm",
                "AUTO cold",
                "AUTO warm",
                "cold ratio",
                "warm ratio",
                "run (UTC)",
            ],
            "rows": summary,
        },
        {
            "title": "Every compared point (end: a branch ending on the period bound, its last point; "
            "Δ = ours − AUTO-07p in the parameter; the period AUTO-07p's, ours for a point of ours alone)",
            "columns": ["system", "point", "AUTO-07p", "wingrock-jax", "Δ", "period", "status"],
            "rows": points,
        },
    ]


def literature_notes(systems: list[dict], history: list[str]) -> list[str]:
    """How the times were taken, each system's branch ends and its third method's verdicts in
    full, then ``history`` (summaries of earlier runs, kept across runs)."""
    notes = [
        "Cold: a fresh `wingrock continue` process on an empty compilation cache (AUTO-07p: gfortran's "
        "build of the equation file plus its runs); warm: a second fresh process on the cache the first "
        "filled (AUTO-07p: its runs). Third method: AUTO-07p at NTST × 2, DSMAX / 4; for a point of ours "
        "alone, also the multipliers of AUTO-07p's orbits 0.1 % either side of its period by long-time "
        "integration (SciPy DOP853, rtol 1e-12). `--literature NAME ...` replaces only those systems' "
        "records; each row carries its own run date, load and commit.",
    ]
    for r in systems:
        ends = []
        for k, c in enumerate(r["cycles"]):
            end = c["end"] or {}
            ends.append(
                f"cycles from Hopf point {k}: {c['termination']}"
                + (
                    f", last point {r['parameter']} = {end['param']:.10g}, period {end['period']:.6g}, "
                    f"max |multiplier| {end['max_multiplier']:.2g}"
                    if end
                    else ""
                )
                + f", {len(c['unconfirmed'])} unconfirmed, {len(c['inaccurate'])} inaccurate"
            )
        notes.append(
            f"{r['system']} (commit {r['environment'].get('commit') or 'unknown'}, exit code {r['exit_code']}, "
            f"warm JSON identical: {r['warm_result_identical']}): " + "; ".join(ends or ["no cycles"]) + "."
        )
        for v in r["third_method"]:
            notes.append(f"{r['system']}, {_label(v)} (reported by {v['reported_by']}): {v['verdict']}.")
    return notes + list(history)


def write_results(records: list[dict], history: list[str] | None = None) -> Path:
    """``results/peers_literature.json`` and ``.md`` through ``record.write``, with ``records`` in
    place of the same systems' earlier records (kept raw under ``systems``; the tables are
    rendered from them). ``history`` replaces the kept notes on earlier runs (None: keep them)."""
    path = RESULTS / f"{LITERATURE_RESULT}.json"
    earlier = json.loads(path.read_text()) if path.exists() else {}
    by_name = {r["system"]: r for r in earlier.get("systems", [])} | {r["system"]: r for r in records}
    order = [s.name for s in auto_zoo.LITERATURE]
    systems = sorted(by_name.values(), key=lambda r: order.index(r["system"]) if r["system"] in order else len(order))
    kept = earlier.get("history", []) if history is None else history
    return record.write(
        LITERATURE_RESULT,
        literature_tables(systems),
        literature_notes(systems, kept),
        command=LITERATURE_COMMAND,
        extra={"tolerance": TOL, "systems": systems, "history": kept},
    )


def main_literature(names) -> int:
    if not ar.auto_available():
        print(ar.NOT_AVAILABLE_MESSAGE)
        return 0
    known = {s.name: s for s in auto_zoo.LITERATURE}
    systems = [known[n] for n in names] if names else list(known.values())  # in the order given
    records = []
    for system in systems:
        run = run_literature(system)
        print_comparison(system, run["_auto"], run["_ours"], run["_result"], bar_met(run))
        t = run["seconds"]
        print(
            f"  wingrock continue: exit code {run['exit_code']}, cold {t['ours_cold']:.1f} s, warm "
            f"{t['ours_warm']:.1f} s | AUTO-07p cold {t['auto_cold']:.2f} s (gfortran {t['auto_compile']:.2f} s), "
            f"warm {t['auto_warm']:.2f} s | warm result identical: {run['warm_result_identical']}"
        )
        if run["exit_code"]:
            print(f"  wingrock continue failed: {run['stderr'].strip().splitlines()[-1:]}")
        for v in run["third_method"]:
            print(f"  third method: {v['type']} at {v['param']:.10f} ({v['reported_by']}): {v['verdict']}")
        records.append({k: v for k, v in run.items() if not k.startswith("_")} | {"environment": environment()})
        path = write_results(records)  # after each system: a long run keeps what it has
    met = sum(bar_met(r) for r in records)
    print(
        f"\n{met} of {len(records)} literature systems meet the bar (every AUTO-07p point within {TOL:g}, nothing extra"
    )
    print("but points long-time integration shows real, exit code 0)")
    print(f"written: {path}, {path.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    flags = {"--switching", "--literature"} & set(sys.argv[1:])
    names = [a for a in sys.argv[1:] if a not in flags]
    if "--switching" in flags:
        raise SystemExit(main_switching(names))
    if "--literature" in flags:
        raise SystemExit(main_literature(names))
    raise SystemExit(main(names))
