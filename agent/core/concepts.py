"""Values of the data model (DESIGN.md section 2): demonstrations, patterns, concepts."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

TEMPLATES = ("initial", "final", "always", "step", "start_end")
"""The paper's five pattern templates (section 3.2)."""

VALUE_TEMPLATES = ("initial", "final", "always")
"""Templates that compare a feature with a constant value."""

OPERATORS = ("=", "!=", "<", "<=", ">", ">=")
"""Comparison operators; the ordering ones only on ordered alphabets."""

ORDERING_OPERATORS = ("<", "<=", ">", ">=")

DYNAMIC_ROLES = ("last_moved", "next_moved")
"""The paper's dynamic binding: L(S), the last moved block, and C(S), the block chosen
for the next move, re-evaluated at every frame of a multi-object demonstration."""

CONCEPT_SCHEMA = 1
"""Version of the concept JSON document (docs/concepts.md)."""


SET_ROLE = "set"
"""The role of a multi-object request's blocks (nlu.parse.Predicate.roles); member k is bound as 'set<k>'."""


def set_binding(ids: Sequence[str]) -> dict[str, str]:
    """The binding of a set of blocks: {'set1': first, 'set2': second, ...} (a binding maps
    a role to one object, so each member has a role of its own)."""
    return {f"{SET_ROLE}{k}": obj for k, obj in enumerate(dict.fromkeys(ids), start=1)}


def set_members(binding: Mapping[str, str]) -> tuple[str, ...]:
    """The members of a set binding, in order."""
    keys = [r for r in binding if r.startswith(SET_ROLE) and r[len(SET_ROLE):].isdigit()]
    return tuple(binding[r] for r in sorted(keys, key=lambda r: int(r[len(SET_ROLE):])))


class DemoError(ValueError):
    """A demonstration that cannot be used, with the reason."""


class PatternError(ValueError):
    """A pattern that is not well formed (unknown template, operator, value)."""


def _readonly(a: np.ndarray, dtype=float) -> np.ndarray:
    arr = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


MAX_SPREAD_BLOCKS = 60.0
"""A demonstration whose blocks spread over more block sizes than this (3 m of 5 cm blocks; the
default table is 24 by 18) is in other units than its block size: a tracker's file in millimetres
read as metres has its blocks thousands of block sizes apart, and every lesson from it would be
about blocks "very far" from each other."""


