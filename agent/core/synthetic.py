"""Synthetic demonstrations: the paper's scenario and multi-object actions, made exactly."""

from __future__ import annotations

import numpy as np

from agent.core.concepts import Demonstration


def around(theme: str = "red", landmark: str = "green", clockwise: bool = True, radius: float = 0.1,
           turns: float = 1.0, n_frames: int = 90, fps: float = 30.0, block_size: float = 0.05,
           centre=(0.0, 0.0), start_angle: float = -np.pi / 2, noise: float = 0.0, wobble: float = 0.0,
           rng: np.random.Generator | None = None) -> Demonstration:
    """The theme slides around the landmark (clockwise with y up by default).

    `wobble` is the relative radius variation of a hand-drawn circle: a person does not
    keep the distance exact, it drifts in and out a few times per turn.
    """
    sign = -1.0 if clockwise else 1.0
    u = np.linspace(0.0, 1.0, n_frames)
    a = start_angle + sign * 2 * np.pi * turns * u
    r = radius * (1.0 + wobble * np.sin(2 * np.pi * 3.3 * turns * u))
    c = np.asarray(centre, dtype=float)
    pos = np.zeros((n_frames, 2, 2))
    pos[:, 0] = c + r[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1)
    pos[:, 1] = c
    if noise:
        pos = pos + (rng or np.random.default_rng(0)).normal(0.0, noise, pos.shape)
    return Demonstration(t=np.arange(n_frames) / fps, pos=pos, objects=(theme, landmark),
                         binding={"theme": theme, "landmark": landmark}, block_size=block_size,
                         source=f"synthetic:around:{'cw' if clockwise else 'ccw'}")


def straight(theme: str = "red", landmark: str = "green", start=(0.3, 0.0), end=(0.06, 0.0),
             n_frames: int = 60, fps: float = 30.0, block_size: float = 0.05, noise: float = 0.0,
             rng: np.random.Generator | None = None) -> Demonstration:
    """The theme slides in a straight line from start to end; the landmark sits at the origin."""
    s = np.linspace(0.0, 1.0, n_frames)[:, None]
    pos = np.zeros((n_frames, 2, 2))
    pos[:, 0] = (1 - s) * np.asarray(start) + s * np.asarray(end)
    if noise:
        pos = pos + (rng or np.random.default_rng(0)).normal(0.0, noise, pos.shape)
    return Demonstration(t=np.arange(n_frames) / fps, pos=pos, objects=(theme, landmark),
                         binding={"theme": theme, "landmark": landmark}, block_size=block_size,
                         source="synthetic:straight")


def between(l1=(0.0, 0.0), l2=(4.0, 0.0), start=(2.0, 4.0), theme: str = "blue", landmark: str = "red",
            landmark2: str = "green", n_frames: int = 60, fps: float = 30.0, block_size: float = 0.05) -> Demonstration:
    """The theme slides from `start` to halfway between two still blocks (positions in block sizes),
    easing in and out like a hand; roles theme, landmark and landmark2."""
    l1, l2, st = (np.asarray(p, dtype=float) * block_size for p in (l1, l2, start))
    s = np.concatenate([[0.0], _ease(n_frames)])[:, None]
    pos = np.zeros((n_frames, 3, 2))
    pos[:, 0] = (1 - s) * st + s * (l1 + l2) / 2
    pos[:, 1], pos[:, 2] = l1, l2
    return Demonstration(t=np.arange(n_frames) / fps, pos=pos, objects=(theme, landmark, landmark2),
                         binding={"theme": theme, "landmark": landmark, "landmark2": landmark2},
                         block_size=block_size, source="synthetic:between")


def betweens(rng: np.random.Generator, n: int) -> list[Demonstration]:
    """`n` between-demonstrations with the two blocks (at least 3.5 apart) and the start anywhere
    within 9 blocks of the centre, each start one from which the straight way to the middle passes
    1.5 blocks or more from either block: what a truthful teacher of "between" has seen."""
    out: list[Demonstration] = []
    while len(out) < n:
        a, b, st = rng.uniform(-6, 6, 2), rng.uniform(-6, 6, 2), rng.uniform(-9, 9, 2)
        if np.linalg.norm(a - b) < 3.5 or min(np.linalg.norm(st - a), np.linalg.norm(st - b)) < 2.5:
            continue
        seg = (a + b) / 2 - st
        if all(np.linalg.norm(st + np.clip(np.dot(p - st, seg) / np.dot(seg, seg), 0, 1) * seg - p) > 1.5
               for p in (a, b)):
            out.append(between(a, b, st))
    return out


