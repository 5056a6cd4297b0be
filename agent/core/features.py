"""QSR feature types (DESIGN.md section 2): alphabets, the registry, vectorised computation.

Every feature type is a frozen value whose `compute(track, params)` maps a whole track to
small int codes at once (numpy over all frames and all ordered pairs), with `UNDEFINED`
where a value does not exist (the diagonal of a pair relation, the first frame of a
relation that needs a previous frame, `turn` without yaw).

The values are QSRLib's (Gatsoulis et al. 2016; repository strands-project/strands_qsr_lib,
qsr_lib/src/qsrlib_qsrs/): `mos` from qsr_moving_or_stationary.py, `cardir` from
qsr_cardinal_direction.py, `qdc` from qsr_arg_relations_distance.py (argd), `qtc_c1..4`
from qsr_qtc_simplified_abstractclass.py (QTC_C, per frame: no collapsing, no validation).
QSRLib's floating-point arithmetic is reproduced operation for operation where it is plain
arithmetic. Where QSRLib calls a scalar routine that numpy's vectorised loops do not
reproduce bit for bit (math.atan2 and float ** 2 vs numpy's SIMD loops, np.linalg.det's
LU-and-log determinant vs a cross product), the fast formula is used and only values
within rounding distance of a decision (a sector boundary, a threshold) are recomputed
with QSRLib's own scalar arithmetic, so that even exact ties decide as QSRLib decides.
Generic data has no such values; the recomputation costs nothing then.

Adding a feature type mirrors QSRLib's minimal working example (qsr_new_mwe.py), whose
relation is "left" / "together" / "right" by comparing x::

    def _mwe(track: Track, params: Mapping[str, object]) -> np.ndarray:
        x = track.pos[:, :, 0]
        codes = (np.sign(x[:, :, None] - x[:, None, :]) + 1).astype(np.int8)  # [t, i, j]: i vs j
        return _undefined_diagonal(codes)

    MWE = FeatureType(name="mwe", alphabet=("left", "together", "right"), ordered=False,
                      arity=2, defaults={}, length_params=(), bias=(1/3, 1/3, 1/3),
                      compute=_mwe, undefined_first=False)

then add MWE to the FEATURES table below (one table, no import-time registration), a check
in _PARAM_CHECKS for any new parameter name, and a naive per-frame version to
tests/qsrlib_reference.py: the contract test in tests/test_features.py then covers it.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Generic, Protocol, TypeVar

import numpy as np

_LOGGER = logging.getLogger(__name__)

UNDEFINED: int = -1
"""The code of a value that does not exist; every pattern template masks it."""


class FeatureError(ValueError):
    """A bad parameter or input of a feature type, saying what was expected and what came."""


class UnknownName(KeyError):
    """A name that is not in a registry; the message lists the known names."""

    def __str__(self) -> str:  # KeyError would print the message in quotes
        return str(self.args[0]) if self.args else ""


# ---------------------------------------------------------------------------------------
# Values


def _readonly(a: object, what: str) -> np.ndarray:
    try:
        arr = np.array(a, dtype=float, copy=True)
    except (TypeError, ValueError) as err:
        raise FeatureError(f"{what} must be an array of numbers: {err}") from None
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True, eq=False)
class Track:
    """The input of every feature type: positions (and optionally yaw) of objects over frames."""

    pos: np.ndarray
    """Positions on the table plane (x east, y north) in any length unit, shape (n_frames, n_objects, 2)."""
    yaw: np.ndarray | None = None
    """Rotation about the vertical axis in radians (counter-clockwise, y up), shape (n_frames, n_objects), or None."""
    z: np.ndarray | None = None
    """Height of each centre (same unit as pos), shape (n_frames, n_objects), or None: every
    object at the same height (resting on the table). Only `on` reads it."""

    def __post_init__(self) -> None:
        pos = _readonly(self.pos, "pos")
        if pos.ndim != 3 or pos.shape[2] != 2:
            raise FeatureError(f"pos must have shape (n_frames, n_objects, 2), got {pos.shape}")
        if not np.all(np.isfinite(pos)):
            raise FeatureError("pos must hold finite numbers")
        object.__setattr__(self, "pos", pos)
        if self.yaw is not None:
            yaw = _readonly(self.yaw, "yaw")
            if yaw.shape != pos.shape[:2]:
                raise FeatureError(f"yaw must have shape {pos.shape[:2]}, got {yaw.shape}")
            if not np.all(np.isfinite(yaw)):
                raise FeatureError("yaw must hold finite numbers")
            object.__setattr__(self, "yaw", yaw)
        if self.z is not None:
            z = _readonly(self.z, "z")
            if z.shape != pos.shape[:2]:
                raise FeatureError(f"z must have shape {pos.shape[:2]}, got {z.shape}")
            if not np.all(np.isfinite(z)):
                raise FeatureError("z must hold finite numbers")
            object.__setattr__(self, "z", z)

    @property
    def n_frames(self) -> int:
        return int(self.pos.shape[0])

    @property
    def n_objects(self) -> int:
        return int(self.pos.shape[1])


ComputeFn = Callable[[Track, Mapping[str, object]], np.ndarray]


@dataclass(frozen=True)
class FeatureType:
    """A named qualitative relation: its value alphabet, arity, parameters, bias and computation."""

    name: str
    """Canonical id, the same string in code, JSON, logs and tests ('mos', 'cardir', ...)."""
    alphabet: tuple[str, ...]
    """Value labels in code order: code i means alphabet[i]."""
    ordered: bool
    """Whether the ordering operators (< <= > >=) apply to the codes (only qdc)."""
    arity: int
    """1: one value per object; 2: one value per ordered pair of objects."""
    defaults: Mapping[str, object]
    """Parameter defaults; lengths in block sizes."""
    length_params: tuple[str, ...]
    """The parameters that are lengths, multiplied by the block size by resolve_params."""
    bias: tuple[float, ...]
    """b(v), how recognisable each value is to a person, in alphabet order (DESIGN.md section 3)."""
    compute: ComputeFn = field(repr=False)
    """(track, resolved params in position units) -> int8 codes, vectorised over frames and pairs."""
    undefined_first: bool
    """True when a value needs the previous frame, so the first frame is UNDEFINED."""
    needs_z: bool = False
    """True when the relation is about heights: without observed heights (Track.z None) every
    object stands on the table and the value cannot vary, so the learner does not mine it
    (patterns.demo_series), and a planner that keeps it must lift blocks (sequence.py)."""
    glance: bool = True
    """True when a person judges the relation at a glance (where a block is, how it moves);
    False when it takes a close look at the blocks' sides and corners (how a block is turned
    or lined up). The learner asks about glance relations first (scoring.QuestionQueue):
    on the real demonstrations a truthful teacher confirmed 31% of the orientation patterns
    that held on a demonstration and decided something, against 84% of the others."""
    needs_yaw: bool = False
    """True when the relation is about the blocks' orientations: a demonstration without them
    (Track.yaw None: typed moves, a trajectory CSV without a yaw column) cannot show it, so the
    learner does not mine it and asks nothing about it (patterns.demo_series)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "alphabet", tuple(self.alphabet))
        object.__setattr__(self, "bias", tuple(float(b) for b in self.bias))
        object.__setattr__(self, "defaults", MappingProxyType(dict(self.defaults)))
        object.__setattr__(self, "length_params", tuple(self.length_params))
        if len(self.bias) != len(self.alphabet):
            raise FeatureError(f"{self.name}: {len(self.bias)} bias values for {len(self.alphabet)} labels")
        if len(set(self.alphabet)) != len(self.alphabet):
            raise FeatureError(f"{self.name}: alphabet labels must be unique, got {self.alphabet}")
        if self.arity not in (1, 2):
            raise FeatureError(f"{self.name}: arity must be 1 or 2, got {self.arity}")
        unknown = set(self.length_params) - set(self.defaults)
        if unknown:
            raise FeatureError(f"{self.name}: length params {sorted(unknown)} have no default")

    def code(self, label: str) -> int:
        """The code of `label`; FeatureError naming the alphabet if it is not in it."""
        try:
            return self.alphabet.index(label)
        except ValueError:
            raise FeatureError(
                f"{label!r} is not a value of {self.name}; its values are {' '.join(self.alphabet)}"
            ) from None


