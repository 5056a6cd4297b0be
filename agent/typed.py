"""Typed demonstrations made as a person makes them: each typed move is a slide of one block
along a natural path, at a hand's pace, sampled as the tracker samples (docs/dialogue.md).

"move the red block to the east of the green block", "now to its north", ... are places,
not motions. A person who is told to put a block there slides it in a straight line,
speeding up and slowing down like a hand; around a block that stands in the way (the
landmark itself, when the block goes to its far side) the hand keeps a little distance and
goes round it; and when the words say so ("round to its north", "clockwise to its west")
it goes round the landmark. The result is a 30 fps trajectory with the tracker's jitter,
so that the learner's noise handling, key frames and features see what a recording of the
same moves would show (agent/core/preprocess.py), and nothing the person did not show:
no orientation (typed moves do not turn blocks), no heights.

Pure: numpy only. `TypedMoveError` says in English why a move cannot be made.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from agent.core.concepts import Demonstration

FPS = 30.0
"""The tracker's frame rate (sim/tracker.py, the real demonstrations: about 30 fps)."""

SPEED_BLOCKS_S = 2.5
"""A hand's mean speed along the path, in block sizes per second. The real recordings
(../shared/data/real_demos, blocks of 0.15 m) go 2 to 4 block sizes a second."""

MIN_MOVE_S = 0.6
"""The shortest slide (seconds): a hand takes this long even for a nudge."""

REST_S = 0.2
"""The still moments before the first move and after the last one (seconds)."""

JITTER_BLOCKS = 0.01
"""Standard deviation of the tracker's jitter on each coordinate, in block sizes."""

CLEARANCE_BLOCKS = 1.5
"""How far (centre to centre, block sizes) a hand keeps the block from one it goes round:
more than the diagonal of a square (1.41), so that blocks at any rotation never touch."""

GAP = 1e-4
"""Metres of overlap tolerated between two squares (touching is allowed)."""


class TypedMoveError(ValueError):
    """A typed move that cannot be made; the message says why, in words for the person."""


@dataclass(frozen=True, slots=True)
class Slide:
    """One typed move: `mover` slides to `target` (x, y in metres)."""

    mover: str
    target: tuple[float, float]
    around: str | None = None
    """The block the words say it goes round ('round to its north'), or None: a straight slide."""
    turn: int = 0
    """+1 counter-clockwise, -1 clockwise (the words said so), 0: the natural way."""

    def to_json(self) -> dict:
        return {"mover": self.mover, "target": [float(self.target[0]), float(self.target[1])],
                "around": self.around, "turn": self.turn}

    @classmethod
    def from_json(cls, doc: Mapping) -> "Slide":
        return cls(str(doc["mover"]), (float(doc["target"][0]), float(doc["target"][1])), doc.get("around"),
                   int(doc.get("turn", 0)))


@dataclass(frozen=True, slots=True)
class Square:
    """A block as the path finder sees it (from sim.scene.Block: centre, yaw, edge)."""

    id: str
    x: float
    y: float
    yaw: float
    size: float


def _corners(x: float, y: float, yaw: float, size: float) -> np.ndarray:
    h = size / 2
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
    return local @ np.array([[c, -s], [s, c]]).T + np.array([x, y])


def overlap(a: Square, ax: float, ay: float, b: Square) -> float:
    """Penetration depth (metres, > 0: they overlap) of square `a` moved to (ax, ay) and `b`."""
    ca, cb = _corners(ax, ay, a.yaw, a.size), _corners(b.x, b.y, b.yaw, b.size)
    best = math.inf
    for yaw in (a.yaw, b.yaw):
        for axis in (np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])):
            pa, pb = ca @ axis, cb @ axis
            best = min(best, min(pa.max() - pb.min(), pb.max() - pa.min()))
    return float(best)


def _angle(v: np.ndarray) -> float:
    return math.atan2(float(v[1]), float(v[0]))


