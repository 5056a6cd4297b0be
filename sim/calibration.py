"""Camera-to-table calibration for the camera tracker (docs/tracker.md, "Calibrating").

Markers lying on the table at known spots (sim.markers.TableMarkers) give the homography from
image pixels to the table plane; `calibrate` fits it over every corner seen, says how good it
is in millimetres on the table, and finds where the camera is, so that a marker on top of a
block (one block size above the table) is mapped onto its own plane rather than the table's.

Camera intrinsics are optional: given (a chessboard calibration, `chessboard_intrinsics`), or
else the focal length is estimated from the table markers themselves when the camera looks at
the table at an angle, or else a default from the image size. Lens distortion is only
corrected when intrinsics are given.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from sim.markers import TableMarkers, read_json

CALIBRATION_SCHEMA = 1
"""Version of the calibration and intrinsics documents."""

DEFAULT_FOV_DEG = 60.0
"""Horizontal field of view assumed when nothing better is known (a common webcam)."""

MIN_TILT_DEG = 15.0
"""The focal length is estimated from the table markers only when the camera's axis is at
least this far from looking straight down: closer to straight down it is not determined."""

FOV_RANGE_DEG = (20.0, 120.0)
"""An estimated horizontal field of view outside this range is not believed."""


class CalibrationError(ValueError):
    """A calibration that cannot be made or read, with the reason and what to do."""


def _matrix(value: Any, shape: tuple[int, ...], where: str) -> np.ndarray:
    try:
        out = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise CalibrationError(f"{where} must be numbers of shape {shape}, got {value!r}") from None
    if out.shape != shape or not np.all(np.isfinite(out)):
        raise CalibrationError(f"{where} must be finite numbers of shape {shape}, got shape {out.shape}")
    return out


def _size(value: Any, where: str) -> tuple[int, int]:
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value)):
        raise CalibrationError(f"{where} must be [width, height] in pixels, got {value!r}")
    return int(value[0]), int(value[1])


# --- intrinsics -----------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True, eq=False)
class Intrinsics:
    """A pinhole camera with lens distortion (OpenCV's model)."""

    image_size: tuple[int, int]
    """Width, height in pixels of the images these apply to."""
    camera_matrix: np.ndarray
    """K, shape (3, 3), pixels."""
    dist_coeffs: np.ndarray
    """OpenCV distortion coefficients k1, k2, p1, p2[, k3...], shape (n,)."""
    source: str
    """Where they came from: 'chessboard', 'table markers' (focal length only), 'default'."""
    rms_px: float | None = None
    """Reprojection error of the calibration that found them, pixels (None for the default)."""

    @property
    def fov_deg(self) -> float:
        """Horizontal field of view, degrees."""
        return math.degrees(2 * math.atan(self.image_size[0] / (2 * self.camera_matrix[0, 0])))

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.dist_coeffs != 0))

    def for_size(self, size: tuple[int, int]) -> "Intrinsics":
        """The same camera at another resolution of the same aspect (K scaled); CalibrationError otherwise."""
        if tuple(size) == tuple(self.image_size):
            return self
        sx, sy = size[0] / self.image_size[0], size[1] / self.image_size[1]
        if not math.isclose(sx, sy, rel_tol=0.01):
            raise CalibrationError(f"the intrinsics are for {self.image_size[0]}x{self.image_size[1]} images and "
                                   f"these are {size[0]}x{size[1]}, another shape: calibrate the camera at this size")
        k = self.camera_matrix.copy()
        k[0] *= sx
        k[1] *= sy
        return Intrinsics(tuple(size), k, self.dist_coeffs, self.source, self.rms_px)

    def to_json(self) -> dict[str, Any]:
        return {"schema": CALIBRATION_SCHEMA, "image_size": list(self.image_size),
                "camera_matrix": self.camera_matrix.tolist(), "dist_coeffs": self.dist_coeffs.tolist(),
                "source": self.source, "rms_px": self.rms_px}

    @classmethod
    def from_json(cls, doc: Any, where: str = "") -> "Intrinsics":
        if not isinstance(doc, dict):
            raise CalibrationError(f"{where}intrinsics are a JSON object, got {type(doc).__name__}")
        for key in ("image_size", "camera_matrix"):
            if key not in doc:
                raise CalibrationError(f"{where}{key} is missing")
        dist = np.asarray(doc.get("dist_coeffs", [0, 0, 0, 0]), dtype=float).ravel()
        if dist.shape[0] not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(dist)):
            raise CalibrationError(f"{where}dist_coeffs must be 4, 5, 8, 12 or 14 numbers, got {doc.get('dist_coeffs')!r}")
        rms = doc.get("rms_px")
        return cls(_size(doc["image_size"], f"{where}image_size"),
                   _matrix(doc["camera_matrix"], (3, 3), f"{where}camera_matrix"), dist,
                   str(doc.get("source", "file")), None if rms is None else float(rms))

    @classmethod
    def load(cls, path: str | Path) -> "Intrinsics":
        return cls.from_json(read_json(path, CalibrationError), f"{Path(path).name}: ")

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), indent=2) + "\n", encoding="utf-8")