class _Named(Protocol):
    name: str


T = TypeVar("T", bound=_Named)


class Registry(Generic[T]):
    """An explicit table of named entries; a duplicate name fails when the table is built."""

    def __init__(self, kind: str, entries: Iterable[T]) -> None:
        self.kind = kind
        table: dict[str, T] = {}
        for entry in entries:
            if entry.name in table:
                raise ValueError(f"duplicate {kind} {entry.name!r} in the registry")
            table[entry.name] = entry
        self._table = table

    def __getitem__(self, name: str) -> T:
        try:
            return self._table[name]
        except (KeyError, TypeError):
            raise UnknownName(f"no {self.kind} {name!r}; known: {', '.join(sorted(self._table))}") from None

    def __iter__(self) -> Iterator[T]:
        return iter(self._table.values())

    def __contains__(self, name: object) -> bool:
        return name in self._table

    def __len__(self) -> int:
        return len(self._table)

    def names(self) -> tuple[str, ...]:
        """Entry names in table order."""
        return tuple(self._table)

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {list(self._table)})"


# ---------------------------------------------------------------------------------------
# Shared numeric helpers

_TIE_RTOL = 1e-10
"""Relative distance to a decision inside which QSRLib's own scalar arithmetic decides."""

_DEG = 180 / math.pi  # the same Python constant QSRLib's cardir multiplies by