def _arc(centre: np.ndarray, a0: float, a1: float, r0: float, r1: float, step: float) -> np.ndarray:
    """Points from angle a0 to a1 (already unwrapped: a1 - a0 has the sign of the turn) round
    `centre`, the radius going from r0 to r1; about `step` metres apart."""
    length = abs(a1 - a0) * max(r0, r1)
    n = max(2, int(math.ceil(length / step)) + 1)
    u = np.linspace(0.0, 1.0, n)
    a = a0 + (a1 - a0) * u
    r = r0 + (r1 - r0) * u
    return centre + r[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1)


def _line(p: np.ndarray, q: np.ndarray, step: float) -> np.ndarray:
    n = max(2, int(math.ceil(float(np.linalg.norm(q - p)) / step)) + 1)
    u = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - u) * p + u * q


def _sweep(a0: float, a1: float, turn: int) -> float:
    """The signed angle from a0 to a1 going the way `turn` says (0: the shorter way)."""
    d = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi
    if turn > 0 and d < 0:
        d += 2 * math.pi
    elif turn < 0 and d > 0:
        d -= 2 * math.pi
    return d


def detour(start: np.ndarray, end: np.ndarray, centre: np.ndarray, radius: float, turn: int,
           step: float) -> np.ndarray:
    """The path a hand takes from start to end round a block at `centre`, keeping `radius`:
    straight to where it meets the circle (tangent), along it, and straight on (tangent) to
    the end; an end inside the circle is reached straight from the circle (radially).
    `turn` +1 goes counter-clockwise round the centre, -1 clockwise."""
    return _join(detour_parts(start, end, centre, radius, turn, step))


def detour_parts(start: np.ndarray, end: np.ndarray, centre: np.ndarray, radius: float, turn: int,
                 step: float) -> tuple[np.ndarray, np.ndarray]:
    """`detour` in two parts: up to where it leaves the circle round `centre`, and straight on
    from there to the end."""
    pieces = []
    ds, de = float(np.linalg.norm(start - centre)), float(np.linalg.norm(end - centre))
    a_s, a_e = _angle(start - centre), _angle(end - centre)
    r = radius
    off_s = math.acos(min(1.0, r / ds)) if ds > r else 0.0
    off_e = math.acos(min(1.0, r / de)) if de > r else 0.0
    p0 = a_s + turn * off_s  # where the path meets the circle
    p1 = a_e - turn * off_e  # where it leaves it
    sweep = _sweep(p0, p1, turn)
    if ds > r:
        pieces.append(_line(start, centre + r * np.array([math.cos(p0), math.sin(p0)]), step))
    else:
        pieces.append(_line(start, centre + r * np.array([math.cos(a_s), math.sin(a_s)]), step))
    pieces.append(_arc(centre, p0, p0 + sweep, r, r, step))
    return _join(pieces), _line(centre + r * np.array([math.cos(p1), math.sin(p1)]), end, step)


def _join(pieces: Sequence[np.ndarray]) -> np.ndarray:
    out = [pieces[0]]
    for p in pieces[1:]:
        out.append(p[1:] if np.allclose(p[0], out[-1][-1]) else p)
    return np.concatenate(out)


@dataclass
class Table:
    """The table's half extents (metres), for 'it would go off the table'."""

    half_x: float
    half_y: float


def _name(obj: str) -> str:
    return f"the {obj.replace('_', ' ')} block"


