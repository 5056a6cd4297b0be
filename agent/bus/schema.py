"""The API in machine-readable form: JSON Schema (draft 2020-12) of the envelope and of every payload
type, generated from the message classes of agent/bus/messages.py and checked in under docs/schema/.

    python -m agent.bus.schema docs/schema          # write them
    python -m agent.bus.schema docs/schema --check  # exit 1 when the files differ from the classes

Everything comes from the classes: field types and defaults from the annotations, descriptions
from the docstrings under the fields, value ranges from a class's `RANGES`, required = fields
without a default, no other field allowed (decoding is strict). Constraints that span fields
(a move step has x and y and no angle) are in the descriptions only.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import json
import sys
import textwrap
import types
import typing
from collections.abc import Mapping
from enum import Enum
from pathlib import Path
from typing import Any, Union

from agent.bus import messages as m

DIALECT = "https://json-schema.org/draft/2020-12/schema"
"""The JSON Schema version written."""

ENVELOPE_FILE = "envelope.json"
"""The envelope's schema file; each payload type's is '<type>.json'."""


def _field_docs(cls: type) -> dict[str, str]:
    """The docstrings under a dataclass's fields (STYLE.md section 10), by field name."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body
    out = {}
    for stmt, after in zip(body, body[1:]):
        if (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name) and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)):
            out[stmt.target.id] = " ".join(after.value.value.split())
    return out


def _doc(cls: type) -> str:
    return " ".join((cls.__doc__ or "").split())


class _Builder:
    """The schema of one payload type; nested classes that are not payload types go into $defs."""

    def __init__(self) -> None:
        self.defs: dict[str, Any] = {}

    def type_schema(self, tp: Any) -> dict[str, Any]:
        origin = typing.get_origin(tp)
        if tp is Any:
            return {}
        if origin in (Union, types.UnionType):
            args = typing.get_args(tp)
            inner = [self.type_schema(a) for a in args if a is not type(None)]
            options = inner + ([{"type": "null"}] if type(None) in args else [])
            return options[0] if len(options) == 1 else {"anyOf": options}
        simple = {str: "string", bool: "boolean", int: "integer", float: "number"}
        if tp in simple:
            return {"type": simple[tp]}
        if isinstance(tp, type) and issubclass(tp, Enum):
            return {"type": "string", "enum": [e.value for e in tp]}
        if origin is tuple:
            args = typing.get_args(tp)
            if len(args) == 2 and args[1] is Ellipsis:
                return {"type": "array", "items": self.type_schema(args[0])}
            return {"type": "array", "prefixItems": [self.type_schema(a) for a in args], "items": False,
                    "minItems": len(args), "maxItems": len(args)}
        if origin is dict:
            _key, value = typing.get_args(tp)
            return {"type": "object"} if value is Any else {"type": "object", "additionalProperties": self.type_schema(value)}
        if dataclasses.is_dataclass(tp):
            if getattr(tp, "TYPE", None) in m.PAYLOAD_TYPES:
                return {"$ref": f"{tp.TYPE}.json"}
            if tp.__name__ not in self.defs:
                self.defs[tp.__name__] = {}  # a placeholder while its own fields are built
                self.defs[tp.__name__] = self.object_schema(tp)
            return {"$ref": f"#/$defs/{tp.__name__}"}
        raise TypeError(f"schema: no JSON Schema for {tp!r}")

    def object_schema(self, cls: type) -> dict[str, Any]:
        hints = typing.get_type_hints(cls)
        docs = _field_docs(cls)
        ranges: Mapping[str, tuple[float, float | None]] = getattr(cls, "RANGES", {})
        props: dict[str, Any] = {}
        required = []
        for f in dataclasses.fields(cls):
            prop = self.type_schema(hints[f.name])
            if f.name in ranges:
                low, high = ranges[f.name]
                bounds = {"minimum": low, **({"maximum": high} if high is not None else {})}
                prop = _bounded(prop, bounds)
            if f.name in docs:
                prop = {"description": docs[f.name], **prop}
            if f.default is not dataclasses.MISSING:
                prop["default"] = m._to_json(f.default)
            elif f.default_factory is not dataclasses.MISSING:
                prop["default"] = m._to_json(f.default_factory())
            else:
                required.append(f.name)
            props[f.name] = prop
        return {"title": cls.__name__, "description": _doc(cls), "type": "object", "properties": props,
                "required": required, "additionalProperties": False}


