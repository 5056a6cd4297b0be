"""Messages on the bus (DESIGN.md section 5, docs/api.md): the envelope and one frozen dataclass per payload type.

After Wyoming: one class per message type, one way in (`decode`), one way out (`encode`).
These two are the only JSON code that touches the bus. Decoding is strict: our peers ship
together, so an unknown field, a wrong type or a missing field is a bug to report, with a
code (`MessageError.code`) the caller can act on:

| code | meaning |
|---|---|
| too_large | more bytes than the limit for this key (1 MiB; demo/ keys 8 MiB) |
| bad_json | not UTF-8 JSON, or NaN/Infinity |
| bad_envelope | not an object with exactly the envelope fields of the right types |
| bad_schema | a schema number this version does not read |
| unknown_type | a type not in PAYLOAD_TYPES (the message lists the known ones) |
| wrong_type | a known type, but not one this key takes |
| bad_payload | a payload field missing, unknown, or of the wrong type (the message names it) |
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
import types
import typing
import uuid
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, ClassVar, Union

from agent.dialogue import Act, Expects  # the dialogue layer's vocabularies, carried by dialogue.turn

SCHEMA = 1
"""Envelope and payload schema number; a change of shape is a new number."""

MAX_BYTES = 1 << 20
"""Default size limit of one message: 1 MiB."""

DEMO_MAX_BYTES = 8 << 20
"""Size limit of a whole demonstration (key demo/<sid>): 8 MiB, about 2 minutes of 30 Hz poses for 10 blocks."""

ENVELOPE_FIELDS = ("type", "schema", "id", "ts_ms", "session_id", "turn", "reply_to", "source", "data")
"""The envelope's fields, all required, in this order on the wire."""

ERROR_CODES = ("too_large", "bad_json", "bad_envelope", "bad_schema", "unknown_type", "wrong_type", "bad_payload")
"""Codes raised by decode; peers add their own (docs/api.md, 'Error codes')."""


class MessageError(ValueError):
    """A message that cannot be decoded or encoded, or a request a peer refuses, with a code."""

    def __init__(self, code: str, message: str, context: Mapping[str, Any] | None = None) -> None:
        super().__init__(f"{code}: {message}")
        self.code = code
        """One of ERROR_CODES, or a peer's own code (docs/api.md)."""
        self.message = message
        """What was expected and what came."""
        self.context = dict(context or {})
        """JSON-able details (field, key, limit...)."""


def check_ranges(msg: Any) -> None:
    """The documented ranges of a message's numbers (its class's RANGES: field -> (low, high or None));
    ValueError, which decoding reports as bad_payload. The JSON Schema (agent.bus.schema) has the same."""
    for name, (low, high) in type(msg).RANGES.items():
        value = getattr(msg, name)
        if value is not None and (value < low or (high is not None and value > high)):
            raise ValueError(f"{name} must be {f'in [{low:g}, {high:g}]' if high is not None else f'>= {low:g}'}, "
                             f"got {value!r}")


# --- closed vocabularies (Act and Expects: agent.dialogue's) --------------------------------

class Modality(str, Enum):
    """How a user turn came in."""

    TEXT = "text"
    SPEECH = "speech"


class AudioKind(str, Enum):
    """Place of an audio sample in its stream."""

    START = "start"
    CHUNK = "chunk"
    STOP = "stop"


# --- payloads -----------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class DialogueStartRequest:
    """Ask the agent for a session (queryable dialogue/start)."""

    TYPE: ClassVar[str] = "dialogue.start"
    session_id: str | None = None
    """Resume or name this session ([a-z0-9_-]+); None: the agent makes one."""


@dataclass(frozen=True, slots=True)
class DialogueStarted:
    """The agent's answer to dialogue.start."""

    TYPE: ClassVar[str] = "dialogue.started"
    session_id: str
    """The session's id, to use in dialogue/input/<sid> and friends."""
    agent: str | None = None
    """The one agent that owns the session, '<role>/<instance>' (several agents may share a bus)."""
    resumed: bool = False
    """True when the session existed already (a client coming back, or after an agent restart)."""
    prompt: "DialogueTurn | None" = None
    """For a resumed session: what the agent waits for now (its last question, said again), or None when idle."""
    teaching: bool = True
    """Whether the session may teach the agent new actions and make it forget them. Under the secure
    profile only sessions opened on dialogue/teach/<owner> (teachers only, by the ACL) may; without
    it every session may."""


