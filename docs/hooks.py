"""mkdocs hooks: reference content generated from the code at build time, so it cannot go stale.

``<!-- generated: cli-help COMMAND -->`` becomes the ``--help`` of ``wingrock COMMAND`` (``wingrock``
alone for ``-``), ``<!-- generated: status-table -->`` the table of every :class:`Status` (code,
label, message) and ``<!-- generated: sweep-csv-fields -->`` the columns of ``wingrock sweep --csv``.
None of these imports JAX. In the API page's HTML, the docstrings' Sphinx roles (``:func:`name```)
become plain code.
"""

import argparse
import os
import re

MARKER = re.compile(r"<!-- generated: ([\w-]+) ?([\w-]*) -->")
ROLE = re.compile(r":(?:func|class|mod|data|meth|attr|exc|obj):(<code>)~?")


def _help(command: str) -> str:
    from wingrock_jax import cli

    os.environ["COLUMNS"] = "100"  # argparse wraps at the terminal's width
    parser = cli.build_parser()
    if command == "-":
        return parser.format_help()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[command].format_help()


def _status_table() -> str:
    from wingrock_jax.results import Status

    rows = ["| code | label (JSON) | message |", "|---|---|---|"]
    rows += [f"| {s.value} | `{s.label}` | {s.message} |" for s in Status]
    return "\n".join(rows)


def _sweep_csv_fields() -> str:
    from wingrock_jax.commands.sweep import CSV_FIELDS

    return ", ".join(f"`{name}`" for name in CSV_FIELDS)


def _expand(match: re.Match) -> str:
    kind, arg = match.groups()
    if kind == "cli-help":
        return "```text\n" + _help(arg).rstrip() + "\n```"
    if kind == "status-table":
        return _status_table()
    if kind == "sweep-csv-fields":
        return _sweep_csv_fields()
    raise ValueError(f"unknown generated content {kind!r}")


def on_page_markdown(markdown, page, config, files):
    return MARKER.sub(_expand, markdown)


def on_page_content(html, page, config, files):
    return ROLE.sub(r"\1", html)