# QSRLib's __direction_switch: sector 0..7 -> label, as codes of the cardir alphabet.
_CARDIR = ("n", "ne", "e", "se", "s", "sw", "w", "nw", "eq")
_SECTOR_LABELS = ("s", "sw", "w", "nw", "n", "ne", "e", "se")
_SECTOR_CODE = np.array([_CARDIR.index(lab) for lab in _SECTOR_LABELS] * 2, dtype=np.int8)
_EQ = _CARDIR.index("eq")


def _undefined_diagonal(codes: np.ndarray) -> np.ndarray:
    n = codes.shape[1]
    codes[:, np.arange(n), np.arange(n)] = UNDEFINED
    return codes


def _scalar_sector(dx: float, dy: float) -> int:
    """QSRLib's cardir sector for one difference, with its own scalar arithmetic."""
    angle = (math.atan2(dx, dy) * (180 / math.pi)) + 22.5
    if angle < 0.0:
        angle = 360.0 + angle
    return math.floor(angle / 45.0)


def _sector_codes(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """cardir codes for differences (dx, dy) = centre(B) - centre(A): the direction of A from B.

    QSRLib: angle = degrees(atan2(dx, dy)) + 22.5, wrapped to [0, 360), sector floor(angle / 45).
    QSRLib returns None when rounding makes a tiny negative angle exactly 360 (sector 8);
    here sector 8 is sector 0 ('s'), the sector it borders.
    """
    with np.errstate(invalid="ignore"):
        angle = np.arctan2(dx, dy) * _DEG + 22.5
        angle = np.where(angle < 0.0, 360.0 + angle, angle)
        s = angle / 45.0
        sector = np.floor(s).astype(np.intp)
    near = np.abs(s - np.rint(s)) < 1e-9
    if near.any():  # a sector boundary within rounding: decide with math.atan2 as QSRLib does
        idx = np.nonzero(near)
        sector[idx] = [_scalar_sector(float(a), float(b)) for a, b in zip(dx[idx], dy[idx])]
    codes = _SECTOR_CODE[np.clip(sector, 0, 15)]
    codes[(dx == 0) & (dy == 0)] = _EQ
    return codes


def _moved(pos: np.ndarray, q: float) -> np.ndarray:
    """Whether each object moved more than q since the previous frame, shape (n_frames - 1, n_objects).

    QSRLib's mos: sqrt((x1 - x2)**2 + (y1 - y2)**2) > q, with Python float arithmetic.
    """
    d = pos[1:] - pos[:-1]
    dist = np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])
    moved = dist > q
    near = np.abs(dist - q) <= _TIE_RTOL * q
    if near.any():  # x ** 2 (libm pow) can differ from x * x in the last bit
        idx = np.nonzero(near)
        moved[idx] = [math.sqrt(float(a) ** 2 + float(b) ** 2) > q for a, b in zip(d[idx][:, 0], d[idx][:, 1])]
    return moved


