"""Noise handling for real demonstrations: outlier removal, smoothing, key frames, debouncing.

Real demonstrations are 30 fps tracker streams with jitter, tracking gaps filled by
interpolation, and jumps when tracking resumes (../shared/data/real_demos/README.md).
The paper's own interface produces a few key frames instead (section 4). Both go
through the same steps; every threshold is in block sizes and every window in
seconds, so a key-frame demo (one frame a second) passes through unchanged. A slow hand
is filtered over longer windows (Preprocess.slow_pace): the filters span about the same
motion, so a person who moves half as fast is read as the same demonstration.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Mapping

import numpy as np

from agent.core.concepts import Demonstration, DemoError
from agent.core.features import UNDEFINED


@dataclass(frozen=True, slots=True)
class Preprocess:
    """Parameters of the noise handling, lengths in block sizes and windows in seconds."""

    median_s: float = 0.5
    """Width of the running median that removes tracking jumps (seconds)."""
    jump: float = 0.5
    """A block that leaps this far (blocks) in one frame and comes back (nearer than
    half the leap) within `jump_back_s` is a tracking glitch: the frames in between
    are repaired. A leap that stays is real motion seen late, and is kept."""
    jump_back_s: float = 1.0
    """The longest glitch that is repaired (seconds)."""
    min_separation: float = 0.8
    """Blocks are solid: frames where two centres are closer than this (blocks) are
    tracking errors (one marker read at the other's place) and are dropped."""
    max_gap: float = 4.0
    """Straight-line stretches longer than this (blocks) are tracking gaps that were
    filled in upstream by interpolation across what the hand really did (through the
    landmark, across the circle): their inside frames are dropped as unobserved."""
    smooth_s: float = 0.2
    """Width of the running mean that removes jitter after the median (seconds)."""
    slow_pace: float = 2.5
    """A demonstration whose moving block goes slower than this (blocks a second, its median
    pace while it moves: hand_pace) has both windows stretched by slow_pace / pace, at most
    MAX_STRETCH times: the same motion per window, so the same tracker jitter is removed
    from a slow hand as from a quick one, and a slow demonstration asks no more questions
    (bench/teach.py --perturbed, "half speed": mean 4.0 -> 3.3 questions). Faster hands keep
    the windows as they are (0: never stretch)."""
    key_step: float = 0.5
    """A new key frame when some object has moved this far since the last one (blocks)."""
    min_run: int = 2
    """A qualitative value must hold for this many key frames, or it is noise."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"The {f.name!r} parameter of preprocessing must be >= 0. Got {value!r}.")
        if self.key_step <= 0:
            raise ValueError(f"The 'key_step' parameter of preprocessing must be > 0. Got {self.key_step!r}.")

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, doc: Mapping[str, Any] | None) -> "Preprocess":
        doc = dict(doc or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(doc) - known)
        if unknown:
            raise ValueError(f"unknown preprocessing parameters {unknown}; known: {sorted(known)}")
        return cls(**doc)


def _window(t: np.ndarray, seconds: float) -> int:
    """An odd number of frames spanning about `seconds` at the demo's frame rate."""
    if t.shape[0] < 3 or seconds <= 0:
        return 1
    dt = float(np.median(np.diff(t)))
    if dt <= 0:
        return 1
    n = int(round(seconds / dt))
    n = max(1, min(n, t.shape[0]))
    return n if n % 2 == 1 else n - 1


def _running(values: np.ndarray, width: int, how: str) -> np.ndarray:
    """Running median or mean along axis 0 with edge padding, shape preserved."""
    if width <= 1:
        return values.copy()
    half = width // 2
    padded = np.concatenate([np.repeat(values[:1], half, axis=0), values, np.repeat(values[-1:], half, axis=0)])
    windows = np.lib.stride_tricks.sliding_window_view(padded, width, axis=0)
    return np.median(windows, axis=-1) if how == "median" else windows.mean(axis=-1)


MAX_STRETCH = 4.0
"""The most the windows are stretched for a slow hand (Preprocess.slow_pace)."""

PACE_LAG_S = 0.5
"""hand_pace measures displacement over this lag (seconds): long enough that jitter does not
count as motion, short enough that a turn does not shorten it much."""

MOVING_PACE = 0.3
"""Below this pace (blocks a second) a block is at rest, not moving slowly (hand_pace)."""


def hand_pace(demo: Demonstration) -> float | None:
    """The median pace (blocks a second) of the block that moved most, over the frames where
    it moves at all; None when nothing moved or the recording is too short to tell."""
    t = np.asarray(demo.t, dtype=float)
    pos = np.asarray(points(demo), dtype=float)[..., :2]
    if t.shape[0] < 3 or demo.block_size <= 0:
        return None
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        return None
    lag = max(1, int(round(PACE_LAG_S / dt)))
    if pos.shape[0] <= lag:
        return None
    mover = int(np.argmax(np.nansum(np.linalg.norm(np.diff(pos, axis=0), axis=2), axis=0)))
    pace = np.linalg.norm(pos[lag:, mover] - pos[:-lag, mover], axis=1) / (lag * dt) / demo.block_size
    pace = pace[np.isfinite(pace) & (pace > MOVING_PACE)]
    return float(np.median(pace)) if pace.size else None


def stretch(demo: Demonstration, pp: Preprocess) -> float:
    """How many times longer the filter windows are for this demonstration (Preprocess.slow_pace)."""
    if pp.slow_pace <= 0:
        return 1.0
    pace = hand_pace(demo)
    return 1.0 if pace is None else min(MAX_STRETCH, max(1.0, pp.slow_pace / pace))


def _at_pace(demo: Demonstration, pp: Preprocess) -> Preprocess:
    """pp with both filter windows stretched for this demonstration's hand (stretch), and no
    stretching left to do (slow_pace 0): what smooth_positions and smooth_yaw filter with, the
    pace measured once when both are given it."""
    if pp.slow_pace <= 0:
        return pp
    s = stretch(demo, pp)
    return replace(pp, median_s=pp.median_s * s, smooth_s=pp.smooth_s * s, slow_pace=0.0)


def _filtered(values: np.ndarray, t: np.ndarray, pp: Preprocess) -> np.ndarray:
    """The running median (tracking jumps) and then the running mean (jitter) of pp's windows."""
    return _running(_running(values, _window(t, pp.median_s), "median"), _window(t, pp.smooth_s), "mean")


def smooth_yaw(demo: Demonstration, pp: Preprocess, symmetry: int = 4) -> np.ndarray | None:
    """Yaw with jitter removed like the positions, shape (n_frames, n_objects), or None.

    A square looks the same every quarter turn, so yaw is unwrapped with period
    2*pi/symmetry before the running median and mean (a reading jumping from 89 to 1
    degree is a 2 degree turn, not 88)."""
    if demo.yaw is None:
        return None
    k = float(symmetry)
    unwrapped = np.unwrap(demo.yaw * k, axis=0) / k
    return _filtered(unwrapped, demo.t, _at_pace(demo, pp))


def tracking_noise(demo: Demonstration, symmetry: int = 4) -> tuple[float, float]:
    """How much the tracker shook in this recording: the standard deviation of white noise on
    the positions (metres) and on the yaw (radians, 0 without orientations), estimated from
    the frames' second differences (robustly: a hand's smooth motion hardly changes them from
    one frame to the next, the jitter does; median absolute deviation / 0.6745 / sqrt(6))."""

    def sigma(x: np.ndarray) -> float:
        if x.shape[0] < 3:
            return 0.0
        v = float(np.nanmedian(np.abs(np.diff(x, n=2, axis=0)))) / 0.6745 / math.sqrt(6.0)
        return v if math.isfinite(v) else 0.0

    pos = sigma(np.asarray(demo.pos, dtype=float))
    if demo.yaw is None:
        return pos, 0.0
    k = float(symmetry)
    yaw = np.asarray(demo.yaw, dtype=float)
    return pos, sigma(np.unwrap(np.nan_to_num(yaw) * k, axis=0) / k)


def renoised(demo: Demonstration, rng: np.random.Generator, symmetry: int = 4) -> Demonstration:
    """The recording as the same tracker could have read it another time: its own tracking
    noise (tracking_noise) drawn again and added to positions and yaw."""
    sp, sy = tracking_noise(demo, symmetry)
    pos = np.asarray(demo.pos, dtype=float)
    pos = pos + rng.normal(0.0, sp, pos.shape) if sp > 0 else pos
    yaw = demo.yaw
    if yaw is not None and sy > 0:
        yaw = np.asarray(yaw, dtype=float) + rng.normal(0.0, sy, np.shape(yaw))
    return replace(demo, pos=pos, yaw=yaw)


def smooth_positions(demo: Demonstration, pp: Preprocess) -> np.ndarray:
    """Positions with tracking jumps and jitter removed, shape (n_frames, n_objects, 2), or
    (n_frames, n_objects, 3) with the heights last when the demo has them."""
    return _filtered(points(demo), demo.t, _at_pace(demo, pp))


def points(demo: Demonstration) -> np.ndarray:
    """Centres as the noise handling sees them: x, y, and z when heights were observed,
    shape (n_frames, n_objects, 2 or 3). A block resting on another is a block above it,
    not one overlapping it; a lift is motion."""
    if demo.z is None:
        return demo.pos
    return np.concatenate([demo.pos, demo.z[:, :, None]], axis=2)


def key_frames(pos: np.ndarray, step: float) -> np.ndarray:
    """Indices of key frames: the first, each frame where some object has moved at
    least `step` (position units) since the previous key frame, and the last.

    Still stretches (before the person starts, after they stop) collapse to one frame.
    """
    n = pos.shape[0]
    if n == 0:
        return np.zeros(0, dtype=int)
    keep = [0]
    ref = pos[0]
    for i in range(1, n):
        if np.max(np.linalg.norm(pos[i] - ref, axis=1)) >= step:
            keep.append(i)
            ref = pos[i]
    if keep[-1] != n - 1:
        # the end state matters (final patterns): the last frame is always a key frame,
        # replacing the previous one if that lies too close to it
        if len(keep) > 1 and np.max(np.linalg.norm(pos[n - 1] - pos[keep[-1]], axis=1)) < step / 2:
            keep[-1] = n - 1
        else:
            keep.append(n - 1)
    return np.asarray(keep, dtype=int)


def interpolated(pos: np.ndarray, max_gap: float) -> np.ndarray:
    """Frames inside straight-line stretches longer than `max_gap` (position units):
    an object moving at exactly constant velocity, which tracking gaps filled by
    interpolation produce and a hand does not. Shape (n_frames,), True = unobserved."""
    n = pos.shape[0]
    out = np.zeros(n, dtype=bool)
    if n < 3 or max_gap <= 0:
        return out
    acc = np.linalg.norm(pos[2:] - 2 * pos[1:-1] + pos[:-2], axis=2)  # (n-2, n_objects)
    vel = np.linalg.norm(pos[2:] - pos[1:-1], axis=2)
    scale = np.maximum(vel, 1e-9)
    linear = (acc < 1e-3 * scale + 1e-7) & (vel > 1e-6)  # [i, o]: frame i+1 of object o is on a line
    # per object: a block creeping at a constant micro-velocity (physics settling a stack)
    # must not make another block's real move look like an interpolated gap
    for o in range(pos.shape[1]):
        run_start = None
        for i in range(linear.shape[0] + 1):
            on = i < linear.shape[0] and linear[i, o]
            if on and run_start is None:
                run_start = i
            elif not on and run_start is not None:
                first, last = run_start + 1, i  # frames first..last lie inside the line
                end = min(last + 1, n - 1)
                if np.linalg.norm(pos[end, o] - pos[first - 1, o]) > max_gap:
                    out[first:last + 1] = True
                run_start = None
    return out


def repair_jumps(pos: np.ndarray, t: np.ndarray, jump: float, back_s: float) -> np.ndarray:
    """Positions with out-and-back tracking glitches replaced by the line between the
    last good frame and the first good one after it. Shape preserved."""
    out = np.array(pos, copy=True)
    n = out.shape[0]
    for obj in range(out.shape[1]):
        i = 1
        while i < n:
            if np.linalg.norm(out[i, obj] - out[i - 1, obj]) > jump:
                base = out[i - 1, obj].copy()
                excursion = np.linalg.norm(out[i, obj] - base)
                k = i + 1
                while k < n and t[k] - t[i - 1] <= back_s and np.linalg.norm(out[k, obj] - base) > excursion / 2:
                    k += 1
                if k < n and t[k] - t[i - 1] <= back_s:
                    s = (np.arange(i, k) - (i - 1)) / (k - (i - 1))
                    out[i:k, obj] = (1 - s)[:, None] * base + s[:, None] * out[k, obj]
                    i = k
                    continue
            i += 1
    return out


def overlapping(pos: np.ndarray, min_separation: float) -> np.ndarray:
    """Frames where two objects are closer than `min_separation`, shape (n_frames,).

    With heights (pos of shape (..., 3)) the distance is in space: a block on top of
    another (one block above it) does not overlap it."""
    n_obj = pos.shape[1]
    if n_obj < 2 or min_separation <= 0:
        return np.zeros(pos.shape[0], dtype=bool)
    d = np.linalg.norm(pos[:, :, None, :] - pos[:, None, :, :], axis=-1)
    d[:, np.arange(n_obj), np.arange(n_obj)] = np.inf
    return d.min(axis=(1, 2)) < min_separation


def unobserved_fraction(demo: Demonstration, pp: Preprocess | None = None) -> float:
    """The fraction of the demo's frames that tracking never saw (interpolated gaps,
    overlapping blocks): a recording mostly filled in upstream is a poor witness."""
    pp = pp or Preprocess()
    pts = points(demo)
    hidden = interpolated(pts, pp.max_gap * demo.block_size) | overlapping(pts, pp.min_separation * demo.block_size)
    return float(hidden.mean()) if hidden.size else 0.0


def preprocess_with_gaps(demo: Demonstration, pp: Preprocess | None = None) -> tuple[Demonstration, np.ndarray]:
    """The demo reduced to smoothed key frames, and for each key frame whether an
    unobserved gap lies between it and the previous one, shape (n_key,)."""
    pp = pp or Preprocess()
    if demo.n_frames < 2:
        raise DemoError(f"a demonstration needs at least 2 frames, got {demo.n_frames}")
    pts = points(demo)
    hidden = interpolated(pts, pp.max_gap * demo.block_size) | overlapping(pts, pp.min_separation * demo.block_size)
    observed = np.flatnonzero(~hidden)
    repaired = repair_jumps(pts[observed], demo.t[observed], pp.jump * demo.block_size, pp.jump_back_s)
    seen = demo.with_frames(observed)
    seen = seen.with_frames(np.arange(seen.n_frames), pos=repaired[:, :, :2],
                            z=None if demo.z is None else repaired[:, :, 2])
    filters = _at_pace(seen, pp)  # the hand's pace read once for positions and yaw
    smoothed = smooth_positions(seen, filters)
    keep = key_frames(smoothed, pp.key_step * demo.block_size)
    pos = smoothed[:, :, :2]
    z = None if demo.z is None else smoothed[:, :, 2]
    if keep.shape[0] < 2:
        raise DemoError(
            f"nothing moved: no object moved {pp.key_step} block sizes "
            f"({pp.key_step * demo.block_size:.3f} m) during the demonstration"
        )
    # a gap lies before key frame k when observed frames were skipped since key frame k-1
    skipped = np.diff(observed) > 1
    before = np.concatenate([[False], np.cumsum(skipped)])
    gaps = np.concatenate([[False], np.diff(before[keep]) > 0])
    return seen.with_frames(keep, pos=pos, yaw=smooth_yaw(seen, filters), z=z), gaps


def preprocess(demo: Demonstration, pp: Preprocess | None = None) -> Demonstration:
    """The demo reduced to smoothed key frames, ready for feature computation."""
    return preprocess_with_gaps(demo, pp)[0]


def debounce(codes: np.ndarray, min_run: int, keep_ends: bool = True) -> np.ndarray:
    """Replace runs of a value shorter than `min_run` frames by a neighbouring value.

    `codes` has shape (n_frames,); UNDEFINED entries are left alone and do not end runs
    of defined values. With `keep_ends` (state features: distance, direction) the first
    and the last run are kept whatever their length: they are the initial and the final
    state, where the blocks stand still and are seen best. Motion features (which need
    a previous frame) are debounced at the ends too: a bump at the start is not a state.
    """
    out = np.array(codes, copy=True)
    if min_run <= 1:
        return out
    defined = np.flatnonzero(out != UNDEFINED)
    if defined.shape[0] == 0:
        return out
    seq = out[defined]
    change = np.flatnonzero(np.diff(seq) != 0) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [seq.shape[0]]])
    result = seq.copy()
    runs = list(zip(starts, ends))
    for k, (s, e) in enumerate(runs):
        if e - s >= min_run or len(runs) == 1 or (keep_ends and k in (0, len(runs) - 1)):
            continue
        result[s:e] = result[s - 1] if s > 0 else seq[e]
    out[defined] = result
    return out
