"""The pybullet adapter: one BulletClient owning a table and blocks, re-posed per scene, never reloaded.

Every pybullet call goes through this module; its result tuples become named values here and
pybullet errors become SimError. A World is confined to the thread that entered it.
"""

from __future__ import annotations

import ctypes
import logging
import math
import os
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import pybullet_data

from sim.scene import Block, Scene, Table, check_scene, colour_rgb

_LOGGER = logging.getLogger(__name__)

TIME_STEP_S = 1.0 / 240.0
"""Physics step in seconds (pybullet's default, 240 Hz)."""
BLOCK_MASS_KG = 0.1
"""Mass of one block."""
FRICTION = 0.5
"""Lateral friction of blocks and table."""
TABLE_THICKNESS = 0.04
"""Metres; the table top is at z = 0."""
FLOOR_Z = -0.75
"""Height of the floor plane in metres (what a block pushed off the table lands on)."""
_PARK_X = 50.0
"""Unused blocks wait on the floor from this x on, far from the table and the camera."""
_TABLE_RGBA = (0.78, 0.64, 0.46, 1.0)
_MOUSE_MOVE_EVENT, _MOUSE_BUTTON_EVENT = 1, 2
"""getMouseEvents' eventType values (pybullet exports no names for them)."""
GUI_CAMERA_WAIT_S = 10.0
"""Longest wait for the GUI window to take a new camera."""


class SimError(RuntimeError):
    """pybullet failed or was misused; names the body and the step where known."""

    def __init__(self, message: str, *, body: str | None = None, step: int | None = None) -> None:
        where = ", ".join(x for x in (f"body {body!r}" if body else "", f"step {step}" if step is not None else "") if x)
        super().__init__(f"{message} ({where})" if where else message)
        self.body = body
        self.step = step


@contextmanager
def _quiet(fd: int) -> Iterator[None]:
    """Keep C-level writes to file descriptor `fd` (1: C's stdout, 2: stderr) from showing while
    the block runs; what Python buffered for either stream is written out first."""
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            stream.flush()
    try:
        saved = os.dup(fd)
    except OSError:  # no such descriptor: nothing to keep quiet
        yield
        return
    try:
        with open(os.devnull, "wb") as devnull:
            os.dup2(devnull.fileno(), fd)
            try:
                yield
            finally:
                try:
                    _libc_fflush()
                finally:
                    os.dup2(saved, fd)
    finally:
        os.close(saved)


def _quiet_stdout():
    """Keep pybullet's C-level chatter ("argv[0]=" on connect) off fd 1: stdout, which carries our
    data, or stderr once c_stdout_to_stderr has run (`showme run`'s simulator child)."""
    return _quiet(1)


def c_stdout_to_stderr() -> None:
    """Send C-level writes to stdout (fd 1) to stderr for good, keeping sys.stdout on the real stdout.

    pybullet's GUI thread prints ("ven = Mesa/X.org") whenever it likes, not only while
    connecting; a process whose stdout carries data (`showme sim --gui`) calls this first.
    """
    sys.stdout.flush()
    data = os.dup(1)
    os.dup2(2, 1)
    sys.stdout = os.fdopen(data, "w", buffering=1, encoding=sys.stdout.encoding or "utf-8")


def _libc_fflush() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


with _quiet(2):  # pybullet prints its build time on stderr when it is first imported
    import pybullet  # noqa: E402
    from pybullet_utils import bullet_client  # noqa: E402


@dataclass(frozen=True, slots=True)
class Pose:
    """A block's pose in the table frame."""

    position: tuple[float, float, float]
    """x, y, z of the centre in metres."""
    orientation: tuple[float, float, float, float]
    """Quaternion qx, qy, qz, qw."""

    @property
    def yaw(self) -> float:
        """Rotation about z in radians, in (-pi, pi]."""
        qx, qy, qz, qw = self.orientation
        return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))

    @property
    def xy(self) -> tuple[float, float]:
        return (self.position[0], self.position[1])