@dataclass(frozen=True, slots=True)
class DialogueInput:
    """A user turn for a session (key dialogue/input/<sid>)."""

    TYPE: ClassVar[str] = "dialogue.input"
    text: str
    """What the user said or typed."""
    modality: Modality = Modality.TEXT
    """text or speech."""
    confidence: float | None = None
    """Recogniser confidence in [0, 1] for speech; None for typed text."""

    RANGES: ClassVar[Mapping[str, tuple[float, float | None]]] = {"confidence": (0.0, 1.0)}

    def __post_init__(self) -> None:
        check_ranges(self)


@dataclass(frozen=True, slots=True)
class PatternRef:
    """A pattern (DESIGN.md section 2): one part of a grouped question."""

    template: str
    feature: str
    roles: tuple[str, ...]
    op: str
    value: str | None = None


@dataclass(frozen=True, slots=True)
class Question:
    """The pattern a yes/no question asks about (DESIGN.md section 2; docs/api.md, "The question object").
    A grouped question asks about several at once: its fields are the first part's, and `patterns`
    and `parts` list every part."""

    template: str
    """initial (the first frame), final (the last), always (every frame), step (every frame and the
    next: value-free, "stays the same"), start_end (the first frame and the last)."""
    feature: str
    """The feature type (docs/features.md): mos, cardir, qdc, qtc_c1, qtc_c2, qtc_c3, qtc_c4, move_dir,
    turn, align, on."""
    roles: tuple[str, ...]
    """The roles it is about, one for mos/move_dir/turn, else a pair (first seen from the second): theme,
    landmark, or for a multi-object action last_moved and next_moved."""
    op: str
    """= != < <= > >= (the ordering ones only on ordered features: qdc)."""
    value: str | None
    """The value compared with (a letter of the feature's alphabet), or null for step and start_end."""
    binding: dict[str, str]
    """The request's roles to block ids."""
    confidence: float
    """q(p), the paper's confidence that the pattern holds, in [0, 1] (of a grouped question: the least of its parts')."""
    kind: str = "pattern"
    """pattern: a yes/no question about the one pattern above. group: "So around means: A, B and C. Is
    that right?", yes confirms every part, no is followed by a question of kind which. which: "Which part
    is wrong?", answered by the parts' numbers or order ("the second", "2 and 4", "the last two") or in
    words that name one part; "I don't know" has the agent ask the parts one by one."""
    patterns: tuple[PatternRef, ...] = ()
    """Of a group or which question: every part, in order."""
    parts: tuple[str, ...] = ()
    """Of a group or which question: every part in plain English, in order (as the question says them;
    "Which part is wrong?" numbers these)."""
    part_of: tuple[int, ...] = ()
    """Of a group or which question: for each of `patterns`, the 0-based index of the part that says it
    (a part said "at the start and at the end" says two patterns)."""

    RANGES: ClassVar[Mapping[str, tuple[float, float | None]]] = {"confidence": (0.0, 1.0)}

    def __post_init__(self) -> None:
        check_ranges(self)
        if self.kind not in ("pattern", "group", "which"):
            raise ValueError(f"kind must be pattern, group or which, got {self.kind!r}")


@dataclass(frozen=True, slots=True)
class DialogueTurn:
    """An agent turn (key dialogue/turn/<sid>)."""

    TYPE: ClassVar[str] = "dialogue.turn"
    text: str
    """What the agent says."""
    act: Act
    """The dialogue act."""
    expects: Expects = Expects.NONE
    """What the agent waits for next."""
    question: Question | None = None
    """For ask_confirm: the pattern asked about."""


@dataclass(frozen=True, slots=True)
class DialogueState:
    """The session's state after a transition (key dialogue/state/<sid>)."""

    TYPE: ClassVar[str] = "dialogue.state"
    state: str
    """State name (agent.dialogue.State values)."""
    previous: str | None = None
    """The state before the transition; None for the first."""


@dataclass(frozen=True, slots=True)
class DialogueEnd:
    """End a session (queryable dialogue/end)."""

    TYPE: ClassVar[str] = "dialogue.end"
    session_id: str
    """The session to end."""


@dataclass(frozen=True, slots=True)
class DialogueEnded:
    """The agent's answer to dialogue.end."""

    TYPE: ClassVar[str] = "dialogue.ended"
    session_id: str
    """The session that ended."""
    n_turns: int = 0
    """How many turns it had."""


@dataclass(frozen=True, slots=True)
class AudioChunk:
    """Meta data of one audio sample (the attachment of audio/<id> and tts/audio/<sid>; the payload is PCM)."""

    TYPE: ClassVar[str] = "audio.chunk"
    kind: AudioKind
    """start (no samples), chunk, or stop (no samples)."""
    seq: int
    """Sequence number in the stream, from 0."""
    sample_offset: int
    """Index of the first sample of this chunk in the stream."""
    session_id: str | None = None
    """The dialogue session the audio belongs to, if any."""
    rate: int = 16000
    """Samples per second; the payload is s16le mono."""

    RANGES: ClassVar[Mapping[str, tuple[float, float | None]]] = {"seq": (0, None), "sample_offset": (0, None),
                                                                   "rate": (1, None)}

    def __post_init__(self) -> None:
        check_ranges(self)


