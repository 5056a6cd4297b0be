"""The tracker peer: pose frames on scene/poses from the simulator, a recording, or a real tracker.

A `PoseSource` yields ScenePoses frames; `Tracker` paces recorded ones by their time stamps
(divided by `speed`) and publishes them. Sources here:

- `SimSource`: the simulator's ground truth (its scene/poses), with optional Gaussian noise.
- `ReplaySource`: a recording: CSV `frame,object,x,y[,z][,yaw]`, the real demonstrations of
  data/real_demos (one selected by action:session:demo), or our JSON demo.
- `sim.camera.ArucoSource`: a camera, video file or folder of images with ArUco markers on
  the blocks (docs/tracker.md); other real trackers (a depth camera...) are PoseSource
  subclasses too, whose `frames()` yields live frames with `is_live = True`.

The parsing and noise functions are pure and take `rng` as an argument.
"""

from __future__ import annotations

import abc
import csv
import json
import logging
import math
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from agent.bus.keys import BadId, Keys, check_id, default_instance
from agent.bus.messages import (
    DEMO_MAX_BYTES,
    DemoMessage,
    MessageError,
    ObjectPose,
    ScenePoses,
    decode,
    encode,
    encoding_of,
    yaw_quaternion,
)
from agent.bus.node import Inbox, Node
from agent.core.concepts import Demonstration, DemoError
from agent.trajectory_io import DEGREES_HINT, looks_like_degrees

_LOGGER = logging.getLogger(__name__)

FPS = 30.0
"""Frame rate assumed for CSV recordings (the real demos were captured at about 30 fps)."""

DEFAULT_COLOURS = ("red", "green", "blue", "yellow", "orange", "purple", "cyan", "magenta")
"""Colours given to recorded objects whose id is not a colour name, in order of appearance."""

SUBSCRIBER_WAIT_S = 5.0
"""A recording or video starts when a scene/poses subscriber is there, or after this long."""

REAL_BLOCK_SIZE = 0.15
"""Edge of the real blocks of data/real_demos, metres."""


class TrackerError(ValueError):
    """A recording or option the tracker cannot use, with the place (file:line) and the reason."""


# --- pure parts ------------------------------------------------------------------------------

def _colour_for(obj_id: str, index: int, colours: Mapping[str, str] | None) -> str:
    from sim.scene import PALETTE

    if colours and obj_id in colours:
        return colours[obj_id]
    return obj_id if obj_id in PALETTE else DEFAULT_COLOURS[index % len(DEFAULT_COLOURS)]


def demonstration_frames(demo: Demonstration, *, colours: Mapping[str, str] | None = None,
                         size: float | None = None) -> list[ScenePoses]:
    """The frames of a Demonstration as ScenePoses (z from the demo's heights, size / 2 when it has
    none; no yaw when it has none: the poses say the demonstration shows no orientations)."""
    size = demo.block_size if size is None else size
    out = []
    for i in range(demo.n_frames):
        objects = []
        for j, obj in enumerate(demo.objects):
            yaw = None if demo.yaw is None else float(demo.yaw[i, j])
            x, y = (float(v) for v in demo.pos[i, j])
            z = size / 2 if demo.z is None else float(demo.z[i, j])
            objects.append(ObjectPose(id=obj, colour=_colour_for(obj, j, colours), size=size,
                                      position=(x, y, z), yaw=yaw))
        out.append(ScenePoses(t=float(demo.t[i]), objects=tuple(objects)))
    return out


def centre_frames(frames: Sequence[ScenePoses]) -> list[ScenePoses]:
    """Frames shifted in x, y so the bounding box of every position is centred on the table origin (metres kept)."""
    xy = np.array([[o.position[0], o.position[1]] for f in frames for o in f.objects], dtype=float)
    if xy.size == 0:
        return list(frames)
    centre = (xy.min(axis=0) + xy.max(axis=0)) / 2
    out = []
    for f in frames:
        objects = tuple(ObjectPose(id=o.id, colour=o.colour, size=o.size,
                                   position=(float(o.position[0] - centre[0]), float(o.position[1] - centre[1]), o.position[2]),
                                   orientation=o.orientation, yaw=o.yaw) for o in f.objects)
        out.append(ScenePoses(t=f.t, objects=objects))
    return out


