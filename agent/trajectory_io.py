"""Trajectory CSV files: one row per frame and object, columns frame,object,x,y (z and yaw optional)."""

from __future__ import annotations

import csv
import logging
import math
import os
from collections.abc import Sequence

import numpy as np

_LOGGER = logging.getLogger(__name__)

REQUIRED_COLUMNS = ("frame", "object", "x", "y")
OPTIONAL_COLUMNS = ("z", "yaw")
"""z: height of the block's centre above the table top; yaw: rotation about the vertical axis
in radians (counter-clockwise, x east, y north). Without yaw a demonstration shows no
orientations, and the learner asks nothing about turning or lining up."""


class TrajectoryError(ValueError):
    """A trajectory file that cannot be read; the message starts with 'path:line:'."""


def _number(text: str, column: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise TrajectoryError(f"{where}: {column} is not a number: {text!r}") from None
    if not math.isfinite(value):
        raise TrajectoryError(f"{where}: {column} must be finite, got {text!r}")
    return value


def read_trajectory_csv(path: str | os.PathLike) -> tuple[np.ndarray, tuple[str, ...], np.ndarray]:
    """Read a trajectory CSV.

    Returns (frames, objects, pos): frame numbers ascending, shape (n_frames,) int; object ids
    in order of first appearance; positions in the file's units, shape (n_frames, n_objects, 2).
    A z column is checked and left out here (read_trajectory_csv_z returns it). Every object
    must appear exactly once in every frame. Raises TrajectoryError naming file and line.
    """
    frames, ids, pos, _ = read_trajectory_csv_z(path)
    return frames, ids, pos


def read_trajectory_csv_z(path: str | os.PathLike) -> tuple[np.ndarray, tuple[str, ...], np.ndarray, np.ndarray | None]:
    """As read_trajectory_csv, and the z column (heights of the centres, shape (n_frames,
    n_objects)), or None when the file has none (the old frame,object,x,y format)."""
    frames, ids, pos, z, _ = read_trajectory_csv_all(path)
    return frames, ids, pos, z


def read_trajectory_csv_all(
    path: str | os.PathLike,
) -> tuple[np.ndarray, tuple[str, ...], np.ndarray, np.ndarray | None, np.ndarray | None]:
    """As read_trajectory_csv_z, and the yaw column (radians, shape (n_frames, n_objects)), or
    None when the file has none."""
    name = os.fspath(path)
    try:
        handle = open(name, newline="", encoding="utf-8")
    except OSError as err:
        raise TrajectoryError(f"{name}: cannot open: {err.strerror}") from None
    with handle:
        reader = csv.reader(handle)
        try:
            header = next(reader, None)
            if header is None or not any(h.strip() for h in header):
                raise TrajectoryError(f"{name}:1: empty file; expected a header {','.join(REQUIRED_COLUMNS)}")
            header = [h.strip() for h in header]
            missing = [c for c in REQUIRED_COLUMNS if c not in header]
            if missing:
                raise TrajectoryError(
                    f"{name}:1: missing column {', '.join(missing)}; the header must name "
                    f"{','.join(REQUIRED_COLUMNS)} (z optional), got {','.join(header)}"
                )
            unknown = [c for c in header if c not in REQUIRED_COLUMNS + OPTIONAL_COLUMNS]
            if unknown or len(set(header)) != len(header):
                what = f"unknown column {', '.join(unknown)}" if unknown else "a column is named twice"
                raise TrajectoryError(f"{name}:1: {what}; columns are {','.join(REQUIRED_COLUMNS + OPTIONAL_COLUMNS)} "
                                      "(z and yaw optional)")
            col = {c: header.index(c) for c in header}
            rows: dict[int, dict[str, tuple[float, ...]]] = {}
            first_line: dict[int, int] = {}
            objects: dict[str, None] = {}
            for row in reader:
                line = reader.line_num
                where = f"{name}:{line}"
                if not row or not any(cell.strip() for cell in row):
                    continue
                if len(row) != len(header):
                    raise TrajectoryError(f"{where}: {len(row)} fields, expected {len(header)} ({','.join(header)})")
                frame_text = row[col["frame"]].strip()
                try:
                    frame = int(frame_text)
                except ValueError:
                    raise TrajectoryError(f"{where}: frame is not an integer: {frame_text!r}") from None
                obj = row[col["object"]].strip()
                if not obj:
                    raise TrajectoryError(f"{where}: empty object id")
                x = _number(row[col["x"]].strip(), "x", where)
                y = _number(row[col["y"]].strip(), "y", where)
                z = _number(row[col["z"]].strip(), "z", where) if "z" in col else 0.0
                yaw = _number(row[col["yaw"]].strip(), "yaw", where) if "yaw" in col else 0.0
                in_frame = rows.setdefault(frame, {})
                first_line.setdefault(frame, line)
                if obj in in_frame:
                    raise TrajectoryError(f"{where}: object {obj!r} appears twice in frame {frame}")
                in_frame[obj] = (x, y, z, yaw)
                objects.setdefault(obj, None)
        except csv.Error as err:
            raise TrajectoryError(f"{name}:{reader.line_num}: {err}") from None
        except UnicodeDecodeError:
            raise TrajectoryError(f"{name}:{reader.line_num + 1}: not UTF-8 text") from None
    if not rows:
        raise TrajectoryError(f"{name}:2: no data rows after the header")
    frames = np.array(sorted(rows), dtype=np.int64)
    ids = tuple(objects)
    pos = np.empty((len(frames), len(ids), 4), dtype=float)
    for t, frame in enumerate(frames.tolist()):
        in_frame = rows[frame]
        for o, obj in enumerate(ids):
            if obj not in in_frame:
                raise TrajectoryError(f"{name}:{first_line[frame]}: object {obj!r} missing in frame {frame}")
            pos[t, o] = in_frame[obj]
    if "yaw" in col and looks_like_degrees(pos[:, :, 3].T):
        raise TrajectoryError(f"{name}: the yaw column looks like degrees (readings up to "
                              f"{np.abs(pos[:, :, 3]).max():.0f}); {DEGREES_HINT}")
    _LOGGER.debug("read %s: %d frames, objects %s", name, len(frames), ", ".join(ids))
    return (frames, ids, pos[:, :, :2].copy(), (pos[:, :, 2].copy() if "z" in col else None),
            (pos[:, :, 3].copy() if "yaw" in col else None))


def looks_like_degrees(per_object) -> bool:
    """Yaw written in degrees by mistake, judged on each object's readings in frame order
    (an iterable of 1-D arrays): a block's first reading beyond a full turn (a tracker reads
    within one turn, and one that unwraps starts from there), or readings beyond a full turn in
    a file where most of the frames on which a block turns at all turn by more than an eighth
    of a turn (as radians) since the last. A block unwrapped over several turns in radians
    turns a little between frames; a tracker flipping a square's reading by a quarter turn
    stays within a turn."""
    full = 2 * np.pi + 1e-6
    series = [np.asarray(y, dtype=float) for y in per_object if len(y)]
    if not series or max(float(np.abs(y).max()) for y in series) <= full:
        return False
    if any(abs(float(y[0])) > full for y in series):
        return True
    steps = np.concatenate([np.abs(np.diff(y)) for y in series])
    moving = steps[steps > 1e-9]
    return bool(moving.size and np.median(moving) > np.pi / 4)


DEGREES_HINT = "yaw is in radians (counter-clockwise): multiply degrees by pi/180"


def write_trajectory_csv(
    path: str | os.PathLike, frames: Sequence[int] | np.ndarray, objects: Sequence[str], pos: np.ndarray,
    z: np.ndarray | None = None, yaw: np.ndarray | None = None,
) -> None:
    """Write what read_trajectory_csv_all reads back exactly (floats as their shortest round-trip
    repr); with heights `z` and orientations `yaw` (each shape (n_frames, n_objects)) the file
    has a z and a yaw column."""
    frames = np.asarray(frames)
    pos = np.asarray(pos, dtype=float)
    if pos.ndim != 3 or pos.shape[2] != 2 or pos.shape[:2] != (len(frames), len(objects)):
        raise TrajectoryError(
            f"pos must have shape (n_frames={len(frames)}, n_objects={len(objects)}, 2), got {pos.shape}"
        )
    extra = {name: np.asarray(v, dtype=float) for name, v in (("z", z), ("yaw", yaw)) if v is not None}
    for name, v in extra.items():
        if v.shape != pos.shape[:2]:
            raise TrajectoryError(f"{name} must have shape {pos.shape[:2]}, got {v.shape}")
    with open(os.fspath(path), "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(REQUIRED_COLUMNS + tuple(extra))
        for t, frame in enumerate(frames.tolist()):
            for o, obj in enumerate(objects):
                row = (int(frame), obj, repr(float(pos[t, o, 0])), repr(float(pos[t, o, 1])))
                writer.writerow(row + tuple(repr(float(v[t, o])) for v in extra.values()))


def read_trajectory_csv_fast(path: str | os.PathLike) -> tuple[np.ndarray, tuple[str, ...], np.ndarray, np.ndarray | None] | None:
    """What read_trajectory_csv_z returns (a yaw column is read and left out), parsed by pyarrow's CSV reader (tens of times faster on big
    files), for a well-formed file; None for anything it does not read exactly as the careful reader
    would (odd spacing or quoting, a bad number, a missing or repeated object...): call that one then,
    and it names the file and line of the problem."""
    import pyarrow as pa
    import pyarrow.compute as pc
    from pyarrow import csv as pa_csv

    name = os.fspath(path)
    try:
        with open(name, "rb") as handle:
            header = handle.readline().decode("utf-8").rstrip("\r\n").split(",")
    except (OSError, UnicodeDecodeError):
        return None
    columns = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
    if len(set(header)) != len(header) or not set(REQUIRED_COLUMNS) <= set(header) <= set(columns):
        return None
    types = {"frame": pa.int64(), "object": pa.string(), **{c: pa.float64() for c in ("x", "y", "z", "yaw")}}
    try:
        table = pa_csv.read_csv(name, convert_options=pa_csv.ConvertOptions(
            column_types={c: types[c] for c in header}, strings_can_be_null=False, quoted_strings_can_be_null=False))
    except (pa.ArrowInvalid, pa.ArrowTypeError, OSError):
        return None
    if table.num_rows == 0 or any(table.column(c).null_count for c in header):
        return None
    encoded = pc.dictionary_encode(table.column("object").combine_chunks())
    ids = tuple(encoded.dictionary.to_pylist())  # in order of first appearance
    if any(not i or i != i.strip() for i in ids):  # the careful reader strips cells and refuses empty ids
        return None
    obj = encoded.indices.to_numpy().astype(np.int64)
    frame_col = table.column("frame").to_numpy()
    step = np.diff(frame_col)
    if step.size == 0 or step.min() >= 0:  # frames in order, as files usually are: no sort needed
        new = np.concatenate(([True], step != 0))
        frames, t = frame_col[new], np.cumsum(new) - 1
    else:
        frames, t = np.unique(frame_col, return_inverse=True)
    n_frames, n_objects = len(frames), len(ids)
    cell = t * n_objects + obj
    if table.num_rows != n_frames * n_objects or np.bincount(cell, minlength=n_frames * n_objects).max() != 1:
        return None  # an object missing from a frame, or twice in one
    values = {c: table.column(c).to_numpy() for c in header if c in ("x", "y", "z")}
    if not all(np.isfinite(v).all() for v in values.values()):
        return None
    pos = np.empty((n_frames * n_objects, 2))
    pos[cell, 0], pos[cell, 1] = values["x"], values["y"]
    z = None
    if "z" in values:
        z = np.empty(n_frames * n_objects)
        z[cell] = values["z"]
        z = z.reshape(n_frames, n_objects)
    return frames.astype(np.int64), ids, pos.reshape(n_frames, n_objects, 2), z