@dataclass(frozen=True, slots=True)
class Word:
    """One recognised word."""

    word: str
    """The word."""
    conf: float
    """Recogniser confidence in [0, 1]."""
    start: float
    """Start time in seconds from the start of the utterance."""
    end: float
    """End time in seconds."""

    RANGES: ClassVar[Mapping[str, tuple[float, float | None]]] = {"conf": (0.0, 1.0)}

    def __post_init__(self) -> None:
        check_ranges(self)


@dataclass(frozen=True, slots=True)
class AsrTranscript:
    """A partial or final transcript (asr/partial/<sid>, asr/transcript/<sid>, reply of asr/transcribe)."""

    TYPE: ClassVar[str] = "asr.transcript"
    text: str
    """The words, space-separated."""
    words: tuple[Word, ...] = ()
    """Per-word confidences and times (empty for partials)."""
    is_final: bool = True
    """False for a partial result."""
    confidence: float | None = None
    """For speech decoded for meaning: the calibrated probability in [0, 1] that the meaning is what
    was said (docs/speech.md); None otherwise (the words' conf are Vosk's)."""


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (qx, qy, qz, qw) of a rotation by yaw radians about z."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


@dataclass(frozen=True, slots=True)
class ObjectPose:
    """One object in a pose frame."""

    id: str
    """Object id ([a-z0-9_-]+)."""
    colour: str
    """Palette name or '#rrggbb' (sim.scene.PALETTE)."""
    size: float
    """Cube edge in metres."""
    position: tuple[float, float, float]
    """x, y, z of the centre in metres, table frame (x east, y north, z up; table top z = 0)."""
    orientation: tuple[float, float, float, float] | None = None
    """Quaternion qx, qy, qz, qw; null or absent: see yaw."""
    yaw: float | None = None
    """Rotation about z in radians, counter-clockwise seen from above. Give yaw, orientation or
    both (yaw wins; the other is derived from it). With neither (absent or null) the pose does
    not show how the block is turned: a demonstration made of such poses has no orientations,
    and the agent asks nothing about turning or lining up from it (docs/api.md, 'Demonstrations')."""
    observed: bool = True
    """False: a camera tracker did not see the object in this frame (a hand over its marker) and
    repeats the last pose it saw; capture fills such stretches in (sim.capture)."""

    def __post_init__(self) -> None:
        if self.yaw is not None:
            if self.orientation is None:
                object.__setattr__(self, "orientation", yaw_quaternion(self.yaw))
        elif self.orientation is not None:
            qx, qy, qz, qw = self.orientation
            if not (qx * qx + qy * qy + qz * qz + qw * qw) > 0:
                raise ValueError("orientation must be a quaternion, not all zeros")
            # the heading about z (the z-y-x Euler yaw), whatever the quaternion's length
            object.__setattr__(self, "yaw", math.atan2(2 * (qw * qz + qx * qy), qw * qw + qx * qx - qy * qy - qz * qz))

    @property
    def shows_orientation(self) -> bool:
        """Whether this pose says how the block is turned (a yaw or an orientation was given)."""
        return self.yaw is not None


@dataclass(frozen=True, slots=True)
class ScenePoses:
    """One frame of the scene (key scene/poses; frames of demo and sim results)."""

    TYPE: ClassVar[str] = "scene.poses"
    t: float
    """Seconds on the publisher's clock (sim: simulated time since reset; tracker: since start)."""
    objects: tuple[ObjectPose, ...] = ()
    """The objects seen in this frame."""


@dataclass(frozen=True, slots=True)
class DemoMessage:
    """A whole recorded demonstration for a session that awaits one (key demo/<sid>; limit DEMO_MAX_BYTES)."""

    TYPE: ClassVar[str] = "demo"
    frames: tuple[ScenePoses, ...]
    """Pose frames in time order."""
    binding: dict[str, str] = field(default_factory=dict)
    """Request roles to object ids, e.g. {"theme": "red", "landmark": "green"}."""


@dataclass(frozen=True, slots=True)
class SimReset:
    """Set up a scene (queryable sim/reset)."""

    TYPE: ClassVar[str] = "sim.reset"
    scene: dict[str, Any]
    """A scene document (docs/scene.md: schema, table, block_size, objects)."""