def add_noise(frame: ScenePoses, rng: np.random.Generator, sigma_m: float, sigma_yaw: float = 0.0) -> ScenePoses:
    """The frame with zero-mean Gaussian noise of sigma_m metres on x and y (and sigma_yaw radians on
    yaw, for poses that carry one)."""
    if sigma_m < 0 or sigma_yaw < 0:
        raise TrackerError(f"noise sigmas must be >= 0, got {sigma_m} m and {sigma_yaw} rad")
    if sigma_m == 0 and sigma_yaw == 0:
        return frame
    objects = []
    for o in frame.objects:
        dx, dy = rng.normal(0.0, sigma_m, size=2) if sigma_m else (0.0, 0.0)
        turn = sigma_yaw and o.yaw is not None
        yaw = o.yaw + float(rng.normal(0.0, sigma_yaw)) if turn else o.yaw
        objects.append(ObjectPose(id=o.id, colour=o.colour, size=o.size,
                                  position=(o.position[0] + float(dx), o.position[1] + float(dy), o.position[2]),
                                  orientation=yaw_quaternion(yaw) if turn else o.orientation, yaw=yaw))
    return ScenePoses(t=frame.t, objects=tuple(objects))


def parse_ids(text: str | None) -> dict[str, str]:
    """'theme=red,landmark=green' -> {"theme": "red", "landmark": "green"}; TrackerError if malformed."""
    out: dict[str, str] = {}
    for part in (text or "").split(","):
        if not part.strip():
            continue
        name, sep, obj = part.partition("=")
        if not sep:
            raise TrackerError(f"--ids takes name=id pairs separated by commas, got {part!r}")
        try:
            out[name.strip()] = check_id(obj.strip(), f"id for {name.strip()!r}")
        except BadId as err:
            raise TrackerError(str(err)) from None
    return out


def real_demo_frames(path: str | Path, selector: str | None, ids: Mapping[str, str] | None = None,
                     *, centre: bool = True) -> tuple[list[ScenePoses], dict[str, str]]:
    """Frames and binding of one real demonstration (data/real_demos format) chosen by 'Action:Session:demo'.

    Objects are named by role: the mover -> ids['theme'] (default 'theme'), the other block ->
    ids['landmark'] (default 'landmark'); block names of the file ('Stella Artois') may also be
    keys of `ids` (as in agent.realdata.object_id). Positions stay in metres, centred on the table.
    """
    from agent import realdata

    try:
        demos = realdata.load(path)
        found = realdata.select(demos, selector) if selector else demos
    except DemoError as err:
        raise TrackerError(str(err)) from None
    if len(found) != 1:
        raise TrackerError(f"{Path(path).name}: {selector or 'no selector'!r} matches {len(found)} demonstrations; "
                           f"choose one with --select Action:Session:demo, e.g. {found[0].selector}")
    demo = found[0].demo
    ids = dict(ids or {})
    mover, landmark = demo.objects
    theme_id = ids.get("theme", ids.get(mover, "theme"))
    landmark_id = ids.get("landmark", ids.get(landmark, "landmark"))
    if theme_id == landmark_id:
        raise TrackerError(f"theme and landmark need different ids, both are {theme_id!r}")
    renamed = Demonstration(t=demo.t, pos=demo.pos, objects=(theme_id, landmark_id), yaw=demo.yaw,
                            binding={"theme": theme_id, "landmark": landmark_id}, block_size=demo.block_size,
                            source=demo.source)
    frames = demonstration_frames(renamed, size=REAL_BLOCK_SIZE)
    return (centre_frames(frames) if centre else frames), dict(renamed.binding)


def csv_frames(path: str | Path, *, fps: float = FPS, size: float = 0.05,
               colours: Mapping[str, str] | None = None) -> list[ScenePoses]:
    """Frames of a CSV with a header `frame,object,x,y[,z][,yaw]` (metres, yaw radians; frame numbers at `fps`).

    Rows of one frame number form one frame; z defaults to size / 2. A file without a yaw column
    shows no orientations, and its poses carry none (ObjectPose.yaw None). Errors name file:line.
    """
    path = Path(path)
    by_frame: dict[int, dict[str, tuple[tuple[float, float, float], float | None]]] = {}
    order: list[str] = []
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            header = [h.strip() for h in (reader.fieldnames or [])]
            missing = [c for c in ("frame", "object", "x", "y") if c not in header]
            if missing:
                raise TrackerError(f"{path}:1: missing column(s) {', '.join(missing)}; a recording has "
                                   f"frame,object,x,y[,z][,yaw] or the real-demo columns")
            has_yaw = "yaw" in header
            for line, row in enumerate(reader, start=2):
                row = {k.strip(): (v or "").strip() for k, v in row.items() if k is not None}
                try:
                    frame = int(row["frame"])
                    xyz = (float(row["x"]), float(row["y"]), float(row["z"]) if row.get("z") else size / 2)
                    yaw = float(row["yaw"]) if has_yaw else None
                except ValueError:
                    raise TrackerError(f"{path}:{line}: frame must be an integer and x, y, z, yaw numbers") from None
                if not all(math.isfinite(v) for v in (*xyz, 0.0 if yaw is None else yaw)):
                    raise TrackerError(f"{path}:{line}: positions and yaw must be finite numbers")
                try:
                    obj = check_id(row["object"], "object")
                except BadId as err:
                    raise TrackerError(f"{path}:{line}: {err}") from None
                if obj not in order:
                    order.append(obj)
                objs = by_frame.setdefault(frame, {})
                if obj in objs:
                    raise TrackerError(f"{path}:{line}: object {obj!r} appears twice in frame {frame}")
                objs[obj] = (xyz, yaw)
    except OSError as err:
        raise TrackerError(f"{path}: cannot read: {err.strerror}") from None
    if not by_frame:
        raise TrackerError(f"{path}: no rows")
    if has_yaw:
        per_object = [[by_frame[f][o][1] for f in sorted(by_frame) if o in by_frame[f]] for o in order]
        if looks_like_degrees(per_object):
            top = max(abs(y) for ys in per_object for y in ys)
            raise TrackerError(f"{path}: the yaw column looks like degrees (readings up to {top:.0f}); {DEGREES_HINT}")
    first = min(by_frame)
    out = []
    for frame in sorted(by_frame):
        objects = tuple(ObjectPose(id=o, colour=_colour_for(o, order.index(o), colours), size=size, position=xyz, yaw=yaw)
                        for o, (xyz, yaw) in by_frame[frame].items())
        out.append(ScenePoses(t=(frame - first) / fps, objects=objects))
    return out