def default_intrinsics(size: tuple[int, int], fov_deg: float = DEFAULT_FOV_DEG) -> Intrinsics:
    """Square pixels, the principal point at the centre, no distortion, and the given horizontal
    field of view."""
    w, h = size
    f = w / (2 * math.tan(math.radians(fov_deg) / 2))
    k = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]], dtype=float)
    return Intrinsics((int(w), int(h)), k, np.zeros(5), "default")


def chessboard_intrinsics(images: Sequence[np.ndarray], pattern: tuple[int, int], square_m: float) -> Intrinsics:
    """Intrinsics from pictures of a printed chessboard (`pattern` inner corners, columns x rows,
    squares of square_m metres) held at different angles; at least 3 pictures where it was found."""
    if not images:
        raise CalibrationError("no images of the chessboard")
    size = (images[0].shape[1], images[0].shape[0])
    grid = np.zeros((pattern[0] * pattern[1], 3), np.float32)
    grid[:, :2] = np.mgrid[0:pattern[0], 0:pattern[1]].T.reshape(-1, 2) * square_m
    obj, img = [], []
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
    for i, image in enumerate(images):
        if (image.shape[1], image.shape[0]) != size:
            raise CalibrationError(f"image {i} is {image.shape[1]}x{image.shape[0]}, the first is {size[0]}x{size[1]}")
        grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        found, corners = cv2.findChessboardCorners(grey, pattern)
        if found:
            obj.append(grid)
            img.append(cv2.cornerSubPix(grey, corners, (5, 5), (-1, -1), criteria))
    if len(obj) < 3:
        raise CalibrationError(f"the {pattern[0]}x{pattern[1]} chessboard was found in {len(obj)} of {len(images)} "
                               f"images; at least 3 are needed (count the inner corners, and show all of it)")
    rms, k, dist, _, _ = cv2.calibrateCamera(obj, img, size, None, None)
    return Intrinsics(size, k, np.asarray(dist, dtype=float).ravel(), "chessboard", float(rms))


# --- the table ----------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class CalibrationQuality:
    """How well the table markers' corners fit, in millimetres on the table."""

    median_mm: float
    """Median distance between a corner's known spot and where the calibration maps its image."""
    max_mm: float
    """The largest such distance."""
    held_out_mm: float | None
    """The largest mean corner error of a marker left out of the fit and predicted by the others
    (None with fewer than 3 markers): an upper bound, since it extrapolates to a corner of the
    area where the tracker interpolates between the markers."""
    reprojection_px: float
    """RMS distance in pixels between the corners seen and the camera model's projection of their spots."""
    n_markers: int
    """Markers seen and used."""

    def to_json(self) -> dict[str, Any]:
        return {"median_mm": self.median_mm, "max_mm": self.max_mm, "held_out_mm": self.held_out_mm,
                "reprojection_px": self.reprojection_px, "n_markers": self.n_markers}

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> "CalibrationQuality":
        held = doc.get("held_out_mm")
        return cls(float(doc["median_mm"]), float(doc["max_mm"]), None if held is None else float(held),
                   float(doc["reprojection_px"]), int(doc["n_markers"]))

    def summary(self) -> str:
        held = ("" if self.held_out_mm is None else
                f"; a marker left out and found from the others is off by at most {self.held_out_mm:.1f} mm")
        return (f"reprojection error on the table: median {self.median_mm:.1f} mm, max {self.max_mm:.1f} mm over "
                f"{4 * self.n_markers} corners of {self.n_markers} markers{held} ({self.reprojection_px:.2f} px)")


