"""From camera images to block poses: ArUco detection (OpenCV) and a per-block filter that
never lets a block jump.

`MarkerDetector` finds markers in an image. `MarkerTracker` maps each block's marker onto the
plane of its top face through the table calibration (sim.calibration), checks that what was
found looks like that marker (its printed size, square), and keeps one pose per block:

- a block whose marker is not seen in a frame (a hand over it, motion blur) keeps the last
  pose seen, marked `observed = False` (sim.capture fills such stretches in);
- a detection farther from the last pose than a hand moves a block in the time since
  (`max_speed_m_s`, plus a margin for jitter) is not believed at once: only when the marker is
  seen there frame after frame does the block move there (`confirm_frames` when it could have
  been carried there while hidden, `jump_frames` when not). A marker read for a moment at the
  wrong place (a false detection, a printed copy of it on the table) never moves a block, and
  while the block's own marker is seen near its pose, a copy elsewhere is ignored.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, fields

import cv2
import numpy as np

from agent.bus.messages import ObjectPose, ScenePoses
from sim.calibration import TableCalibration
from sim.markers import BlockMarkers, MarkedBlock, dictionary


@dataclass(frozen=True, slots=True, eq=False)
class Detection:
    """One marker found in an image."""

    marker: int
    """ArUco marker id."""
    corners: np.ndarray
    """Pixels, shape (4, 2), ArUco's order: the printed marker's top-left, top-right,
    bottom-right, bottom-left."""


class MarkerDetector:
    """ArUco markers of one dictionary in images (cv2.aruco.ArucoDetector)."""

    def __init__(self, dictionary_name: str, *, refine: bool = True) -> None:
        params = cv2.aruco.DetectorParameters()
        if refine:
            # sub-pixel corners: the yaw of a 20-pixel marker is otherwise good to only a few degrees
            params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        # Motion blur smears a small marker's cells into each other and rounds its corners: read
        # each cell from its middle only, take the dictionary's whole error correction and allow a
        # rounder outline and a greyer border. On footage of a block pushed round another (sim.film,
        # 20 fps, a 1/40 s shutter, no hand) this read the moving marker in 93% of frames instead of
        # 60%, with no wrong id; what remains wrong is caught by the tracker's size, shape and
        # distance checks.
        params.perspectiveRemoveIgnoredMarginPerCell = 0.3
        params.errorCorrectionRate = 1.0
        params.polygonalApproxAccuracyRate = 0.08
        params.maxErroneousBitsInBorderRate = 0.6
        self._detector = cv2.aruco.ArucoDetector(dictionary(dictionary_name), params)

    def detect(self, image: np.ndarray) -> list[Detection]:
        """Markers in a BGR or grey image."""
        grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        corners, ids, _ = self._detector.detectMarkers(grey)
        if ids is None:
            return []
        return [Detection(int(i), np.asarray(c, dtype=float).reshape(4, 2)) for i, c in zip(ids.ravel(), corners)]


@dataclass(frozen=True, slots=True)
class TrackParams:
    """How far detections are believed; lengths in block sizes, times in seconds."""

    max_speed_m_s: float = 2.0
    """Fastest a hand moves a block on the table, metres a second."""
    margin: float = 0.5
    """Jitter allowed on top of that, block sizes."""
    confirm_frames: int = 3
    """Frames running a marker must be seen at a new place after it was hidden, before the
    block is moved there (and before a block is first placed)."""
    jump_frames: int = 8
    """Frames running a marker must be seen at a place the block cannot have reached in the
    time it was hidden, before the block is moved there."""
    confirm_gap_s: float = 0.25
    """A block seen this recently is followed frame to frame; longest gap between two
    confirming frames."""
    size_tolerance: float = 0.3
    """A marker whose size on its plane differs from the printed size by more than this
    fraction is not that marker on that block (a block held up high towards the camera, a
    false detection); a lift of a few centimetres changes the size too little to be seen."""
    shape_tolerance: float = 0.25
    """A marker whose sides or diagonals differ from each other by more than this fraction is
    not a flat square (corners torn by blur, a marker on a block's side)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"The {f.name!r} parameter of the tracker must be >= 0. Got {value!r}.")
        for name in ("confirm_frames", "jump_frames"):
            if getattr(self, name) < 1 or getattr(self, name) != int(getattr(self, name)):
                raise ValueError(f"The {name!r} parameter of the tracker must be an integer >= 1. "
                                 f"Got {getattr(self, name)!r}.")


@dataclass(frozen=True, slots=True)
class Measurement:
    """A block's pose from one detection of its marker."""

    block: MarkedBlock
    x: float
    """Metres east."""
    y: float
    """Metres north."""
    yaw: float
    """Radians counter-clockwise, the marker's top edge (left to right) against east."""


@dataclass(slots=True)
class _Track:
    pose: Measurement | None = None
    t_seen: float = -math.inf
    candidates: list[tuple[float, Measurement]] = field(default_factory=list)


def _dist(a: Measurement, b: Measurement) -> float:
    return math.hypot(a.x - b.x, a.y - b.y)


class MarkerTracker:
    """Detections -> one ScenePoses per frame, in the table frame (see the module docstring).

    Counters (`n_*`) say what happened to the detections so far.
    """

    def __init__(self, blocks: BlockMarkers, calibration: TableCalibration, params: TrackParams | None = None) -> None:
        self.blocks = blocks
        self.calibration = calibration
        self.params = params or TrackParams()
        self._tracks = {b.marker: _Track() for b in blocks.blocks}
        self.n_frames = 0
        """Frames seen."""
        self.n_accepted = 0
        """Detections that set a block's pose."""
        self.n_misshapen = 0
        """Detections of a block's marker rejected for their size or shape."""
        self.n_unconfirmed = 0
        """Detections too far from the block's last pose, not (yet) confirmed."""
        self.n_moved = 0
        """Blocks moved to a far place after confirm_frames detections there."""
        self.n_hidden = 0
        """Block-frames published with the last pose, not observed."""

    def measure(self, det: Detection) -> Measurement | None:
        """The pose of the block that carries this marker, or None when it is not a block's marker
        or does not look like one (counted in n_misshapen)."""
        block = self.blocks.by_marker.get(det.marker)
        if block is None:
            return None
        q = self.calibration.image_to_table(det.corners, height=block.size)
        sides = np.linalg.norm(q - np.roll(q, -1, axis=0), axis=1)  # top, right, bottom, left
        diagonals = np.linalg.norm(q[:2] - q[2:], axis=1)
        size = float(sides.mean())
        tol = self.params.shape_tolerance
        across = q[1] - q[0] + q[2] - q[3]  # the marker's x axis, twice over
        up = q[0] - q[3] + q[1] - q[2]  # its y axis
        if (abs(size / block.marker_size - 1) > self.params.size_tolerance
                or sides.max() > (1 + tol) * sides.min() or diagonals.max() > (1 + tol) * diagonals.min()
                or across[0] * up[1] - across[1] * up[0] <= 0):  # mirrored: not a marker seen from above
            self.n_misshapen += 1
            return None
        # the x axis and the y axis turned a quarter clockwise both point along the marker's x
        direction = across + np.array([up[1], -up[0]])
        centre = q.mean(axis=0)
        return Measurement(block, float(centre[0]), float(centre[1]), math.atan2(direction[1], direction[0]))

    def update(self, t: float, detections: Iterable[Detection]) -> ScenePoses:
        """The frame at time t (seconds) from that image's detections."""
        self.n_frames += 1
        found: dict[int, list[Measurement]] = {}
        for det in detections:
            m = self.measure(det)
            if m is not None:
                found.setdefault(m.block.marker, []).append(m)
        objects = []
        for block in self.blocks.blocks:
            track = self._tracks[block.marker]
            observed = self._step(track, t, found.get(block.marker, []))
            if track.pose is None:
                continue
            if not observed:
                self.n_hidden += 1
            p = track.pose
            objects.append(ObjectPose(id=block.id, colour=block.colour, size=block.size,
                                      position=(p.x, p.y, block.size / 2),
                                      orientation=(0.0, 0.0, math.sin(p.yaw / 2), math.cos(p.yaw / 2)),
                                      yaw=p.yaw, observed=observed))
        return ScenePoses(t=float(t), objects=tuple(objects))

    def _reach(self, block: MarkedBlock, dt: float) -> float:
        return self.params.max_speed_m_s * max(dt, 0.0) + self.params.margin * block.size

    def _step(self, track: _Track, t: float, seen: Sequence[Measurement]) -> bool:
        """Update one block's track with this frame's measurements of it; whether it was observed.

        Believed at once: a detection near the pose seen in the last confirm_gap_s (within what a
        hand moves the block in that time), or where the block was before it was hidden. Believed
        after confirm_frames frames running: a detection elsewhere within reach of the time the
        block was hidden (it was carried), and the first sight of a block. Believed after
        jump_frames frames running: a detection beyond that reach (the pose held was wrong)."""
        if not seen:
            return False
        block = seen[0].block
        p = self.params
        if track.pose is not None:
            near = min(seen, key=lambda m: _dist(m, track.pose))
            d, dt = _dist(near, track.pose), t - track.t_seen
            if d <= p.margin * block.size or (dt <= p.confirm_gap_s and d <= self._reach(block, dt)):
                track.pose, track.t_seen = near, t
                track.candidates.clear()
                self.n_accepted += 1
                return True
        if track.candidates:
            last_t, last = track.candidates[-1]
            near = min(seen, key=lambda m: _dist(m, last))
            if t - last_t > p.confirm_gap_s or _dist(near, last) > self._reach(block, t - last_t):
                track.candidates.clear()
        else:
            near = seen[0] if len(seen) == 1 else None
        if near is None:  # two places at once and nothing to go by
            self.n_unconfirmed += len(seen)
            return False
        track.candidates.append((t, near))
        first_t = track.candidates[0][0]
        reachable = track.pose is None or _dist(near, track.pose) <= self._reach(block, first_t - track.t_seen)
        if len(track.candidates) < (p.confirm_frames if reachable else p.jump_frames):
            self.n_unconfirmed += 1
            return False
        if track.pose is not None:
            self.n_moved += 1
        track.pose, track.t_seen = near, t
        track.candidates.clear()
        self.n_accepted += 1
        return True

    def stats(self) -> dict[str, int]:
        return {"frames": self.n_frames, "accepted": self.n_accepted, "misshapen": self.n_misshapen,
                "unconfirmed": self.n_unconfirmed, "moved": self.n_moved, "hidden": self.n_hidden}
