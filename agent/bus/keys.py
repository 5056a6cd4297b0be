"""Key expressions of the zenoh API v1 (DESIGN.md section 5, docs/api.md): the only place that builds them.

Ids that go into keys (session ids, instances, stream ids, object or concept slugs) must
match `[a-z0-9_-]+`; user text is never pasted into a key. `ANY` stands for one chunk
of any value (`*`) where a subscriber or a liveliness query wants every id.
"""

from __future__ import annotations

import os
import re
import socket
from collections.abc import Mapping
from dataclasses import dataclass

ID_PATTERN = re.compile(r"[a-z0-9_-]+")
"""What an id in a key must look like."""

ROOT_CHUNK = re.compile(r"[A-Za-z0-9_.-]+")
"""What each chunk of the key root must look like (no wildcards, no '$')."""

VERSION = "v1"
"""API version chunk after the root."""

OWNER_PATTERN = re.compile(r"[a-z0-9_]+")
"""What a session owner (a client's user name) looks like: an id without '-', so that the
owner's sessions `<owner>-<rest>` are exactly the keys a zenoh ACL matches with `<owner>-$*`."""

ROLES = ("agent", "asr", "tts", "sim", "tracker", "chat")
"""Roles that declare liveliness and info (DESIGN.md section 5)."""


class _Any:
    """The wildcard marker: one chunk, any value ('*'). Not a string, so user text cannot pass for it."""

    def __repr__(self) -> str:
        return "ANY"


ANY = _Any()
"""Use in place of an id to get a key expression that matches every id in that place."""