def swept(rel: np.ndarray) -> float:
    """The signed angle (radians, counter-clockwise positive) that a vector, shape (n_frames, 2),
    turns through from its first frame to its last: the mover seen from the landmark goes that far
    round it (the concept's extent.sweep is its size; the planner reads its sign)."""
    bearing = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    return float(bearing[-1] - bearing[0])



# ---------------------------------------------------------------------------------------
# Compute functions: (track, params in position units) -> int8 codes


def _mos(track: Track, params: Mapping[str, object]) -> np.ndarray:
    codes = np.full(track.pos.shape[:2], UNDEFINED, dtype=np.int8)
    codes[1:] = np.where(_moved(track.pos, float(params["q"])), 0, 1)
    return codes


def _cardir(track: Track, params: Mapping[str, object]) -> np.ndarray:
    x, y = track.pos[..., 0], track.pos[..., 1]
    # [t, i, j] = cardir(data1 = i, data2 = j): QSRLib's dx = centre(data2) - centre(data1)
    dx = x[:, None, :] - x[:, :, None]
    dy = y[:, None, :] - y[:, :, None]
    return _undefined_diagonal(_sector_codes(dx, dy))


def _qdc(track: Track, params: Mapping[str, object]) -> np.ndarray:
    bounds = np.asarray(params["bounds"], dtype=float)
    x, y = track.pos[..., 0], track.pos[..., 1]
    dx = x[:, :, None] - x[:, None, :]
    dy = y[:, :, None] - y[:, None, :]
    d = np.sqrt(np.square(dx) + np.square(dy))  # QSRLib argd, 2D branch
    # The first label whose bound is >= d; past every bound, the last label.
    codes = np.searchsorted(bounds, d, side="left").astype(np.int8)
    return _undefined_diagonal(codes)


def _side(px, py, x1, y1, x2, y2, q):
    """QSRLib's _test_constraint for arrays: -1/0/+1 codes before the 'side' inversion.

    test = (x0 - x1) * (y2 - y1) - (x2 - x1) * (y0 - y1) with (x0, y0) the new position and
    (x1, y1) -> (x2, y2) the reference line; d = |det([L1 - L0; P - L0])| / |L1 - L0|;
    -1 if test > 0 and d > q, +1 if test < 0 and d > q, else 0.
    """
    ax, ay = x2 - x1, y2 - y1
    bx, by = px - x1, py - y1
    test = bx * ay - ax * by
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.abs(test) / np.sqrt(ax * ax + ay * ay)
        near = np.abs(d - q) <= _TIE_RTOL * (np.abs(bx) + np.abs(by) + q)
    if near.any():  # QSRLib's d: np.linalg.det (LU, then exp of summed logs) over np.linalg.norm (BLAS dot)
        idx = np.nonzero(near)
        a = np.stack((ax[idx], ay[idx]), -1)
        m = np.stack((a, np.stack((bx[idx], by[idx]), -1)), -2)
        with np.errstate(invalid="ignore", divide="ignore"):
            d[idx] = np.abs(np.linalg.det(m)) / np.sqrt(np.vecdot(a, a))
    with np.errstate(invalid="ignore"):
        far = d > q
    return np.where(far, -np.sign(test), 0.0).astype(np.int8)  # test > 0: -1, test < 0: +1