@dataclass(frozen=True, slots=True)
class SimState:
    """The simulator's current scene (reply of sim/reset and sim/state)."""

    TYPE: ClassVar[str] = "sim.state"
    scene: dict[str, Any]
    """The scene document as it is now (positions after any execution)."""
    poses: ScenePoses
    """The current frame, with 3-D poses."""


class DragKind(str, Enum):
    """What a pointer on the table did (sim/drag)."""

    PRESS = "press"
    MOVE = "move"
    RELEASE = "release"


@dataclass(frozen=True, slots=True)
class SimDrag:
    """A pointer dragging a block on the table, in table coordinates (queryable sim/drag; the reply
    is the same type with `obj` = the block held after it, null when none)."""

    TYPE: ClassVar[str] = "sim.drag"
    kind: DragKind
    """press (pick up the block under the point), move (the held block follows), release (put it down)."""
    x: float
    """Metres east of the table centre."""
    y: float
    """Metres north of the table centre."""
    obj: str | None = None
    """In the reply: the block being dragged (or still settling after release), null when none."""


class StepOp(str, Enum):
    """Primitive steps of the planner (DESIGN.md section 4)."""

    MOVE = "move"
    ROTATE = "rotate"
    PLACE = "place"


@dataclass(frozen=True, slots=True)
class Step:
    """One primitive step: slide obj to (x, y), turn obj in place to the yaw `angle`, or pick
    obj up and put it down at (x, y) on the block `on` (or on the table when `on` is None)."""

    op: StepOp
    """move, rotate or place."""
    obj: str
    """Object id."""
    x: float | None = None
    """Target x in metres (move and place)."""
    y: float | None = None
    """Target y in metres (move and place)."""
    angle: float | None = None
    """Target yaw in radians, absolute, counter-clockwise seen from above (rotate only)."""
    on: str | None = None
    """The block to put obj on (place only; None: on the table)."""

    def __post_init__(self) -> None:
        if self.op in (StepOp.MOVE, StepOp.PLACE) and (self.x is None or self.y is None or self.angle is not None):
            raise ValueError(f"a {self.op.value} step has x and y and no angle")
        if self.op == StepOp.ROTATE and (self.angle is None or self.x is not None or self.y is not None):
            raise ValueError("a rotate step has an angle and no x, y")
        if self.op != StepOp.PLACE and self.on is not None:
            raise ValueError("only a place step puts a block on another")

    def to_op(self) -> dict[str, Any]:
        """The executor's form: {"op": "move", "obj", "x", "y"}, {"op": "rotate", "obj", "angle"}
        or {"op": "place", "obj", "x", "y", "on"}."""
        if self.op == StepOp.MOVE:
            return {"op": "move", "obj": self.obj, "x": self.x, "y": self.y}
        if self.op == StepOp.PLACE:
            return {"op": "place", "obj": self.obj, "x": self.x, "y": self.y, "on": self.on}
        return {"op": "rotate", "obj": self.obj, "angle": self.angle}

    @classmethod
    def from_op(cls, doc: Mapping[str, Any]) -> "Step":
        """The wire form of an executor step document (the inverse of to_op)."""
        if doc["op"] == "move":
            return cls(op=StepOp.MOVE, obj=doc["obj"], x=float(doc["x"]), y=float(doc["y"]))
        if doc["op"] == "place":
            return cls(op=StepOp.PLACE, obj=doc["obj"], x=float(doc["x"]), y=float(doc["y"]), on=doc.get("on"))
        return cls(op=StepOp.ROTATE, obj=doc["obj"], angle=float(doc["angle"]))


@dataclass(frozen=True, slots=True)
class SimExecute:
    """Execute steps in order (queryable sim/execute)."""

    TYPE: ClassVar[str] = "sim.execute"
    steps: tuple[Step, ...]
    """The steps."""
    progress: bool = True
    """Send a sim.progress reply after each step."""


@dataclass(frozen=True, slots=True)
class SimProgress:
    """A step starts (a reply of sim/execute before the final sim.result)."""

    TYPE: ClassVar[str] = "sim.progress"
    step: int
    """Index of the step that just started, from 0."""
    n_steps: int
    """Number of steps requested."""
    status: str = "started"
    """started (the only value in schema 1; per-step outcomes come in sim.result)."""
    frame: ScenePoses | None = None
    """The scene as the step starts."""