@dataclass(frozen=True, slots=True)
class Contact:
    """One contact point between two bodies (getContactPoints, named)."""

    other: str
    """Id of the block touched, or 'table' / 'floor'."""
    distance: float
    """Signed distance in metres; negative means penetration."""
    normal_force: float
    """Newtons."""


@dataclass(frozen=True, slots=True)
class GuiCamera:
    """The GUI window's camera (getDebugVisualizerCamera, named): pixels <-> world rays."""

    width: int
    """Window width in pixels."""
    height: int
    """Window height in pixels."""
    view: np.ndarray
    """4x4 view matrix (world -> eye), acting on column vectors."""
    proj: np.ndarray
    """4x4 OpenGL projection matrix (eye -> clip), acting on column vectors."""

    @classmethod
    def from_json(cls, doc: dict) -> "GuiCamera":
        """From to_json()'s dict (the matrices as 16 numbers each, pybullet's column-major order)."""
        return cls(int(doc["width"]), int(doc["height"]), np.array(doc["view"], dtype=float).reshape(4, 4).T,
                   np.array(doc["proj"], dtype=float).reshape(4, 4).T)

    def to_json(self) -> dict:
        return {"width": self.width, "height": self.height, "view": [float(v) for v in self.view.T.ravel()],
                "proj": [float(v) for v in self.proj.T.ravel()]}

    def pixel(self, point: tuple[float, float, float]) -> tuple[float, float]:
        """Window pixel (x right, y down, from the top-left corner) where a world point is drawn."""
        clip = self.proj @ self.view @ np.array([*point, 1.0])
        ndc = clip[:3] / clip[3]
        return (float((ndc[0] + 1.0) / 2.0 * self.width), float((1.0 - ndc[1]) / 2.0 * self.height))

    def ray(self, px: float, py: float) -> tuple[np.ndarray, np.ndarray]:
        """(near, far): world points on the near and far planes under window pixel (px, py)."""
        inv = np.linalg.inv(self.proj @ self.view)
        nx, ny = 2.0 * px / self.width - 1.0, 1.0 - 2.0 * py / self.height
        ends = []
        for nz in (-1.0, 1.0):
            w = inv @ np.array([nx, ny, nz, 1.0])
            ends.append(w[:3] / w[3])
        return ends[0], ends[1]


@dataclass(frozen=True, slots=True)
class MouseEvent:
    """One GUI mouse event (getMouseEvents, named)."""

    x: float
    """Window pixel, from the left."""
    y: float
    """Window pixel, from the top."""
    button: int | None = None
    """None for a move; 0 left, 1 middle, 2 right for a button event."""
    down: bool = False
    """A button event: pressed (True) or released (False)."""


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (qx, qy, qz, qw) of a rotation by yaw radians about z."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


@dataclass(slots=True)
class _Body:
    uid: int
    size: float
    colour: str


