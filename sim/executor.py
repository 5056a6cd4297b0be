"""Executing Move/Rotate/Place steps in the pybullet world under physics (docs/scene.md).

A Move or Rotate drives one block along a straight segment (or turns it in place) through a
fixed constraint whose target advances in small increments (about 0.25 m/s, 240 Hz physics).
Before each increment the block's next footprint is checked against every other block; a step
that would run into one stops short and reports `collision` with it. A Place picks a block up,
carries it above every other block and sets it down on the table or on another block, with a
hand's ease-in/ease-out; then it lets go and physics decides whether it stays (a block that
slides off, tips or knocks another reports `fell`). Poses (with heights) are sampled at 30 Hz.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from agent.core.concepts import Demonstration
from sim.scene import Block, off_table_by, separation
from sim.world import SimError, World, poses_frame

_LOGGER = logging.getLogger(__name__)

__all__ = ["Execution", "Move", "Place", "Rotate", "StepError", "StepResult", "StepStatus", "execute",
           "parse_step", "poses_frame"]

SPEED_M_S = 0.25
"""Default sliding speed."""
ANGULAR_SPEED_RAD_S = math.pi / 2
"""Default turning speed."""
SAMPLE_HZ = 30
"""Trajectory sampling rate (and rate of progress callbacks)."""
CLEARANCE_M = 0.001
"""A block stops when its next footprint would come closer than this to another block."""
REACHED_M = 0.002
"""Settling ends when the block is this close to its target and nearly at rest."""
REACHED_RAD = 0.005
"""... and turned to within this of its target yaw."""
PUSHED_M = 0.001
"""Another block that moved more than this (or turned more than PUSHED_RAD) during a step was pushed."""
PUSHED_RAD = 0.02
MAX_FORCE_N = 20.0
"""Force limit of the constraint that drives a block."""
SETTLE_S = 0.5
"""Longest time spent letting a block come to rest at the end of a step."""
GOAL_TOLERANCE_M = 0.005
"""A step whose block ends farther than this from its target is reported as an error."""
LIFT_CLEARANCE = 1.5
"""A Place carries its block with its bottom this many block sizes above every other block's top."""
VERTICAL_SPEED_FACTOR = 0.5
"""A Place lifts and lowers at this fraction of the speed it carries with: the block comes
down onto its support from straight above, and an observer sees it come down (the last
key frames of the move are vertical, not the end of the carry blurred into the descent)."""
PLACE_SETTLE_S = 1.0
"""Time a placed block is watched after it is let go (it stays, or it falls)."""
PLACE_TOLERANCE = 0.25
"""A placed block that ends farther than this (block sizes) from where it was put, along the
table or in height, has fallen (or was knocked off)."""

ProgressCallback = Callable[[int, int, dict], None]
"""on_progress(step_index, n_steps, frame): frame is a poses_frame dict, called at SAMPLE_HZ."""


class StepError(ValueError):
    """A step document that is not well formed."""


class StepStatus(str, Enum):
    """Outcome of one step."""

    OK = "ok"
    COLLISION = "collision"
    UNREACHABLE = "unreachable"
    ERROR = "error"
    SKIPPED = "skipped"
    FELL = "fell"


@dataclass(frozen=True, slots=True)
class Move:
    """Slide block `obj` in a straight line until its centre is at (x, y); its yaw is kept."""

    obj: str
    """Block id."""
    x: float
    """Target x of the centre, metres in the table frame."""
    y: float
    """Target y of the centre, metres in the table frame."""

    def to_json(self) -> dict[str, Any]:
        return {"op": "move", "obj": self.obj, "x": self.x, "y": self.y}


@dataclass(frozen=True, slots=True)
class Rotate:
    """Turn block `obj` in place to the absolute yaw `angle`, the shorter way round."""

    obj: str
    """Block id."""
    angle: float
    """Target yaw in radians, counter-clockwise seen from above (absolute, not a change)."""

    def to_json(self) -> dict[str, Any]:
        return {"op": "rotate", "obj": self.obj, "angle": self.angle}


@dataclass(frozen=True, slots=True)
class Place:
    """Pick block `obj` up, carry it above the others and put it down with its centre over
    (x, y): on the block `on` (resting on its top face) or, with on=None, on the table; its
    yaw is kept. Physics decides whether it stays there."""

    obj: str
    """Block id."""
    x: float
    """Target x of the centre, metres in the table frame."""
    y: float
    """Target y of the centre, metres in the table frame."""
    on: str | None = None
    """The block to put it on, or None for the table."""

    def to_json(self) -> dict[str, Any]:
        return {"op": "place", "obj": self.obj, "x": self.x, "y": self.y, "on": self.on}