@dataclass(frozen=True, slots=True)
class StepResult:
    """How one step went (sim.executor.StepResult on the wire)."""

    index: int
    """Position of the step in the request, from 0."""
    step: Step
    """The step as requested."""
    status: str
    """ok, collision, unreachable (not executed), error, skipped (after a failure), or fell
    (a placed block did not stay where it was put, or knocked another)."""
    collided_with: str | None = None
    """For collision: the block in the way."""
    pushed: tuple[str, ...] = ()
    """Other blocks that physics moved during the step."""
    message: str = ""
    """Details for a person, for any status but ok."""
    final: tuple[float, float, float] | None = None
    """The mover's x, y (metres) and yaw (radians) after the step, if it was executed."""


@dataclass(frozen=True, slots=True)
class SimResult:
    """The final reply of sim/execute."""

    TYPE: ClassVar[str] = "sim.result"
    status: str
    """ok when every step was ok, else the first failing step's status."""
    steps: tuple[StepResult, ...] = ()
    """Per-step results, in order."""
    trajectory: tuple[ScenePoses, ...] = ()
    """The executed motion, 30 Hz frames."""


@dataclass(frozen=True, slots=True)
class UnderstoodDemo:
    """A demonstration as the agent understood it (key dialogue/understood/<sid>; limit DEMO_MAX_BYTES):
    published before the first turn that follows a usable demonstration."""

    TYPE: ClassVar[str] = "demo.understood"
    concept: str
    """The concept it is learning from the demonstration."""
    binding: dict[str, str]
    """The request's roles to the demonstration's blocks, as the agent bound them."""
    frames: tuple[ScenePoses, ...]
    """The key frames it mined: smoothed, unobserved stretches dropped, one every half block of motion."""
    n_frames: int
    """How many frames the demonstration it received had."""


@dataclass(frozen=True, slots=True)
class DemoSetup:
    """Where a typed demonstration begins (key dialogue/setup/<sid>): published before the turn that
    says so ("first put the red block to the north of the blue block"), and again when 'undo' takes
    such a placing back. The recording then starts with the blocks there."""

    TYPE: ClassVar[str] = "demo.setup"
    concept: str
    """The concept being shown."""
    frame: ScenePoses
    """Every block where the demonstration begins."""
    table: tuple[float, float]
    """The table's size (metres, x by y) the blocks stand on."""
    placed: tuple[str, ...] = ()
    """The blocks the person's words put there (empty: the last one was taken back)."""


@dataclass(frozen=True, slots=True)
class Performance:
    """What the agent did when it performed a concept (key dialogue/performance/<sid>; limit
    DEMO_MAX_BYTES): published before the perform_done turn."""

    TYPE: ClassVar[str] = "performance"
    concept: str
    """The concept performed."""
    binding: dict[str, str]
    """Its roles to the blocks it moved."""
    ok: bool
    """Planned, executed, and the executed trajectory checked as an instance of the concept."""
    message: str
    """What went right or wrong, for a person."""
    steps: tuple[StepResult, ...] = ()
    """The steps executed, with their outcomes (sim.result's steps)."""
    trajectory: tuple[ScenePoses, ...] = ()
    """The executed motion, 30 Hz frames from the scene's start (empty when nothing was executed)."""


@dataclass(frozen=True, slots=True)
class ConceptSummary:
    """One learned concept in a listing."""

    name: str
    """The concept's name, e.g. 'slide around clockwise'."""
    key: str
    """Its slug for the key concepts/<key> (agent.bus.keys.slug)."""
    roles: tuple[str, ...] = ()
    """Argument roles."""
    parent: str | None = None
    """The concept it refines, if any."""


@dataclass(frozen=True, slots=True)
class ConceptList:
    """Learned concepts (reply of queryable concepts)."""

    TYPE: ClassVar[str] = "concept.list"
    concepts: tuple[ConceptSummary, ...] = ()
    """One summary per concept."""


@dataclass(frozen=True, slots=True)
class ConceptDoc:
    """One learned concept in full (reply of queryable concepts/<key>)."""

    TYPE: ClassVar[str] = "concept.doc"
    concept: dict[str, Any]
    """The concept document (agent.core.concepts.Concept.to_json, with its own schema)."""


@dataclass(frozen=True, slots=True)
class Info:
    """What a peer is and can do (queryable <role>/<instance>/info)."""

    TYPE: ClassVar[str] = "info"
    version: str
    """showme version."""
    role: str = ""
    """The peer's role (agent.bus.keys.ROLES)."""
    capabilities: tuple[str, ...] = ()
    """Key names (agent.bus.keys.TEMPLATES) it serves or publishes."""
    models: dict[str, str] = field(default_factory=dict)
    """Models in use, name -> identifier (e.g. {"asr": "vosk-model-small-en-us-0.15"})."""


