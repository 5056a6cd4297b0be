"""Contrasts: what the person could have shown instead, made from the demonstration itself.

A question costs a person's time, so the agent asks about a pattern only when the answer
changes what it will do (DESIGN.md section 3). What it does with a concept is perform it and
judge demonstrations by it; both come down to telling the trajectory that was shown from
the trajectories that could have been shown or performed instead. Those alternatives are
made here from the demonstration by transformations that know nothing of any concept or
feature: play it backwards, mirror it, stop halfway, go further, go straight from start to
end, come back, let the still blocks move (or move instead of the others for a while), spiral in or out, zigzag, turn the whole
table. A pattern that holds on the demonstration and fails on an alternative
which every confirmed pattern still admits decides something: confirming it makes the agent
reject that alternative (and never perform it). A pattern that fails on no alternative still
admitted decides nothing and is not asked (agent.core.scoring.QuestionQueue).

Pure: numpy only. The transformations work on the preprocessed key frames of a
demonstration and return key-frame demonstrations, resampled at the learner's key step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from agent.core.concepts import Demonstration
from agent.core.preprocess import Preprocess, key_frames, points

MOVED = 1.0
"""An object whose key-frame path is at least this long (blocks) moved in the demonstration."""


@dataclass(frozen=True, slots=True)
class Contrast:
    """One alternative to the demonstration: a name for reports and its key frames."""

    name: str
    demo: Demonstration


def _dense(pos: np.ndarray, yaw: np.ndarray | None, k: int = 4) -> tuple[np.ndarray, np.ndarray | None]:
    """Key frames upsampled k times by straight lines between them (a hand moves smoothly)."""
    n = pos.shape[0]
    if n < 2:
        return pos.copy(), None if yaw is None else yaw.copy()
    s = np.linspace(0, n - 1, (n - 1) * k + 1)
    i = np.minimum(np.floor(s).astype(int), n - 2)
    w = (s - i)[:, None, None]
    out = (1 - w) * pos[i] + w * pos[i + 1]
    if yaw is None:
        return out, None
    return out, (1 - w[..., 0]) * yaw[i] + w[..., 0] * yaw[i + 1]


def _paths(pos: np.ndarray) -> np.ndarray:
    """Path length of each object, shape (n_objects,)."""
    return np.linalg.norm(np.diff(pos, axis=0), axis=2).sum(axis=0)


def _arc(pos: np.ndarray) -> np.ndarray:
    """Fraction of the movers' total path covered at each frame, shape (n_frames,) in [0, 1]."""
    step = np.linalg.norm(np.diff(pos, axis=0), axis=2).sum(axis=1)
    cum = np.concatenate([[0.0], np.cumsum(step)])
    return cum / cum[-1] if cum[-1] > 0 else np.linspace(0, 1, pos.shape[0])