Step = Move | Rotate | Place

_STEP_FIELDS = {"move": ("obj", "x", "y"), "rotate": ("obj", "angle"), "place": ("obj", "x", "y")}
_OPTIONAL_FIELDS = {"place": ("on",)}


def parse_step(doc: Any) -> Step:
    """A Move, Rotate or Place from its JSON form {"op": "move", "obj", "x", "y"} /
    {"op": "rotate", "obj", "angle"} / {"op": "place", "obj", "x", "y", "on": ID or null}."""
    if isinstance(doc, (Move, Rotate, Place)):
        return doc
    if not isinstance(doc, Mapping):
        raise StepError(f"a step is an object like {{\"op\": \"move\", \"obj\": \"red\", \"x\": 0.1, \"y\": 0.0}}, got {doc!r}")
    op = doc.get("op")
    if op not in _STEP_FIELDS:
        raise StepError(f"unknown op {op!r}; known: {', '.join(_STEP_FIELDS)}")
    fields = _STEP_FIELDS[op]
    optional = _OPTIONAL_FIELDS.get(op, ())
    unknown = sorted(set(doc) - {"op", *fields, *optional})
    if unknown:
        raise StepError(f"{op}: unknown key(s) {', '.join(map(repr, unknown))}; allowed: op, {', '.join(fields + optional)}")
    for name in fields:
        if name not in doc:
            raise StepError(f"{op}: lacks field {name!r}")
    if not isinstance(doc["obj"], str):
        raise StepError(f"{op}: obj must be a block id string, got {doc['obj']!r}")
    values = {}
    for name in fields[1:]:
        value = doc[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise StepError(f"{op}: {name} must be a finite number, got {value!r}")
        values[name] = float(value)
    if op == "place":
        on = doc.get("on")
        if on is not None and not isinstance(on, str):
            raise StepError(f"place: on must be a block id string or null, got {on!r}")
        if on == doc["obj"]:
            raise StepError(f"place: a block cannot be put on itself ({on!r})")
        return Place(doc["obj"], on=on, **values)
    return Move(doc["obj"], **values) if op == "move" else Rotate(doc["obj"], **values)


def _step_json(step: Any) -> Any:
    return step.to_json() if isinstance(step, (Move, Rotate, Place)) else step


@dataclass(frozen=True, slots=True)
class StepResult:
    """What happened to one step."""

    index: int
    """Position of the step in the plan, from 0."""
    step: Any
    """The step as given (its JSON form)."""
    status: StepStatus
    """ok, collision, unreachable (not executed), error (not executed or failed), skipped (after a failure)."""
    collided_with: str | None = None
    """For collision: the block that the mover stopped short of (or touched)."""
    pushed: tuple[str, ...] = ()
    """Other blocks that physics moved during the step (only when hit)."""
    message: str = ""
    """Human-readable reason for any status but ok."""
    final: tuple[float, float, float] | None = None
    """The mover's x, y (metres) and yaw (radians) after the step, if it was executed."""

    @property
    def is_ok(self) -> bool:
        return self.status is StepStatus.OK

    def to_json(self) -> dict[str, Any]:
        return {"index": self.index, "step": _step_json(self.step), "status": self.status.value,
                "with": self.collided_with, "pushed": list(self.pushed), "message": self.message,
                "final": None if self.final is None else [round(v, 6) for v in self.final]}

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> "StepResult":
        """The StepResult of a `to_json` document."""
        final = doc.get("final")
        return cls(int(doc["index"]), doc["step"], StepStatus(doc["status"]), collided_with=doc.get("with"),
                   pushed=tuple(doc.get("pushed", ())), message=str(doc.get("message", "")),
                   final=None if final is None else (float(final[0]), float(final[1]), float(final[2])))


@dataclass(frozen=True, slots=True, eq=False)
class Execution:
    """The outcome of executing a plan: per-step results and the trajectory sampled at SAMPLE_HZ."""

    steps: tuple[StepResult, ...]
    """One result per step, in order."""
    t: np.ndarray
    """Seconds since the first frame, shape (n_frames,)."""
    pos: np.ndarray
    """x, y of each block's centre, metres, shape (n_frames, n_objects, 2)."""
    yaw: np.ndarray
    """Yaw of each block, radians, shape (n_frames, n_objects)."""
    objects: tuple[str, ...]
    """Block ids in the order of the second axis."""
    colours: tuple[str, ...]
    """Colour of each block (sim.scene.PALETTE names or '#rrggbb')."""
    sizes: tuple[float, ...]
    """Edge of each block in metres."""
    table_size: tuple[float, float]
    """Table extent in metres along x and y."""
    block_size: float
    """The scene's block size in metres."""
    z: np.ndarray | None = None
    """Height of each block's centre above the table top, metres, shape (n_frames, n_objects)."""

    def __post_init__(self) -> None:
        for name in ("t", "pos", "yaw", "z"):
            if getattr(self, name) is None:
                continue
            arr = np.array(getattr(self, name), dtype=float, copy=True)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        n = len(self.objects)
        if self.pos.shape != (self.t.shape[0], n, 2) or self.yaw.shape != (self.t.shape[0], n) or \
                (self.z is not None and self.z.shape != (self.t.shape[0], n)):
            raise SimError(f"trajectory shapes disagree: t {self.t.shape}, pos {self.pos.shape}, yaw {self.yaw.shape}, "
                           f"z {None if self.z is None else self.z.shape}, {n} objects")

    @property
    def is_ok(self) -> bool:
        """True when every step succeeded."""
        return all(r.is_ok for r in self.steps)

    @property
    def n_frames(self) -> int:
        return int(self.t.shape[0])

    def to_demonstration(self, binding: Mapping[str, str] | None = None, *, source: str = "sim") -> Demonstration:
        """The trajectory as a Demonstration with the given role binding (and heights, when sampled)."""
        return Demonstration(t=self.t, pos=self.pos, objects=self.objects, binding=dict(binding or {}),
                             yaw=self.yaw, block_size=self.block_size, source=source, z=self.z)

    def to_json(self) -> dict[str, Any]:
        return {"ok": self.is_ok, "steps": [r.to_json() for r in self.steps],
                "objects": list(self.objects), "colours": list(self.colours), "sizes": list(self.sizes),
                "table_size": list(self.table_size), "block_size": self.block_size,
                "t": [round(float(v), 6) for v in self.t], "pos": np.round(self.pos, 6).tolist(),
                "yaw": np.round(self.yaw, 6).tolist(),
                "z": None if self.z is None else np.round(self.z, 6).tolist()}

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> "Execution":
        """The Execution of a `to_json` document (SimError when its shapes disagree)."""
        objects = tuple(doc["objects"])
        n = len(objects)
        t = np.asarray(doc["t"], dtype=float)
        return cls(steps=tuple(StepResult.from_json(r) for r in doc["steps"]), t=t,
                   pos=np.asarray(doc["pos"], dtype=float).reshape(len(t), n, 2),
                   yaw=np.asarray(doc["yaw"], dtype=float).reshape(len(t), n),
                   objects=objects, colours=tuple(doc["colours"]), sizes=tuple(float(v) for v in doc["sizes"]),
                   table_size=(float(doc["table_size"][0]), float(doc["table_size"][1])),
                   block_size=float(doc["block_size"]),
                   z=None if doc.get("z") is None else np.asarray(doc["z"], dtype=float).reshape(len(t), n))


def _wrap(angle: float) -> float:
    """Angle in (-pi, pi]."""
    out = math.remainder(angle, 2 * math.pi)
    return math.pi if out == -math.pi else out


class _Recorder:
    """Steps the world one physics step at a time and samples every block at SAMPLE_HZ."""

    def __init__(self, world: World, n_steps: int, on_progress: ProgressCallback | None, sample_hz: float) -> None:
        self.world = world
        self.objects = world.objects
        self.n_steps = n_steps
        self.on_progress = on_progress
        self.every = max(1, round(1.0 / (sample_hz * world.time_step_s)))
        self.start = world.n_steps
        self.step_index = 0
        self.t: list[float] = []
        self.pos: list[list[tuple[float, float]]] = []
        self.yaw: list[list[float]] = []
        self.z: list[list[float]] = []
        self.sample()

    def sample(self) -> None:
        poses = self.world.poses()
        self.t.append((self.world.n_steps - self.start) * self.world.time_step_s)
        self.pos.append([poses[o].xy for o in self.objects])
        self.yaw.append([poses[o].yaw for o in self.objects])
        self.z.append([poses[o].position[2] for o in self.objects])
        if self.on_progress is not None:
            self.on_progress(self.step_index, self.n_steps, poses_frame(self.world))

    def step(self) -> None:
        self.world.step(1)
        if (self.world.n_steps - self.start) % self.every == 0:
            self.sample()


def execute(
    world: World,
    steps: Sequence[Any],
    *,
    on_progress: ProgressCallback | None = None,
    speed_m_s: float = SPEED_M_S,
    angular_speed_rad_s: float = ANGULAR_SPEED_RAD_S,
    sample_hz: float = SAMPLE_HZ,
    stop_on_failure: bool = True,
) -> Execution:
    """Execute `steps` (Move/Rotate values or their JSON forms) in order in `world`.

    Each step reports ok, collision (stopped short of the named block), unreachable (target
    footprint off the table: not executed), or error (bad step, unknown block, or the block
    did not reach its target). After the first failure the rest are skipped unless
    stop_on_failure=False. on_progress(step_index, n_steps, frame) is called at every sample.
    """
    if speed_m_s <= 0 or angular_speed_rad_s <= 0 or sample_hz <= 0:
        raise StepError("speed_m_s, angular_speed_rad_s and sample_hz must be > 0")
    scene = world.scene
    rec = _Recorder(world, len(steps), on_progress, sample_hz)
    results: list[StepResult] = []
    failed = False
    for index, raw in enumerate(steps):
        rec.step_index = index
        if failed and stop_on_failure:
            results.append(StepResult(index, _step_json(raw), StepStatus.SKIPPED, message="an earlier step failed"))
            continue
        try:
            step = parse_step(raw)
            for obj in (step.obj, getattr(step, "on", None)):
                if obj is not None and obj not in scene.ids:
                    raise StepError(f"no block {obj!r}; the scene has {', '.join(scene.ids) or 'no blocks'}")
        except StepError as err:
            result = StepResult(index, _step_json(raw), StepStatus.ERROR, message=str(err))
        else:
            if isinstance(step, Place):
                result = _place(world, rec, index, step, speed_m_s)
            else:
                result = _execute_one(world, rec, index, step, speed_m_s, angular_speed_rad_s)
        _LOGGER.debug("step %d %s: %s %s", index, _step_json(raw), result.status.value, result.message)
        results.append(result)
        failed = failed or not result.is_ok
    return Execution(
        steps=tuple(results),
        t=np.asarray(rec.t), pos=np.asarray(rec.pos, dtype=float).reshape(len(rec.t), len(rec.objects), 2),
        yaw=np.asarray(rec.yaw, dtype=float).reshape(len(rec.t), len(rec.objects)),
        z=np.asarray(rec.z, dtype=float).reshape(len(rec.t), len(rec.objects)),
        objects=rec.objects, colours=tuple(o.colour for o in scene.objects),
        sizes=tuple(o.size for o in scene.objects), table_size=scene.table.size, block_size=scene.block_size,
    )


def _execute_one(world: World, rec: _Recorder, index: int, step: Step, speed: float, angular_speed: float) -> StepResult:
    state = world.state()
    mover = state.get(step.obj)
    x0, y0, yaw0 = mover.position[0], mover.position[1], mover.yaw
    if isinstance(step, Move):
        x1, y1, yaw1 = step.x, step.y, yaw0
        n_inc = max(1, math.ceil(math.hypot(x1 - x0, y1 - y0) / (speed * world.time_step_s)))
    else:
        x1, y1, yaw1 = x0, y0, yaw0 + _wrap(step.angle - yaw0)
        n_inc = max(1, math.ceil(abs(yaw1 - yaw0) / (angular_speed * world.time_step_s)))
    goal = mover.moved(x1, y1, yaw1)
    out = off_table_by(goal, state.table)
    if out > 1e-6:
        hx, hy = state.table.half
        return StepResult(index, step.to_json(), StepStatus.UNREACHABLE, final=(x0, y0, yaw0),
                          message=f"the target ({x1:.3f}, {y1:.3f}) puts {step.obj!r} {out * 1000:.0f} mm off the table "
                                  f"(x in ±{hx:.3f}, y in ±{hy:.3f} m)")
    others_start = {b.id: b for b in state.objects if b.id != step.obj}
    z = mover.z
    constraint = world.grab(step.obj)
    collided: str | None = None
    commanded = mover
    try:
        for k in range(1, n_inc + 1):
            f = k / n_inc
            nxt = mover.moved(x0 + (x1 - x0) * f, y0 + (y1 - y0) * f, yaw0 + (yaw1 - yaw0) * f)
            collided = _blocking(world, commanded, nxt, others_start)
            if collided is not None:
                break
            world.drive(constraint, nxt.position[0], nxt.position[1], z, nxt.yaw, MAX_FORCE_N)
            rec.step()
            commanded = nxt
            collided = _hit(world, step.obj, others_start)
            if collided is not None:
                break
        # Let the block catch up with its last commanded pose (short of any obstacle).
        world.drive(constraint, commanded.position[0], commanded.position[1], z, commanded.yaw, MAX_FORCE_N)
        for _ in range(round(SETTLE_S / world.time_step_s)):
            pose = world.pose(step.obj)
            lin, ang = world.velocity(step.obj)
            if (math.dist(pose.xy, commanded.position) < REACHED_M and math.hypot(*lin[:2]) < 0.002
                    and abs(_wrap(pose.yaw - commanded.yaw)) < REACHED_RAD and abs(ang[2]) < 0.01):
                break
            rec.step()
    finally:
        world.release(constraint)
    pose = world.pose(step.obj)
    final = (pose.position[0], pose.position[1], pose.yaw)
    pushed = _pushed(world, others_start)
    if collided is not None:
        what = "turning" if isinstance(step, Rotate) else "moving"
        return StepResult(index, step.to_json(), StepStatus.COLLISION, collided_with=collided, pushed=pushed, final=final,
                          message=f"{step.obj!r} stopped {what} at ({final[0]:.3f}, {final[1]:.3f}): "
                                  f"{collided!r} is in the way")
    miss = math.dist(pose.xy, (x1, y1))
    turn = abs(_wrap(pose.yaw - yaw1))
    if miss > GOAL_TOLERANCE_M or turn > 0.02:
        return StepResult(index, step.to_json(), StepStatus.ERROR, pushed=pushed, final=final,
                          message=f"{step.obj!r} ended {miss * 1000:.1f} mm and {math.degrees(turn):.1f} degrees from its target")
    return StepResult(index, step.to_json(), StepStatus.OK, pushed=pushed, final=final)


def _blocking(world: World, now: Block, nxt: Block, others: Mapping[str, Block]) -> str | None:
    """The block that the mover's next footprint would come too close to, approaching it, if any."""
    for obj_id, start in others.items():
        pose = world.pose(obj_id)
        other = start.moved(pose.position[0], pose.position[1], pose.yaw)
        gap_next = separation(nxt, other)
        # Blocks that already touch may part: only a shrinking gap under the clearance blocks.
        if gap_next < CLEARANCE_M and gap_next < separation(now, other) - 1e-9:
            return obj_id
    return None


def _hit(world: World, mover: str, others: Mapping[str, Block]) -> str | None:
    """A block that the mover touches and that has been displaced since the step began."""
    for contact in world.contacts(mover):
        start = others.get(contact.other)
        if start is not None and contact.distance < 0.0005:
            pose = world.pose(contact.other)
            if math.dist(pose.xy, start.position) > PUSHED_M or abs(_wrap(pose.yaw - start.yaw)) > PUSHED_RAD:
                return contact.other
    return None


def _pushed(world: World, others: Mapping[str, Block]) -> tuple[str, ...]:
    out = []
    for obj_id, start in others.items():
        pose = world.pose(obj_id)
        if math.dist(pose.xy, start.position) > PUSHED_M or abs(_wrap(pose.yaw - start.yaw)) > PUSHED_RAD:
            out.append(obj_id)
    return tuple(out)


def _smooth(n: int) -> np.ndarray:
    """Fractions 1/n .. 1 of a hand's move (smoothstep: it speeds up and slows down)."""
    s = np.arange(1, n + 1) / n
    return s * s * (3.0 - 2.0 * s)


def _resting_on(world: World, obj: str, others: Sequence[str], size: float) -> list[str]:
    """The blocks that rest on `obj`: centre over its top face, about one block higher."""
    p = world.pose(obj).position
    out = []
    for o in others:
        q = world.pose(o).position
        if max(abs(q[0] - p[0]), abs(q[1] - p[1])) < size / 2 and 0.5 * size < q[2] - p[2] < 1.5 * size:
            out.append(o)
    return out


def _place(world: World, rec: _Recorder, index: int, step: Place, speed: float) -> StepResult:
    """Lift, carry, lower and let go; then watch whether the block (and the others) stay."""
    state = world.state()
    mover = state.get(step.obj)
    size = mover.size
    start = world.pose(step.obj)
    x0, y0, z0 = start.position
    yaw0 = start.yaw
    others = [b.id for b in state.objects if b.id != step.obj]
    final0 = (x0, y0, yaw0)
    on_top = _resting_on(world, step.obj, others, size)
    if on_top:
        return StepResult(index, step.to_json(), StepStatus.ERROR, final=final0,
                          message=f"{step.obj!r} cannot be picked up: {on_top[0]!r} is on it")
    goal = mover.moved(step.x, step.y, yaw0)
    out = off_table_by(goal, state.table)
    if out > 1e-6:
        hx, hy = state.table.half
        return StepResult(index, step.to_json(), StepStatus.UNREACHABLE, final=final0,
                          message=f"the target ({step.x:.3f}, {step.y:.3f}) puts {step.obj!r} {out * 1000:.0f} mm off the table "
                                  f"(x in ±{hx:.3f}, y in ±{hy:.3f} m)")
    if step.on is not None:
        support = world.pose(step.on).position
        busy = _resting_on(world, step.on, [o for o in others if o != step.on], state.get(step.on).size)
        if busy:
            return StepResult(index, step.to_json(), StepStatus.ERROR, final=final0,
                              message=f"{step.obj!r} cannot be put on {step.on!r}: {busy[0]!r} is on it")
        z1 = support[2] + (state.get(step.on).size + size) / 2
    else:
        z1 = size / 2
    tops = [world.pose(o).position[2] + state.get(o).size / 2 for o in others]
    carry = max([z0, z1 - size / 2] + tops) + (LIFT_CLEARANCE + 0.5) * size
    before = {o: world.pose(o).position for o in others}
    constraint = world.grab(step.obj)
    try:
        a = np.array([x0, y0, z0])
        for b, v in ((np.array([x0, y0, carry]), VERTICAL_SPEED_FACTOR), (np.array([step.x, step.y, carry]), 1.0),
                     (np.array([step.x, step.y, z1]), VERTICAL_SPEED_FACTOR)):
            # smoothstep: on average half the peak speed
            n_inc = max(2, math.ceil(2.0 * float(np.linalg.norm(b - a)) / (v * speed * world.time_step_s)))
            for f in _smooth(n_inc):
                p = a + (b - a) * f
                world.drive(constraint, float(p[0]), float(p[1]), float(p[2]), yaw0, MAX_FORCE_N)
                rec.step()
            a = b
        for _ in range(round(SETTLE_S / world.time_step_s)):
            pose = world.pose(step.obj)
            lin, _ = world.velocity(step.obj)
            if math.dist(pose.position, (step.x, step.y, z1)) < REACHED_M and math.hypot(*lin) < 0.002:
                break
            rec.step()
    finally:
        world.release(constraint)
    for _ in range(round(PLACE_SETTLE_S / world.time_step_s)):
        rec.step()
    pose = world.pose(step.obj)
    final = (pose.position[0], pose.position[1], pose.yaw)
    moved = tuple(o for o in others if math.dist(world.pose(o).position, before[o]) > PUSHED_M)
    off_xy = math.dist(pose.xy, (step.x, step.y))
    off_z = abs(pose.position[2] - z1)
    if off_xy > PLACE_TOLERANCE * size or off_z > PLACE_TOLERANCE * size or \
            any(math.dist(world.pose(o).position, before[o]) > PLACE_TOLERANCE * state.get(o).size for o in moved):
        where = f"on {step.on!r}" if step.on else "on the table"
        knocked = f"; {', '.join(map(repr, moved))} moved" if moved else ""
        return StepResult(index, step.to_json(), StepStatus.FELL, pushed=moved, final=final,
                          collided_with=moved[0] if moved else None,
                          message=f"{step.obj!r} did not stay where it was put {where}: it ended at "
                                  f"({pose.position[0]:.3f}, {pose.position[1]:.3f}, {pose.position[2]:.3f}), "
                                  f"{off_xy * 1000:.0f} mm along the table and {off_z * 1000:.0f} mm in height "
                                  f"from ({step.x:.3f}, {step.y:.3f}, {z1:.3f}){knocked}")
    return StepResult(index, step.to_json(), StepStatus.OK, pushed=moved, final=final)
