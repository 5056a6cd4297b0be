"""The JSON Schema of the API (docs/schema/, agent/bus/schema.py) agrees with the message classes."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator
from referencing import Registry, Resource

from agent.bus import messages as m
from agent.bus import schema
from agent.core import concepts, features
from test_messages import EXAMPLES

FOLDER = Path(__file__).resolve().parents[1] / "docs" / "schema"


@pytest.fixture(scope="module")
def validator():
    """A validator of envelopes on the checked-in files (their $refs resolved among themselves)."""
    docs = {p.name: json.loads(p.read_text(encoding="utf-8")) for p in FOLDER.glob("*.json")}
    registry = Registry().with_resources((name, Resource.from_contents(doc)) for name, doc in docs.items())
    Draft202012Validator.check_schema(docs[schema.ENVELOPE_FILE])
    return Draft202012Validator(docs[schema.ENVELOPE_FILE], registry=registry)


def test_schema_files_are_generated_from_the_classes():
    assert schema.main([str(FOLDER), "--check"]) == 0, "run: python -m agent.bus.schema docs/schema"
    assert {p.name for p in FOLDER.glob("*.json")} == {"envelope.json"} | {f"{t}.json" for t in m.PAYLOAD_TYPES}


@pytest.mark.parametrize("type_name", sorted(m.PAYLOAD_TYPES))
def test_schema_accepts_what_the_classes_encode(validator, type_name):
    doc = json.loads(m.encode(EXAMPLES[type_name], session_id="s1", turn=2, source="sim/t1"))
    validator.validate(doc)
    minimal = {k: v for k, v in doc["data"].items()
               if k in schema.payload_schema(type_name)["required"]}  # defaults may be left out
    validator.validate({**doc, "data": minimal})
    assert m.decode(json.dumps({**doc, "data": minimal}).encode()).type == type_name


def _refused(validator, doc) -> tuple[bool, bool]:
    """(the schema refuses it, decoding refuses it)."""
    by_schema = not validator.is_valid(doc)
    try:
        m.decode(json.dumps(doc).encode())
        by_decode = False
    except m.MessageError:
        by_decode = True
    return by_schema, by_decode


@pytest.mark.parametrize("type_name", sorted(m.PAYLOAD_TYPES))
def test_schema_refuses_what_decoding_refuses(validator, type_name):
    doc = json.loads(m.encode(EXAMPLES[type_name]))
    data = doc["data"]
    assert _refused(validator, {**doc, "data": {**data, "surprise": 1}}) == (True, True)
    for field in schema.payload_schema(type_name)["required"]:
        assert _refused(validator, {**doc, "data": {k: v for k, v in data.items() if k != field}}) == (True, True)
        wrong = [1] if not isinstance(data[field], list) else "x"
        assert _refused(validator, {**doc, "data": {**data, field: wrong}}) == (True, True), field
    assert _refused(validator, {**doc, "extra": 1}) == (True, True)
    assert _refused(validator, {**doc, "schema": 2}) == (True, True)


@pytest.mark.parametrize("type_name, path, value", [
    ("dialogue.turn", ("question", "confidence"), 1.5),
    ("dialogue.turn", ("question", "confidence"), -0.1),
])
def test_schema_ranges_are_the_classes_ranges(validator, type_name, path, value):
    doc = json.loads(m.encode(EXAMPLES[type_name]))
    target = doc["data"]
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    assert _refused(validator, doc) == (True, True)


def test_schema_question_lists_the_cores_vocabularies():
    props = schema.payload_schema("dialogue.turn")["$defs"]["Question"]["properties"]
    words = lambda text: set(re.findall(r"[a-z_0-9]+|[=!<>]+", text))  # noqa: E731
    assert set(features.FEATURES.names()) <= words(props["feature"]["description"])
    assert set(concepts.TEMPLATES) <= words(props["template"]["description"])
    assert set(concepts.OPERATORS) <= words(props["op"]["description"])