@dataclass(frozen=True, slots=True, eq=False)
class TableCalibration:
    """Image pixels -> the table frame (metres, x east, y north), for points on the table or at
    a height above it."""

    image_size: tuple[int, int]
    """Width, height of the images, pixels."""
    homography: np.ndarray
    """Undistorted pixels -> table plane z = 0, shape (3, 3)."""
    intrinsics: Intrinsics
    """The camera model used for the camera's position and for undistorting."""
    rvec: np.ndarray
    """Rotation table -> camera (Rodrigues vector), shape (3,)."""
    tvec: np.ndarray
    """Translation table -> camera, metres, shape (3,)."""
    quality: CalibrationQuality
    """How good it is."""
    layout: TableMarkers
    """The table markers it was made from."""

    @property
    def camera_position(self) -> np.ndarray:
        """The camera's centre in the table frame, metres, shape (3,)."""
        r, _ = cv2.Rodrigues(self.rvec)
        return (-r.T @ self.tvec).ravel()

    @property
    def tilt_deg(self) -> float:
        """Angle between the camera's axis and straight down, degrees."""
        r, _ = cv2.Rodrigues(self.rvec)
        axis = r.T @ np.array([0.0, 0.0, 1.0])
        return math.degrees(math.acos(max(-1.0, min(1.0, -axis[2]))))

    def undistort(self, px: np.ndarray) -> np.ndarray:
        px = np.asarray(px, dtype=np.float64).reshape(-1, 2)
        if not self.intrinsics.has_distortion:
            return px
        k = self.intrinsics.camera_matrix
        return cv2.undistortPoints(px.reshape(-1, 1, 2), k, self.intrinsics.dist_coeffs, P=k).reshape(-1, 2)

    def image_to_table(self, px: np.ndarray, height: float = 0.0) -> np.ndarray:
        """Table x, y (metres) of image points (pixels, shape (n, 2)) that lie `height` metres above
        the table: the table-plane point is moved towards the camera's foot by height / camera height
        (similar triangles along the ray)."""
        pts = self.undistort(px)
        q = cv2.perspectiveTransform(pts.reshape(-1, 1, 2), self.homography).reshape(-1, 2)
        if height:
            c = self.camera_position
            if c[2] <= height:
                raise CalibrationError(f"the camera is {c[2]:.2f} m above the table, not above {height} m")
            q = c[:2] + (q - c[:2]) * (1.0 - height / c[2])
        return q

    def table_to_image(self, xyz: np.ndarray) -> np.ndarray:
        """Pixels of table points (metres, shape (n, 3)) through the camera model."""
        xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        px, _ = cv2.projectPoints(xyz, self.rvec, self.tvec, self.intrinsics.camera_matrix,
                                  self.intrinsics.dist_coeffs)
        return px.reshape(-1, 2)

    def check_size(self, size: tuple[int, int]) -> None:
        if tuple(size) != tuple(self.image_size):
            raise CalibrationError(f"the calibration is for {self.image_size[0]}x{self.image_size[1]} images and "
                                   f"the camera gives {size[0]}x{size[1]}: calibrate at this size, or ask the "
                                   f"camera for {self.image_size[0]}x{self.image_size[1]}")

    def to_json(self) -> dict[str, Any]:
        return {"schema": CALIBRATION_SCHEMA, "image_size": list(self.image_size),
                "homography": self.homography.tolist(), "intrinsics": self.intrinsics.to_json(),
                "rvec": self.rvec.tolist(), "tvec": self.tvec.tolist(),
                "camera_position": self.camera_position.tolist(), "tilt_deg": self.tilt_deg,
                "quality": self.quality.to_json(), "layout": self.layout.to_json()}

    @classmethod
    def from_json(cls, doc: Any, where: str = "") -> "TableCalibration":
        if not isinstance(doc, dict):
            raise CalibrationError(f"{where}a calibration is a JSON object, got {type(doc).__name__}")
        if doc.get("schema") != CALIBRATION_SCHEMA:
            raise CalibrationError(f"{where}schema {doc.get('schema')!r} is not a calibration this version reads "
                                   f"({CALIBRATION_SCHEMA}); make one with `showme tracker calibrate`")
        try:
            return cls(_size(doc["image_size"], f"{where}image_size"),
                       _matrix(doc["homography"], (3, 3), f"{where}homography"),
                       Intrinsics.from_json(doc["intrinsics"], f"{where}intrinsics."),
                       _matrix(doc["rvec"], (3,), f"{where}rvec"), _matrix(doc["tvec"], (3,), f"{where}tvec"),
                       CalibrationQuality.from_json(doc["quality"]), TableMarkers.from_json(doc["layout"]))
        except KeyError as err:
            raise CalibrationError(f"{where}{err.args[0]} is missing") from None
        except (TypeError, ValueError) as err:
            raise CalibrationError(f"{where}{err}") from None

    @classmethod
    def load(cls, path: str | Path) -> "TableCalibration":
        return cls.from_json(read_json(path, CalibrationError), f"{Path(path).name}: ")

    def save(self, path: str | Path) -> None:
        try:
            Path(path).write_text(json.dumps(self.to_json(), indent=2) + "\n", encoding="utf-8")
        except OSError as err:
            raise CalibrationError(f"{path}: cannot write: {err.strerror}") from None