@dataclass(frozen=True, slots=True)
class Error:
    """An error: the body of every reply_err and of error/<role>/<sid> publications."""

    TYPE: ClassVar[str] = "error"
    code: str
    """A code from docs/api.md ('Error codes')."""
    message: str
    """What was expected and what came, for a person."""
    context: dict[str, Any] = field(default_factory=dict)
    """JSON details: key, field, limit, step..."""


@dataclass(frozen=True, slots=True)
class ReplicaSession:
    """An agent's copy of a dialogue session, for the other agents (replica/session/<sid>, replica/sync)."""

    TYPE: ClassVar[str] = "replica.session"
    session_id: str
    """The session."""
    owner: str
    """'agent/<instance>' that serves it now."""
    seq: int
    """Inputs handled so far (the newer copy has the larger seq)."""
    snapshot: dict[str, Any] | None = None
    """agent.session.Session.snapshot(), or None once the session ended."""


@dataclass(frozen=True, slots=True)
class ReplicaConcept:
    """An agent's copy of a learned concept, for the other agents (replica/concept/<key>, replica/sync)."""

    TYPE: ClassVar[str] = "replica.concept"
    name: str
    """The concept's name."""
    updated_ms: int
    """When it was learned or forgotten (the later change wins)."""
    concept: dict[str, Any] | None = None
    """The concept document, or None once it was forgotten."""


PAYLOAD_TYPES: Mapping[str, type] = {cls.TYPE: cls for cls in (
    DialogueStartRequest, DialogueStarted, DialogueInput, DialogueTurn, DialogueState,
    DialogueEnd, DialogueEnded, AudioChunk, AsrTranscript, ScenePoses, DemoMessage,
    SimReset, SimState, SimExecute, SimProgress, SimResult, SimDrag, UnderstoodDemo, DemoSetup, Performance,
    ConceptList, ConceptDoc, Info, Error, ReplicaSession, ReplicaConcept,
)}
"""Every payload type by its wire name: the whole table."""

if len(PAYLOAD_TYPES) != 26:  # a duplicate TYPE would silently shadow a class
    raise RuntimeError("duplicate TYPE in PAYLOAD_TYPES")

MAX_BYTES_BY_TYPE: Mapping[str, int] = {t.TYPE: DEMO_MAX_BYTES for t in (DemoMessage, SimResult, UnderstoodDemo, Performance,
                                                                   ReplicaSession, ReplicaConcept)}
"""Types allowed past MAX_BYTES (a whole demo; a long trajectory)."""


@dataclass(frozen=True, slots=True)
class Envelope:
    """A decoded message: the header fields and the payload as its dataclass."""

    type: str
    """The payload's wire type (a PAYLOAD_TYPES key)."""
    data: Any
    """The payload dataclass instance."""
    id: str
    """Message id (hex), unique per message."""
    ts_ms: int
    """Sender's wall clock, milliseconds since the epoch."""
    session_id: str | None = None
    """Dialogue session, if the message belongs to one."""
    turn: int | None = None
    """Turn number in the session (stale replies carry an old one)."""
    reply_to: str | None = None
    """Id of the message this one answers."""
    source: str | None = None
    """Sender, '<role>/<instance>'."""
    schema: int = SCHEMA
    """Schema number."""


def encoding_of(type_name: str) -> str:
    """The zenoh encoding string of a payload type: 'application/json;showme.<type>/1'."""
    return f"application/json;showme.{type_name}/{SCHEMA}"


# --- to JSON ------------------------------------------------------------------------------