class BadId(KeyError, ValueError):
    """An id or root that cannot go into a key expression, with the reason."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


TEMPLATES: Mapping[str, tuple[str, str]] = {
    "alive": ("alive/{role}/{instance}", "liveliness"),
    "info": ("{role}/{instance}/info", "queryable"),
    "dialogue_start": ("dialogue/start", "queryable"),
    "dialogue_input": ("dialogue/input/{sid}", "pub"),
    "dialogue_turn": ("dialogue/turn/{sid}", "pub"),
    "dialogue_state": ("dialogue/state/{sid}", "pub"),
    "dialogue_end": ("dialogue/end", "queryable"),
    "dialogue_start_as": ("dialogue/start/{owner}", "queryable"),
    "dialogue_end_as": ("dialogue/end/{owner}", "queryable"),
    "dialogue_teach_as": ("dialogue/teach/{owner}", "queryable"),
    "dialogue_progress": ("dialogue/progress/{sid}", "pub"),
    "dialogue_understood": ("dialogue/understood/{sid}", "pub"),
    "dialogue_setup": ("dialogue/setup/{sid}", "pub"),
    "dialogue_performance": ("dialogue/performance/{sid}", "pub"),
    "audio": ("audio/{stream_id}", "pub"),
    "asr_transcribe": ("asr/transcribe", "queryable"),
    "asr_partial": ("asr/partial/{sid}", "pub"),
    "asr_transcript": ("asr/transcript/{sid}", "pub"),
    "tts_audio": ("tts/audio/{sid}", "pub"),
    "scene_poses": ("scene/poses", "pub"),
    "demo": ("demo/{sid}", "pub"),
    "sim_reset": ("sim/reset", "queryable"),
    "sim_state": ("sim/state", "queryable"),
    "sim_execute": ("sim/execute", "queryable"),
    "sim_drag": ("sim/drag", "queryable"),
    "concepts": ("concepts", "queryable"),
    "concept": ("concepts/{name}", "queryable"),
    "error": ("error/{role}/{sid}", "pub"),
    "replica_session": ("replica/session/{sid}", "pub"),
    "replica_concept": ("replica/concept/{name}", "pub"),
    "replica_sync": ("replica/sync", "queryable"),
}
"""Every key of API v1 below `<root>/v1/`: name -> (template, kind). docs/api.md lists the same table."""


def check_id(value: object, what: str = "id") -> str:
    """`value` if it can go into a key, else BadId naming what it is and what it should be."""
    if not isinstance(value, str) or not ID_PATTERN.fullmatch(value):
        raise BadId(f"{what} must match [a-z0-9_-]+, got {value!r}")
    return value


def check_owner(value: object, what: str = "owner") -> str:
    """`value` if it can name a session owner ([a-z0-9_]+, no '-'), else BadId."""
    if not isinstance(value, str) or not OWNER_PATTERN.fullmatch(value):
        raise BadId(f"{what} must match [a-z0-9_]+ (no '-'), got {value!r}")
    return value


def owner_of(sid: str) -> str | None:
    """The owner of a session id '<owner>-<rest>', or None for an id without an owner part."""
    head, sep, rest = sid.partition("-")
    return head if sep and rest and OWNER_PATTERN.fullmatch(head) else None


def check_root(root: object) -> str:
    """A key root such as 'showme' or 'acme/robots/showme' (chunks of [A-Za-z0-9_.-]+)."""
    if not isinstance(root, str) or not root or not all(ROOT_CHUNK.fullmatch(c) for c in root.split("/")):
        raise BadId(f"key root must be chunks of [A-Za-z0-9_.-]+ separated by '/', e.g. 'acme/robots/showme', got {root!r}")
    return root


def slug(text: str) -> str:
    """A key-safe id for free text: 'Slide around clockwise' -> 'slide_around_clockwise'."""
    out = re.sub(r"[^a-z0-9_-]+", "_", str(text).strip().lower()).strip("_")
    if not out:
        raise BadId(f"{text!r} has no letters or digits to make an id of")
    return out


def default_instance() -> str:
    """An instance id for this process: '<host>-<pid>', made key-safe."""
    return slug(f"{socket.gethostname()}-{os.getpid()}")


@dataclass(frozen=True, slots=True)
class Keys:
    """Key expressions under one root (default 'showme'); every method returns a str."""

    root: str = "showme"
    """Prefix of every key; a host system may put us under its own, e.g. 'acme/robots/showme'."""

    def __post_init__(self) -> None:
        check_root(self.root)

    @property
    def prefix(self) -> str:
        """'<root>/v1'."""
        return f"{self.root}/{VERSION}"

    def _key(self, _template: str, /, **ids: object) -> str:
        template, _kind = TEMPLATES[_template]
        chunks = {}
        for field, value in ids.items():
            if value is ANY:
                chunks[field] = "*"
            elif field == "owner":
                chunks[field] = check_owner(value, field)
            elif field == "role":
                if value not in ROLES:
                    raise BadId(f"role must be one of {', '.join(ROLES)}, got {value!r}")
                chunks[field] = value
            else:
                chunks[field] = check_id(value, field)
        return f"{self.prefix}/{template.format(**chunks)}"

    def alive(self, role: str | _Any, instance: str | _Any) -> str:
        return self._key("alive", role=role, instance=instance)

    def alive_all(self) -> str:
        """Every liveliness token of the API: '<root>/v1/alive/**'."""
        return f"{self.prefix}/alive/**"

    def info(self, role: str | _Any, instance: str | _Any) -> str:
        return self._key("info", role=role, instance=instance)

    def dialogue_start(self) -> str:
        return self._key("dialogue_start")

    def dialogue_input(self, sid: str | _Any) -> str:
        return self._key("dialogue_input", sid=sid)

    def dialogue_turn(self, sid: str | _Any) -> str:
        return self._key("dialogue_turn", sid=sid)

    def dialogue_state(self, sid: str | _Any) -> str:
        return self._key("dialogue_state", sid=sid)

    def dialogue_end(self) -> str:
        return self._key("dialogue_end")

    def dialogue_start_as(self, owner: str | _Any) -> str:
        """dialogue/start for sessions owned by `owner` (ids '<owner>-...'; the secure profile's ACL
        lets a user query only its own)."""
        return self._key("dialogue_start_as", owner=owner)

    def dialogue_end_as(self, owner: str | _Any) -> str:
        return self._key("dialogue_end_as", owner=owner)

    def dialogue_teach_as(self, owner: str | _Any) -> str:
        """dialogue/start for a teaching session of `owner` (ids '<owner>-...'): one that may teach new
        actions and forget them. The secure profile's ACL lets only teachers query it, each its own,
        and there only teaching sessions may change concepts."""
        return self._key("dialogue_teach_as", owner=owner)

    def dialogue_progress(self, sid: str | _Any) -> str:
        """Progress of a performance (sim.progress frames) while it runs."""
        return self._key("dialogue_progress", sid=sid)

    def replica_session(self, sid: str | _Any) -> str:
        """Agents' copies of a session (agent to agent)."""
        return self._key("replica_session", sid=sid)

    def replica_concept(self, name: str | _Any) -> str:
        """Agents' copies of a concept (agent to agent); `name` is its slug."""
        return self._key("replica_concept", name=name)

    def replica_sync(self) -> str:
        """An agent's whole replica (sessions and concepts), asked by an agent that starts."""
        return self._key("replica_sync")

    def dialogue_understood(self, sid: str | _Any) -> str:
        """The demonstration as the agent understood it (demo.understood)."""
        return self._key("dialogue_understood", sid=sid)

    def dialogue_setup(self, sid: str | _Any) -> str:
        """Where a typed demonstration begins (demo.setup)."""
        return self._key("dialogue_setup", sid=sid)

    def dialogue_performance(self, sid: str | _Any) -> str:
        """What the agent did when it performed (performance)."""
        return self._key("dialogue_performance", sid=sid)

    def audio(self, stream_id: str | _Any) -> str:
        return self._key("audio", stream_id=stream_id)

    def asr_transcribe(self) -> str:
        return self._key("asr_transcribe")

    def asr_partial(self, sid: str | _Any) -> str:
        return self._key("asr_partial", sid=sid)

    def asr_transcript(self, sid: str | _Any) -> str:
        return self._key("asr_transcript", sid=sid)

    def tts_audio(self, sid: str | _Any) -> str:
        return self._key("tts_audio", sid=sid)

    def scene_poses(self) -> str:
        return self._key("scene_poses")

    def demo(self, sid: str | _Any) -> str:
        return self._key("demo", sid=sid)

    def sim_reset(self) -> str:
        return self._key("sim_reset")

    def sim_state(self) -> str:
        return self._key("sim_state")

    def sim_execute(self) -> str:
        return self._key("sim_execute")

    def sim_drag(self) -> str:
        return self._key("sim_drag")

    def concepts(self) -> str:
        return self._key("concepts")

    def concept(self, name: str | _Any) -> str:
        """A concept's key; `name` is its slug (see `slug`), e.g. 'slide_around_clockwise'."""
        return self._key("concept", name=name)

    def error(self, role: str | _Any, sid: str | _Any) -> str:
        return self._key("error", role=role, sid=sid)

    def session_all(self, sid: str) -> str:
        """Everything published for one session ('<root>/v1/*/*/<sid>': its turns, states, errors,
        transcripts, records), for one subscriber that keeps their order."""
        return f"{self.prefix}/*/*/{check_id(sid, 'sid')}"

    def parse(self, key: str) -> tuple[str, dict[str, str]]:
        """(name in TEMPLATES, ids) of a concrete key under this root; BadId if it is none of ours."""
        key = str(key)
        head = self.prefix + "/"
        if not key.startswith(head):
            raise BadId(f"key {key!r} is not under {self.prefix!r}")
        chunks = key[len(head):].split("/")
        for name, (template, _kind) in TEMPLATES.items():
            parts = template.split("/")
            if len(parts) != len(chunks):
                continue
            ids: dict[str, str] = {}
            for part, chunk in zip(parts, chunks):
                if part.startswith("{"):
                    field = part[1:-1]
                    if field == "role" and chunk not in ROLES:
                        break
                    if field == "owner" and not OWNER_PATTERN.fullmatch(chunk):
                        break
                    if not ID_PATTERN.fullmatch(chunk):
                        break
                    ids[field] = chunk
                elif part != chunk:
                    break
            else:
                return name, ids
        raise BadId(f"key {key!r} is not a key of API {VERSION}; known: {', '.join(TEMPLATES)}")
