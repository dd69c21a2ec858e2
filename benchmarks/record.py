"""Recorded benchmark results: ``benchmarks/results/NAME.json`` and the Markdown table made from it.

A maintained benchmark ends with :func:`write`, which stores its tables with the machine, the date
and the versions they were measured with, and renders ``NAME.md`` from that JSON. The docs include
the ``.md`` files (Explanation, "Benchmark results"); ``python benchmarks/record.py`` renders every
``.md`` again from its ``.json`` (after a hand edit of a note, say), and ``tests/test_docs.py``
checks that each ``.md`` is what its ``.json`` renders to.

The JSON: ``{"benchmark", "command", "date" (UTC, ISO 8601), "machine", "versions",
"tables": [{"title", "columns", "rows"}], "notes": [str]}``; a cell is a string or a number,
``null`` for an empty one. A benchmark may keep its raw data under further keys (``extra``), which
the rendering does not read: ``peers.py --literature`` merges its per-system records there.
"""

import datetime
import importlib.metadata
import json
import os
import platform
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
PACKAGES = ("wingrock-jax", "jax", "jaxlib", "diffrax", "equinox", "numpy")


def machine() -> dict:
    """The machine a result was measured on: architecture, CPU model, core count, OS, load."""
    cpu = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        names = [
            line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines() if line.startswith("model name")
        ]
        cpu = names[0] if names else cpu
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    return {
        "arch": platform.machine(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "os": platform.platform(),
        "load_average": load,
    }


def versions() -> dict:
    """Python and the installed versions of the packages that decide the timings."""
    found = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            found[name] = None
    return found


def write(
    name: str, tables: list[dict], notes: list[str] = (), command: str | None = None, extra: dict | None = None
) -> Path:
    """Store one run's ``tables`` ([{"title", "columns", "rows"}]) as ``results/NAME.json`` with
    machine, date and versions, and render ``results/NAME.md``; returns the JSON's path. ``extra``:
    further top-level keys of raw data, stored and not rendered."""
    clash = set(extra or {}) & {"benchmark", "command", "date", "machine", "versions", "tables", "notes"}
    if clash:
        raise ValueError(f"extra must not hold the record's own keys, got {sorted(clash)}")
    record = {
        "benchmark": name,
        "command": command or "python " + " ".join([f"benchmarks/{Path(sys.argv[0]).name}", *sys.argv[1:]]),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "machine": machine(),
        "versions": versions(),
        "tables": [{"title": t.get("title", ""), "columns": list(t["columns"]), "rows": t["rows"]} for t in tables],
        "notes": list(notes),
        **(extra or {}),
    }
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(record, indent=2, ensure_ascii=False) + "\n")
    path.with_suffix(".md").write_text(render(record))
    return path


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value).replace("|", "\\|")


def render(record: dict) -> str:
    """The Markdown of one recorded result: what ran, where and when, its tables and notes."""
    m, v = record["machine"], record["versions"]
    load = m.get("load_average")
    lines = [
        f"**`{record['command']}`**, {record['date']}",
        "",
        f"Machine: {m.get('cpu')}, {m.get('cores')} cores, {m.get('os')}"
        + (f", load average {load:.1f}" if isinstance(load, int | float) else "")
        + ". Versions: "
        + ", ".join(f"{k} {val}" for k, val in v.items() if val)
        + ".",
    ]
    for table in record["tables"]:
        lines += ["", f"*{table['title']}*", ""] if table.get("title") else [""]
        lines.append("| " + " | ".join(_cell(c) for c in table["columns"]) + " |")
        lines.append("|" + "---|" * len(table["columns"]))
        lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in table["rows"]]
    if record.get("notes"):
        lines.append("")
        lines += [f"- {note}" for note in record["notes"]]
    return "\n".join(lines) + "\n"


def main() -> int:
    for path in sorted(RESULTS.glob("*.json")):
        path.with_suffix(".md").write_text(render(json.loads(path.read_text())))
        print(f"rendered {path.with_suffix('.md').relative_to(RESULTS.parent.parent)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
