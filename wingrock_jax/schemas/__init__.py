"""The JSON Schemas (Draft 2020-12) of what the commands write with ``--json``, shipped as
package data: one file per record type, the shared records in ``records.json`` (``$defs``).

:data:`SCHEMAS` names them: ``hopf``, ``orbit``, ``branch``, ``continue`` (with and without
``--sweep``), ``sweep``, ``tune``, and ``summary`` (``wingrock reproduce``'s summary.json). Every
numeric field's ``description`` ends with its unit in brackets. Fixed shapes allow no other key,
so a renamed key fails validation.
"""

import functools
import json
from importlib.resources import files

SCHEMAS = ("hopf", "orbit", "branch", "continue", "sweep", "tune", "summary")
SHARED = "records"


@functools.cache
def load(name: str) -> dict:
    """The schema ``name`` (one of :data:`SCHEMAS`, or ``"records"``) as a dict."""
    if name not in (*SCHEMAS, SHARED):
        raise ValueError(f"name must be one of {', '.join((*SCHEMAS, SHARED))}, got {name!r}")
    return json.loads(files(__name__).joinpath(f"{name}.json").read_text(encoding="utf-8"))


def validator(name: str):
    """A ``jsonschema.Draft202012Validator`` of the schema ``name``, its references to
    ``records.json`` resolved from the package (needs ``jsonschema``: the ``[test]`` extra).
    ``validator("branch").validate(record)`` raises ``jsonschema.ValidationError`` naming the key."""
    from jsonschema import Draft202012Validator
    from referencing import Registry
    from referencing.jsonschema import DRAFT202012

    resources = [(load(n)["$id"], DRAFT202012.create_resource(load(n))) for n in (*SCHEMAS, SHARED)]
    return Draft202012Validator(load(name), registry=Registry().with_resources(resources))