@dataclass(frozen=True, slots=True, eq=False)
class Demonstration:
    """One demonstration, as frames on the table plane."""

    t: np.ndarray
    """Seconds since the first frame, shape (n_frames,)."""
    pos: np.ndarray
    """Metres in the table frame (x east, y north), shape (n_frames, n_objects, 2)."""
    objects: tuple[str, ...]
    """Object ids, in the order of pos's second axis."""
    binding: Mapping[str, str] = field(default_factory=dict)
    """Request roles to object ids, e.g. {"theme": "red", "landmark": "green"}."""
    yaw: np.ndarray | None = None
    """Rotation about the vertical axis in radians, shape (n_frames, n_objects), or None."""
    block_size: float = 0.05
    """Edge of one block in metres: every threshold of the learner is in block sizes."""
    source: str = ""
    """Provenance: file and selector, or 'synthetic', or the session that recorded it."""
    z: np.ndarray | None = None
    """Height of each block's centre above the table top in metres, shape (n_frames, n_objects),
    or None: no heights were observed, every block rests on the table (z = block_size / 2).
    Features that need heights (`on`) are mined only from demonstrations that have them."""

    def __post_init__(self) -> None:
        t = _readonly(self.t)
        pos = _readonly(self.pos)
        if t.ndim != 1:
            raise DemoError(f"t must have shape (n_frames,), got {t.shape}")
        if pos.ndim != 3 or pos.shape[2] != 2 or pos.shape[0] != t.shape[0]:
            raise DemoError(
                f"pos must have shape (n_frames={t.shape[0]}, n_objects, 2), got {pos.shape}"
            )
        if pos.shape[1] != len(self.objects):
            raise DemoError(f"pos has {pos.shape[1]} objects but {len(self.objects)} ids were given")
        if len(set(self.objects)) != len(self.objects):
            raise DemoError(f"object ids must be unique, got {self.objects}")
        if not np.all(np.isfinite(pos)):
            raise DemoError("positions must be finite numbers")
        if self.block_size <= 0:
            raise DemoError(f"block_size must be > 0, got {self.block_size}")
        spread = float(np.ptp(pos.reshape(-1, 2), axis=0).max()) if pos.size else 0.0
        if spread > MAX_SPREAD_BLOCKS * self.block_size:
            raise DemoError(
                f"the blocks are spread over {spread / self.block_size:.0f} block sizes ({spread:g} in the positions' "
                f"units, a block being {self.block_size:g}); a table holds a few dozen. Positions are in metres and "
                "the block size in the same units: a file in centimetres or millimetres needs its positions divided "
                "by 100 or 1000, or a block size in its own units (5 cm blocks: 5 or 50)")
        for role, obj in self.binding.items():
            if obj not in self.objects:
                raise DemoError(f"role {role!r} is bound to {obj!r}, which is not in the demo {self.objects}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "pos", pos)
        object.__setattr__(self, "objects", tuple(self.objects))
        object.__setattr__(self, "binding", dict(self.binding))
        if self.yaw is not None:
            yaw = _readonly(self.yaw)
            if yaw.shape != pos.shape[:2]:
                raise DemoError(f"yaw must have shape {pos.shape[:2]}, got {yaw.shape}")
            object.__setattr__(self, "yaw", yaw)
        if self.z is not None:
            z = _readonly(self.z)
            if z.shape != pos.shape[:2]:
                raise DemoError(f"z must have shape {pos.shape[:2]}, got {z.shape}")
            if not np.all(np.isfinite(z)):
                raise DemoError("heights must be finite numbers")
            object.__setattr__(self, "z", z)

    @property
    def heights(self) -> np.ndarray:
        """z, or every block resting on the table (block_size / 2) when no heights were observed."""
        if self.z is not None:
            return self.z
        return np.full(self.pos.shape[:2], self.block_size / 2)

    @property
    def n_frames(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_objects(self) -> int:
        return len(self.objects)

    def index(self, obj: str) -> int:
        try:
            return self.objects.index(obj)
        except ValueError:
            raise DemoError(f"no object {obj!r} in the demo; it has {', '.join(self.objects)}") from None

    def with_frames(self, keep: np.ndarray, pos: np.ndarray | None = None, yaw: np.ndarray | None = None,
                    z: np.ndarray | None = None) -> "Demonstration":
        """A copy restricted to the frames `keep` (indices), optionally with new positions (and heights)."""
        keep = np.asarray(keep, dtype=int)
        return Demonstration(
            t=self.t[keep],
            pos=(self.pos if pos is None else pos)[keep],
            objects=self.objects,
            binding=self.binding,
            yaw=None if (self.yaw is None and yaw is None) else (self.yaw if yaw is None else yaw)[keep],
            block_size=self.block_size,
            source=self.source,
            z=None if (self.z is None and z is None) else (self.z if z is None else z)[keep],
        )

    def with_binding(self, binding: Mapping[str, str]) -> "Demonstration":
        """A copy with another role binding (every other field kept, heights included)."""
        return Demonstration(t=self.t, pos=self.pos, objects=self.objects, binding=binding, yaw=self.yaw,
                             block_size=self.block_size, source=self.source, z=self.z)

    def to_json(self) -> dict[str, Any]:
        """The JSON document; "z" is present only when heights were observed (older readers ignore it)."""
        doc = {
            "objects": list(self.objects),
            "binding": dict(self.binding),
            "block_size": self.block_size,
            "source": self.source,
            "t": [round(float(v), 6) for v in self.t],
            "pos": np.round(self.pos, 6).tolist(),
            "yaw": None if self.yaw is None else np.round(self.yaw, 6).tolist(),
        }
        if self.z is not None:
            doc["z"] = np.round(self.z, 6).tolist()
        return doc

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> "Demonstration":
        try:
            return cls(
                t=np.asarray(doc["t"], dtype=float),
                pos=np.asarray(doc["pos"], dtype=float).reshape(len(doc["t"]), len(doc["objects"]), 2),
                objects=tuple(doc["objects"]),
                binding=dict(doc.get("binding") or {}),
                yaw=None if doc.get("yaw") is None else np.asarray(doc["yaw"], dtype=float),
                block_size=float(doc.get("block_size", 0.05)),
                source=str(doc.get("source", "")),
                z=None if doc.get("z") is None else np.asarray(doc["z"], dtype=float),
            )
        except KeyError as err:
            raise DemoError(f'not a demonstration document: it has no "{err.args[0]}"') from err
        except (TypeError, ValueError) as err:
            if isinstance(err, DemoError):
                raise
            raise DemoError(f"not a demonstration document: {err}") from err


@dataclass(frozen=True, slots=True)
class Pattern:
    """One of the paper's five templates over a feature type, bound to request roles.

    `initial`/`final`/`always` compare f with `value`; `step` compares f_t with f_t+1;
    `start_end` compares f_0 with f_F (those two have value None).
    """

    template: str
    """One of TEMPLATES."""
    feature: str
    """A feature type name (agent.core.features.FEATURES)."""
    roles: tuple[str, ...]
    """The roles the feature's arguments bind to: (theme,) or (theme, landmark), or DYNAMIC_ROLES."""
    op: str
    """One of OPERATORS."""
    value: str | None = None
    """A value of the feature's alphabet for value templates, else None."""

    def __post_init__(self) -> None:
        if self.template not in TEMPLATES:
            raise PatternError(f"unknown template {self.template!r}; known: {', '.join(TEMPLATES)}")
        if self.op not in OPERATORS:
            raise PatternError(f"unknown operator {self.op!r}; known: {' '.join(OPERATORS)}")
        if (self.template in VALUE_TEMPLATES) != (self.value is not None):
            raise PatternError(f"template {self.template!r} {'needs' if self.template in VALUE_TEMPLATES else 'takes no'} value")
        object.__setattr__(self, "roles", tuple(self.roles))

    @property
    def key(self) -> str:
        """A stable text id, e.g. 'always mos(landmark) = s'."""
        args = ",".join(self.roles)
        if self.template in VALUE_TEMPLATES:
            return f"{self.template} {self.feature}({args}) {self.op} {self.value}"
        return f"{self.template} {self.feature}({args}) {self.op}"

    def to_json(self) -> dict[str, Any]:
        return {"template": self.template, "feature": self.feature, "roles": list(self.roles),
                "op": self.op, "value": self.value}

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> "Pattern":
        try:
            return cls(template=doc["template"], feature=doc["feature"], roles=tuple(doc["roles"]),
                       op=doc["op"], value=doc.get("value"))
        except KeyError as err:
            raise PatternError(f"pattern document lacks field {err.args[0]!r}") from None


@dataclass(frozen=True, slots=True)
class Concept:
    """A learned action concept: its name, roles, and the patterns the teacher judged."""

    name: str
    """Verb + path/relation adjunct + manner, e.g. 'slide around clockwise'."""
    roles: tuple[str, ...]
    """Typed argument roles, e.g. ('theme', 'landmark') or ('theme', 'set')."""
    confirmed: tuple[Pattern, ...] = ()
    """Patterns the teacher said yes to (and what they imply is not repeated here)."""
    rejected: tuple[Pattern, ...] = ()
    """Patterns the teacher said no to."""
    preferred: tuple[Pattern, ...] = ()
    """Patterns that held on the demonstrations but were never asked (their answer would not
    have changed what the agent does, or the teacher stopped first): the planner keeps them
    where it can, as soft preferences, never as hard constraints; recognition ignores them."""
    params: Mapping[str, Any] = field(default_factory=dict)
    """Feature parameters and preprocessing, in block sizes (agent.core.preprocess)."""
    demos: tuple[Mapping[str, Any], ...] = ()
    """The demonstrations it was learned from (Demonstration.to_json documents)."""
    extent: Mapping[str, Any] = field(default_factory=dict)
    """How much the demos changed, per feature and binding: what performing must match."""
    parent: str | None = None
    """The concept this one refines (its confirmed patterns imply the parent's)."""
    provenance: Mapping[str, Any] = field(default_factory=dict)
    """Who taught it, when, from what: free-form but JSON."""

    def to_json(self) -> dict[str, Any]:
        return {
            "schema": CONCEPT_SCHEMA,
            "name": self.name,
            "roles": list(self.roles),
            "confirmed": [p.to_json() for p in self.confirmed],
            "rejected": [p.to_json() for p in self.rejected],
            "preferred": [p.to_json() for p in self.preferred],
            "params": dict(self.params),
            "extent": dict(self.extent),
            "parent": self.parent,
            "provenance": dict(self.provenance),
            "demos": list(self.demos),
        }

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> "Concept":
        if not isinstance(doc, Mapping):
            raise PatternError("a concept document is a JSON object")
        schema = doc.get("schema")
        if schema != CONCEPT_SCHEMA:
            raise PatternError(f"concept schema {schema!r} is not supported; this version reads schema {CONCEPT_SCHEMA}")
        try:
            return cls(
                name=str(doc["name"]),
                roles=tuple(doc["roles"]),
                confirmed=tuple(Pattern.from_json(p) for p in doc.get("confirmed", ())),
                rejected=tuple(Pattern.from_json(p) for p in doc.get("rejected", ())),
                preferred=tuple(Pattern.from_json(p) for p in doc.get("preferred") or ()),
                params=dict(doc.get("params") or {}),
                demos=tuple(doc.get("demos") or ()),
                extent=dict(doc.get("extent") or {}),
                parent=doc.get("parent"),
                provenance=dict(doc.get("provenance") or {}),
            )
        except KeyError as err:
            raise PatternError(f"concept document lacks field {err.args[0]!r}") from None


def binding_objects(demo: Demonstration, roles: Sequence[str]) -> tuple[int, ...]:
    """Indices of the objects that static roles bind to in `demo`."""
    out = []
    for role in roles:
        if role not in demo.binding:
            raise DemoError(f"the demo binds no object to role {role!r}; it binds {sorted(demo.binding)}")
        out.append(demo.index(demo.binding[role]))
    return tuple(out)