class Typist:
    """The blocks of a scene and the slides typed so far; `add` checks and records one move,
    `demonstration` makes the 30 fps recording of all of them."""

    def __init__(self, squares: Sequence[Square], table: tuple[float, float], block_size: float) -> None:
        self.squares = {s.id: s for s in squares}
        self.start = {s.id: np.array([s.x, s.y], dtype=float) for s in squares}
        self.table = Table(table[0] / 2, table[1] / 2)
        self.block = float(block_size)
        self.origin = {k: v.copy() for k, v in self.start.items()}
        """Where the blocks stood before anything was typed (the table as it is)."""
        self.placed: list[Slide] = []
        """The blocks put where the demonstration begins ('first put the red block to the north of
        the blue block'), in order: not part of the recording, which starts with them there."""
        self.slides: list[Slide] = []
        self.paths: list[np.ndarray] = []
        self.positions = {k: v.copy() for k, v in self.start.items()}

    # --- one move ----------------------------------------------------------------------

    def square_at(self, obj: str) -> Square:
        """The block `obj` where the moves so far left it."""
        s = self.squares[obj]
        p = self.positions[obj]
        return Square(obj, float(p[0]), float(p[1]), s.yaw, s.size)

    def _blocked_by(self, mover: str, path: np.ndarray) -> str | None:
        """The first block the path runs into, or None."""
        me = self.squares[mover]
        for point in path:
            for other in self.squares:
                if other == mover:
                    continue
                if overlap(me, float(point[0]), float(point[1]), self.square_at(other)) > GAP:
                    return other
        return None

    def _check_room(self, mover: str, end: np.ndarray) -> None:
        """A TypedMoveError when `mover` put at `end` would overlap another block or leave the table."""
        for other in self.squares:
            if other != mover and overlap(self.squares[mover], float(end[0]), float(end[1]),
                                          self.square_at(other)) > GAP:
                raise TypedMoveError(f"there is no room for {_name(mover)} there: {_name(other)} is in the way")
        if self._off_table(mover, end[None]):
            raise TypedMoveError(f"that would put {_name(mover)} off the table")

    def _off_table(self, mover: str, path: np.ndarray) -> bool:
        reach = self.squares[mover].size * math.sqrt(0.5)
        return bool(np.any(np.abs(path[:, 0]) > self.table.half_x - reach * 0.5)
                    or np.any(np.abs(path[:, 1]) > self.table.half_y - reach * 0.5))

    def _turned_so_far(self, mover: str, centre: np.ndarray) -> int:
        """Which way the mover has gone round `centre` in the moves so far (+1, -1, or 0)."""
        total = 0.0
        for slide, path in zip(self.slides, self.paths):
            if slide.mover != mover:
                continue
            ang = np.unwrap(np.arctan2(path[:, 1] - centre[1], path[:, 0] - centre[0]))
            total += float(ang[-1] - ang[0])
        return 0 if abs(total) < math.radians(20) else (1 if total > 0 else -1)

    def path(self, slide: Slide) -> np.ndarray:
        """The path of one slide from where the blocks stand now; TypedMoveError when the
        block cannot get there."""
        mover = slide.mover
        if mover not in self.squares:
            raise TypedMoveError(f"I don't see {_name(mover)}")
        start = self.positions[mover].copy()
        end = np.asarray(slide.target, dtype=float)
        step = self.block / 10
        if float(np.linalg.norm(end - start)) < 0.05 * self.block:
            raise TypedMoveError(f"{_name(mover)} is there already")
        self._check_room(mover, end)
        if slide.around is not None:
            centre = self.positions[slide.around]
            a0, a1 = _angle(start - centre), _angle(end - centre)
            turn = slide.turn or self._turned_so_far(mover, centre)
            sweep = _sweep(a0, a1, turn)
            if abs(sweep) < 1e-6:
                sweep = 2 * math.pi * (turn or 1)
            path = _arc(centre, a0, a0 + sweep, float(np.linalg.norm(start - centre)),
                        float(np.linalg.norm(end - centre)), step)
        else:
            path = _line(start, end, step)
        tried: set[str] = set()
        done: list[np.ndarray] = []  # the way round the blocks passed so far (each once)
        here = start
        while (hit := self._blocked_by(mover, path)) is not None:
            if hit in tried and slide.around is None:
                # round one block it runs into the next: the way a hand finds between all of them
                path = self.route(mover, start, end)
                if path is not None:
                    done.clear()  # the route is the whole way from the start
                    break
            if hit in tried or slide.around is not None:
                raise TypedMoveError(f"{_name(hit)} is in the way of {_name(mover)}; say a place it can "
                                     "reach, or move the other block first")
            tried.add(hit)
            centre = self.positions[hit]
            turn = slide.turn or self._turned_so_far(mover, centre)
            if turn == 0:  # the shorter way: keep the block on the side the line passes it
                d = end - here
                v = centre - here
                cross = float(d[0] * v[1] - d[1] * v[0])
                turn = 1 if cross >= -1e-12 else -1
            head, tail = detour_parts(here, end, centre, CLEARANCE_BLOCKS * self.block, turn, step)
            if self._blocked_by(mover, head) is None and self._blocked_by(mover, tail) not in (None, hit):
                # past this block, another stands in the way on to the end: round that one from here
                done.append(head)
                here, path = head[-1], tail
            else:
                path = _join([head, tail])
        if done:
            path = _join(done + [path])
        if self._off_table(mover, path):
            raise TypedMoveError(f"{_name(mover)} would have to leave the table to get there")
        return path

    def route(self, mover: str, start: np.ndarray, end: np.ndarray, points: int = 48) -> np.ndarray | None:
        """The shortest way from `start` to `end` that keeps CLEARANCE_BLOCKS from every other
        block (from the blocks the start or the end is already nearer to: no touching), on the
        table; None when there is none. A hand's way past several blocks: straight, round one
        block, straight on to the next (points on a circle round each block, the straight
        pieces between them that keep clear, Dijkstra); the path of a slide that one detour
        cannot make (agent.typed.detour goes round one block only)."""
        others = [o for o in self.squares if o != mover]
        if not others:
            return None
        me = self.squares[mover]
        radius = CLEARANCE_BLOCKS * self.block
        centres = np.array([self.positions[o] for o in others], dtype=float)
        ring = 2 * math.pi * np.arange(points) / points
        circle = np.stack([np.cos(ring), np.sin(ring)], axis=1) * radius * 1.02
        nodes = np.concatenate([start[None], end[None]] + [c + circle for c in centres])
        reach = me.size * math.sqrt(0.5) * 0.5
        inside = (np.abs(nodes[:, 0]) <= self.table.half_x - reach) & (np.abs(nodes[:, 1]) <= self.table.half_y - reach)
        clear = np.linalg.norm(nodes[:, None, :] - centres[None], axis=2) >= radius * 0.99
        keep = np.flatnonzero(inside & clear.all(axis=1))
        keep = np.concatenate([[0, 1], keep[keep > 1]])
        nodes = nodes[keep]
        n = len(nodes)
        # blocks the start or the end stands nearer to than the clearance: kept from touching only
        near = [k for k, c in enumerate(centres)
                if min(np.linalg.norm(start - c), np.linalg.norm(end - c)) < radius * 0.99]
        a, b = nodes[:, None, :], nodes[None, :, :]
        ok = np.ones((n, n), dtype=bool)
        for k, c in enumerate(centres):
            if k in near:
                continue
            d = b - a
            t = np.clip(((c - a) * d).sum(axis=2) / np.maximum((d * d).sum(axis=2), 1e-12), 0.0, 1.0)
            closest = a + t[..., None] * d
            ok &= np.linalg.norm(closest - c, axis=2) >= radius * 0.97
        step = self.block / 10
        for i in range(n):
            for j in range(i + 1, n):
                if ok[i, j] and near:
                    seg = _line(nodes[i], nodes[j], step)
                    ok[i, j] = not any(overlap(me, float(q[0]), float(q[1]), self.square_at(others[k])) > GAP
                                       for k in near for q in seg)
                ok[j, i] = ok[i, j]
        cost = np.where(ok, np.linalg.norm(a - b, axis=2), np.inf)
        best = np.full(n, np.inf)
        best[0] = 0.0
        prev = np.full(n, -1)
        done = np.zeros(n, dtype=bool)
        while True:
            i = int(np.argmin(np.where(done, np.inf, best)))
            if done[i] or not np.isfinite(best[i]) or i == 1:
                break
            done[i] = True
            better = best[i] + cost[i] < best
            best[better], prev[better] = best[i] + cost[i][better], i
        if not np.isfinite(best[1]):
            return None
        chain = [1]
        while chain[-1] != 0:
            chain.append(int(prev[chain[-1]]))
        corners = nodes[chain[::-1]]
        path = _join([_line(p, q, step) for p, q in zip(corners[:-1], corners[1:])])
        return None if self._blocked_by(mover, path) is not None else path

    def place(self, mover: str, target: tuple[float, float]) -> None:
        """Put `mover` at `target` before the demonstration begins (a hand lifts it there: no path,
        nothing recorded); the recording then starts with it there. TypedMoveError when a move
        was made already, or the place is taken or off the table."""
        if mover not in self.squares:
            raise TypedMoveError(f"I don't see {_name(mover)}")
        if self.slides:
            raise TypedMoveError(f"the demonstration has begun already, so {_name(mover)} cannot start somewhere "
                                 "else now")
        end = np.asarray(target, dtype=float)
        self._check_room(mover, end)
        self.placed.append(Slide(mover, (float(end[0]), float(end[1]))))
        self.start[mover] = end.copy()
        self.positions[mover] = end.copy()

    def checkpoint(self) -> tuple:
        """What `rollback` needs to forget everything added after now."""
        return (len(self.placed), len(self.slides), {k: v.copy() for k, v in self.start.items()},
                {k: v.copy() for k, v in self.positions.items()})

    def rollback(self, mark: tuple) -> None:
        n_placed, n_slides, start, positions = mark
        del self.placed[n_placed:], self.slides[n_slides:], self.paths[n_slides:]
        self.start, self.positions = start, positions

    def add(self, slide: Slide) -> np.ndarray:
        """Check and record one move; its path. The blocks stand where it leaves them."""
        path = self.path(slide)
        self.slides.append(slide)
        self.paths.append(path)
        self.positions[slide.mover] = path[-1].copy()
        return path

    def take_back(self) -> Slide | None:
        """Forget the last move ('undo'): the block it moved stands where it stood before; with
        no move left, the last block put where the demonstration begins goes back where it stood.
        The move or placing taken back, or None when there is none."""
        if not self.slides:
            if not self.placed:
                return None
            slide = self.placed.pop()
            self.start[slide.mover] = self.origin[slide.mover].copy()
            for earlier in self.placed:
                if earlier.mover == slide.mover:
                    self.start[slide.mover] = np.asarray(earlier.target, dtype=float)
            self.positions[slide.mover] = self.start[slide.mover].copy()
            return slide
        slide = self.slides.pop()
        path = self.paths.pop()
        self.positions[slide.mover] = path[0].copy()
        return slide

    def undo(self) -> None:
        """Forget every move and every placing (start the demonstration over)."""
        self.slides.clear()
        self.paths.clear()
        self.placed.clear()
        self.start = {k: v.copy() for k, v in self.origin.items()}
        self.positions = {k: v.copy() for k, v in self.start.items()}

    # --- the recording -----------------------------------------------------------------

    def demonstration(self, binding: Mapping[str, str], source: str, seed: int = 0) -> Demonstration:
        """The typed moves as a tracker would have recorded them: each slide eased in and
        out (smoothstep along the path) at SPEED_BLOCKS_S, 30 frames a second, still
        moments before and after, and the tracker's jitter (seeded, so a demonstration is
        the same every time). The bound blocks come first."""
        bound = list(dict.fromkeys(binding.values()))
        objects = tuple(bound + [o for o in self.squares if o not in bound])
        index = {o: i for i, o in enumerate(objects)}
        cur = np.array([self.start[o] for o in objects], dtype=float)
        frames = [cur.copy() for _ in range(max(1, int(round(REST_S * FPS))))]
        for slide, path in zip(self.slides, self.paths):
            seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
            arclen = np.concatenate([[0.0], np.cumsum(seg)])
            total = float(arclen[-1])
            seconds = max(MIN_MOVE_S, total / self.block / SPEED_BLOCKS_S)
            n = max(2, int(round(seconds * FPS)))
            u = np.linspace(0.0, 1.0, n + 1)[1:]
            s = u * u * (3.0 - 2.0 * u) * total
            xy = np.stack([np.interp(s, arclen, path[:, 0]), np.interp(s, arclen, path[:, 1])], axis=1)
            k = index[slide.mover]
            for p in xy:
                cur[k] = p
                frames.append(cur.copy())
        frames += [cur.copy() for _ in range(max(1, int(round(REST_S * FPS))))]
        pos = np.asarray(frames)
        rng = np.random.default_rng(seed)
        pos = pos + rng.normal(0.0, JITTER_BLOCKS * self.block, pos.shape)
        return Demonstration(t=np.arange(pos.shape[0]) / FPS, pos=pos, objects=objects, binding=dict(binding),
                             block_size=self.block, source=source)