def _to_json(value: Any) -> Any:
    if isinstance(value, Enum):
        return value.value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _to_json(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (list, tuple)):
        return [_to_json(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _to_json(v) for k, v in value.items()}
    if hasattr(value, "item") and hasattr(value, "dtype"):  # numpy scalar
        return value.item()
    if hasattr(value, "tolist") and hasattr(value, "dtype"):  # numpy array
        return value.tolist()
    return value


def to_json(msg: Any) -> dict[str, Any]:
    """The payload `data` object of a payload dataclass."""
    if type(msg) not in PAYLOAD_TYPES.values():
        raise MessageError("unknown_type", f"{type(msg).__name__} is not a payload type; known: {', '.join(PAYLOAD_TYPES)}")
    return _to_json(msg)


def encode(
    msg: Any,
    *,
    session_id: str | None = None,
    turn: int | None = None,
    reply_to: str | None = None,
    source: str | None = None,
    msg_id: str | None = None,
    ts_ms: int | None = None,
    max_bytes: int | None = None,
) -> bytes:
    """The wire bytes of a payload dataclass in its envelope (UTF-8 JSON).

    Raises MessageError bad_payload for values JSON cannot hold (NaN, infinity, sets),
    too_large past the type's limit (MAX_BYTES_BY_TYPE, else MAX_BYTES).
    """
    data = to_json(msg)
    doc = {
        "type": msg.TYPE, "schema": SCHEMA, "id": msg_id or uuid.uuid4().hex,
        "ts_ms": int(time.time() * 1000) if ts_ms is None else int(ts_ms),
        "session_id": session_id, "turn": turn, "reply_to": reply_to, "source": source, "data": data,
    }
    try:
        out = json.dumps(doc, ensure_ascii=False, allow_nan=False, separators=(",", ":")).encode("utf-8")
    except (TypeError, ValueError) as err:
        raise MessageError("bad_payload", f"{msg.TYPE}: cannot be written as JSON: {err}") from None
    limit = max_bytes if max_bytes is not None else MAX_BYTES_BY_TYPE.get(msg.TYPE, MAX_BYTES)
    if len(out) > limit:
        raise MessageError("too_large", f"{msg.TYPE} message of {len(out)} bytes exceeds the limit of {limit} bytes",
                           {"size": len(out), "limit": limit})
    return out


def error_body(code: str, message: str, context: Mapping[str, Any] | None = None, *, reply_to: str | None = None,
               source: str | None = None, session_id: str | None = None) -> bytes:
    """Encoded Error message, for reply_err and error/ publications."""
    return encode(Error(code=code, message=message, context=dict(context or {})),
                  reply_to=reply_to, source=source, session_id=session_id)


# --- from JSON ----------------------------------------------------------------------------

def _describe(value: Any) -> str:
    text = json.dumps(value) if isinstance(value, (str, int, float, bool, type(None))) else type(value).__name__
    return text if len(text) <= 60 else text[:57] + "..."


def _bad(path: str, expected: str, value: Any) -> MessageError:
    return MessageError("bad_payload", f"{path}: expected {expected}, got {_describe(value)}", {"field": path})


_HINTS: dict[type, dict[str, Any]] = {}


def _hints(cls: type) -> dict[str, Any]:
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def _from_json(tp: Any, value: Any, path: str) -> Any:
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if origin in (Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None:
            if type(None) in args:
                return None
            raise _bad(path, "a value", None)
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return _from_json(inner[0], value, path)
        for a in inner:
            try:
                return _from_json(a, value, path)
            except MessageError:
                continue
        raise _bad(path, " or ".join(getattr(a, "__name__", str(a)) for a in inner), value)
    if tp is str:
        if not isinstance(value, str):
            raise _bad(path, "a string", value)
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise _bad(path, "true or false", value)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _bad(path, "an integer", value)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _bad(path, "a number", value)
        try:
            return float(value)
        except OverflowError:
            raise _bad(path, "a finite number", value) from None
    if isinstance(tp, type) and issubclass(tp, Enum):
        try:
            return tp(value)
        except ValueError:
            raise _bad(path, "one of " + ", ".join(m.value for m in tp), value) from None
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list):
            raise _bad(path, "a list", value)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_from_json(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise _bad(path, f"a list of {len(args)} items", value)
        return tuple(_from_json(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if origin is dict:
        key_tp, val_tp = typing.get_args(tp)
        if not isinstance(value, dict):
            raise _bad(path, "an object", value)
        return {k: _from_json(val_tp, v, f"{path}.{k}") for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        return _dataclass_from_json(tp, value, path)
    raise TypeError(f"messages: no decoder for {tp!r} at {path}")  # our bug, not the sender's


def _dataclass_from_json(cls: type, value: Any, path: str) -> Any:
    if not isinstance(value, dict):
        raise _bad(path or cls.__name__, "an object", value)
    hints = _hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    prefix = f"{path}." if path else ""
    unknown = sorted(set(value) - set(fields))
    if unknown:
        raise MessageError("bad_payload", f"{prefix}{unknown[0]}: unknown field of {cls.__name__}; "
                           f"fields: {', '.join(fields)}", {"field": f"{prefix}{unknown[0]}"})
    kwargs = {}
    for name, f in fields.items():
        if name not in value:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise MessageError("bad_payload", f"{prefix}{name}: missing field of {cls.__name__}",
                                   {"field": f"{prefix}{name}"})
            continue
        kwargs[name] = _from_json(hints[name], value[name], f"{prefix}{name}")
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as err:
        raise MessageError("bad_payload", f"{path or cls.__name__}: {err}", {"field": path}) from None


def from_json(cls: type, data: Any) -> Any:
    """A payload dataclass from its `data` object (strict; MessageError bad_payload)."""
    return _dataclass_from_json(cls, data, "")


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"number {text[:20]} is out of range")
    return value


def decode(data: bytes | bytearray | memoryview, max_bytes: int | None = MAX_BYTES,
           expect: tuple[type, ...] | type | None = None) -> Envelope:
    """The Envelope of wire bytes; MessageError with one of ERROR_CODES when they are not a valid message.

    `max_bytes`: the limit for this key (default 1 MiB; DEMO_MAX_BYTES for demo/ keys);
    None: the limit of the message's own type (MAX_BYTES_BY_TYPE, else MAX_BYTES), for
    replies whose type the caller does not know in advance. `expect`: the payload class(es) this key takes;
    another known type is wrong_type.
    """
    raw = bytes(data)
    by_type = max_bytes is None
    if by_type:
        max_bytes = max(MAX_BYTES, *MAX_BYTES_BY_TYPE.values())
    if len(raw) > max_bytes:
        raise MessageError("too_large", f"message of {len(raw)} bytes exceeds the limit of {max_bytes} bytes",
                           {"size": len(raw), "limit": max_bytes})
    try:
        doc = json.loads(raw.decode("utf-8"), parse_constant=_no_constant, parse_float=_finite_float)
    except UnicodeDecodeError as err:
        raise MessageError("bad_json", f"not UTF-8 text: {err.reason} at byte {err.start}") from None
    except (ValueError, RecursionError) as err:
        raise MessageError("bad_json", f"not JSON: {err}") from None
    if not isinstance(doc, dict):
        raise MessageError("bad_envelope", f"a message is a JSON object with {', '.join(ENVELOPE_FIELDS)}; got {type(doc).__name__}")
    missing = [k for k in ENVELOPE_FIELDS if k not in doc]
    unknown = sorted(set(doc) - set(ENVELOPE_FIELDS))
    if missing or unknown:
        parts = ([f"missing {', '.join(missing)}"] if missing else []) + ([f"unknown {', '.join(unknown)}"] if unknown else [])
        raise MessageError("bad_envelope", f"envelope fields: {'; '.join(parts)}", {"missing": missing, "unknown": unknown})
    schema = doc["schema"]
    if isinstance(schema, bool) or not isinstance(schema, int):
        raise MessageError("bad_envelope", f"schema: expected an integer, got {_describe(schema)}", {"field": "schema"})
    if schema != SCHEMA:
        raise MessageError("bad_schema", f"schema {schema} is not supported; this version reads schema {SCHEMA}",
                           {"schema": schema, "supported": [SCHEMA]})
    checks = (("type", str, False), ("id", str, False), ("ts_ms", int, False), ("session_id", str, True),
              ("turn", int, True), ("reply_to", str, True), ("source", str, True))
    for name, tp, nullable in checks:
        v = doc[name]
        if v is None and nullable:
            continue
        if isinstance(v, bool) or not isinstance(v, tp):
            raise MessageError("bad_envelope", f"{name}: expected {'an integer' if tp is int else 'a string'}"
                               f"{' or null' if nullable else ''}, got {_describe(v)}", {"field": name})
    type_name = doc["type"]
    cls = PAYLOAD_TYPES.get(type_name)
    if cls is None:
        raise MessageError("unknown_type", f"unknown message type {type_name!r}; known: {', '.join(PAYLOAD_TYPES)}",
                           {"type": type_name, "known": list(PAYLOAD_TYPES)})
    if by_type and len(raw) > MAX_BYTES_BY_TYPE.get(type_name, MAX_BYTES):
        limit = MAX_BYTES_BY_TYPE.get(type_name, MAX_BYTES)
        raise MessageError("too_large", f"{type_name} message of {len(raw)} bytes exceeds the limit of {limit} bytes",
                           {"size": len(raw), "limit": limit})
    if expect is not None:
        allowed = expect if isinstance(expect, tuple) else (expect,)
        if cls not in allowed:
            raise MessageError("wrong_type", f"expected {' or '.join(c.TYPE for c in allowed)}, got {type_name}",
                               {"type": type_name, "expected": [c.TYPE for c in allowed]})
    payload = _dataclass_from_json(cls, doc["data"], "")
    return Envelope(type=type_name, data=payload, id=doc["id"], ts_ms=doc["ts_ms"], session_id=doc["session_id"],
                    turn=doc["turn"], reply_to=doc["reply_to"], source=doc["source"], schema=schema)


def decode_error(data: bytes | bytearray | memoryview) -> Error:
    """The Error inside a reply_err body; a body that is not one becomes Error('bad_reply', ...)."""
    try:
        env = decode(data, expect=Error)
    except MessageError as err:
        return Error(code="bad_reply", message=f"error reply is not an error message ({err})")
    return env.data


def is_finite_number(value: Any) -> bool:
    """True for a JSON number that is finite (helper for peers' own checks)."""
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