def _qtc_all(track: Track, params: Mapping[str, object]) -> np.ndarray:
    """QTC_C (q1, q2, q4, q5) for every ordered pair (k = i, l = j), shape (n_frames, n, n, 4), codes 0 1 2 for - 0 +.

    Operation for operation QSRLib's _create_qtc_representation with pos_k = (k_prev, k_now).
    """
    q = float(params["q"])
    pos = track.pos
    n_frames, n = pos.shape[:2]
    out = np.full((n_frames, n, n, 4), UNDEFINED, dtype=np.int8)
    if n_frames < 2 or n < 2:
        return out
    prev, now = pos[:-1], pos[1:]
    kx, ky = prev[:, :, None, 0], prev[:, :, None, 1]  # pk, broadcast over l
    lx, ly = prev[:, None, :, 0], prev[:, None, :, 1]  # pl, broadcast over k
    k1x, k1y = now[:, :, None, 0], now[:, :, None, 1]
    l1x, l1y = now[:, None, :, 0], now[:, None, :, 1]
    shape = (n_frames - 1, n, n)
    kx, ky, lx, ly = (np.broadcast_to(a, shape) for a in (kx, ky, lx, ly))
    k1x, k1y, l1x, l1y = (np.broadcast_to(a, shape) for a in (k1x, k1y, l1x, l1y))
    # RL_ext: the connecting line, extended by half its length on both sides.
    ax_, ay_ = kx + (kx - lx) / 2, ky + (ky - ly) / 2
    bx_, by_ = lx + (lx - kx) / 2, ly + (ly - ky) / 2
    # rot_RL: through pk, along (pl - pk) turned by +pi/2; trans_RL_k centres it on pk.
    dx, dy = lx - kx, ly - ky
    r0x, r0y = kx, ky
    r1x, r1y = kx + (-1 * dy), ky + dx
    hx, hy = (r0x - r1x) / 2, (r0y - r1y) / 2
    t0x, t0y, t1x, t1y = r0x + hx, r0y + hy, r1x + hx, r1y + hy
    # trans_RL_l: the same line moved onto pl.
    u0x, u0y, u1x, u1y = t0x + dx, t0y + dy, t1x + dx, t1y + dy
    res = np.empty(shape + (4,), dtype=np.int8)
    res[..., 0] = _side(k1x, k1y, t0x, t0y, t1x, t1y, q)
    res[..., 1] = _side(l1x, l1y, u1x, u1y, u0x, u0y, q)  # turned around for l
    res[..., 2] = -_side(k1x, k1y, ax_, ay_, bx_, by_, q)  # side constraints are inverted
    res[..., 3] = -_side(l1x, l1y, bx_, by_, ax_, ay_, q)
    out[1:] = res + 1
    idx = np.arange(n)
    out[:, idx, idx, :] = UNDEFINED
    return out


def _qtc_component(index: int) -> ComputeFn:
    def compute_component(track: Track, params: Mapping[str, object]) -> np.ndarray:
        return np.ascontiguousarray(_qtc_all(track, params)[..., index])

    compute_component.__name__ = f"_qtc_c{index + 1}"
    return compute_component


def _move_dir(track: Track, params: Mapping[str, object]) -> np.ndarray:
    codes = np.full(track.pos.shape[:2], UNDEFINED, dtype=np.int8)
    prev, now = track.pos[:-1], track.pos[1:]
    # cardir(data1 = now, data2 = prev): the direction of the new position seen from the old.
    step = _sector_codes(prev[..., 0] - now[..., 0], prev[..., 1] - now[..., 1])
    codes[1:] = np.where(_moved(track.pos, float(params["q"])), step, _MOVE_NONE)
    return codes


def _turn(track: Track, params: Mapping[str, object]) -> np.ndarray:
    codes = np.full(track.pos.shape[:2], UNDEFINED, dtype=np.int8)
    if track.yaw is None:
        return codes
    period = 2 * math.pi / int(params["symmetry"])
    threshold = float(params["threshold"])
    delta = track.yaw[1:] - track.yaw[:-1]
    delta = np.mod(delta + period / 2, period) - period / 2  # in [-period/2, period/2)
    codes[1:] = np.where(delta < -threshold, 0, np.where(delta > threshold, 2, 1))
    return codes


