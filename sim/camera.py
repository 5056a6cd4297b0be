"""The camera tracker's adapters: frames from a V4L2 camera, a video file or a folder of images
(OpenCV), and the PoseSource that turns them into scene/poses (docs/tracker.md).

`CameraReader` grabs on a thread of its own and always hands over the newest frame, so a slow
frame never makes the next ones late (frames the tracker had no time for are dropped and
counted). `VideoReader` and `ImageFolderReader` hand over every frame, timed by its place in
the file (the Tracker paces them, `--speed`). `ArucoSource` detects the markers, keeps one
pose per block (sim.detection) and measures how long each frame took from the camera to the
bus.
"""

from __future__ import annotations

import abc
import logging
import math
import os
import queue
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from agent.bus.messages import ScenePoses
from sim.calibration import CalibrationError, Intrinsics, TableCalibration, calibrate
from sim.detection import Detection, MarkerDetector, MarkerTracker, TrackParams
from sim.markers import BlockMarkers, TableMarkers
from sim.tracker import PoseSource, TrackerError

_LOGGER = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
"""Files a folder of images is read from, in name order."""

FIRST_FRAME_TIMEOUT_S = 10.0
"""How long a camera may take to send its first frame."""

FRAME_TIMEOUT_S = 5.0
"""A camera that sends nothing for this long has stopped."""


class CameraError(TrackerError):
    """A camera, video or folder that cannot be read, with what to try."""


@dataclass(frozen=True, slots=True, eq=False)
class Frame:
    """One image from a reader."""

    index: int
    """Frames since the reader opened (a camera's dropped frames are counted too)."""
    t: float
    """Seconds: since the first frame for a camera; index / fps for a file."""
    grabbed_s: float
    """time.monotonic() when it was read from the device or file."""
    image: np.ndarray
    """BGR, shape (height, width, 3), uint8."""


class FrameReader(abc.ABC):
    """Where images come from; use as a context manager (or call close())."""

    is_live: bool = False
    """True: frames come at the device's rate and are published as they come."""
    fps: float = 30.0
    """Frames a second (of the device, or of the file)."""
    n_dropped: int = 0
    """Frames the device sent that were never handed over (the tracker was busy)."""

    @abc.abstractmethod
    def read(self) -> Frame | None:
        """The next frame, or None at the end."""

    def close(self) -> None:
        """Release the device or file."""

    def __enter__(self) -> "FrameReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __iter__(self) -> Iterator[Frame]:
        while (frame := self.read()) is not None:
            yield frame


def _positive_fps(fps: float | None, fallback: float, where: str) -> float:
    if fps is None:
        return fallback
    if not (math.isfinite(fps) and fps > 0):
        raise CameraError(f"{where}: frames a second must be > 0, got {fps}")
    return float(fps)