class World:
    """A pybullet world with a table and blocks; `reset(scene)` re-poses, `state()` reads back.

    Use as a context manager: the BulletClient is connected in __enter__ (DIRECT, or GUI when
    gui=True) and disconnected in __exit__.
    """

    def __init__(self, *, gui: bool = False, time_step_s: float = TIME_STEP_S) -> None:
        self.gui = gui
        """Open a GUI window instead of DIRECT (needs a display)."""
        self.time_step_s = time_step_s
        """Physics step in seconds."""
        self._client: bullet_client.BulletClient | None = None
        self._thread: int | None = None
        self._tables: dict[tuple[float, float], int] = {}
        self._bodies: dict[str, _Body] = {}
        self._spare: list[_Body] = []
        self._collision_shapes: dict[float, int] = {}
        self._scene: Scene | None = None
        self._floor = -1
        self._table = -1
        self.n_steps = 0
        """Physics steps since the last reset."""
        self._substeps = 1
        self._adding = False
        self._not_drawing = False

    # --- lifetime ---------------------------------------------------------------------------

    def __enter__(self) -> "World":
        if self._client is not None:
            raise SimError("this World is already open")
        mode = pybullet.GUI if self.gui else pybullet.DIRECT
        if self.gui:
            # Mesa's software OpenGL (llvmpipe, e.g. under Xvfb) draws on one thread instead of one
            # per core: on 2 busy cores every pybullet call of the GUI then waits about half as long.
            # Hardware OpenGL ignores it; a value already set is kept.
            os.environ.setdefault("LP_NUM_THREADS", "1")
        try:
            with _quiet_stdout():
                self._client = bullet_client.BulletClient(connection_mode=mode)
        except pybullet.error as err:
            raise SimError(f"cannot connect to pybullet: {err}") from err
        self._thread = threading.get_ident()
        with self._calls("set up"), self._adding_bodies():
            c = self._client
            c.setAdditionalSearchPath(pybullet_data.getDataPath())
            c.setGravity(0, 0, -9.81)
            c.setTimeStep(self.time_step_s)
            self._before_adding_a_body()
            self._floor = c.loadURDF("plane.urdf", [0, 0, FLOOR_Z], useFixedBase=True)
        _LOGGER.debug("pybullet %s connected", "GUI" if self.gui else "DIRECT")
        return self

    def __exit__(self, *exc) -> None:
        client, self._client = self._client, None
        if client is not None:
            try:
                client.disconnect()
            except pybullet.error:
                _LOGGER.warning("pybullet disconnect failed", exc_info=True)
        self._tables.clear()
        self._bodies.clear()
        self._spare.clear()
        self._collision_shapes.clear()
        self._scene = None

    @property
    def client(self) -> bullet_client.BulletClient:
        """The BulletClient, for callers in sim/ (render, executor) only."""
        if self._client is None:
            raise SimError("the World is not open: use it in a `with World() as world:` block")
        if threading.get_ident() != self._thread:
            raise SimError("a World is confined to the thread that opened it")
        return self._client

    @contextmanager
    def _adding_bodies(self) -> Iterator[None]:
        """A block of calls that may add bodies (each one after _before_adding_a_body()); in GUI
        mode the window draws nothing from the first such body to the end of the block.

        pybullet's GUI draws on a thread of its own, which walks the physics world's array of
        bodies without a lock while pybullet's physics thread serves our calls. A body added
        while it draws can move that array to new memory and free the old one under the drawing
        thread's feet. Turning drawing off is a handshake with the drawing thread (the call
        returns once that thread has taken it), so nothing walks the world until it is back on.
        """
        if self._adding:  # nested: the outermost block turns drawing back on
            yield
            return
        self._adding = True
        try:
            yield
        finally:
            self._adding = False
            if self._not_drawing:
                self._not_drawing = False
                if self._client is not None:
                    with self._calls("draw the GUI window again"):
                        self._client.configureDebugVisualizer(pybullet.COV_ENABLE_RENDERING, 1)

    def _before_adding_a_body(self) -> None:
        if not self._adding:
            raise SimError("a body may only be added inside World._adding_bodies()")
        if self.gui and not self._not_drawing:
            with self._calls("stop drawing the GUI window"):
                self.client.configureDebugVisualizer(pybullet.COV_ENABLE_RENDERING, 0)
            self._not_drawing = True

    @contextmanager
    def _calls(self, what: str, body: str | None = None) -> Iterator[None]:
        try:
            yield
        except pybullet.error as err:
            raise SimError(f"pybullet failed to {what}: {err}", body=body, step=self.n_steps) from err

    # --- scene ------------------------------------------------------------------------------

    @property
    def scene(self) -> Scene:
        """The scene last given to reset (its table, block size and colours)."""
        self.client  # noqa: B018  (raises when the World is closed or used from another thread)
        if self._scene is None:
            raise SimError("no scene yet: call reset(scene) first")
        return self._scene

    @property
    def objects(self) -> tuple[str, ...]:
        """Ids of the blocks in the current scene, in scene order."""
        return self.scene.ids if self._scene is not None else ()

    def reset(self, scene: Scene, *, check: bool = True) -> None:
        """Pose the world as `scene`, reusing bodies: no reconnection, no body leaked.

        check=False skips the geometric check (for replaying recorded poses without physics).
        """
        if check:
            check_scene(scene)
        with self._adding_bodies():
            self._reset(scene)
        self._scene = scene
        self.n_steps = 0

    def _reset(self, scene: Scene) -> None:
        c = self.client
        self._use_table(scene.table)
        wanted = {obj.id: obj for obj in scene.objects}
        # Free bodies whose id left the scene or whose size changed, then bind the rest.
        for obj_id in list(self._bodies):
            obj = wanted.get(obj_id)
            if obj is None or not math.isclose(obj.size, self._bodies[obj_id].size, abs_tol=1e-9):
                self._spare.append(self._bodies.pop(obj_id))
        for obj in scene.objects:
            body = self._bodies.get(obj.id)
            if body is None:
                body = self._take_spare(obj) or self._new_body(obj)
                self._bodies[obj.id] = body
            if body.colour != obj.colour:
                with self._calls("recolour a block", obj.id):
                    c.changeVisualShape(body.uid, -1, rgbaColor=(*colour_rgb(obj.colour), 1.0))
                body.colour = obj.colour
            self.place(obj.id, obj.position[0], obj.position[1], obj.yaw, z=obj.z)
        for i, body in enumerate(self._spare):
            with self._calls("park a block"):
                c.resetBasePositionAndOrientation(body.uid, [_PARK_X + i * 0.5, 0, FLOOR_Z + body.size / 2], [0, 0, 0, 1])
                c.resetBaseVelocity(body.uid, [0, 0, 0], [0, 0, 0])

    def _use_table(self, table: Table) -> None:
        c = self.client
        if table.size not in self._tables:
            hx, hy = table.half
            self._before_adding_a_body()
            with self._calls("create the table"):
                col = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[hx, hy, TABLE_THICKNESS / 2])
                vis = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=[hx, hy, TABLE_THICKNESS / 2], rgbaColor=_TABLE_RGBA)
                uid = c.createMultiBody(0, col, vis, [0, 0, -TABLE_THICKNESS / 2])
                c.changeDynamics(uid, -1, lateralFriction=FRICTION, restitution=0.0)
            self._tables[table.size] = uid
        for size, uid in self._tables.items():
            with self._calls("place the table"):
                # Tables of other sizes wait below the floor: static, out of sight.
                z = -TABLE_THICKNESS / 2 if size == table.size else FLOOR_Z - 10.0
                c.resetBasePositionAndOrientation(uid, [0, 0, z], [0, 0, 0, 1])
        self._table = self._tables[table.size]

    def _take_spare(self, obj: Block) -> _Body | None:
        for i, body in enumerate(self._spare):
            if math.isclose(body.size, obj.size, abs_tol=1e-9):
                return self._spare.pop(i)
        return None

    def _new_body(self, obj: Block) -> _Body:
        c = self.client
        self._before_adding_a_body()
        with self._calls("create a block", obj.id):
            col = self._collision_shapes.get(obj.size)
            if col is None:
                col = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[obj.size / 2] * 3)
                self._collision_shapes[obj.size] = col
            vis = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=[obj.size / 2] * 3,
                                      rgbaColor=(*colour_rgb(obj.colour), 1.0))
            uid = c.createMultiBody(BLOCK_MASS_KG, col, vis, [0, 0, obj.z])
            c.changeDynamics(uid, -1, lateralFriction=FRICTION, spinningFriction=0.001,
                             rollingFriction=0.0, restitution=0.0)
        _LOGGER.debug("created body %d for block %r", uid, obj.id)
        return _Body(uid=uid, size=obj.size, colour=obj.colour)

    # --- reading and writing poses ---------------------------------------------------------

    def body_id(self, obj_id: str) -> int:
        """The pybullet body unique id of a block (stable across resets while its size stays)."""
        body = self._bodies.get(obj_id)
        if body is None or obj_id not in self.objects:
            raise SimError(f"no block {obj_id!r} in the world; it has {', '.join(self.objects) or 'none'}")
        return body.uid

    @property
    def n_bodies(self) -> int:
        """Bodies in the pybullet world (floor, tables, blocks, parked blocks)."""
        return int(self.client.getNumBodies())

    @property
    def n_constraints(self) -> int:
        return int(self.client.getNumConstraints())

    @property
    def time_s(self) -> float:
        """Simulated seconds since the last reset."""
        return self.n_steps * self.time_step_s

    def pose(self, obj_id: str) -> Pose:
        uid = self.body_id(obj_id)
        with self._calls("read a pose", obj_id):
            pos, orn = self.client.getBasePositionAndOrientation(uid)
        return Pose(position=tuple(map(float, pos)), orientation=tuple(map(float, orn)))

    def poses(self) -> dict[str, Pose]:
        """Current pose of every block of the scene, in scene order."""
        return {obj_id: self.pose(obj_id) for obj_id in self.objects}

    def velocity(self, obj_id: str) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Linear (m/s) and angular (rad/s) velocity of a block."""
        uid = self.body_id(obj_id)
        with self._calls("read a velocity", obj_id):
            lin, ang = self.client.getBaseVelocity(uid)
        return tuple(map(float, lin)), tuple(map(float, ang))

    def place(self, obj_id: str, x: float, y: float, yaw: float, *, z: float | None = None) -> None:
        """Teleport a block (no physics) to rest on the table at (x, y) with the given yaw."""
        body = self._bodies.get(obj_id)  # also during reset, before the new scene is the current one
        if body is None:
            raise SimError(f"no block {obj_id!r} in the world; it has {', '.join(self.objects) or 'none'}")
        uid = body.uid
        z = body.size / 2 if z is None else z
        with self._calls("place a block", obj_id):
            self.client.resetBasePositionAndOrientation(uid, [x, y, z], yaw_quaternion(yaw))
            self.client.resetBaseVelocity(uid, [0, 0, 0], [0, 0, 0])

    def state(self) -> Scene:
        """The current poses as a Scene (not geometrically checked: physics may leave blocks touching)."""
        scene = self.scene
        blocks = []
        for obj in scene.objects:
            pose = self.pose(obj.id)
            blocks.append(obj.moved(pose.position[0], pose.position[1], pose.yaw))
        return scene.with_objects(blocks)

    def contacts(self, obj_id: str) -> tuple[Contact, ...]:
        """Contact points of a block with anything else, after the last step."""
        uid = self.body_id(obj_id)
        names = {body.uid: name for name, body in self._bodies.items()}
        names[self._table] = "table"
        names[self._floor] = "floor"
        with self._calls("read contacts", obj_id):
            points = self.client.getContactPoints(bodyA=uid)
        # getContactPoints tuple: 2 bodyUniqueIdB, 8 contactDistance, 9 normalForce
        return tuple(Contact(other=names.get(p[2], f"body{p[2]}"), distance=float(p[8]), normal_force=float(p[9]))
                     for p in points)

    def step(self, n: int = 1) -> None:
        """Advance physics by n steps of time_step_s."""
        with self._calls("step the simulation"):
            self._use_substeps(1)
            for _ in range(n):
                self.client.stepSimulation()
                self.n_steps += 1

    def advance(self, n: int) -> None:
        """Advance physics by n steps of time_step_s in one pybullet call (its sub-steps).

        The same integration steps of time_step_s as step(n) (equal to within pybullet's contact
        warm-starting), for a GUI World: there every pybullet call waits for the window's thread,
        so one call instead of n keeps up with real time.
        """
        if n < 1:
            return
        with self._calls("step the simulation"):
            self._use_substeps(n)
            self.client.stepSimulation()
            self.n_steps += n

    def _use_substeps(self, n: int) -> None:
        if n != self._substeps:
            self.client.setPhysicsEngineParameter(fixedTimeStep=n * self.time_step_s, numSubSteps=n)
            self._substeps = n

    # --- driving a block (for sim.executor) ------------------------------------------------

    def grab(self, obj_id: str) -> int:
        """Attach a fixed constraint to a block at its current pose; returns its id for drive/release."""
        uid = self.body_id(obj_id)
        pose = self.pose(obj_id)
        with self._calls("grab a block", obj_id):
            return int(self.client.createConstraint(uid, -1, -1, -1, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                                    list(pose.position), childFrameOrientation=list(pose.orientation)))

    def drive(self, constraint: int, x: float, y: float, z: float, yaw: float, max_force: float) -> None:
        """Move a grab constraint's target; physics pulls the block there with at most max_force newtons."""
        with self._calls("drive a block"):
            self.client.changeConstraint(constraint, jointChildPivot=[x, y, z],
                                         jointChildFrameOrientation=yaw_quaternion(yaw), maxForce=max_force)

    def release(self, constraint: int) -> None:
        with self._calls("release a block"):
            self.client.removeConstraint(constraint)

    def camera_image(self, width: int = 320, height: int = 240, *, distance: float | None = None,
                     yaw_deg: float = 0.0, pitch_deg: float = -55.0,
                     target: tuple[float, float, float] = (0.0, -0.05, 0.0)) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 from a camera looking down at the table at an angle.

        ER_TINY_RENDERER works in DIRECT mode (no GPU, no display).
        """
        table = self.scene.table if self._scene is not None else Table()
        if distance is None:
            distance = 1.2 * max(table.size[0], table.size[1] * width / height)
        c = self.client
        with self._calls("render a camera image"):
            view = c.computeViewMatrixFromYawPitchRoll(cameraTargetPosition=list(target), distance=distance,
                                                       yaw=yaw_deg, pitch=pitch_deg, roll=0, upAxisIndex=2)
            proj = c.computeProjectionMatrixFOV(fov=45, aspect=width / height, nearVal=0.05, farVal=20.0)
            img = c.getCameraImage(width, height, viewMatrix=view, projectionMatrix=proj,
                                   renderer=pybullet.ER_TINY_RENDERER, lightDirection=[0.4, -0.6, 1.0],
                                   shadow=1)
        # getCameraImage tuple: width, height, rgba pixels, depth, segmentation
        rgba = np.reshape(np.asarray(img[2], dtype=np.uint8), (img[1], img[0], 4))
        return np.ascontiguousarray(rgba[:, :, :3])


    # --- the GUI window (gui=True only) -----------------------------------------------------

    def setup_gui(self, *, distance: float | None = None, yaw_deg: float = 0.0, pitch_deg: float = -89.99) -> GuiCamera:
        """Hide the side panels and the shadows, turn pybullet's own mouse picking off (sim.drag drags
        blocks instead) and look straight down at the table (x to the right, y up the screen); returns the camera."""
        if not self.gui:
            raise SimError("setup_gui needs World(gui=True)")
        table = self.scene.table if self._scene is not None else Table()
        if distance is None:
            # The GUI camera's vertical field of view is 90 degrees: the table's depth (and its
            # width at the window's 4:3) fits at a distance of its half side, plus a margin.
            distance = 1.15 * max(table.half[1], table.half[0] * 3 / 4)
        c = self.client
        with self._calls("set up the GUI"):
            c.configureDebugVisualizer(pybullet.COV_ENABLE_GUI, 0)
            c.configureDebugVisualizer(pybullet.COV_ENABLE_MOUSE_PICKING, 0)
            c.configureDebugVisualizer(pybullet.COV_ENABLE_SHADOWS, 0)  # software OpenGL draws far faster
            c.resetDebugVisualizerCamera(cameraDistance=distance, cameraYaw=yaw_deg, cameraPitch=pitch_deg,
                                         cameraTargetPosition=[0, 0, 0])
            # The GUI thread takes the new camera on its next frame; until then the old one is read back.
            deadline = time.monotonic() + GUI_CAMERA_WAIT_S
            while True:
                # getDebugVisualizerCamera tuple: ..., 8 yaw, 9 pitch, 10 distance, 11 target
                cam = c.getDebugVisualizerCamera()
                if (math.isclose(cam[10], distance, abs_tol=1e-4) and math.isclose(cam[8], yaw_deg, abs_tol=1e-2)
                        and math.isclose(cam[9], pitch_deg, abs_tol=1e-2)):
                    break
                if time.monotonic() > deadline:
                    raise SimError(f"the GUI camera did not move within {GUI_CAMERA_WAIT_S:g} s: it reads yaw {cam[8]}, "
                                   f"pitch {cam[9]}, distance {cam[10]}")
                time.sleep(0.02)
        return self.gui_camera()

    def gui_camera(self) -> GuiCamera:
        """The GUI window's camera now (the user may have turned or zoomed it)."""
        with self._calls("read the GUI camera"):
            cam = self.client.getDebugVisualizerCamera()
        # getDebugVisualizerCamera tuple: width, height, view (16, column-major), projection (16), ...
        return GuiCamera(int(cam[0]), int(cam[1]), np.array(cam[2], dtype=float).reshape(4, 4).T,
                         np.array(cam[3], dtype=float).reshape(4, 4).T)

    def mouse_events(self) -> tuple[MouseEvent, ...]:
        """The GUI mouse events since the last call, oldest first (none in DIRECT mode)."""
        if not self.gui:
            return ()
        with self._calls("read mouse events"):
            events = self.client.getMouseEvents()
        # getMouseEvents tuple: eventType (1 move, 2 button), x, y, buttonIndex, buttonState (bit 1 down, 4 released)
        out = []
        for kind, x, y, button, state in events:
            if kind == _MOUSE_MOVE_EVENT:
                out.append(MouseEvent(float(x), float(y)))
            elif kind == _MOUSE_BUTTON_EVENT:
                out.append(MouseEvent(float(x), float(y), int(button), bool(state & pybullet.KEY_IS_DOWN)))
        return tuple(out)

    def block_hit(self, start: np.ndarray, end: np.ndarray) -> tuple[str, tuple[float, float, float]] | None:
        """(block id, world point) of the first block the segment start -> end hits, None if it hits no block."""
        with self._calls("cast a ray"):
            (hit,) = self.client.rayTest(list(map(float, start)), list(map(float, end)))
        # rayTest tuple: objectUniqueId, linkIndex, hitFraction, hitPosition, hitNormal
        names = {body.uid: name for name, body in self._bodies.items() if name in self.objects}
        if hit[0] not in names:
            return None
        return names[hit[0]], tuple(float(v) for v in hit[3])

    def stop(self, obj_id: str) -> None:
        """Zero a block's linear and angular velocity."""
        uid = self.body_id(obj_id)
        with self._calls("stop a block", obj_id):
            self.client.resetBaseVelocity(uid, [0, 0, 0], [0, 0, 0])


def poses_frame(world: World) -> dict:
    """One pose frame as published on showme/v1/scene/poses (DESIGN.md section 5).

    {"t": seconds since reset, "objects": [{"id", "colour", "size", "position": [x, y, z],
    "orientation": [qx, qy, qz, qw], "yaw"}]}
    """
    objects = []
    scene = world.scene
    for obj in scene.objects:
        pose = world.pose(obj.id)
        objects.append({"id": obj.id, "colour": obj.colour, "size": obj.size,
                        "position": [round(v, 6) for v in pose.position],
                        "orientation": [round(v, 8) for v in pose.orientation],
                        "yaw": round(pose.yaw, 6)})
    return {"t": round(world.time_s, 6), "objects": objects}