def _align(track: Track, params: Mapping[str, object]) -> np.ndarray:
    n_frames, n = track.pos.shape[:2]
    yaw = np.zeros((n_frames, n)) if track.yaw is None else track.yaw
    period = 2 * math.pi / int(params["symmetry"])
    face = math.radians(float(params["face_deg"]))
    d = track.pos[:, :, None, :] - track.pos[:, None, :, :]  # [t, i, j] = pos_i - pos_j
    bearing = np.arctan2(d[..., 1], d[..., 0]) - yaw[:, None, :]  # in j's own frame
    off = np.mod(bearing, period)
    off = np.minimum(off, period - off)
    codes = np.where(off <= face, 0, 1).astype(np.int8)  # coincident centres: bearing 0, a face
    return _undefined_diagonal(codes)


def _on(track: Track, params: Mapping[str, object]) -> np.ndarray:
    """[t, i, j]: 'on' when i rests on j (i's centre within `reach` of j's along x and along y,
    and `height` +- `height_tol` above it), 'under' when j rests on i, else 'off'."""
    n_frames, n = track.pos.shape[:2]
    z = np.zeros((n_frames, n)) if track.z is None else track.z
    reach, height, tol = float(params["reach"]), float(params["height"]), float(params["height_tol"])
    d = track.pos[:, :, None, :] - track.pos[:, None, :, :]  # [t, i, j] = pos_i - pos_j
    over = np.maximum(np.abs(d[..., 0]), np.abs(d[..., 1])) < reach
    dz = z[:, :, None] - z[:, None, :]  # height of i above j
    codes = np.full((n_frames, n, n), 2, dtype=np.int8)
    codes[over & (np.abs(dz - height) <= tol)] = 0
    codes[over & (np.abs(dz + height) <= tol)] = 1
    return _undefined_diagonal(codes)


# ---------------------------------------------------------------------------------------
# Parameter checks: (feature, name, value in block sizes) -> normalised value


def _bad(feature: FeatureType, name: str, expected: str, value: object) -> FeatureError:
    return FeatureError(f"The {name!r} parameter of {feature.name} must be {expected}. Got {value!r}.")


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _positive(feature: FeatureType, name: str, value: object) -> float:
    if not _is_number(value):
        raise _bad(feature, name, "a number", value)
    if not (math.isfinite(float(value)) and float(value) > 0):
        raise _bad(feature, name, "> 0", value)
    return float(value)


def _bounds(feature: FeatureType, name: str, value: object) -> tuple[float, ...]:
    n = len(feature.alphabet) - 1
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise _bad(feature, name, f"a sequence of {n} upper bounds", value)
    values = list(value)
    if len(values) != n or not all(_is_number(v) for v in values):
        raise _bad(feature, name, f"a sequence of {n} numbers (upper bounds of {', '.join(feature.alphabet[:-1])})", value)
    out = tuple(float(v) for v in values)
    if not all(math.isfinite(v) and v >= 0 for v in out) or any(b <= a for a, b in zip(out, out[1:])):
        raise _bad(feature, name, "finite, >= 0 and strictly increasing", value)
    return out


def _symmetry(feature: FeatureType, name: str, value: object) -> int:
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)) or value < 1:
        raise _bad(feature, name, "an integer >= 1", value)
    return int(value)


_PARAM_CHECKS: Mapping[str, Callable[[FeatureType, str, object], object]] = {
    "q": _positive,
    "threshold": _positive,
    "bounds": _bounds,
    "symmetry": _symmetry,
    "face_deg": _positive,
    "reach": _positive,
    "height": _positive,
    "height_tol": _positive,
}
"""One check per parameter name used by any feature type."""


# ---------------------------------------------------------------------------------------
# The feature types

_MOVE_DIR_ALPHABET = _CARDIR[:8] + ("none",)
_MOVE_NONE = _MOVE_DIR_ALPHABET.index("none")
_QTC_ALPHABET = ("-", "0", "+")

MOS = FeatureType(
    name="mos", alphabet=("m", "s"), ordered=False, arity=1,
    defaults={"q": 0.05}, length_params=("q",), bias=(1.0, 1.0),
    compute=_mos, undefined_first=True,
)
"""Moving (m) or stationary (s): moved more than q since the previous frame (QSRLib mos, strict >)."""

CARDIR = FeatureType(
    name="cardir", alphabet=_CARDIR, ordered=False, arity=2,
    defaults={}, length_params=(), bias=(1 / 9,) * 9,
    compute=_cardir, undefined_first=False,
)
"""Cardinal direction of object i seen from object j, 45-degree sectors centred on n..nw, north = +y."""

