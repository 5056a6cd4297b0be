"""Performing multi-object concepts: the paper's dynamic binding, planned move by move.

A concept learned with the dynamic binding (DYNAMIC_ROLES: L(S), the last moved block,
and C(S), the block chosen for the next move; paper section 3.2) is performed as a
sequence of moves, one per block: choose C among the blocks not yet moved and a target
for it such that the confirmed patterns over f(last_moved, next_moved), evaluated at the
end of C's move exactly as the learner samples them (patterns.demo_series), hold.

Search is a beam over partial sequences. Hard constraints are the confirmed `always`,
`step` and `initial` patterns on the value of each new pair; `final` and `start_end`
decide whether a complete sequence is acceptable. Among the placements the patterns
allow, the planner prefers regularity: a placement whose offset from the last moved
block repeats the previous offset (or, for the first pair, the offset the
demonstrations showed) costs least. That preference is metric and learned from the
demos; it is what makes a qualitative "same direction, same distance" come out as an
evenly spaced row. Nothing here knows a concept's name.

Blocks slide on the table (sim/executor.py): every path is checked against every other
block's square footprint, with one detour waypoint when the straight line is blocked,
and long legs are cut into pieces no longer than `max_leg` blocks, so that the executed
trajectory (which stops between steps) is not mistaken for an interpolated tracking gap
by the learner's noise handling (preprocess.interpolated).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agent.core import features as F
from agent.core.concepts import DYNAMIC_ROLES, Concept, Demonstration, Pattern
from agent.core.patterns import compare, domain_of, learn_params, movement_segments
from agent.core.planner import PlanError, World2D
from agent.core.preprocess import Preprocess, preprocess


@dataclass(frozen=True, slots=True, eq=False)
class SequencePlan:
    """A plan for a multi-object concept: which block moves where, in order."""

    steps: tuple[Mapping[str, Any], ...]
    """Steps {"op": "move", "obj", "x", "y"} in execution order (waypoints included)."""
    order: tuple[str, ...]
    """Object ids in the order they are moved (each once)."""
    targets: np.ndarray
    """Final position of each moved block, metres, shape (n_moves, 2), in `order`."""
    frames: np.ndarray
    """Positions after each move, shape (n_moves + 1, n_objects, 2); frames[0] is the start."""
    values: Mapping[str, tuple[str, ...]]
    """Per dynamic feature, the planned value of f(last_moved, next_moved) for each pair."""
    ok: bool
    """Whether every confirmed pattern holds on the planned pairs."""
    reason: str
    """Why the search stopped, or which pattern failed."""
    expansions: int = 0
    """Partial sequences expanded."""

    def to_json(self) -> dict[str, Any]:
        return {"ok": self.ok, "reason": self.reason, "order": list(self.order),
                "targets": np.round(self.targets, 6).tolist(), "values": {k: list(v) for k, v in self.values.items()},
                "steps": list(self.steps), "expansions": self.expansions}


@dataclass
class _Node:
    cost: float
    pos: np.ndarray
    moved: list = field(default_factory=list)
    legs: list = field(default_factory=list)
    values: dict = field(default_factory=dict)
    """(feature, roles) -> list of codes, one per pair so far."""
    offsets: list = field(default_factory=list)
    """Offset next - last of each pair, in block sizes."""


def is_dynamic(concept: Concept) -> bool:
    """Whether the concept has confirmed patterns over the dynamic binding."""
    return any(tuple(p.roles) == DYNAMIC_ROLES for p in concept.confirmed)


def square_gap(a: np.ndarray, yaw_a: float, b: np.ndarray, yaw_b: float, size: float) -> np.ndarray:
    """Separating-axis gap between squares of edge `size` centred at a (shape (n, 2)) and
    b (shape (2,)): > 0 apart, <= 0 touching or overlapping; a lower bound of the true
    distance. Shape (n,)."""
    a = np.atleast_2d(a)
    d = a - np.asarray(b)[None]
    axes = [(math.cos(y), math.sin(y)) for y in (yaw_a, yaw_b)]
    axes = axes + [(-s, c) for c, s in axes]
    gaps = []
    for ax, ay in axes:
        proj = np.abs(d[:, 0] * ax + d[:, 1] * ay)
        r = 0.0
        for y in (yaw_a, yaw_b):
            c, s = math.cos(y), math.sin(y)
            r += size / 2 * (abs(ax * c + ay * s) + abs(-ax * s + ay * c))
        gaps.append(proj - r)
    return np.max(np.stack(gaps), axis=0)


class SequencePlanner:
    """Plans performances of one multi-object concept; parameters as given (scikit-learn style)."""

    def __init__(self, concept: Concept, beam: int = 8, n_angles: int = 24, max_leg: float = 3.0,
                 clearance: float = 0.15, branch: int = 6):
        self.concept = concept
        self.beam = beam
        """Partial sequences kept after each move."""
        self.n_angles = n_angles
        """Headings sampled around the last moved block."""
        self.max_leg = max_leg
        """Longest single Move step, in block sizes (less than preprocess max_gap)."""
        self.clearance = clearance
        """Least gap between a sliding block and any other, in block sizes."""
        self.branch = branch
        """Children kept per expanded sequence."""
        params = concept.params or {}
        self.params_ = learn_params(params.get("features"))
        self.pp_ = Preprocess.from_json(params.get("preprocess"))
        self.dynamic_ = [p for p in concept.confirmed if tuple(p.roles) == DYNAMIC_ROLES]
        static = [p for p in concept.confirmed if tuple(p.roles) != DYNAMIC_ROLES]
        if not self.dynamic_:
            raise PlanError("the concept has no confirmed pattern over the last moved and the next moved block")
        if static:
            raise PlanError(f"a multi-object plan cannot also keep {static[0].key}: "
                            "it binds request roles, not the moved blocks")
        self.keys_ = sorted({(p.feature, tuple(p.roles)) for p in self.dynamic_})
        self.prototype_, self.n_moves_ = self._demo_offsets()

    def _demo_offsets(self) -> tuple[np.ndarray | None, int]:
        """The median offset (next - last, block sizes) at the end of each move in the
        demonstrations, and the most moves a demonstration made."""
        offs, moves = [], 0
        for doc in self.concept.demos:
            try:
                kd = preprocess(Demonstration.from_json(doc), self.pp_)
            except ValueError:
                continue
            q = F.resolve_params(F.FEATURES["mos"], self.params_.get("mos"), kd.block_size)["q"]
            segs = movement_segments(kd, q)
            moves = max(moves, len({s[0] for s in segs}))
            # where the blocks came to rest (the last frame), not where the key frame
            # at the end of a move caught them, which may be short of the target
            for s in range(1, len(segs)):
                if segs[s - 1][0] != segs[s][0]:
                    offs.append((kd.pos[-1, segs[s][0]] - kd.pos[-1, segs[s - 1][0]]) / kd.block_size)
        return (np.median(np.asarray(offs), axis=0) if offs else None), moves

    # -- geometry --------------------------------------------------------------

    def _free(self, pts: np.ndarray, mover: int, pos: np.ndarray, yaw: np.ndarray, block: float) -> np.ndarray:
        """Whether the mover's footprint at each point (n, 2) keeps the clearance from
        every other block, shape (n,)."""
        ok = np.ones(pts.shape[0], dtype=bool)
        for j in range(pos.shape[0]):
            if j != mover:
                ok &= square_gap(pts, yaw[mover], pos[j], yaw[j], block) >= self.clearance * block
        return ok

    def _on_table(self, pts: np.ndarray, world: World2D) -> np.ndarray:
        hx = world.table[0] / 2 - 0.75 * world.block_size
        hy = world.table[1] / 2 - 0.75 * world.block_size
        return (np.abs(pts[:, 0]) <= hx) & (np.abs(pts[:, 1]) <= hy)

    def _segment_free(self, a, b, mover, pos, yaw, block) -> bool:
        n = max(2, int(math.ceil(np.linalg.norm(b - a) / (0.2 * block))) + 1)
        s = np.linspace(0.0, 1.0, n)[:, None]
        return bool(self._free((1 - s) * a + s * b, mover, pos, yaw, block).all())

    def _path(self, mover: int, target: np.ndarray, pos: np.ndarray, yaw: np.ndarray, world: World2D):
        """Waypoints from the mover's place to target (straight, or with one detour), or None."""
        block = world.block_size
        a = pos[mover]
        if self._segment_free(a, target, mover, pos, yaw, block):
            return [target]
        d = target - a
        length = float(np.linalg.norm(d))
        if length < 1e-9:
            return None
        perp = np.array([-d[1], d[0]]) / length
        for along in (0.5, 0.25, 0.75):
            for side in (1.5, -1.5, 2.5, -2.5, 4.0, -4.0, 6.0, -6.0, 8.0, -8.0):
                w = a + along * d + side * block * perp
                if (self._on_table(w[None], world)[0] and self._segment_free(a, w, mover, pos, yaw, block)
                        and self._segment_free(w, target, mover, pos, yaw, block)):
                    return [w, target]
        return None

    def _legs(self, start: np.ndarray, waypoints: Sequence[np.ndarray], block: float) -> list[np.ndarray]:
        out, cur = [], np.asarray(start, dtype=float)
        for w in waypoints:
            n = max(1, int(math.ceil(np.linalg.norm(w - cur) / (self.max_leg * block))))
            out.extend(cur + (k / n) * (w - cur) for k in range(1, n + 1))
            cur = w
        return out

    # -- pattern values --------------------------------------------------------

    def _pair_codes(self, last: np.ndarray, ends: np.ndarray, approach: np.ndarray, block: float) -> dict:
        """Codes of f(last, next) for next arriving at each of `ends` (n, 2) along the unit
        vectors `approach` (n, 2), with last still at `last`: shape (n, 2) per key, at the
        target and half a key step short of it (the learner's key frame may fall there)."""
        n = ends.shape[0]
        h = self.pp_.key_step * block
        w = np.zeros((n, 4, 2, 2))
        w[:, :, 0] = last
        for k in range(4):
            w[:, k, 1] = ends - (3 - k) * h * approach
        w[:, 2, 1] = ends - 0.5 * h * approach
        names = sorted({k[0] for k in self.keys_})
        codes = F.compute_all(F.Track(pos=w.reshape(n * 4, 2, 2)), {m: self.params_.get(m, {}) for m in names},
                              block_size=block, names=names)
        return {key: codes[key[0]].reshape(n, 4, 2, 2)[:, 2:, 0, 1].astype(int) for key in self.keys_}

    def _admits(self, p: Pattern, prev: list, v: int) -> bool:
        if v == F.UNDEFINED:
            return False
        if p.template == "always" or (p.template == "initial" and not prev):
            return v in domain_of(F.FEATURES[p.feature], p.op, p.value)
        if p.template == "step" and prev:
            return bool(compare(p.op, np.array([prev[-1]]), np.array([v]))[0])
        return True

    def failed_at_end(self, values: Mapping[tuple, list]) -> list[Pattern]:
        """The confirmed patterns that a complete sequence of pair values breaks."""
        bad = []
        for p in self.dynamic_:
            s = values.get((p.feature, tuple(p.roles)), [])
            if not s:
                bad.append(p)
            elif p.template == "final" and s[-1] not in domain_of(F.FEATURES[p.feature], p.op, p.value):
                bad.append(p)
            elif p.template == "start_end" and not bool(compare(p.op, np.array([s[0]]), np.array([s[-1]]))[0]):
                bad.append(p)
        return bad

    # -- search ----------------------------------------------------------------

    def _anchor_children(self, node: _Node, world: World2D, todo: list[int], yaw: np.ndarray) -> list[_Node]:
        """The first move: a block to a place from which the demonstrated offset has room
        for the remaining blocks (on the table, clear of the others)."""
        block = world.block_size
        hx, hy = world.table[0] / 2, world.table[1] / 2
        gx, gy = np.meshgrid(np.linspace(-hx, hx, 11)[1:-1], np.linspace(-hy, hy, 9)[1:-1])
        grid = np.stack([gx.ravel(), gy.ravel()], axis=1)
        proto = self.prototype_ if self.prototype_ is not None else np.array([1.5, 0.0])
        rest = len(todo) - 1
        out = []
        for c in todo:
            near = node.pos[c] + block * np.array([[1.5, 0], [-1.5, 0], [0, 1.5], [0, -1.5]])
            cands = np.concatenate([near, grid])
            cands = cands[self._on_table(cands, world) & self._free(cands, c, node.pos, yaw, block)]
            for t in cands:
                if np.linalg.norm(t - node.pos[c]) < 1.0 * block:
                    continue
                ahead = t[None] + block * np.arange(1, rest + 1)[:, None] * proto[None]
                off = (~self._on_table(ahead, world)).sum() if rest else 0
                crowd = 0
                for j in range(node.pos.shape[0]):
                    if j != c and rest:
                        crowd += int((square_gap(ahead, 0.0, node.pos[j], yaw[j], block) < 0.5 * block).sum())
                cost = 20.0 * off + 3.0 * crowd + float(np.linalg.norm(t - node.pos[c])) / block * 0.05
                out.append((cost, c, t))
        out.sort(key=lambda x: x[0])
        children = []
        for cost, c, t in out:
            path = self._path(c, t, node.pos, yaw, world)
            if path is None:
                continue
            pos = node.pos.copy()
            pos[c] = t
            children.append(_Node(cost, pos, [c], [(c, self._legs(node.pos[c], path, block))], {k: [] for k in self.keys_}, []))
            if len(children) >= self.beam:
                break
        return children

    def _children(self, node: _Node, world: World2D, todo: list[int], yaw: np.ndarray) -> list[_Node]:
        block = world.block_size
        last = node.moved[-1]
        prefer = np.asarray(node.offsets[-1]) if node.offsets else self.prototype_
        radii = np.array([1.3, 1.5, 1.8, 2.2, 2.7, 3.5, 4.5, 6.0])
        ang = np.linspace(-math.pi, math.pi, self.n_angles, endpoint=False)
        ring = np.stack([np.outer(radii, np.cos(ang)).ravel(), np.outer(radii, np.sin(ang)).ravel()], axis=1)
        if prefer is not None:
            jit = np.array([[0, 0], [0.1, 0], [-0.1, 0], [0, 0.1], [0, -0.1]])
            ring = np.concatenate([prefer[None] + jit, ring])
        scored = []
        for c in todo:
            targets = node.pos[last][None] + block * ring
            keep = self._on_table(targets, world) & self._free(targets, c, node.pos, yaw, block)
            if not keep.any():
                continue
            targets, offs = targets[keep], ring[keep]
            approach = targets - node.pos[c][None]
            dist = np.linalg.norm(approach, axis=1)
            keep = dist >= 0.75 * block  # a move the learner sees as one
            targets, offs, approach, dist = targets[keep], offs[keep], approach[keep], dist[keep]
            if not targets.shape[0]:
                continue
            approach = approach / dist[:, None]
            codes = self._pair_codes(node.pos[last], targets, approach, block)
            ok = np.ones(targets.shape[0], dtype=bool)
            for p in self.dynamic_:
                key = (p.feature, tuple(p.roles))
                prev = node.values[key]
                for col in (0, 1):
                    ok &= np.array([self._admits(p, prev, int(v)) for v in codes[key][:, col]])
            for i in np.flatnonzero(ok):
                dev = float(np.linalg.norm(offs[i] - prefer)) if prefer is not None else 0.0
                scored.append((node.cost + dev + 0.02 * dist[i] / block, c, targets[i], offs[i],
                               {k: int(v[i, 1]) for k, v in codes.items()}))
        scored.sort(key=lambda x: x[0])
        children = []
        for cost, c, t, off, vals in scored:
            path = self._path(c, t, node.pos, yaw, world)
            if path is None:
                continue
            pos = node.pos.copy()
            pos[c] = t
            # a detour costs a little: a straight slide is the plainer way to get there
            children.append(_Node(cost + 0.3 * (len(path) - 1), pos, node.moved + [c],
                                  node.legs + [(c, self._legs(node.pos[c], path, block))],
                                  {k: node.values[k] + [vals[k]] for k in self.keys_}, node.offsets + [off]))
            if len(children) >= self.branch:
                break
        return children

    def plan(self, world: World2D, rng: np.random.Generator, objects: Sequence[str] | None = None) -> SequencePlan:
        """Move each block of `objects` (default: every block of the scene) once."""
        ids = tuple(world.objects)
        chosen = list(ids) if objects is None else list(objects)
        unknown = [o for o in chosen if o not in ids]
        if unknown:
            raise PlanError(f"there is no block {unknown[0]!r} in the scene; it has {', '.join(ids)}")
        if len(chosen) < 2:
            raise PlanError(f"a multi-object action needs at least 2 blocks, the scene has {len(chosen)}")
        pos0 = np.asarray(world.pos, dtype=float)
        yaw = np.zeros(len(ids)) if world.yaw is None else np.asarray(world.yaw, dtype=float)
        idx = [ids.index(o) for o in chosen]
        frontier = [_Node(0.0, pos0)]
        expansions = 0
        for depth in range(len(idx)):
            nxt = []
            for node in frontier:
                expansions += 1
                todo = [i for i in idx if i not in node.moved]
                nxt.extend((self._anchor_children if depth == 0 else self._children)(node, world, todo, yaw))
            if not nxt:
                return self._result(frontier[0] if frontier else None, pos0, ids, False,
                                    self._why_stuck(depth, frontier), expansions)
            # random tie-breaking between equally good sequences
            order = np.argsort(np.array([n.cost for n in nxt]) + rng.uniform(0, 1e-6, len(nxt)))
            frontier = [nxt[i] for i in order[: self.beam]]
        complete = [(n, self.failed_at_end(n.values)) for n in frontier]
        good = [n for n, bad in complete if not bad]
        if good:
            return self._result(good[0], pos0, ids, True, "every block moved once", expansions)
        node, bad = complete[0]
        return self._result(node, pos0, ids, False, f"no sequence keeps {bad[0].key}", expansions)

    def _why_stuck(self, depth: int, frontier: list[_Node]) -> str:
        if depth == 0:
            return "no block can be moved to a free place"
        pats = ", ".join(p.key for p in self.dynamic_ if p.template in ("always", "step", "initial"))
        return f"after {depth} move(s), no free place for another block keeps {pats}"

    def _result(self, node: _Node | None, pos0, ids, ok: bool, reason: str, expansions: int) -> SequencePlan:
        if node is None:
            return SequencePlan((), (), np.zeros((0, 2)), pos0[None], {}, ok, reason, expansions)
        steps, frames, cur = [], [pos0], pos0.copy()
        for c, legs in node.legs:
            for w in legs:
                steps.append({"op": "move", "obj": ids[c], "x": float(w[0]), "y": float(w[1])})
            cur = cur.copy()
            cur[c] = legs[-1]
            frames.append(cur)
        values = {f"{k[0]}({','.join(k[1])})": tuple(F.FEATURES[k[0]].alphabet[v] for v in vs)
                  for k, vs in node.values.items()}
        return SequencePlan(tuple(steps), tuple(ids[c] for c in node.moved),
                            np.array([node.pos[c] for c in node.moved]), np.asarray(frames), values,
                            ok, reason, expansions)