def _rotate(v: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return v @ np.array([[c, s], [-s, c]])


class _Builder:
    """The transformations of one demonstration, on its densified key frames."""

    def __init__(self, kd: Demonstration, pp: Preprocess):
        self.kd, self.pp = kd, pp
        self.block = kd.block_size
        # x, y (and the height, when the demonstration has heights): transformations of the
        # path act on the plane, those of time on every coordinate
        self.pos, self.yaw = _dense(points(kd), kd.yaw)
        self.dims = self.pos.shape[2]
        paths = _paths(self.pos) / self.block
        self.movers = np.flatnonzero(paths >= MOVED)
        self.still = np.flatnonzero(paths < MOVED)
        self.centre = kd.pos[0].mean(axis=0)
        """The first frame's centroid on the table plane (mirror and turn about it)."""

    def demo(self, got) -> Demonstration | None:
        """Key frames of a transformation's result: positions and yaws, or positions alone,
        which keep the demonstration's orientations over the new length (a contrast about the
        path leaves how the blocks turned as it was)."""
        if isinstance(got, tuple):
            pos, yaw = got
        else:
            pos, yaw = got, self._yaw_over(got.shape[0])
        keep = key_frames(pos, self.pp.key_step * self.block)
        if keep.shape[0] < 2:
            return None
        return Demonstration(t=np.arange(keep.shape[0], dtype=float), pos=pos[keep, :, :2], objects=self.kd.objects,
                             binding=self.kd.binding, yaw=None if yaw is None else yaw[keep],
                             block_size=self.block, source=self.kd.source,
                             z=pos[keep, :, 2] if self.dims == 3 else None)

    def _yaw_over(self, n: int) -> np.ndarray | None:
        """The demonstration's yaws stretched or squeezed over n frames."""
        if self.yaw is None:
            return None
        src = np.linspace(0, 1, self.yaw.shape[0])
        dst = np.linspace(0, 1, n)
        return np.stack([np.interp(dst, src, self.yaw[:, i]) for i in range(self.yaw.shape[1])], axis=1)

    def _moved_only(self, new: np.ndarray) -> np.ndarray:
        """The still objects keep the demonstration's positions (a transformation of the movers)."""
        out = self.pos.copy()
        out[:, self.movers] = new[:, self.movers]
        return out

    # -- the transformations: positions (or positions and yaws), or None when it says nothing

    def reverse(self):
        return self.pos[::-1].copy()

    def mirror(self):
        pos = self.pos.copy()
        pos[..., 0] = 2 * self.centre[0] - pos[..., 0]
        return pos, None if self.yaw is None else math.pi - self.yaw

    def turn_table(self, angle: float):
        pos = self.pos.copy()
        pos[..., :2] = self.centre + _rotate(self.pos[..., :2] - self.centre, angle)
        return pos, None if self.yaw is None else self.yaw + angle

    def half(self):
        n = int(np.searchsorted(_arc(self.pos), 0.5)) + 1
        return self.pos[:n].copy() if n >= 2 else None

    def further(self):
        """The movers go on: the last third of their motion once more, continuing from the end."""
        n = self.pos.shape[0]
        k = max(2, n // 3)
        tail = self.pos[n - k:] - self.pos[n - k]
        extra = self.pos[-1] + tail[1:]
        extra[:, self.still] = self.pos[-1, self.still]
        return np.concatenate([self.pos, extra])

    def straight(self):
        """Each mover slides straight from where it began to where it ended."""
        start, end = self.pos[0], self.pos[-1]
        if np.all(np.linalg.norm(end[self.movers] - start[self.movers], axis=1) < MOVED * self.block):
            return None  # it came back where it began: no straight line to go
        s = _arc(self.pos)[:, None, None]
        return self._moved_only((1 - s) * start + s * end)

    def back(self):
        """Halfway along the demonstration, then the same way back to the start."""
        n = int(np.searchsorted(_arc(self.pos), 0.5)) + 1
        if n < 2:
            return None
        return np.concatenate([self.pos[:n], self.pos[:n - 1][::-1]])

    def _slide_still(self, n: int) -> np.ndarray:
        """Offsets (n, n_still, 2) that slide each still block away from the movers, an eighth
        of a block a frame (the movers' pace between key frames), 3 blocks at most."""
        s = np.minimum(np.arange(n) / 8.0, 3.0)[:, None]
        movers_mid = self.pos[:, self.movers, :2].mean(axis=(0, 1))
        out = np.zeros((n, self.still.size, self.dims))
        for k, i in enumerate(self.still):
            away = self.pos[0, i, :2] - movers_mid
            norm = float(np.linalg.norm(away))
            unit = away / norm if norm > 1e-9 else np.array([1.0, 0.0])
            out[:, k, :2] = s * unit * self.block
        return out

    def still_move(self):
        """The blocks that stayed put move too: each makes the movers' first mover's moves."""
        if not self.still.size or not self.movers.size:
            return None
        pos = self.pos.copy()
        pos[:, self.still] += (self.pos[:, self.movers[0]] - self.pos[0, self.movers[0]])[:, None, :]
        return pos

    def took_turns(self):
        """Halfway, the movers stop while the still blocks slide 3 blocks; then the movers go on."""
        if not self.still.size or not self.movers.size:
            return None
        n = self.pos.shape[0]
        mid, k = n // 2, 25
        hold = np.repeat(self.pos[mid:mid + 1], k, axis=0)
        slide = self._slide_still(k)
        hold[:, self.still] += slide
        rest = self.pos[mid:].copy()
        rest[:, self.still] += slide[-1]
        return np.concatenate([self.pos[:mid], hold, rest])

    def spiral(self, factor: float):
        """Each mover's offset from the nearest still block grows or shrinks steadily to `factor`."""
        if not self.movers.size:
            return None
        s = _arc(self.pos)[:, None]
        pos = self.pos.copy()
        for i in self.movers:
            if self.still.size:
                c = min(self.still, key=lambda j: float(np.linalg.norm(self.pos[0, i] - self.pos[0, j])))
                centre = self.pos[:, c]
            else:
                centre = np.broadcast_to(self.centre, self.pos[:, i, :2].shape)
            pos[:, i, :2] = centre[:, :2] + (self.pos[:, i, :2] - centre[:, :2]) * (1 + (factor - 1) * s)
        return pos

    def zigzag(self):
        """Each mover weaves a block to either side of its path, every two blocks of it."""
        if not self.movers.size:
            return None
        pos = self.pos.copy()
        for i in self.movers:
            d = np.gradient(self.pos[:, i, :2], axis=0)
            norm = np.linalg.norm(d, axis=1, keepdims=True)
            normal = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.maximum(norm, 1e-12)
            along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.pos[:, i, :2], axis=0), axis=1))])
            pos[:, i, :2] = self.pos[:, i, :2] + normal * (self.block * np.sin(along / (2 * self.block) * math.pi))[:, None]
        return pos


def contrasts(kd: Demonstration, pp: Preprocess | None = None) -> list[Contrast]:
    """The alternatives to a preprocessed (key-frame) demonstration, each resampled at the
    learner's key step. Transformations that say nothing here (no still block to move, no
    orientations to spin) are left out."""
    pp = pp or Preprocess()
    b = _Builder(kd, pp)
    made: list[tuple[str, Callable[[], Any]]] = [
        ("backwards", b.reverse), ("mirrored", b.mirror), ("turned a quarter", lambda: b.turn_table(math.pi / 2)),
        ("turned a half", lambda: b.turn_table(math.pi)), ("stopped halfway", b.half), ("went further", b.further),
        ("went straight", b.straight), ("came back", b.back), ("still blocks moved", b.still_move),
        ("took turns", b.took_turns), ("spiralled in", lambda: b.spiral(0.5)), ("spiralled out", lambda: b.spiral(2.0)),
        ("zigzagged", b.zigzag),
    ]
    out = []
    for name, make in made:
        got = make()
        if got is None:
            continue
        demo = b.demo(got)
        if demo is not None:
            out.append(Contrast(name, demo))
    return out