QDC = FeatureType(
    name="qdc", alphabet=("adjacent", "close", "far", "very_far"), ordered=True, arity=2,
    defaults={"bounds": (1.2, 3.0, 6.0)}, length_params=("bounds",),
    bias=(1.0, 1 / 2, 1 / 3, 1 / 4),
    compute=_qdc, undefined_first=False,
)
"""Qualitative distance (QSRLib argd): the first label whose upper bound is >= the distance."""

QTC_C1, QTC_C2, QTC_C3, QTC_C4 = (
    FeatureType(
        name=f"qtc_c{i + 1}", alphabet=_QTC_ALPHABET, ordered=False, arity=2,
        defaults={"q": 0.02}, length_params=("q",), bias=(1 / 3,) * 3,
        compute=_qtc_component(i), undefined_first=True,
    )
    for i in range(4)
)
"""QTC_C components of the pair (k = i, l = j): C1 k towards (-) / away from (+) l, C2 the same
for l, C3 k to the left (-) / right (+) of the directed line k->l, C4 l left/right of l->k."""

MOVE_DIR = FeatureType(
    name="move_dir", alphabet=_MOVE_DIR_ALPHABET, ordered=False, arity=1,
    defaults={"q": 0.05}, length_params=("q",), bias=(1 / 9,) * 9,
    compute=_move_dir, undefined_first=True,
)
"""Direction of an object's motion since the previous frame (cardir sectors), 'none' when mos is s."""

TURN = FeatureType(
    name="turn", alphabet=("-", "0", "+"), ordered=False, arity=1,
    defaults={"threshold": 0.05, "symmetry": 4}, length_params=(), bias=(1 / 3,) * 3,
    compute=_turn, undefined_first=True, needs_yaw=True, glance=False,
)
"""Rotation about the vertical axis since the previous frame: clockwise (-), none (0), counter-clockwise (+)."""

ALIGN = FeatureType(
    name="align", alphabet=("face", "corner"), ordered=False, arity=2,
    defaults={"face_deg": 15.0, "symmetry": 4}, length_params=(), bias=(1.0, 0.5),
    compute=_align, undefined_first=False, needs_yaw=True, glance=False,
)
"""Whether object i lies off a face of object j (bearing within face_deg of one of j's own
axes, j's yaw taken mod the square's quarter turn) or off a corner. Not in QSRLib: an
intrinsic relation of the blocks' own frames. Bias: blocks set face to face are the
configuration a person notices (as qdc's 'adjacent'); off a corner is the generic case."""

ON = FeatureType(
    name="on", alphabet=("on", "under", "off"), ordered=False, arity=2,
    defaults={"reach": 0.5, "height": 1.0, "height_tol": 0.5}, length_params=("reach", "height", "height_tol"),
    bias=(1.0, 1.0, 0.5), compute=_on, undefined_first=False, needs_z=True,
)
"""Whether block i rests on block j ('on'), j on i ('under'), or neither ('off'): i's centre
over j's top face (within half a block along x and along y, yaw ignored) and about one block
above j's centre (0.5 to 1.5 blocks: a block let go up to a key step above its support is
caught on the way down). Not in QSRLib: a 3-D relation, from heights (Track.z). Bias: a block
standing on another is the configuration a person notices (as qdc's 'adjacent'); off is
the generic case."""

FEATURES: Registry[FeatureType] = Registry(
    "feature type", (MOS, CARDIR, QDC, QTC_C1, QTC_C2, QTC_C3, QTC_C4, MOVE_DIR, TURN, ALIGN, ON)
)
"""Every feature type, the one table."""

# compute_all computes QTC_C once for its four components when their parameters agree.
_JOINT: Mapping[str, tuple[ComputeFn, int]] = {
    f.name: (_qtc_all, i) for i, f in enumerate((QTC_C1, QTC_C2, QTC_C3, QTC_C4))
}


# ---------------------------------------------------------------------------------------
# Entry points


def _feature(name: str | FeatureType) -> FeatureType:
    return name if isinstance(name, FeatureType) else FEATURES[name]