NEXT_TO_GAP_BLOCKS = 0.1
"""The gap a hand leaves between two blocks it puts next to each other (block sizes)."""

ADJACENT_BLOCKS = 1.18
"""Centres of blocks put next to each other are at most this far apart (block sizes), when
they can be: inside qdc's 'adjacent' (1.2 blocks, agent/core/features.py) with a margin for
the tracker's jitter."""


def beside(mover: Square, here: np.ndarray, landmark: Square, there: np.ndarray,
           others: Sequence[Square] = ()) -> np.ndarray:
    """Where a hand puts `mover` (now at `here`) next to `landmark` (at `there`): against the
    landmark's face that looks toward the mover (in the landmark's own frame, so a turned
    block is met face to face), centred on it, NEXT_TO_GAP_BLOCKS apart. When another block
    (`others`, where they stand) takes that place, the next face round that has room, as a
    person puts it on a free side; when none has, the facing one (the move then says what
    is in the way)."""
    d = np.asarray(here, dtype=float) - np.asarray(there, dtype=float)
    ux = np.array([math.cos(landmark.yaw), math.sin(landmark.yaw)])
    uy = np.array([-math.sin(landmark.yaw), math.cos(landmark.yaw)])
    faces = sorted((ux, -ux, uy, -uy), key=lambda n: -float(n @ d))  # the face looking at the mover first
    places = [_against(mover, landmark, there, normal) for normal in faces]
    for place in places:
        if not any(overlap(mover, float(place[0]), float(place[1]), o) > GAP for o in others):
            return place
    return places[0]


def _against(mover: Square, landmark: Square, there: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The mover's centre against the landmark's face with outward `normal`, NEXT_TO_GAP_BLOCKS apart."""
    probe = Square(landmark.id, float(there[0]), float(there[1]), landmark.yaw, landmark.size)
    lo, hi = 0.0, (mover.size + landmark.size) * 1.5
    for _ in range(40):  # the nearest centre distance along the normal where they just touch
        mid = (lo + hi) / 2
        p = there + normal * mid
        if overlap(mover, float(p[0]), float(p[1]), probe) > 0:
            lo = mid
        else:
            hi = mid
    # a tenth of a block apart, less when that would leave them farther than 'right next to'
    # (qdc's adjacent, 1.2 blocks) would be, as a straight block beside a turned one is
    gap = NEXT_TO_GAP_BLOCKS * landmark.size
    near = ADJACENT_BLOCKS * (mover.size + landmark.size) / 2
    if hi + gap > near:
        gap = max(0.02 * landmark.size, near - hi)
    return np.asarray(there, dtype=float) + normal * (hi + gap)
