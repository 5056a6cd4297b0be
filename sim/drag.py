"""Dragging a block with the mouse in the GUI window: a person's demonstration, seen as poses.

pybullet's own mouse picking pulls the picked point with a weak point-to-point constraint
held at a fixed distance from the eye: the block tilts, rises off the table as the mouse
moves away from the centre of the view, and a quick flick throws it. `MouseDrag` turns that
off (World.setup_gui) and drags the block itself, the way sim.executor moves one: a grab
constraint that keeps the block flat on the table at its yaw and height, driven with a
limited force towards the point under the mouse on the horizontal plane through the point
first pressed, at most `speed_m_s` fast, never past the table's edge. The block follows the
pointer's path, through every point aimed at in turn, however late the physics steps come: a
busy machine that handles a burst of moves before its next step must not cut the corners the
person drew (a demonstration is its path). On release the block is still brought to the last
point (at that speed), stopped and let go. Every call happens on the thread that
owns the World (the sim peer's worker).

The same drag is driven in table coordinates (`press`, `aim`, `release`) by a pointer that
is not the window's mouse: the sim peer's `sim/drag` key, which the browser page uses.
"""

from __future__ import annotations

import collections
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sim.world import GuiCamera, MouseEvent, SimError, World

_LOGGER = logging.getLogger(__name__)

SPEED_M_S = 0.5
"""Fastest a dragged block follows the mouse."""
MAX_FORCE_N = 20.0
"""Force limit of the constraint that drags a block (sim.executor's)."""
SETTLE_S = 0.5
"""Longest time a released block is still held while it reaches the last point."""
REACHED_M = 0.002
"""A released block this close to the last point is let go at once."""
LEFT = 0
"""MouseEvent.button of the left button."""
MAX_WAYPOINTS = 1000
"""Most points aimed at that the block has still to pass through (more than a minute of a pointer
at 15 Hz); past it the oldest is skipped, so a drag far behind its pointer cuts one corner."""


@dataclass
class _Held:
    obj: str
    constraint: int
    plane_z: float
    """Height of the horizontal plane the mouse ray is cut with (the point first pressed)."""
    offset: tuple[float, float]
    """Block centre minus the point pressed, in x and y."""
    z: float
    yaw: float
    goal: tuple[float, float]
    """Where the mouse wants the block centre (clamped to the table)."""
    commanded: tuple[float, float]
    """The constraint's target now: moves through `path` towards goal at most speed_m_s."""
    path: collections.deque[tuple[float, float]] = field(default_factory=collections.deque)
    """The points aimed at that the target has still to pass through, in order; the last is goal."""
    released_s: float | None = None
    """Seconds held since the button went up and the target reached the last point, None while the button is down."""