def resolve_params(feature: FeatureType, params: Mapping[str, object] | None, block_size: float) -> dict[str, object]:
    """Defaults filled in and checked, length parameters multiplied by `block_size` (so in position units).

    Unknown keys and invalid values raise FeatureError.
    """
    if not _is_number(block_size) or not (math.isfinite(float(block_size)) and float(block_size) > 0):
        raise FeatureError(f"The 'block_size' of {feature.name} must be a number > 0. Got {block_size!r}.")
    if params is None:
        params = {}
    if not isinstance(params, Mapping):
        raise FeatureError(f"parameters of {feature.name} must be a mapping, got {type(params).__name__}")
    unknown = sorted(set(params) - set(feature.defaults), key=str)
    if unknown:
        known = ", ".join(feature.defaults) or "none"
        raise FeatureError(f"unknown parameter {unknown[0]!r} of {feature.name}; known: {known}")
    out: dict[str, object] = {}
    for name, default in feature.defaults.items():
        value = params.get(name, default)
        check = _PARAM_CHECKS.get(name)
        value = check(feature, name, value) if check else value
        if name in feature.length_params:
            bs = float(block_size)
            value = tuple(v * bs for v in value) if isinstance(value, tuple) else value * bs
        out[name] = value
    return out


def _check_track(track: object) -> Track:
    if not isinstance(track, Track):
        raise FeatureError(f"expected a Track, got {type(track).__name__}")
    return track


def compute(
    name: str | FeatureType, track: Track, params: Mapping[str, object] | None = None, block_size: float = 1.0
) -> np.ndarray:
    """int8 codes of one feature type over a whole track.

    Arity 1: shape (n_frames, n_objects). Arity 2: shape (n_frames, n_objects, n_objects) with
    [t, i, j] the relation of object i with respect to object j (QSRLib's data1/k = i,
    data2/l = j); the diagonal is UNDEFINED, and so is the first frame when undefined_first.
    `params` are in block sizes; `block_size` is in position units.
    """
    feature = _feature(name)
    resolved = resolve_params(feature, params, block_size)
    return feature.compute(_check_track(track), resolved)


def qtc_c(track: Track, q: float) -> np.ndarray:
    """QTC_C's four components at once, codes 0 1 2 for - 0 + (qtc_c1..qtc_c4 on the last axis, shape
    (n_frames, n_objects, n_objects, 4)), for a quantisation `q` >= 0 in position units. QSRLib's own
    default is 0, which resolve_params refuses for the learner: floating-point noise then gives signs."""
    if not _is_number(q) or not (math.isfinite(float(q)) and float(q) >= 0):
        raise FeatureError(f"The quantisation of QTC_C must be a number >= 0. Got {q!r}.")
    return _qtc_all(_check_track(track), {"q": float(q)})


def compute_all(
    track: Track,
    params: Mapping[str, Mapping[str, object]] | None = None,
    block_size: float = 1.0,
    names: Iterable[str] | None = None,
) -> dict[str, np.ndarray]:
    """Codes of several feature types (all by default), parameters namespaced per feature:
    {"qdc": {"bounds": [...]}, "mos": {"q": 0.1}}. An unknown feature name raises UnknownName."""
    _check_track(track)
    params = {} if params is None else params
    if not isinstance(params, Mapping):
        raise FeatureError(f"parameters must be a mapping of feature name to mapping, got {type(params).__name__}")
    for key in params:
        FEATURES[key]
    features = [FEATURES[n] for n in (FEATURES.names() if names is None else names)]
    out: dict[str, np.ndarray] = {}
    joint: dict[tuple, np.ndarray] = {}
    for feature in features:
        resolved = resolve_params(feature, params.get(feature.name), block_size)
        if feature.name in _JOINT:
            fn, index = _JOINT[feature.name]
            key = (fn, tuple(sorted(resolved.items())))
            if key not in joint:
                joint[key] = fn(track, resolved)
            out[feature.name] = np.ascontiguousarray(joint[key][..., index])
        else:
            out[feature.name] = feature.compute(track, resolved)
    return out
