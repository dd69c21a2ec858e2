"""``wingrock continue --from FILE.json:LABEL``: a saved run continued again from one of its
labelled special points, as AUTO-07p restarts from a labelled solution (IRS).

The saved document's ``inputs`` name the field, its parameter and parameters, the phase
condition and the steps. A label of a cycle branch's special point holds its cycle (``x0``,
``period``, ``param``) and the branch's ``tangent`` there: that branch goes on from it
(:func:`~wingrock_jax._field_sweep.restart_from_values`). A label of a fold of the equilibria holds its ``x``,
``param`` and ``tangent``: the whole run (equilibria, their Hopf points, the cycles from them)
is made again with the equilibria going on from the fold the way they went
(:func:`~wingrock_jax.field_sweep`'s ``start``). ``--range``, ``--max-period`` and the step
flags may be given anew.
"""

import contextlib
import math
import sys
from pathlib import Path

from ..validation import as_number
from .common import parse_from, read_saved, write_json

# flags that name the field and its parameters: a restart takes them from the saved run
_SAVED = (("FILE.py:FUNC", "field"), ("--parameter", "parameter"), ("--x0", "x0"), ("--phase", "phase"))
_SAVED_LISTS = (("--param", "param"), ("--sweep", "sweep"), ("--switch", "switch"))


def _labelled(doc: dict):
    """``(member index, periodic record index, special point record)`` of every labelled special
    point of a ``wingrock continue`` document, in label order (the record index None for a fold
    of the equilibria)."""
    for m, member in enumerate(doc.get("members", [])):
        for fold in member.get("equilibrium", {}).get("folds", []):
            if fold.get("label") is not None:
                yield m, None, fold
        for j, record in enumerate(member.get("periodic", [])):
            for sp in record.get("special_points", []):
                if sp.get("label") is not None:
                    yield m, j, sp


def find_label(doc: dict, label: int):
    """``(member index, periodic record index, special point record)`` of the special point
    labelled ``label`` in a ``wingrock continue`` document (the record index None for a fold of
    the equilibria), or None."""
    return next((found for found in _labelled(doc) if found[2]["label"] == label), None)


def restart_inputs(args) -> dict:
    """The inputs of a restart, checked before anything is loaded or computed (one-line
    ValueErrors naming the flag): :func:`~wingrock_jax.commands.continue_.parse_inputs`'s keys
    from the saved run, with ``--range``, ``--max-period`` and the step flags given anew over
    the saved ones, and ``"restart"``: for a cycle branch's point ``{"file", "label", "branch":
    "periodic", "member", "record", "point", "hopf_x", "z", "tangent", "first_cycle", "doublings",
    "source"}``; for a fold of the equilibria ``{"file", "label", "branch": "equilibrium",
    "member", "point", "z", "tangent"}``, z = (x, λ)."""
    from .continue_ import check_outputs, parse_range, step_options

    given = [flag for flag, key in _SAVED if getattr(args, key, None) is not None]
    given += [flag for flag, key in _SAVED_LISTS if getattr(args, key, None)]
    if given:
        raise ValueError(f"--from restarts the saved run's field and parameters: drop {', '.join(given)}")
    path, label = parse_from(args.from_)
    doc = read_saved(path, "continue")
    found = find_label(doc, label)
    if found is None:
        count = max((point["label"] for *_, point in _labelled(doc)), default=0)
        labels = f"its labels are 1 to {count}" if count else "it has no labelled special point"
        raise ValueError(f"--from: {path!r} has no special point labelled {label}: {labels}")
    m, j, point = found
    saved = doc["inputs"]
    member = doc["members"][m]
    record = None if j is None else member["periodic"][j]
    field_path, _, func = str(saved["field"]).rpartition(":")
    if not Path(field_path).is_file():
        raise ValueError(f"--from: the saved run's field file {field_path!r} is gone: restore it to restart")
    if point.get("tangent") is None or (record is not None and not record.get("points")):
        raise ValueError(f"--from: the point labelled {label} holds no tangent to go on along: compute it again")
    lo, hi = parse_range(args.range) if args.range is not None else tuple(saved["range"])
    max_period = math.inf if saved["max_period"] is None else float(saved["max_period"])
    if args.max_period is not None:
        max_period = as_number("--max-period", args.max_period)
        if not max_period > 0:
            raise ValueError(f"--max-period must be > 0, got {args.max_period!r}")
    steps = step_options(args, lo, hi, saved=saved["steps"])
    check_outputs(args)
    inputs = {
        "path": field_path,
        "func": func,
        "parameter": saved["parameter"],
        "range": (lo, hi),
        "params": {k: float(v) for k, v in member["params"].items()},
        "axes": {},
        "x0": saved["x0"],
        "phase": saved["phase"],
        "max_period": max_period,
        "switch": None,
        "steps": steps,
    }
    if record is None:  # a fold of the equilibria: the run again, its equilibria from the fold
        z = [float(v) for v in point["x"]] + [float(point["param"])]
        start = {"z": z, "tangent": [float(v) for v in point["tangent"]]}
        where = {"file": path, "label": label, "branch": "equilibrium", "member": m}
        return {**inputs, "restart": {**where, "point": {"kind": "fold", "param": z[-1], "period": None}, **start}}
    hopf_x = [float(v) for v in member["hopf"][record["from_hopf"]]["x"]]
    z = [x - h for x, h in zip(point["x0"], hopf_x)] + [float(point["period"]), float(point["param"])]
    if "first_cycle" in record:  # a branch of the batch, or a restart of one
        first_cycle = [float(record["first_cycle"]["amplitude"]), float(record["first_cycle"]["period"])]
        doublings = int(record["doublings"])
    else:  # a --switch branch (the shooting stages'), or a document written before records had it
        first = record["points"][0]
        first_cycle = [float(first["amplitude"]), float(first["period"])]
        doublings = int(record.get("start", {}).get("doublings", 0)) + int(record.get("refinements", 0))
    return {
        **inputs,
        "restart": {
            "file": path,
            "label": label,
            "branch": "periodic",
            "member": m,
            "record": j,
            "point": {k: point[k] for k in ("kind", "param", "period")},
            "hopf_x": hopf_x,
            "z": z,
            "tangent": [float(v) for v in point["tangent"]],
            "first_cycle": first_cycle,
            "doublings": doublings,
            "source": doc,
        },
    }