class MouseDrag:
    """Feed it the GUI's mouse events (`handle`) and advance it with every physics step (`step`)."""

    def __init__(self, world: World, *, speed_m_s: float = SPEED_M_S, max_force_n: float = MAX_FORCE_N,
                 camera: Callable[[], GuiCamera] | None = None) -> None:
        self.world = world
        self.camera = camera or world.gui_camera
        """Where the window's camera is read at each press (tests give one without a window)."""
        self.speed_m_s = speed_m_s
        self.max_force_n = max_force_n
        self._held: _Held | None = None
        self._camera: GuiCamera | None = None
        self.n_drags = 0
        """Blocks picked up so far."""

    @property
    def held(self) -> str | None:
        """The id of the block being dragged (or settling after release), None when none is."""
        return None if self._held is None else self._held.obj

    def handle(self, events: tuple[MouseEvent, ...]) -> None:
        """Press on a block: pick it up; move: a new goal; release: put it down at the last goal."""
        for ev in events:
            if ev.button is None:
                if self._held is not None and self._held.released_s is None:
                    self._aim(ev.x, ev.y)
            elif ev.button == LEFT and ev.down:
                self.cancel()
                self._pick(ev.x, ev.y)
            elif ev.button == LEFT and self._held is not None and self._held.released_s is None:
                self._aim(ev.x, ev.y)
                self._held.released_s = 0.0

    def step(self, dt: float) -> None:
        """Before physics advances by dt seconds: move the constraint's target towards the goal."""
        held = self._held
        if held is None:
            return
        cx, cy = held.commanded
        reach = self.speed_m_s * dt
        while held.path and reach > 0:  # along the pointer's path, one point after the other
            gx, gy = held.path[0]
            dist = math.hypot(gx - cx, gy - cy)
            if dist > reach:
                cx, cy = cx + (gx - cx) * reach / dist, cy + (gy - cy) * reach / dist
                reach = 0.0
            else:
                cx, cy = gx, gy
                reach -= dist
                held.path.popleft()
        held.commanded = (cx, cy)
        if held.released_s is not None and not held.path:
            # Released, and the target has caught up with the last point: a little time to get there.
            held.released_s += dt
            if math.dist(self.world.pose(held.obj).xy, held.goal) < REACHED_M or held.released_s > SETTLE_S:
                self._let_go()
                return
        self.world.drive(held.constraint, cx, cy, held.z, held.yaw, self.max_force_n)

    def cancel(self) -> None:
        """Let go of the block at once (before a reset or an execution)."""
        if self._held is not None:
            self._let_go()

    # --- a pointer in table coordinates (sim/drag) -------------------------------------------

    def press(self, x: float, y: float) -> str | None:
        """Press at the table point (x, y) (metres): pick up the block under it, seen from above;
        returns its id, or None when no block is there (a block held before is let go)."""
        self.cancel()
        top = 2.0 * max((b.size for b in self.world.scene.objects), default=0.1) + 1.0
        hit = self.world.block_hit(np.array([x, y, top]), np.array([x, y, -0.01]))
        if hit is None:
            return None
        self._grab(*hit)
        return self._held.obj if self._held is not None else None

    def aim(self, x: float, y: float) -> None:
        """The pointer is at the table point (x, y): the held block's new goal (clamped to the table)."""
        held = self._held
        if held is not None and held.released_s is None:
            self._to(held, self._on_table(held.obj, x + held.offset[0], y + held.offset[1], held.yaw))

    def release(self, x: float | None = None, y: float | None = None) -> None:
        """The pointer went up (at (x, y) when given): the block is put down at the last goal."""
        if x is not None and y is not None:
            self.aim(x, y)
        if self._held is not None and self._held.released_s is None:
            self._held.released_s = 0.0

    # --- internals ---------------------------------------------------------------------------

    def _pick(self, px: float, py: float) -> None:
        camera = self._camera = self.camera()  # kept while the button is down
        near, far = camera.ray(px, py)
        hit = self.world.block_hit(near, far)
        if hit is not None:
            self._grab(*hit)

    def _grab(self, obj: str, point: tuple[float, float, float]) -> None:
        pose = self.world.pose(obj)
        constraint = self.world.grab(obj)
        here = (pose.position[0], pose.position[1])
        self._held = _Held(obj=obj, constraint=constraint, plane_z=point[2],
                           offset=(here[0] - point[0], here[1] - point[1]), z=pose.position[2], yaw=pose.yaw,
                           goal=here, commanded=here)
        self.n_drags += 1
        _LOGGER.info("picked %r at (%.3f, %.3f)", obj, *here)

    def _aim(self, px: float, py: float) -> None:
        held = self._held
        assert held is not None
        assert self._camera is not None
        near, far = self._camera.ray(px, py)
        dz = far[2] - near[2]
        if abs(dz) < 1e-9:
            return  # the ray runs along the plane: keep the last goal
        f = (held.plane_z - near[2]) / dz
        if f <= 0:
            return  # the plane is behind the eye
        x, y = near[0] + f * (far[0] - near[0]) + held.offset[0], near[1] + f * (far[1] - near[1]) + held.offset[1]
        self._to(held, self._on_table(held.obj, x, y, held.yaw))

    @staticmethod
    def _to(held: _Held, point: tuple[float, float]) -> None:
        """The pointer is at `point` now: the block's new goal, after the points aimed at before it."""
        if point == held.goal and held.path:
            return
        held.goal = point
        held.path.append(point)
        if len(held.path) > MAX_WAYPOINTS:
            held.path.popleft()

    def _on_table(self, obj: str, x: float, y: float, yaw: float) -> tuple[float, float]:
        scene = self.world.scene
        hx, hy = scene.table.half
        reach = scene.get(obj).size / 2 * (abs(math.cos(yaw)) + abs(math.sin(yaw)))
        return (min(max(x, -hx + reach), hx - reach), min(max(y, -hy + reach), hy - reach))

    def _let_go(self) -> None:
        held, self._held = self._held, None
        assert held is not None
        try:
            self.world.release(held.constraint)
            self.world.stop(held.obj)
        except SimError:
            _LOGGER.warning("could not let go of %r", held.obj, exc_info=True)
            return
        pose = self.world.pose(held.obj)
        _LOGGER.info("put %r down at (%.3f, %.3f)", held.obj, *pose.xy)


__all__ = ["MAX_FORCE_N", "MAX_WAYPOINTS", "MouseDrag", "SPEED_M_S"]
