"""The simulator peer: sim/reset, sim/state, sim/execute and scene/poses on zenoh (docs/api.md).

Every pybullet call happens on the peer's one worker thread (agent.bus.node.Server), which
opens the World, serves the queries in arrival order, publishes poses and closes the World.
With a GUI World the worker also steps physics in real time between queries (its idle task)
and lets a person drag blocks with the mouse (sim.drag): the drag is published on
scene/poses like any pose stream. `sim/drag` drags a block with a pointer in table
coordinates (the browser page's): in either mode physics then runs in real time from the
press until the block rests again.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

import zenoh

from agent.bus.keys import Keys, default_instance
from agent.bus.messages import (
    DragKind,
    MessageError,
    ScenePoses,
    SimDrag,
    SimExecute,
    SimProgress,
    SimReset,
    SimResult,
    SimState,
    Step,
    StepResult,
    encode,
    encoding_of,
    from_json,
)
from agent.bus.node import Node, Request, stop_on_sigterm, wait_for_stop
from sim.drag import MouseDrag
from sim.executor import Execution, StepError, execute
from sim.scene import SceneError, scene_from_json
from sim.world import GuiCamera, SimError, World, poses_frame

_LOGGER = logging.getLogger(__name__)

MAX_STEPS = 500
"""Most steps one sim/execute may ask for."""

IDLE_POSES_S = 1.0
"""While nothing moves, the current frame is published this often (late subscribers see the scene)."""

POSES_HZ = 30.0
"""GUI mode: while anything moves, a frame is published at this rate."""
TICK_S = 0.005
"""GUI mode: the first tick comes this long after a query; ticks then come at poses_hz."""
MAX_CATCH_UP_S = 0.1
"""GUI mode: at most this much simulated time per tick; a slower machine runs slower than real time."""
IDLE_WAIT_S = 0.5
"""DIRECT mode without idle frames: how long the worker waits between looks at the pointer."""
MIN_WAIT_S = 0.002
"""Shortest wait the idle task asks for."""
MOVED_M = 1e-4
"""GUI mode: a block that moved more than this (or turned more than MOVED_RAD) since the last frame moves."""
MOVED_RAD = 1e-3

DEFAULT_SCENE: Mapping[str, Any] = {
    "schema": 1, "table": {"size": [1.2, 0.9]}, "block_size": 0.05,
    "objects": [{"id": "red", "colour": "red", "position": [-0.15, 0.0]},
                {"id": "green", "colour": "green", "position": [0.1, 0.0]}],
}
"""The scene the peer starts with unless given one: a red and a green block."""

SIM_ERROR_CODES = ("bad_scene", "no_scene", "too_many_steps", "sim_error")
"""Error codes of the sim peer beyond the decoding ones (docs/api.md)."""


def frame_message(frame: Mapping[str, Any]) -> ScenePoses:
    """A sim.world.poses_frame dict as the ScenePoses message."""
    try:
        return from_json(ScenePoses, dict(frame))
    except MessageError as err:  # our own frame: a bug, not the caller's
        raise SimError(f"poses_frame is not a scene.poses frame: {err}") from err


def _wire_step(step_json: Any) -> Step:
    return Step.from_op(step_json)


def result_message(execution: Execution, frames: list[ScenePoses], requested: tuple[Step, ...]) -> SimResult:
    """The sim.result of an Execution; `frames` are its 30 Hz samples as published."""
    steps = []
    for res, asked in zip(execution.steps, requested):
        steps.append(StepResult(index=res.index, step=asked, status=res.status.value, collided_with=res.collided_with,
                                pushed=tuple(res.pushed), message=res.message,
                                final=None if res.final is None else tuple(float(v) for v in res.final)))
    failed = next((r.status for r in steps if r.status != "ok"), "ok")
    return SimResult(status=failed, steps=tuple(steps), trajectory=tuple(frames))


class SimPeer:
    """The simulator on the bus: give it an unopened World; it opens, serves and closes it on its thread."""

    def __init__(self, session: zenoh.Session, world: World, keys: Keys | None = None, *, instance: str | None = None,
                 scene: Mapping[str, Any] | None = DEFAULT_SCENE, idle_poses_s: float | None = IDLE_POSES_S,
                 poses_hz: float = POSES_HZ, clock: Callable[[], float] = time.monotonic) -> None:
        self.session = session
        self.world = world
        self.keys = keys or Keys()
        self.instance = instance or default_instance()
        self.initial_scene = scene
        self._has_scene = False
        self._publisher: Any = None
        self.idle_poses_s = idle_poses_s
        self.poses_hz = poses_hz
        self.clock = clock
        self.gui_camera: GuiCamera | None = None
        """GUI mode: the window's camera as set up on opening (top-down over the table)."""
        self.drag: MouseDrag | None = None
        """The drag: the GUI's mouse, and sim/drag's pointer (set when the World opens)."""
        self._pointer = False
        """DIRECT mode: physics runs in real time from a sim/drag press until the block rests."""
        self._last_tick: float | None = None
        self._owed_s = 0.0
        self._next_frame = -math.inf
        self._last_published: dict[str, tuple[float, float, float, float]] = {}
        self._last_published_at = -math.inf
        self._at_rest = False
        self.node = Node(session, self.keys, "sim", self.instance,
                         capabilities=("sim_reset", "sim_state", "sim_execute", "sim_drag", "scene_poses"),
                         models={"physics": "pybullet"}, idle_s=TICK_S, on_idle=self._tick,
                         on_start=self._open, on_stop=self._close)
        self.n_frames_published = 0
        """Pose frames published so far."""
        self.n_steps_real_time = 0
        """GUI mode: physics steps taken between queries."""

    # --- lifetime (worker thread) ------------------------------------------------------------

    def _open(self) -> None:
        self.world.__enter__()
        if self.initial_scene is not None:
            self.world.reset(scene_from_json(self.initial_scene))
            self._has_scene = True
        if self.world.gui:
            self.gui_camera = self.world.setup_gui()
        self.drag = MouseDrag(self.world)

    def _close(self) -> None:
        if self.drag is not None:
            self.drag.cancel()
        self.world.__exit__(None, None, None)

    def __enter__(self) -> "SimPeer":
        self._publisher = self.session.declare_publisher(self.keys.scene_poses(), encoding=encoding_of(ScenePoses.TYPE))
        self.node.__enter__()
        server = self.node.server
        server.add(self.keys.sim_reset(), self.handle_reset)
        server.add(self.keys.sim_state(), self.handle_state)
        server.add(self.keys.sim_execute(), self.handle_execute)
        server.add(self.keys.sim_drag(), self.handle_drag)
        self.node.declare_alive()
        return self

    def __exit__(self, *exc: object) -> None:
        self.node.__exit__(*exc)
        if self._publisher is not None:
            try:
                self._publisher.undeclare()
            except zenoh.ZError:
                pass
            self._publisher = None

    # --- publishing ----------------------------------------------------------------------------

    def _publish(self, frame: ScenePoses) -> None:
        if self._publisher is not None:
            self._publisher.put(encode(frame, source=self.node.source))
            self.n_frames_published += 1
            self._last_published = {o.id: (*o.position[:3], o.yaw) for o in frame.objects}
            self._last_published_at = self.clock()

    def _publish_now(self) -> None:
        if self._has_scene:
            self._publish(frame_message(poses_frame(self.world)))

    def _moved_since_published(self, frame: ScenePoses) -> bool:
        last = self._last_published
        for o in frame.objects:
            before = last.get(o.id)
            if before is None or math.dist(o.position[:3], before[:3]) > MOVED_M or \
                    abs(math.remainder(o.yaw - before[3], math.tau)) > MOVED_RAD:
                return True
        return len(frame.objects) != len(last)

    def _tick(self) -> float:
        """Between queries: in GUI mode (and in DIRECT mode while a sim/drag pointer moves a block)
        the mouse, physics caught up with the clock, and a frame when anything moved (else at the
        idle rate); returns the seconds until the next tick (poses_hz). DIRECT mode otherwise only
        publishes the frame at the idle rate.

        Few pybullet calls, back to back: in GUI mode each one waits for the window's thread, and
        one that comes after a pause waits for a frame to be drawn (docs/scene.md, "Speed").
        """
        now = self.clock()
        period = 1.0 / self.poses_hz
        if not self.world.gui and not self._pointer:
            self._last_tick = None
            if self.idle_poses_s is None or not self._has_scene:
                return IDLE_WAIT_S if self.idle_poses_s is None else self.idle_poses_s
            if now - self._last_published_at >= self.idle_poses_s:
                self._publish_now()
            return max(self._last_published_at + self.idle_poses_s - self.clock(), MIN_WAIT_S)
        elapsed = 0.0 if self._last_tick is None else now - self._last_tick
        self._last_tick = now
        if not self._has_scene:
            return period
        assert self.drag is not None
        if self.world.gui:
            self.drag.handle(self.world.mouse_events())
        dt = self.world.time_step_s
        self._owed_s = min(self._owed_s + elapsed, MAX_CATCH_UP_S)
        n = int(self._owed_s / dt + 1e-9)
        if n:
            self.drag.step(n * dt)
            self.world.advance(n)
            self._owed_s -= n * dt
            self.n_steps_real_time += n
        idle_due = self.idle_poses_s is not None and now - self._last_published_at >= self.idle_poses_s
        if idle_due or not self._at_rest or self.drag.held is not None:
            # At rest with nothing held, nothing but a query can move a block: no poses to read.
            frame = frame_message(poses_frame(self.world))
            moved = self._moved_since_published(frame)
            if idle_due or moved:
                self._publish(frame)
            self._at_rest = not moved and self.drag.held is None
            if self._at_rest:
                self._pointer = False
        self._next_frame += period
        if self._next_frame <= now:  # late: skip the missed slots rather than tick twice in a row
            self._next_frame = now + period
        return max(self._next_frame - self.clock(), 0.0)

    def _let_go(self) -> None:
        # A query that moves blocks ends any drag first (its constraint would fight the step).
        self._at_rest = False
        self._pointer = False
        if self.drag is not None:
            self.drag.cancel()

    def _state(self) -> SimState:
        return SimState(scene=self.world.state().to_json(), poses=frame_message(poses_frame(self.world)))

    # --- handlers (worker thread) -------------------------------------------------------------

    def handle_reset(self, request: Request) -> SimState:
        msg: SimReset = request.message(SimReset).data
        try:
            scene = scene_from_json(msg.scene)
        except SceneError as err:
            raise MessageError("bad_scene", str(err)) from None
        self._let_go()
        table_before = self.world.scene.table if self._has_scene else None
        self._run("reset", lambda: self.world.reset(scene))
        self._has_scene = True
        if self.world.gui and scene.table != table_before:
            self.gui_camera = self._run("frame the new table", self.world.setup_gui)
        state = self._state()
        self._publish(state.poses)
        return state

    def handle_state(self, request: Request) -> SimState:
        if request.payload:
            raise MessageError("bad_payload", "sim/state takes no payload", {"size": len(request.payload)})
        self._need_scene()
        return self._state()

    def handle_execute(self, request: Request) -> SimResult:
        msg: SimExecute = request.message(SimExecute).data
        if len(msg.steps) > MAX_STEPS:
            raise MessageError("too_many_steps", f"{len(msg.steps)} steps asked, at most {MAX_STEPS} per request",
                               {"n_steps": len(msg.steps), "limit": MAX_STEPS})
        self._need_scene()
        self._let_go()
        frames: list[ScenePoses] = []
        last_step = [-1]

        def on_progress(step_index: int, n_steps: int, frame: dict) -> None:
            poses = frame_message(frame)
            frames.append(poses)
            self._publish(poses)
            if msg.progress and step_index != last_step[0] and n_steps:
                last_step[0] = step_index
                request.reply_now(SimProgress(step=step_index, n_steps=n_steps, status="started", frame=poses))

        execution = self._run("execute", lambda: execute(self.world, [s.to_op() for s in msg.steps],
                                                         on_progress=on_progress))
        return result_message(execution, frames, msg.steps)

    def handle_drag(self, request: Request) -> SimDrag:
        """A pointer on the table: press picks up the block under (x, y), move leads it, release
        puts it down; the reply names the block held afterwards (null when none)."""
        msg: SimDrag = request.message(SimDrag).data
        self._need_scene()
        assert self.drag is not None
        if msg.kind is DragKind.PRESS:
            if self._run("pick up a block", lambda: self.drag.press(msg.x, msg.y)) is not None:
                if not self._pointer:
                    self._last_tick = None  # real time starts now, not at the last idle frame
                    self._next_frame = -math.inf
                self._pointer = True
                self._at_rest = False
        elif msg.kind is DragKind.MOVE:
            self.drag.aim(msg.x, msg.y)
        else:
            self.drag.release(msg.x, msg.y)
        if self._pointer and self._last_tick is not None and self.clock() - self._last_tick >= 1.0 / self.poses_hz:
            self._tick()  # moves that come faster than the idle wait would otherwise starve physics
        return SimDrag(kind=msg.kind, x=msg.x, y=msg.y, obj=self.drag.held)

    def _need_scene(self) -> None:
        if not self._has_scene:
            raise MessageError("no_scene", "no scene yet: send sim/reset with a scene first")

    def _run(self, what: str, fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except (StepError, SceneError) as err:
            raise MessageError("bad_scene" if isinstance(err, SceneError) else "bad_payload", str(err)) from None
        except SimError as err:
            _LOGGER.exception("pybullet failed during %s", what)
            raise MessageError("sim_error", f"{what}: {err}") from None


def run_sim(config: zenoh.Config, keys: Keys, *, gui: bool = False, scene: Mapping[str, Any] | None = DEFAULT_SCENE,
            instance: str | None = None, ready: Callable[[SimPeer], None] | None = None,
            stop: threading.Event | None = None) -> int:
    """Run the sim peer until `stop` is set or KeyboardInterrupt; `ready(peer)` once it serves."""
    stop = stop_on_sigterm(stop)  # close the World and the session cleanly
    with zenoh.open(config) as session, SimPeer(session, World(gui=gui), keys, scene=scene, instance=instance) as peer:
        _LOGGER.info("sim peer %s serving under %s", peer.node.source, keys.prefix)
        if ready is not None:
            ready(peer)
        wait_for_stop(stop)
    return 0


__all__ = ["DEFAULT_SCENE", "MAX_STEPS", "SimPeer", "frame_message", "result_message", "run_sim"]