def json_frames(path: str | Path) -> tuple[list[ScenePoses], dict[str, str]]:
    """Frames and binding of our JSON demo: a `demo` message (docs/api.md) or a Demonstration document."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise TrackerError(f"{path}: cannot read: {err.strerror}") from None
    try:
        doc = json.loads(raw)
    except (ValueError, UnicodeDecodeError) as err:
        raise TrackerError(f"{path}: not JSON: {err}") from None
    if isinstance(doc, dict) and "type" in doc and "data" in doc:
        try:
            msg: DemoMessage = decode(raw, max_bytes=DEMO_MAX_BYTES, expect=DemoMessage).data
        except MessageError as err:
            raise TrackerError(f"{path}: {err}") from None
        return list(msg.frames), dict(msg.binding)
    try:
        demo = Demonstration.from_json(doc)
    except DemoError as err:
        raise TrackerError(f"{path}: {err}") from None
    return demonstration_frames(demo), dict(demo.binding)


def load_recording(path: str | Path, *, select: str | None = None, ids: Mapping[str, str] | None = None,
                   fps: float = FPS) -> tuple[list[ScenePoses], dict[str, str]]:
    """Frames and binding (may be empty) of a recording file, whatever its format."""
    from agent import realdata

    path = Path(path)
    if path.suffix.lower() == ".json":
        return json_frames(path)
    if not path.exists():
        raise TrackerError(f"{path}: no such file")
    if realdata.is_real_format(path):
        return real_demo_frames(path, select, ids)
    if select:
        raise TrackerError(f"{path}: --select only applies to the real-demo format (action,session,demo columns)")
    return csv_frames(path, fps=fps), {}


# --- sources --------------------------------------------------------------------------------

class PoseSource(abc.ABC):
    """Extension point: where frames come from.

    A real tracker subclasses this, sets `is_live = True` and yields a ScenePoses per
    detection in `frames()` (t in seconds on its own clock, positions in metres in the
    table frame: calibrate the camera to the table once, e.g. with a fiducial marker at
    the table origin, and map each marker id to an object id). `close()` releases the device.
    """

    is_live: bool = False
    """True: frames are published as they come; False: paced by their t."""

    @abc.abstractmethod
    def frames(self) -> Iterator[ScenePoses]:
        """Frames in time order; the iterator ends when the source has no more."""

    def close(self) -> None:
        """Release what the source holds (default: nothing)."""


class ReplaySource(PoseSource):
    """Recorded frames, optionally with noise."""

    def __init__(self, frames: Sequence[ScenePoses], *, sigma_m: float = 0.0, rng: np.random.Generator | None = None,
                 loop: bool = False) -> None:
        if not frames:
            raise TrackerError("a recording needs at least one frame")
        self._frames = list(frames)
        self.sigma_m = sigma_m
        self.rng = rng or np.random.default_rng(0)
        self.loop = loop

    def frames(self) -> Iterator[ScenePoses]:
        offset = 0.0
        span = self._frames[-1].t - self._frames[0].t + 1.0 / FPS
        while True:
            for f in self._frames:
                f = ScenePoses(t=f.t + offset, objects=f.objects) if offset else f
                yield add_noise(f, self.rng, self.sigma_m)
            if not self.loop:
                return
            offset += span


class SimSource(PoseSource):
    """The simulator's ground truth: its scene/poses publications (frames of trackers are ignored), plus noise."""

    is_live = True

    def __init__(self, session: zenoh.Session, keys: Keys, *, sigma_m: float = 0.0,
                 rng: np.random.Generator | None = None, stop: threading.Event | None = None) -> None:
        self.sigma_m = sigma_m
        self.rng = rng or np.random.default_rng(0)
        self.stop = stop or threading.Event()
        self._inbox = Inbox(session, keys.scene_poses(), maxlen=300).__enter__()

    def frames(self) -> Iterator[ScenePoses]:
        while not self.stop.is_set():
            item = self._inbox.get(timeout_s=0.2)
            if item is None:
                continue
            try:
                env = item.message(ScenePoses)
            except MessageError as err:
                _LOGGER.warning("ignoring a bad scene/poses frame: %s", err)
                continue
            if (env.source or "").startswith("tracker/"):
                continue  # our own (or another tracker's) output on the same key
            yield add_noise(env.data, self.rng, self.sigma_m)

    def close(self) -> None:
        self._inbox.__exit__(None, None, None)