def run_restart(args, inputs: dict) -> int:
    """Continue the saved branch from its labelled point, write the document (the same shape as
    ``wingrock continue``'s, one member, its one cycle branch the restarted one, the saved
    member's equilibria and Hopf points; ``restarted_from`` says from where) and print its table."""
    from .._field_sweep import restart_from_values
    from ..console import FIRST_RUN, progress
    from .continue_ import (
        label_points,
        load_field,
        periodic_record,
        pipeline_of,
        probe_field,
        restarted_from,
        saved_inputs,
        summarise,
    )

    restart, parameter, (lo, hi) = inputs["restart"], inputs["parameter"], inputs["range"]
    name = inputs["func"]
    with contextlib.redirect_stdout(sys.stderr):  # the field prints when it is traced: never into --json -
        field = load_field(inputs["path"], name)
        x0 = probe_field(field, name, inputs["x0"], {**inputs["params"], parameter: lo}, inputs["path"])
        what = f"wingrock continue: cycles from the point labelled {restart['label']}{FIRST_RUN}"
        with progress(what, args.progress):
            pipeline = pipeline_of(inputs, field, len(x0))
            branch = restart_from_values(
                pipeline,
                inputs["params"],
                restart["hopf_x"],
                restart["z"],
                restart["tangent"],
                restart["first_cycle"],
                max_period=inputs["max_period"],
                doublings=restart["doublings"],
            )
    source = restart["source"]["members"][restart["member"]]
    record = periodic_record(branch, source["periodic"][restart["record"]]["from_hopf"])
    member = {**{k: source[k] for k in ("params", "equilibrium", "hopf", "hopf_not_located")}, "periodic": [record]}
    doc = {"parameter": parameter, **member, "members": [member]}
    summarise(doc, (lo, hi), True)
    label_points(doc)
    doc["restarted_from"] = restarted_from(restart)
    doc["inputs"] = saved_inputs(inputs, x0)
    write_json(doc, args.json)
    if args.json != "-":
        _print_restart(record, parameter, restart)
    if not record["points"]:
        print(f"wingrock continue: failed: {record['termination']}", file=sys.stderr)
        return 1
    return 0


def _print_restart(record: dict, parameter: str, restart: dict) -> None:
    """The restarted branch's special points (with their labels) and its end, one row each."""
    from rich import box
    from rich.markup import escape
    from rich.table import Table

    from ..console import console

    point = restart["point"]
    table = Table(
        title=f"cycles from label {restart['label']} ({point['kind']} at {parameter} = {point['param']:.9g}), in {parameter}",
        box=box.SIMPLE_HEAD,
        padding=(0, 1),
        pad_edge=False,
    )
    for col in ("label", "type", parameter, "period", "status / end"):
        table.add_column(escape(col), no_wrap=True)
    for sp in record["special_points"]:
        table.add_row(str(sp["label"]), sp["kind"], f"{sp['param']:.9g}", f"{sp['period']:.9g}", sp["status"])
    table.add_row("", "end", "", "", record["termination"])
    console().print(table)