def _plane_error_mm(h: np.ndarray, img: np.ndarray, table: np.ndarray) -> np.ndarray:
    mapped = cv2.perspectiveTransform(img.reshape(-1, 1, 2), h).reshape(-1, 2)
    return np.linalg.norm(mapped - table, axis=1) * 1000.0


def _fit(img: np.ndarray, table: np.ndarray) -> np.ndarray:
    h, _ = cv2.findHomography(img, table, 0)
    if h is None:
        raise CalibrationError("the table markers' corners do not determine the table plane "
                               "(are they all in a line?)")
    return h


def _estimate_focal(obj: np.ndarray, img: np.ndarray, size: tuple[int, int]) -> Intrinsics | None:
    """The focal length from one view of the table markers (principal point at the centre,
    square pixels, no distortion), or None when the view does not determine it."""
    guess = default_intrinsics(size)
    flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_FIX_ASPECT_RATIO
             | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3)
    try:
        rms, k, _, rvecs, _ = cv2.calibrateCamera([obj.astype(np.float32)], [img.astype(np.float32)], size,
                                                  guess.camera_matrix.copy(), np.zeros(5), flags=flags)
    except cv2.error:
        return None
    r, _ = cv2.Rodrigues(rvecs[0])
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, -(r.T @ np.array([0.0, 0.0, 1.0]))[2]))))
    found = Intrinsics(size, k, np.zeros(5), "table markers", float(rms))
    if tilt < MIN_TILT_DEG or not FOV_RANGE_DEG[0] <= found.fov_deg <= FOV_RANGE_DEG[1]:
        return None
    return found


def calibrate(observations: Sequence[Mapping[int, np.ndarray]], layout: TableMarkers, image_size: tuple[int, int],
              intrinsics: Intrinsics | None = None) -> TableCalibration:
    """The calibration from one or more frames of the table markers.

    `observations`: per frame, marker id -> its four corners in pixels (shape (4, 2), ArUco's
    order); each corner is the median over the frames that saw the marker, so a few frames of a
    still scene beat one. Markers not in the layout are ignored. Raises CalibrationError when
    fewer than two of the layout's markers were seen.
    """
    known = layout.by_marker
    seen: dict[int, list[np.ndarray]] = {}
    for frame in observations:
        for marker, corners in frame.items():
            if marker in known:
                seen.setdefault(int(marker), []).append(np.asarray(corners, dtype=float).reshape(4, 2))
    if len(seen) < 2:
        missing = sorted(set(known) - set(seen))
        raise CalibrationError(f"saw {len(seen)} of the {len(known)} table markers (missing: "
                               f"{', '.join(map(str, missing))}); at least 2 are needed and all {len(known)} are "
                               f"better: check that each is in the picture, flat, lit and not covered")
    ids = sorted(seen)
    img = np.concatenate([np.median(np.stack(seen[i]), axis=0) for i in ids])
    table = np.concatenate([known[i].corners() for i in ids])
    size = (int(image_size[0]), int(image_size[1]))
    obj = np.concatenate([table, np.zeros((table.shape[0], 1))], axis=1)
    if intrinsics is None:
        model = _estimate_focal(obj, img, size) or default_intrinsics(size)
    else:
        model = intrinsics.for_size(size)
    undistorted = img
    if model.has_distortion:
        k = model.camera_matrix
        undistorted = cv2.undistortPoints(img.reshape(-1, 1, 2), k, model.dist_coeffs, P=k).reshape(-1, 2)
    h = _fit(undistorted, table)
    errors = _plane_error_mm(h, undistorted, table)
    held_out = None
    if len(ids) >= 3:
        worst = 0.0
        for j in range(len(ids)):
            keep = np.ones(len(ids) * 4, dtype=bool)
            keep[4 * j:4 * j + 4] = False
            h_j = _fit(undistorted[keep], table[keep])
            worst = max(worst, float(_plane_error_mm(h_j, undistorted[~keep], table[~keep]).mean()))
        held_out = worst
    ok, rvec, tvec = cv2.solvePnP(obj, img, model.camera_matrix, model.dist_coeffs, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise CalibrationError("cannot place the camera from the table markers")
    proj, _ = cv2.projectPoints(obj, rvec, tvec, model.camera_matrix, model.dist_coeffs)
    rms_px = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
    quality = CalibrationQuality(float(np.median(errors)), float(errors.max()), held_out, rms_px, len(ids))
    out = TableCalibration(size, h, model, rvec.ravel(), tvec.ravel(), quality, layout)
    if out.camera_position[2] <= 0:
        raise CalibrationError("the calibration puts the camera under the table: is a table marker's position "
                               "or orientation (north) wrong in the layout?")
    return out
