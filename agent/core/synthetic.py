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


def row(ids=("red", "green", "blue", "yellow"), spacing: float = 0.075, block_size: float = 0.05,
        frames_per_move: int = 20, fps: float = 30.0, origin=(-0.1, 0.0), axis=(1.0, 0.0),
        rng: np.random.Generator | None = None) -> Demonstration:
    """Blocks scattered on the table are moved one by one into an evenly spaced row."""
    rng = rng or np.random.default_rng(0)
    n = len(ids)
    start = np.stack([rng.uniform(-0.3, 0.3, n), rng.uniform(0.12, 0.3, n)], axis=1)
    goal = np.asarray(origin) + np.arange(n)[:, None] * spacing * np.asarray(axis)
    frames = [start.copy()]
    cur = start.copy()
    for i in range(n):
        a, b = cur[i].copy(), goal[i]
        for s in np.linspace(0, 1, frames_per_move)[1:]:
            cur[i] = (1 - s) * a + s * b
            frames.append(cur.copy())
    pos = np.asarray(frames)
    return Demonstration(t=np.arange(pos.shape[0]) / fps, pos=pos, objects=tuple(ids), binding={},
                         block_size=block_size, source="synthetic:row")