# --- the peer -------------------------------------------------------------------------------

class Tracker:
    """Publishes a PoseSource's frames on scene/poses as the tracker role (liveliness, info)."""

    def __init__(self, session: zenoh.Session, source: PoseSource, keys: Keys | None = None, *,
                 speed: float = 1.0, instance: str | None = None, binding: Mapping[str, str] | None = None) -> None:
        if not speed > 0:
            raise TrackerError(f"speed must be > 0, got {speed}")
        self.session = session
        self.source = source
        self.keys = keys or Keys()
        self.speed = speed
        self.binding = dict(binding or {})
        self.node = Node(session, self.keys, "tracker", instance or default_instance(),
                         capabilities=("scene_poses",), models={"source": type(source).__name__})
        self._publisher: Any = None
        self.n_published = 0
        """Frames published so far."""

    def __enter__(self) -> "Tracker":
        self._publisher = self.session.declare_publisher(self.keys.scene_poses(), encoding=encoding_of(ScenePoses.TYPE))
        self.node.__enter__()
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

    def publish(self, frame: ScenePoses) -> None:
        self._publisher.put(encode(frame, source=self.node.source))
        self.n_published += 1

    def run(self, stop: threading.Event | None = None, *, max_frames: int | None = None) -> int:
        """Publish until the source ends, `stop` is set or max_frames were sent; returns frames published."""
        stop = stop or threading.Event()
        start_wall: float | None = None
        start_t = 0.0
        count = 0
        for frame in self.source.frames():
            if stop.is_set():
                break
            if not self.source.is_live:
                if start_wall is None:
                    start_wall, start_t = time.monotonic(), frame.t
                due = start_wall + (frame.t - start_t) / self.speed
                if stop.wait(max(0.0, due - time.monotonic())):
                    break
            self.publish(frame)
            count += 1
            if max_frames is not None and count >= max_frames:
                break
        return count


def run_tracker(config: zenoh.Config, keys: Keys, *, replay: str | None = None, select: str | None = None,
                ids: Mapping[str, str] | None = None, speed: float = 1.0, sigma_m: float = 0.0, seed: int = 0,
                loop: bool = False, from_sim: bool = False, sim_keys: Keys | None = None,
                instance: str | None = None, stop: threading.Event | None = None,
                source: PoseSource | None = None) -> int:
    """`showme tracker`: publish a recording, the simulator's noisy ground truth or `source` (a
    camera's, sim.camera.ArucoSource; closed at the end); returns frames published."""
    rng = np.random.default_rng(seed)
    stop = stop or threading.Event()
    with zenoh.open(config) as session:
        binding: dict[str, str] = {}
        if source is None and from_sim:
            source = SimSource(session, sim_keys or keys, sigma_m=sigma_m, rng=rng, stop=stop)
        elif source is None:
            frames, binding = load_recording(replay or "", select=select, ids=ids)
            source = ReplaySource(frames, sigma_m=sigma_m, rng=rng, loop=loop)
        try:
            with Tracker(session, source, keys, speed=speed, instance=instance, binding=binding) as tracker:
                _LOGGER.info("tracker %s publishing on %s", tracker.node.source, keys.scene_poses())
                if not source.is_live:
                    # a recording or video played to nobody is lost: give subscribers a moment to connect
                    deadline = time.monotonic() + SUBSCRIBER_WAIT_S
                    while not tracker._publisher.matching_status.matching and time.monotonic() < deadline:
                        if stop.wait(0.05):
                            break
                try:
                    return tracker.run(stop)
                except KeyboardInterrupt:
                    return tracker.n_published
        finally:
            source.close()