class VideoReader(FrameReader):
    """Every frame of a video file, decoded on a thread of its own a few frames ahead."""

    def __init__(self, path: str | os.PathLike[str], *, fps: float | None = None, prefetch: int = 4) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise CameraError(f"{self.path}: no such video file")
        self._cap = cv2.VideoCapture(str(self.path), cv2.CAP_FFMPEG)
        if not self._cap.isOpened():
            raise CameraError(f"{self.path}: not a video OpenCV can read (FFmpeg)")
        file_fps = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps = _positive_fps(fps, file_fps if file_fps and math.isfinite(file_fps) and file_fps > 0 else 30.0,
                                 str(self.path))
        self._queue: queue.Queue = queue.Queue(maxsize=max(1, prefetch))
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._decode, name=f"video {self.path.name}", daemon=True)
        self._thread.start()

    def _decode(self) -> None:
        index = 0
        try:
            while not self._closed.is_set():
                ok, image = self._cap.read()
                if not ok:
                    break
                frame = Frame(index, index / self.fps, time.monotonic(), image)
                while not self._closed.is_set():
                    try:
                        self._queue.put(frame, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                index += 1
        finally:
            self._queue.put(None)

    def read(self) -> Frame | None:
        if self._closed.is_set():
            return None
        frame = self._queue.get()
        if frame is None:
            self._queue.put(None)  # the end stays the end
            return None
        # the frame waited in the queue for the tracker: its latency starts when it is taken
        return Frame(frame.index, frame.t, time.monotonic(), frame.image)

    def close(self) -> None:
        self._closed.set()
        while True:  # let the decoder see the closed flag and finish
            try:
                self._queue.get_nowait()
            except queue.Empty:
                break
        self._thread.join(timeout=2.0)
        self._cap.release()


class ImageFolderReader(FrameReader):
    """The images of a folder in name order, as frames at `fps`."""

    def __init__(self, folder: str | os.PathLike[str], *, fps: float | None = None) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise CameraError(f"{self.folder}: no such folder")
        self.files = sorted(p for p in self.folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise CameraError(f"{self.folder}: no images ({', '.join(IMAGE_SUFFIXES)})")
        self.fps = _positive_fps(fps, 30.0, str(self.folder))
        self._next = 0

    def read(self) -> Frame | None:
        if self._next >= len(self.files):
            return None
        path = self.files[self._next]
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise CameraError(f"{path}: not an image OpenCV can read")
        frame = Frame(self._next, self._next / self.fps, time.monotonic(), image)
        self._next += 1
        return frame


def camera_device(spec: str | int) -> int | str:
    """'0' -> 0 (/dev/video0); a path stays a path."""
    if isinstance(spec, int):
        return spec
    text = str(spec).strip()
    return int(text) if text.isdigit() else text


class CameraReader(FrameReader):
    """A V4L2 camera by index (0 = /dev/video0) or device path; the newest frame each read.

    A grabbing thread reads the device as fast as it sends; `read()` returns the newest frame
    not yet handed over (older ones are dropped and counted in n_dropped), so the latency stays
    one frame even when detection is slower than the camera. The width, height and rate asked
    for are requests: the frames say what the camera gives.
    """

    is_live = True

    def __init__(self, device: str | int, *, width: int | None = None, height: int | None = None,
                 fps: float | None = None) -> None:
        self.device = camera_device(device)
        where = f"/dev/video{self.device}" if isinstance(self.device, int) else str(self.device)
        self.where = where
        if isinstance(self.device, int) and not Path(where).exists():
            raise CameraError(f"no camera at {where} (cameras here: {', '.join(_video_devices()) or 'none'}); "
                              f"to track a recording, use --video FILE")
        backend = cv2.CAP_V4L2 if isinstance(self.device, int) or where.startswith("/dev/") else cv2.CAP_ANY
        self._cap = cv2.VideoCapture(self.device, backend)
        if not self._cap.isOpened():
            raise CameraError(f"cannot open the camera {where}: is it in use, or may this user not read it?")
        if width:
            self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        if height:
            self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        if fps:
            self._cap.set(cv2.CAP_PROP_FPS, fps)
        self._cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # the driver's own queue adds latency
        got = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps = float(got) if got and math.isfinite(got) and got > 0 else 30.0
        self._cond = threading.Condition()
        self._latest: Frame | None = None
        self._taken = -1
        self._ended = False
        self._closed = False
        self._t0: float | None = None
        self._thread = threading.Thread(target=self._grab, name=f"camera {where}", daemon=True)
        self._thread.start()

    def _grab(self) -> None:
        index = 0
        try:
            while not self._closed:
                ok, image = self._cap.read()
                now = time.monotonic()
                if not ok:
                    break
                if self._t0 is None:
                    self._t0 = now
                with self._cond:
                    if self._latest is not None and self._latest.index > self._taken:
                        self.n_dropped += 1
                    self._latest = Frame(index, now - self._t0, now, image)
                    self._cond.notify_all()
                index += 1
        finally:
            with self._cond:
                self._ended = True
                self._cond.notify_all()

    def read(self) -> Frame | None:
        deadline = time.monotonic() + (FIRST_FRAME_TIMEOUT_S if self._taken < 0 else FRAME_TIMEOUT_S)
        with self._cond:
            while not self._closed:
                if self._latest is not None and self._latest.index > self._taken:
                    self._taken = self._latest.index
                    return self._latest
                if self._ended:
                    return None
                left = deadline - time.monotonic()
                if left <= 0:
                    raise CameraError(f"the camera {self.where} sent no frame for {FRAME_TIMEOUT_S:g} s")
                self._cond.wait(left)
        return None

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._thread.join(timeout=2.0)
        self._cap.release()


def _video_devices() -> list[str]:
    return sorted(str(p) for p in Path("/dev").glob("video*"))


def open_reader(*, camera: str | int | None = None, video: str | os.PathLike[str] | None = None,
                images: str | os.PathLike[str] | None = None, fps: float | None = None,
                width: int | None = None, height: int | None = None) -> FrameReader:
    """The reader for exactly one of camera, video and images."""
    given = [name for name, v in (("camera", camera), ("video", video), ("images", images)) if v is not None]
    if len(given) != 1:
        raise CameraError(f"give one of a camera, a video file or a folder of images, got {given or 'none'}")
    if camera is not None:
        return CameraReader(camera, width=width, height=height, fps=fps)
    if video is not None:
        return VideoReader(video, fps=fps)
    return ImageFolderReader(images, fps=fps)


def calibrate_from(reader: FrameReader, layout: TableMarkers, *, n_frames: int = 10,
                   intrinsics: Intrinsics | None = None) -> tuple[TableCalibration, Frame, list[Detection]]:
    """The table calibration from the reader's first n_frames frames (sim.calibration.calibrate),
    with the first frame and what was found in it (for a picture to check by eye)."""
    if n_frames < 1:
        raise CameraError(f"calibrating needs at least 1 frame, got {n_frames}")
    detector = MarkerDetector(layout.dictionary)
    observations: list[dict[int, np.ndarray]] = []
    first: tuple[Frame, list[Detection]] | None = None
    for frame in reader:
        detections = detector.detect(frame.image)
        if first is None:
            first = (frame, detections)
        observations.append({d.marker: d.corners for d in detections})
        if len(observations) >= n_frames:
            break
    if first is None:
        raise CameraError("no frames to calibrate from")
    size = (first[0].image.shape[1], first[0].image.shape[0])
    return calibrate(observations, layout, size, intrinsics), first[0], first[1]


# --- the pose source --------------------------------------------------------------------------

class ArucoSource(PoseSource):
    """scene/poses frames from a FrameReader: markers detected, blocks kept by MarkerTracker.

    `latency_s` collects, per published frame, the seconds from reading the image to the moment
    the Tracker has published its poses (the generator resumes after the publish); `busy_s` the
    seconds spent detecting and tracking. `picture`: a PNG rewritten about once a second with the
    last frame annotated (annotate()).
    """

    def __init__(self, reader: FrameReader, blocks: BlockMarkers, calibration: TableCalibration, *,
                 params: TrackParams | None = None, picture: str | os.PathLike[str] | None = None,
                 stop: threading.Event | None = None) -> None:
        self.reader = reader
        self.is_live = reader.is_live
        self.blocks = blocks
        self.calibration = calibration
        self.tracker = MarkerTracker(blocks, calibration, params)
        self.detector = MarkerDetector(blocks.dictionary)
        self.picture = None if picture is None else Path(picture)
        self.stop = stop or threading.Event()
        self.latency_s: list[float] = []
        self.busy_s: list[float] = []
        self.last: tuple[Frame, list[Detection], ScenePoses] | None = None
        """The last frame, its detections and its poses."""
        self._picture_due = 0.0

    def frames(self) -> Iterator[ScenePoses]:
        for frame in self.reader:
            if self.stop.is_set():
                return
            size = (frame.image.shape[1], frame.image.shape[0])
            try:
                self.calibration.check_size(size)
            except CalibrationError as err:
                raise CameraError(str(err)) from None
            start = time.monotonic()
            detections = self.detector.detect(frame.image)
            poses = self.tracker.update(frame.t, detections)
            self.busy_s.append(time.monotonic() - start)
            self.last = (frame, detections, poses)
            if self.picture is not None and start >= self._picture_due:
                self._picture_due = start + 1.0
                write_picture(self.picture, annotate(frame.image, detections, poses, self.calibration, self.blocks))
            yield poses
            self.latency_s.append(time.monotonic() - frame.grabbed_s)

    def close(self) -> None:
        self.reader.close()


# --- pictures -------------------------------------------------------------------------------------

_GREEN, _ORANGE, _GREY, _WHITE, _BLUE = (60, 200, 60), (0, 140, 255), (150, 150, 150), (255, 255, 255), (230, 120, 20)


def annotate(image: np.ndarray, detections: Sequence[Detection], poses: ScenePoses | None,
             calibration: TableCalibration, blocks: BlockMarkers | None = None) -> np.ndarray:
    """A copy of the BGR image with what the tracker saw: the table's axes (x east in red, y north
    in green, from the origin, 10 cm long) and 10 cm grid over the calibrated area; every marker
    found (block markers green, table markers blue, others grey) with its id; each block's pose
    as published, drawn on its top face, orange and marked 'hidden' when not observed."""
    out = image.copy()
    layout = calibration.layout
    xs = [m.x for m in layout.markers]
    ys = [m.y for m in layout.markers]
    step = 0.1
    gx = np.arange(math.floor(min(xs) / step) * step, max(xs) + step / 2, step)
    gy = np.arange(math.floor(min(ys) / step) * step, max(ys) + step / 2, step)

    def line(a, b, colour, width=1):
        pa, pb = calibration.table_to_image(np.array([a, b], dtype=float))
        cv2.line(out, tuple(int(round(v)) for v in pa), tuple(int(round(v)) for v in pb), colour, width, cv2.LINE_AA)

    for x in gx:
        line((x, gy[0], 0), (x, gy[-1], 0), (200, 200, 200))
    for y in gy:
        line((gx[0], y, 0), (gx[-1], y, 0), (200, 200, 200))
    line((0, 0, 0), (0.1, 0, 0), (40, 40, 220), 2)
    line((0, 0, 0), (0, 0.1, 0), (40, 170, 40), 2)
    block_markers = set(blocks.by_marker) if blocks else set()
    table_markers = set(layout.by_marker)
    for det in detections:
        colour = _GREEN if det.marker in block_markers else _BLUE if det.marker in table_markers else _GREY
        pts = np.round(det.corners).astype(np.int32)
        cv2.polylines(out, [pts], True, colour, 1, cv2.LINE_AA)
        cv2.circle(out, tuple(pts[0]), 2, colour, -1)
        cv2.putText(out, str(det.marker), tuple(pts[1] + (2, 0)), cv2.FONT_HERSHEY_SIMPLEX, 0.35, colour, 1,
                    cv2.LINE_AA)
    for obj in (poses.objects if poses else ()):
        h = obj.size / 2
        c, s = math.cos(obj.yaw), math.sin(obj.yaw)
        local = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
        corners = local @ np.array([[c, s], [-s, c]]) + obj.position[:2]
        top = np.concatenate([corners, np.full((4, 1), obj.size)], axis=1)
        px = np.round(calibration.table_to_image(top)).astype(np.int32)
        colour = _GREEN if obj.observed else _ORANGE
        cv2.polylines(out, [px], True, colour, 2, cv2.LINE_AA)
        centre = calibration.table_to_image(np.array([[*obj.position[:2], obj.size]]))[0]
        ahead = calibration.table_to_image(np.array([[obj.position[0] + h * c, obj.position[1] + h * s, obj.size]]))[0]
        cv2.line(out, tuple(int(round(v)) for v in centre), tuple(int(round(v)) for v in ahead), colour, 2, cv2.LINE_AA)
        label = obj.id if obj.observed else f"{obj.id} (hidden)"
        org = (int(px[:, 0].min()), int(px[:, 1].min()) - 4)
        cv2.putText(out, label, org, cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(out, label, org, cv2.FONT_HERSHEY_SIMPLEX, 0.45, _WHITE, 1, cv2.LINE_AA)
    return out


def write_picture(path: str | os.PathLike[str], image: np.ndarray) -> None:
    """Write a BGR image as PNG, replacing the file in one step (a viewer never reads half of it)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp.png")
    if not cv2.imwrite(str(tmp), image):
        raise CameraError(f"{path}: cannot write the picture")
    os.replace(tmp, path)
