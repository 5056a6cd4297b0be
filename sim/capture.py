"""Demonstration capture: frames of scene/poses between start and stop, or a whole demo from demo/<sid>.

The pure part (`Capture`, `frames_to_demonstration`) orders and checks frames and turns them
into agent.core.concepts.Demonstration; `Recorder` and `wait_demo` are the zenoh adapters.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import zenoh

from agent.bus.keys import Keys
from agent.bus.messages import (
    DEMO_MAX_BYTES,
    DemoMessage,
    MessageError,
    ObjectPose,
    ScenePoses,
    decode,
    encode,
    encoding_of,
)
from agent.bus.node import RELIABLE
from agent.core.concepts import Demonstration, DemoError, set_binding
from agent.trajectory_io import DEGREES_HINT, looks_like_degrees
from sim.scene import PALETTE

_LOGGER = logging.getLogger(__name__)

MAX_SECONDS = 120.0
"""Longest demonstration kept; later frames are dropped."""
MAX_FRAMES = 5000
"""Most frames kept (about 2 3/4 minutes at 30 Hz)."""
MIN_FRAMES = 3
"""Fewer frames than this is too short to learn from."""
START_FRAME_MAX_AGE_S = 2.5
"""Recorder.start(): the last frame seen opens the recording when it came at most this long ago
(a source at rest publishes once a second: its last frame is the scene as it stands)."""
MIN_MOTION_BLOCKS = 0.5
"""Some object must move more than this many block sizes, or nothing was shown."""

LIFTED_BLOCKS = 0.25
"""A block whose centre is this many block sizes above or below resting height was off the
table (lifted, or on another block): the demonstration keeps its heights."""


class Capture:
    """Accumulates frames in time order: duplicates and out-of-order frames are dropped, length is capped."""

    def __init__(self, *, max_seconds: float = MAX_SECONDS, max_frames: int = MAX_FRAMES) -> None:
        self.max_seconds = max_seconds
        self.max_frames = max_frames
        self._frames: list[ScenePoses] = []
        self.n_duplicate = 0
        """Frames dropped because their t equalled the last kept frame's."""
        self.n_out_of_order = 0
        """Frames dropped because their t was before the last kept frame's."""
        self.n_over_cap = 0
        """Frames dropped past max_seconds or max_frames."""

    def add(self, frame: ScenePoses) -> bool:
        """Keep `frame` if it is new, in order and within the caps; returns whether it was kept."""
        if not math.isfinite(frame.t):
            self.n_out_of_order += 1
            return False
        if self._frames:
            last = self._frames[-1].t
            if frame.t == last:
                self.n_duplicate += 1
                return False
            if frame.t < last:
                self.n_out_of_order += 1
                return False
            if len(self._frames) >= self.max_frames or frame.t - self._frames[0].t > self.max_seconds:
                self.n_over_cap += 1
                return False
        self._frames.append(frame)
        return True

    def extend(self, frames: Iterable[ScenePoses]) -> int:
        """Add each frame; returns how many were kept."""
        return sum(self.add(f) for f in frames)

    @property
    def frames(self) -> tuple[ScenePoses, ...]:
        return tuple(self._frames)

    @property
    def is_full(self) -> bool:
        return bool(self._frames) and (len(self._frames) >= self.max_frames
                                       or self._frames[-1].t - self._frames[0].t >= self.max_seconds)

    def left_out(self) -> str:
        """What was left out, in plain words for a person (' (I left out 2 repeated frames)'), or ''."""
        counts = ((self.n_duplicate, "repeated"), (self.n_out_of_order, "out of order"),
                  (self.n_over_cap, "beyond the recording limit"))
        parts = [f"{n} {what}" for n, what in counts if n]
        total = sum(n for n, _ in counts)
        return f" (I left out {_join_and(parts)} frame{'s' if total > 1 else ''})" if parts else ""

    def summary(self) -> str:
        return (f"{len(self._frames)} frames kept, {self.n_duplicate} duplicate, "
                f"{self.n_out_of_order} out of order, {self.n_over_cap} past the cap")


def _frames_words(n: int) -> str:
    return "no usable frames" if n == 0 else f"{n} usable frame{'s' if n != 1 else ''}"