def _ease(n: int) -> np.ndarray:
    """Fractions of a hand's move, shape (n - 1,): it speeds up and slows down (smoothstep).

    A hand does not move at constant velocity; a tracker gap filled in by interpolation
    does, and noise handling drops such stretches (preprocess.interpolated)."""
    s = np.linspace(0.0, 1.0, n)[1:]
    return s * s * (3.0 - 2.0 * s)


def _scattered(rng: np.random.Generator, n: int, x_range, y_range, min_gap: float) -> np.ndarray:
    """n points drawn uniformly in the box, centres at least `min_gap` apart, shape (n, 2)."""
    for _ in range(1000):
        pts = np.stack([rng.uniform(*x_range, n), rng.uniform(*y_range, n)], axis=1)
        d = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(n) * 1e9
        if d.min() >= min_gap:
            return pts
    raise ValueError(f"cannot scatter {n} blocks {min_gap} m apart in x {x_range}, y {y_range}")


def _one_by_one(start: np.ndarray, goal: np.ndarray, order, frames_per_move: int) -> np.ndarray:
    """Frames of blocks moved one at a time, in `order`, from start to goal, shape
    (1 + len(order) * (frames_per_move - 1), n_objects, 2)."""
    frames = [start.copy()]
    cur = start.copy()
    for i in order:
        a, b = cur[i].copy(), goal[i]
        for s in _ease(frames_per_move):
            cur[i] = (1 - s) * a + s * b
            frames.append(cur.copy())
    return np.asarray(frames)


def row(ids=("red", "green", "blue", "yellow"), spacing: float = 0.075, block_size: float = 0.05,
        frames_per_move: int = 20, fps: float = 30.0, origin=(-0.1, 0.0), axis=(1.0, 0.0),
        rng: np.random.Generator | None = None) -> Demonstration:
    """Blocks scattered on the table are moved one by one into an evenly spaced row.

    The blocks start at least two blocks apart, in a band north of the row (y 0.12 to
    0.3 m, sorted west to east so that no block slides across another), and each move
    speeds up and slows down like a hand's.
    """
    rng = rng or np.random.default_rng(0)
    n = len(ids)
    start = _scattered(rng, n, (-0.3, 0.3), (0.12, 0.3), 2.0 * block_size)
    start = start[np.argsort(start[:, 0] * float(np.sign(axis[0]) or 1.0))]
    goal = np.asarray(origin) + np.arange(n)[:, None] * spacing * np.asarray(axis)
    pos = _one_by_one(start, goal, range(n), frames_per_move)
    return Demonstration(t=np.arange(pos.shape[0]) / fps, pos=pos, objects=tuple(ids), binding={},
                         block_size=block_size, source="synthetic:row")


def stack(ids=("red", "green", "blue", "yellow"), block_size: float = 0.05, frames_per_move: int = 45,
          fps: float = 30.0, base=(0.0, -0.1), clearance: float = 1.0, slack: float = 0.08,
          rng: np.random.Generator | None = None) -> Demonstration:
    """Blocks scattered on the table are picked up one by one and each is put on the last one.

    Each move is three hand-like (eased) phases: lift straight up until the block's bottom is
    `clearance` blocks above the top of every other block, carry it across at that height,
    and lower it onto the last placed block (the first one onto the table at `base`). A hand
    does not place exactly: each block lands up to `slack` blocks off the centre of the one
    below, along x and along y. Heights are the centres' (z = block_size / 2 on the table).
    """
    rng = rng or np.random.default_rng(0)
    n = len(ids)
    start = _scattered(rng, n, (-0.3, 0.3), (0.12, 0.3), 2.0 * block_size)
    cur = np.concatenate([start, np.full((n, 1), block_size / 2)], axis=1)
    frames = [cur.copy()]
    top = np.asarray(base, dtype=float)
    level = 0.0  # height of the top face the next block lands on
    phase = max(2, frames_per_move // 3 + 1)
    for k in range(n):
        goal_xy = top + (rng.uniform(-slack, slack, 2) * block_size if k else 0.0)
        others = np.delete(cur, k, axis=0)
        carry = max(float(others[:, 2].max()) + block_size / 2, level) + (clearance + 0.5) * block_size
        a = cur[k].copy()
        legs = [np.array([a[0], a[1], carry]), np.array([goal_xy[0], goal_xy[1], carry]),
                np.array([goal_xy[0], goal_xy[1], level + block_size / 2])]
        for b in legs:
            for s in _ease(phase):
                cur[k] = (1 - s) * a + s * b
                frames.append(cur.copy())
            a = b
        top = goal_xy
        level += block_size
    pts = np.asarray(frames)
    return Demonstration(t=np.arange(pts.shape[0]) / fps, pos=pts[:, :, :2], objects=tuple(ids), binding={},
                         block_size=block_size, source="synthetic:stack", z=pts[:, :, 2])