def _bounded(prop: dict[str, Any], bounds: dict[str, Any]) -> dict[str, Any]:
    if "anyOf" in prop:  # a number or null: the bounds go on the number
        return {"anyOf": [_bounded(p, bounds) if p.get("type") in ("number", "integer") else p for p in prop["anyOf"]]}
    return {**prop, **bounds}


def payload_schema(type_name: str) -> dict[str, Any]:
    """The schema of one payload type's `data` object."""
    cls = m.PAYLOAD_TYPES[type_name]
    builder = _Builder()
    body = builder.object_schema(cls)
    out = {"$schema": DIALECT, "$id": f"{type_name}.json", "title": type_name, **{k: v for k, v in body.items() if k != "title"},
           "x-encoding": m.encoding_of(type_name), "x-max-bytes": m.MAX_BYTES_BY_TYPE.get(type_name, m.MAX_BYTES)}
    if builder.defs:
        out["$defs"] = dict(sorted(builder.defs.items()))
    return out


def envelope_schema() -> dict[str, Any]:
    """The envelope's schema: its fields, and `data` by `type`."""
    hints = typing.get_type_hints(m.Envelope)
    docs = _field_docs(m.Envelope)
    b = _Builder()
    props: dict[str, Any] = {}
    for name in m.ENVELOPE_FIELDS:
        if name == "type":
            prop = {"type": "string", "enum": sorted(m.PAYLOAD_TYPES)}
        elif name == "schema":
            prop = {"const": m.SCHEMA}
        elif name == "data":
            prop = {"type": "object"}
        else:
            prop = b.type_schema(hints[name])
        props[name] = {"description": docs.get(name, "the payload, by type (below)"), **prop}
    by_type = [{"if": {"properties": {"type": {"const": t}}}, "then": {"properties": {"data": {"$ref": f"{t}.json"}}}}
               for t in sorted(m.PAYLOAD_TYPES)]
    return {"$schema": DIALECT, "$id": ENVELOPE_FILE, "title": "envelope",
            "description": "Every JSON payload on the bus: one UTF-8 JSON object with exactly these fields "
                           "(docs/api.md, 'The envelope').",
            "type": "object", "properties": props, "required": list(m.ENVELOPE_FIELDS), "additionalProperties": False,
            "allOf": by_type}


def schemas() -> dict[str, dict[str, Any]]:
    """Every schema file by name: envelope.json and '<type>.json' for each payload type."""
    out = {ENVELOPE_FILE: envelope_schema()}
    out.update({f"{t}.json": payload_schema(t) for t in sorted(m.PAYLOAD_TYPES)})
    return out


def render(schema: Mapping[str, Any]) -> str:
    """The text of a schema file, as checked in."""
    return json.dumps(schema, indent=2, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m agent.bus.schema", description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="where the schema files go (docs/schema)")
    parser.add_argument("--check", action="store_true", help="compare instead of writing; exit 1 on a difference")
    args = parser.parse_args(argv)
    want = {name: render(s) for name, s in schemas().items()}
    if args.check:
        have = {p.name: p.read_text(encoding="utf-8") for p in args.folder.glob("*.json")}
        stale = sorted(n for n in set(want) | set(have) if want.get(n) != have.get(n))
        for name in stale:
            print(f"{args.folder / name}: {'missing' if name not in have else 'not generated' if name not in want else 'differs from the classes'}",
                  file=sys.stderr)
        return 1 if stale else 0
    args.folder.mkdir(parents=True, exist_ok=True)
    for old in args.folder.glob("*.json"):
        if old.name not in want:
            old.unlink()
    for name, text in want.items():
        (args.folder / name).write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