def _join_and(parts: list[str]) -> str:
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def fill_unobserved(t: np.ndarray, observed: np.ndarray, pos: np.ndarray, yaw: np.ndarray | None,
                    z: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Poses with the frames a camera did not see (observed False: the tracker held the last pose
    it saw) replaced by the straight line, at constant speed, between the observed frames on each
    side; before the first and after the last observed frame the pose is held.

    This is what the noise handling expects of a tracking gap (agent.core.preprocess: a long
    straight stretch is dropped as unobserved, motion across it is unknown), instead of a block
    that stands still while a hand covers it and then leaps. Yaw is interpolated the short way
    round; a demonstration that shows no orientations (yaw None) stays without them (None back).
    Shapes: t (n_frames,), observed and yaw and z (n_frames, n_objects), pos (n_frames, n_objects, 2);
    new arrays are returned, the inputs are not changed.
    """
    pos, z = np.array(pos, dtype=float), np.array(z, dtype=float)
    yaw = None if yaw is None else np.array(yaw, dtype=float)
    for o in range(observed.shape[1]):
        seen = observed[:, o]
        if seen.all() or not seen.any():
            continue
        ts = t[seen]
        for k in range(pos.shape[2]):
            pos[:, o, k] = np.interp(t, ts, pos[seen, o, k])
        z[:, o] = np.interp(t, ts, z[seen, o])
        if yaw is not None:
            turned = np.interp(t, ts, np.unwrap(yaw[seen, o]))
            yaw[:, o] = np.angle(np.exp(1j * turned))
    return pos, yaw, z


def frames_to_demonstration(frames: Sequence[ScenePoses], binding: Mapping[str, str], *,
                            block_size: float | None = None, source: str = "capture") -> Demonstration:
    """A Demonstration of `frames` (ordered first through Capture) with the request's binding.

    Objects: the bound ones plus every other object present in all frames (others are left
    out). Poses a camera tracker did not observe are filled in (fill_unobserved). Orientations
    (Demonstration.yaw) are kept when every pose carries one, else the demonstration has none
    (orientations_shown). Heights
    (Demonstration.z, the centres' z) are kept when some block was off the table by more than
    LIFTED_BLOCKS block sizes (picked up, or put on another); otherwise every block rested on
    the table and the demonstration is a plane one (z None). Raises DemoError when the demo is
    too short (< MIN_FRAMES frames), a bound object
    is missing from a frame, or nothing moved (no object moved more than MIN_MOTION_BLOCKS
    block sizes from where it started). block_size defaults to the bound objects' smallest size.
    """
    cap = Capture(max_seconds=math.inf, max_frames=10**9)
    cap.extend(frames)
    kept = cap.frames
    if len(kept) < MIN_FRAMES:
        raise DemoError(f"the demonstration is too short: {_frames_words(len(kept))}, and I need at least {MIN_FRAMES}"
                        f"{cap.left_out()}")
    if not binding:
        raise DemoError("the demonstration has no binding: say which object plays which role (theme, landmark)")
    per_frame = [{o.id: o for o in f.objects} for f in kept]
    bound = list(dict.fromkeys(binding.values()))
    for obj in bound:
        for i, objs in enumerate(per_frame):
            if obj not in objs:
                seen = sorted({o for objs2 in per_frame for o in objs2})
                raise DemoError(f"object {obj!r} (bound to {', '.join(r for r, o in binding.items() if o == obj)}) "
                                f"is missing from frame {i} of {len(kept)}; the frames show {', '.join(seen) or 'no objects'}")
    common = set.intersection(*(set(objs) for objs in per_frame))
    others = sorted(common - set(bound))
    objects = tuple(bound + others)
    pos = np.array([[[objs[o].position[0], objs[o].position[1]] for o in objects] for objs in per_frame], dtype=float)
    turned = orientations_shown(per_frame, objects)
    yaw = np.array([[objs[o].yaw for o in objects] for objs in per_frame], dtype=float) if turned else None
    if yaw is not None and looks_like_degrees(yaw.T):
        raise DemoError(f"the blocks' yaw readings look like degrees (up to {np.abs(yaw).max():.0f}); {DEGREES_HINT}")
    z = np.array([[objs[o].position[2] for o in objects] for objs in per_frame], dtype=float)
    observed = np.array([[objs[o].observed for o in objects] for objs in per_frame], dtype=bool)
    t = np.array([f.t for f in kept], dtype=float)
    pos, yaw, z = fill_unobserved(t, observed, pos, yaw, z)
    if block_size is None:
        block_size = min(per_frame[0][o].size for o in bound)
    if not (block_size > 0 and math.isfinite(block_size)):
        raise DemoError(f"block size must be a positive number of metres, got {block_size}")
    lifted = bool(np.any(np.abs(z - block_size / 2) > LIFTED_BLOCKS * block_size))
    xyz = np.concatenate([pos, z[..., None]], axis=2) if lifted else pos
    moved = np.linalg.norm(xyz - xyz[0], axis=2).max(axis=0)
    if not np.any(moved > MIN_MOTION_BLOCKS * block_size):
        most = int(np.argmax(moved))
        raise DemoError(f"nothing moved: the most any object moved was {moved[most] * 100:.1f} cm ({objects[most]!r}), "
                        f"less than half a block ({MIN_MOTION_BLOCKS * block_size * 100:.1f} cm)")
    return Demonstration(t=t - t[0], pos=pos, objects=objects, binding=dict(binding), yaw=yaw,
                         block_size=float(block_size), source=source, z=z if lifted else None)


def orientations_shown(per_frame: Sequence[Mapping[str, ObjectPose]], objects: Sequence[str]) -> bool:
    """Whether frames show how the blocks are turned: every pose of every object in `objects`
    carries a yaw or an orientation (ObjectPose.shows_orientation).

    The rule for a mix: a demonstration has orientations for all its blocks or for none
    (Demonstration.yaw), so one pose without them makes the whole demonstration one that shows
    no orientations, rather than a block taken as unturned (yaw 0) where nobody said so; the
    learner then asks nothing about turning or lining up. The log says which poses lacked it."""
    missing = [(i, o) for i, objs in enumerate(per_frame) for o in objects if not objs[o].shows_orientation]
    if missing and len(missing) < len(per_frame) * len(objects):
        frames = sorted({i for i, _ in missing})
        _LOGGER.info("the demonstration shows no orientations: %d of %d poses (%s, in %d of %d frames) have no yaw",
                     len(missing), len(per_frame) * len(objects), ", ".join(sorted({o for _, o in missing})),
                     len(frames), len(per_frame))
    return not missing


def demo_from_message(msg: DemoMessage, *, source: str = "demo") -> Demonstration:
    """The Demonstration of a `demo` message (checked as frames_to_demonstration does)."""
    return frames_to_demonstration(msg.frames, msg.binding, source=source)


def pose_frames(t: np.ndarray, pos: np.ndarray, objects: Sequence[str], *, heights: np.ndarray,
                yaw: np.ndarray | None = None, colours: Sequence[str] | None = None,
                sizes: Sequence[float] | float = 0.05) -> tuple[ScenePoses, ...]:
    """scene.poses frames of a trajectory: `t` (n_frames,), `pos` (n_frames, n_objects, 2) and
    `heights` (same, the centres' z) in metres, `yaw` radians (None: the poses carry no yaw, as
    the trajectory shows no orientations); a block whose colour is not given
    is coloured by its id when that is a palette name, else grey (the inverse of frames_to_demonstration)."""
    sizes = [float(sizes)] * len(objects) if isinstance(sizes, (int, float)) else [float(v) for v in sizes]
    colours = list(colours) if colours is not None else [o if o in PALETTE else "grey" for o in objects]
    frames = []
    for i, ti in enumerate(np.asarray(t, dtype=float).tolist()):
        objs = tuple(ObjectPose(id=obj, colour=colours[j], size=sizes[j],
                                position=(float(pos[i, j, 0]), float(pos[i, j, 1]), float(heights[i, j])),
                                yaw=None if yaw is None else float(yaw[i, j])) for j, obj in enumerate(objects))
        frames.append(ScenePoses(t=ti, objects=objs))
    return tuple(frames)


def demo_message(demo: Demonstration) -> DemoMessage:
    """A Demonstration as the `demo` message of demo/<sid> (frames of poses plus binding).

    Heights go with the poses (a stack stays a stack); a demonstration without a role
    binding (a multi-object one: synthetic.row, a trajectory file) names every block as a
    member of the set (concepts.set_binding), since a `demo` message needs a binding."""
    frames = pose_frames(demo.t, demo.pos, demo.objects, heights=demo.heights, yaw=demo.yaw, sizes=demo.block_size)
    return DemoMessage(frames=frames, binding=dict(demo.binding) or set_binding(demo.objects))


# --- zenoh adapters ---------------------------------------------------------------------------

class Recorder:
    """Records scene/poses between start() and stop(); the caller decides when.

    A recording takes its frames from one source (the envelope's `source`, e.g. tracker/<id> or
    sim/<id>): several publish on scene/poses at once (the built-in simulator's frame once a
    second while a tracker replays a recording), and frames of two clocks interleaved are not one
    demonstration. start(source=...) names it; without, it is the source that published most
    during the recording (a source at rest publishes once a second, the one being shown far more).

    The recording opens with the scene as it stood at start(): the source's last frame seen
    before it, when recent (START_FRAME_MAX_AGE_S). A source at rest publishes only once a
    second, so a block picked up soon after start() would otherwise be first seen already on its
    way and the demonstration would lose its start.
    """

    def __init__(self, session: zenoh.Session, keys: Keys | None = None, *, max_seconds: float = MAX_SECONDS,
                 max_frames: int = MAX_FRAMES, clock: Callable[[], float] = time.monotonic) -> None:
        self.session = session
        self.keys = keys or Keys()
        self.max_seconds = max_seconds
        self.max_frames = max_frames
        self.clock = clock
        self._lock = threading.Lock()
        self._raw: list[tuple[str | None, bytes]] | None = None
        self._last: dict[str | None, tuple[float, bytes]] = {}
        """The last publication of each source: (when, payload)."""
        self._latest: str | None = None
        """The source of the last publication seen."""
        self._source: str | None = None
        self._seeded = False
        self._subscriber: Any = None
        self.n_ignored = 0
        """Publications that arrived past the raw cap while recording."""
        self.n_other_source = 0
        """Publications of other sources left out of the last recording."""
        self.n_seen = 0
        """Publications seen since __enter__, recording or not."""

    def _on_sample(self, sample: zenoh.Sample) -> None:
        payload = sample.payload.to_bytes()
        source = _source_of(payload)
        with self._lock:
            self.n_seen += 1
            self._last[source] = (self.clock(), payload)
            self._latest = source
            if self._raw is None:
                return
            if self._source is not None and source != self._source:
                self.n_other_source += 1
                return
            if len(self._raw) >= 2 * self.max_frames:  # duplicates may come in; Capture caps exactly
                self.n_ignored += 1
                return
            self._raw.append((source, payload))

    def __enter__(self) -> "Recorder":
        self._subscriber = self.session.declare_subscriber(self.keys.scene_poses(), self._on_sample)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._subscriber is not None:
            try:
                self._subscriber.undeclare()
            except zenoh.ZError:
                pass
            self._subscriber = None

    @property
    def is_recording(self) -> bool:
        return self._raw is not None

    @property
    def n_frames(self) -> int:
        """Publications received since start() (and the recent frame that opened it); with
        start(source=...), only that source's."""
        with self._lock:
            return 0 if self._raw is None else len(self._raw)

    def start(self, source: str | None = None) -> None:
        """Begin a new recording (an earlier one in progress is discarded), opened by the last
        frame seen when it is recent; `source`: record only that source's frames (the
        envelope's `source`, e.g. a Tracker's node.source)."""
        with self._lock:
            opening = source if source is not None else self._latest
            last = self._last.get(opening)
            recent = last is not None and self.clock() - last[0] <= START_FRAME_MAX_AGE_S
            self._raw = [(opening, last[1])] if recent else []
            self._seeded = recent
            self._source = source
            self.n_ignored = 0
            self.n_other_source = 0

    def stop_frames(self) -> Capture:
        """End the recording; the frames in order, of one source (bad publications are logged and skipped)."""
        with self._lock:
            raw, self._raw = self._raw, None
            seeded, self._seeded = self._seeded, False
            n_other = self.n_other_source
        if raw is None:
            raise DemoError("stop() without start(): no recording in progress")
        after = raw[1:] if seeded else raw
        counts: dict[str | None, int] = {}
        for source, _ in after:
            counts[source] = counts.get(source, 0) + 1
        if len(counts) > 1:  # the source shown is the one that published most (first come wins a tie)
            chosen = max(counts, key=counts.__getitem__)
            n_other += len(after) - counts[chosen]
            _LOGGER.info("recording frames of %s only: %d frames of %s left out", chosen,
                         len(after) - counts[chosen], ", ".join(str(s) for s in counts if s != chosen))
            raw = [r for i, r in enumerate(raw) if r[0] == chosen or (seeded and i == 0)]
        self.n_other_source = n_other
        envelopes = []
        for i, (_, payload) in enumerate(raw):
            try:
                envelopes.append(decode(payload, expect=ScenePoses))
            except MessageError as err:
                seeded = seeded and i > 0
                _LOGGER.warning("skipping a bad scene/poses frame: %s", err)
        if seeded and len(envelopes) >= 2 and (envelopes[1].source != envelopes[0].source
                                               or envelopes[1].data.t <= envelopes[0].data.t):
            # The opening frame came from another source, or before the source's clock restarted
            # (a reset): the recording is what came after start().
            envelopes = envelopes[1:]
        cap = Capture(max_seconds=self.max_seconds, max_frames=self.max_frames)
        for env in envelopes:
            cap.add(env.data)
        _LOGGER.info("recording stopped: %s", cap.summary())
        return cap

    def stop(self, binding: Mapping[str, str], *, block_size: float | None = None,
             source: str = "capture") -> Demonstration:
        """End the recording and return it as a checked Demonstration (DemoError if unusable)."""
        return frames_to_demonstration(self.stop_frames().frames, binding, block_size=block_size, source=source)


def _source_of(payload: bytes) -> str | None:
    """The envelope's `source` of a publication (None when it names none or is no envelope)."""
    try:
        doc = json.loads(payload)
    except (ValueError, UnicodeDecodeError):
        return None
    source = doc.get("source") if isinstance(doc, dict) else None
    return source if isinstance(source, str) else None


def publish_demo(session: zenoh.Session, keys: Keys, sid: str, frames: Sequence[ScenePoses],
                 binding: Mapping[str, str], *, source: str | None = None) -> None:
    """Publish a whole demonstration on demo/<sid> (a client's side)."""
    msg = DemoMessage(frames=tuple(frames), binding=dict(binding))
    session.put(keys.demo(sid), encode(msg, session_id=sid, source=source), encoding=encoding_of(DemoMessage.TYPE),
                congestion_control=RELIABLE)


def wait_demo(session: zenoh.Session, keys: Keys, sid: str, timeout_s: float = 60.0) -> Demonstration:
    """Wait for one demo on demo/<sid> and return it checked; TimeoutError, MessageError or DemoError."""
    got: list[bytes] = []
    ready = threading.Event()

    def on_sample(sample: zenoh.Sample) -> None:
        if not got:
            got.append(sample.payload.to_bytes())
            ready.set()

    subscriber = session.declare_subscriber(keys.demo(sid), on_sample)
    try:
        if not ready.wait(timeout_s):
            raise TimeoutError(f"no demonstration on {keys.demo(sid)} within {timeout_s:g} s")
    finally:
        subscriber.undeclare()
    msg: DemoMessage = decode(got[0], max_bytes=DEMO_MAX_BYTES, expect=DemoMessage).data
    return demo_from_message(msg, source=f"demo/{sid}")


__all__ = ["Capture", "MAX_FRAMES", "MAX_SECONDS", "Recorder", "demo_from_message", "fill_unobserved", "frames_to_demonstration",
           "orientations_shown", "publish_demo", "wait_demo"]
