"""The shipped JSON Schemas: valid Draft 2020-12, every number with its unit, Status labels and
stop reasons from the one enumeration, and a renamed key caught. No JAX program runs here: the
commands' outputs are validated where their own tests compute them."""

import jsonschema
import pytest

from wingrock_jax import schemas
from wingrock_jax.records import ending
from wingrock_jax.results import Status
from wingrock_jax.wingrock.records import hopf_record_from_values

UNIT = "]"  # a numeric field's description ends with its unit in brackets: "α of the cycle [deg]"


def _walk(node, where=""):
    """Every (location, subschema) of a schema."""
    if isinstance(node, dict):
        yield where, node
        for key, value in node.items():
            yield from _walk(value, f"{where}/{key}")
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _walk(value, f"{where}/{i}")


def _types(node: dict) -> set:
    """The JSON types a subschema allows (a property named "type" holds a subschema, not a type)."""
    kind = node.get("type")
    return {kind} if isinstance(kind, str) else set(kind) if isinstance(kind, list) else set()


@pytest.mark.parametrize("name", [*schemas.SCHEMAS, schemas.SHARED])
def test_schema_is_draft_2020_12_and_names_every_unit(name):
    schema = schemas.load(name)
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema.get("$schema") in (None, "https://json-schema.org/draft/2020-12/schema")
    numeric = [(where, node) for where, node in _walk(schema) if {"number", "integer"} & _types(node)]
    assert numeric or name == "hopf"  # the Hopf command's numbers are all in the shared records
    missing = [where for where, node in numeric if not node.get("description", "").rstrip().endswith(UNIT)]
    assert missing == [], f"{name}: numbers without a unit at {missing}"


def test_status_labels_are_the_enumeration():
    assert schemas.load("records")["$defs"]["status_label"]["enum"] == [s.label for s in Status]


def test_a_renamed_key_fails_validation():
    """The Hopf command's record validates; the same record with ``alpha_deg`` renamed, or with
    a common key dropped, does not."""
    validator = schemas.validator("hopf")
    record = {"model": "augmented", **hopf_record_from_values(13.46, 2.31, -0.1)}
    validator.validate(record)
    renamed = {("alpha" if k == "alpha_deg" else k): v for k, v in record.items()}
    with pytest.raises(jsonschema.ValidationError, match="alpha"):
        validator.validate(renamed)
    dropped = {k: v for k, v in record.items() if k != "lyapunov_coefficient"}
    with pytest.raises(jsonschema.ValidationError, match="lyapunov_coefficient"):
        validator.validate(dropped)
    failed = {"model": "lateral", **hopf_record_from_values(float("nan"), float("nan"), float("nan"))}
    validator.validate(failed)  # a failed point: every value null, the status says why
    assert Status.of(failed["status"]) is Status.HOPF_NOT_LOCATED


def test_unknown_schema_name_is_refused():
    with pytest.raises(ValueError, match="name must be one of"):
        schemas.load("branches")


@pytest.mark.parametrize("status", list(Status))
def test_every_status_message_is_its_own_termination(status):
    assert Status.of(status.message) is status
    assert ending(status.ended(12, "--max-points")) == {
        "termination": status.ended(12, "--max-points"),
        "termination_status": status.label,
    }


def test_a_stop_reason_outside_status_is_refused():
    assert Status.of(Status.INACCURATE.message + " (after 2 doublings of the resolution)") is Status.INACCURATE
    with pytest.raises(ValueError, match="must start with a Status message"):
        ending("shooting stopped for no reason")
