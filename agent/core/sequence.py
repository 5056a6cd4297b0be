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
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from agent.core import features as F
from agent.core.concepts import DYNAMIC_ROLES, Concept, Demonstration, Pattern
from agent.core.patterns import compare, domain_of, learn_params, movement_segments
from agent.core.footprint import square_gap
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
    heights: np.ndarray | None = None
    """Height of each centre after each move, metres, shape (n_moves + 1, n_objects), when the
    plan lifts blocks (a confirmed pattern is about heights), else None."""
    failed: tuple[Pattern, ...] = ()
    """The confirmed patterns no sequence found keeps (when not ok)."""

    def to_json(self) -> dict[str, Any]:
        doc = {"ok": self.ok, "reason": self.reason, "order": list(self.order),
               "targets": np.round(self.targets, 6).tolist(), "values": {k: list(v) for k, v in self.values.items()},
               "steps": list(self.steps), "expansions": self.expansions}
        if self.heights is not None:
            doc["heights"] = np.round(self.heights[-1], 6).tolist()
        return doc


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
    z: np.ndarray | None = None
    """Height of each centre, metres, shape (n_objects,)."""


def is_dynamic(concept: Concept) -> bool:
    """Whether the concept has confirmed patterns over the dynamic binding."""
    return any(tuple(p.roles) == DYNAMIC_ROLES for p in concept.confirmed)


class SequencePlanner:
    """Plans performances of one multi-object concept; parameters as given (scikit-learn style)."""

    def __init__(self, concept: Concept, beam: int = 8, n_angles: int = 24, max_leg: float = 3.0,
                 clearance: float = 0.15, branch: int = 6, top_offset: float = 0.15,
                 precision: float = 0.04):
        self.concept = concept
        self.top_offset = top_offset
        self.precision = precision
        """How far the executor may miss a target, in block sizes (sim/executor.py: 2 mm of 5 cm)."""
        """How far off the centre of the block below a placed block may be put, in block sizes."""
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
        self.lifts_ = any(F.FEATURES[p.feature].needs_z for p in self.dynamic_)
        """A confirmed pattern is about heights: blocks may be picked up and put on others."""
        ang8 = np.linspace(-math.pi, math.pi, 8, endpoint=False)
        self.top_offsets_ = self.top_offset * np.stack([np.cos(ang8), np.sin(ang8)], axis=1)
        """Places a little off the centre of the last block's top face (block sizes), where
        patterns about direction (cardir between nearly coincident centres) can be kept."""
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
        """Codes of f(last, next) for next arriving at each of `ends` (n, 2), or (n, 3) with
        heights, along the unit vectors `approach` (same shape), with last still at `last`:
        shape (n, 2) per key, at the target and half a key step short of it (the learner's
        key frame may fall there)."""
        n, dim = ends.shape
        h = self.pp_.key_step * block
        # the target itself, half a key step short of it, and the target missed by the
        # executor's precision along x and along y: a value that flips there is not planned
        shifts = np.zeros((5, dim))
        shifts[1:, :2] = self.precision * block * np.array([[1, 0], [-1, 0], [0, 1], [0, -1]])
        w = np.zeros((n, 5, 4, 2, dim))
        w[:, :, :, 0] = last
        for k in range(4):
            w[:, :, k, 1] = (ends - (3 - k) * h * approach)[:, None]
        w[:, :, 2, 1] = (ends - 0.5 * h * approach)[:, None]
        w[:, :, 3, 1] += shifts[None]
        names = sorted({k[0] for k in self.keys_})
        flat = w.reshape(n * 5 * 4, 2, dim)
        track = F.Track(pos=flat[..., :2], z=flat[..., 2] if dim == 3 else None)
        codes = F.compute_all(track, {m: self.params_.get(m, {}) for m in names}, block_size=block, names=names)
        out = {}
        for key in self.keys_:
            c = codes[key[0]].reshape(n, 5, 4, 2, 2)[..., 0, 1].astype(int)
            # column 0: at the target; 1: half a key step short; 2-5: the target missed
            out[key] = np.concatenate([c[:, 0, 3:4], c[:, 0, 2:3], c[:, 1:, 3]], axis=1)
        return out

    @staticmethod
    def _lean(target: np.ndarray, height: float, pos: np.ndarray, z: np.ndarray, block: float) -> float:
        """How far (block sizes) a block put at `target` would stand off the mean centre of the
        blocks beneath it (those lower down whose footprint it overlaps)."""
        below = (z < height - 0.5 * block) & (np.max(np.abs(pos - target[None]), axis=1) < block)
        if not below.any():
            return 0.0
        return float(np.linalg.norm(target - pos[below].mean(axis=0))) / block

    @staticmethod
    def _resting_on(i: int, pos: np.ndarray, z: np.ndarray, block: float) -> list[int]:
        """The blocks whose centre is over block i's top face, about one block higher."""
        d = np.max(np.abs(pos - pos[i][None]), axis=1)
        up = z - z[i]
        return [j for j in range(pos.shape[0]) if j != i and d[j] < 0.5 * block and 0.5 * block < up[j] < 1.5 * block]

    def _admits(self, p: Pattern, prev: list, v: int, last: bool = False) -> bool:
        """Whether the pair value v may come after the values `prev`; on the last move
        (`last`) the final and start_end patterns must hold too."""
        if v == F.UNDEFINED:
            return False
        if p.template == "always" or (p.template == "initial" and not prev) or (p.template == "final" and last):
            return v in domain_of(F.FEATURES[p.feature], p.op, p.value)
        if p.template == "step" and prev:
            return bool(compare(p.op, np.array([prev[-1]]), np.array([v]))[0])
        if p.template == "start_end" and last:
            return bool(compare(p.op, np.array([prev[0] if prev else v]), np.array([v]))[0])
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
            children.append(_Node(cost, pos, [c], [(c, self._legs(node.pos[c], path, block), None)],
                                  {k: [] for k in self.keys_}, [], node.z))
            if len(children) >= self.beam:
                break
        return children

    def _children(self, node: _Node, world: World2D, todo: list[int], yaw: np.ndarray) -> list[_Node]:
        block = world.block_size
        last_move = len(todo) == 1
        last = node.moved[-1]
        prefer = np.asarray(node.offsets[-1]) if node.offsets else self.prototype_
        radii = np.array([1.3, 1.5, 1.8, 2.2, 2.7, 3.5, 4.5, 6.0])
        ang = np.linspace(-math.pi, math.pi, self.n_angles, endpoint=False)
        ring = np.stack([np.outer(radii, np.cos(ang)).ravel(), np.outer(radii, np.sin(ang)).ravel()], axis=1)
        if prefer is not None:
            jit = np.array([[0, 0], [0.1, 0], [-0.1, 0], [0, 0.1], [0, -0.1]])
            ring = np.concatenate([prefer[None] + jit, ring])
        scored = []
        z = node.z
        # with heights, a block can also go on top of the last one (when nothing is on it yet)
        top = self.lifts_ and not self._resting_on(last, node.pos, z, block)
        for c in todo:
            targets = node.pos[last][None] + block * ring
            keep = self._on_table(targets, world) & self._free(targets, c, node.pos, yaw, block)
            targets, offs = targets[keep], ring[keep]
            heights = np.full(targets.shape[0], block / 2)
            placed = np.zeros(targets.shape[0], dtype=bool)
            if top and not self._resting_on(c, node.pos, z, block):
                # over the centre of its top face, or a little off it (as a hand puts it down)
                above = np.concatenate([np.zeros((1, 2)), self.top_offsets_]
                                       + ([prefer[None]] if prefer is not None and np.max(np.abs(prefer)) < 0.5 else []))
                targets = np.concatenate([targets, node.pos[last][None] + block * above])
                offs = np.concatenate([offs, above])
                heights = np.concatenate([heights, np.full(above.shape[0], z[last] + block)])
                placed = np.concatenate([placed, np.ones(above.shape[0], dtype=bool)])
            if not targets.shape[0]:
                continue
            if self.lifts_:
                # a block put down on another arrives from above; a slide along the table
                ends = np.concatenate([targets, heights[:, None]], axis=1)
                approach = np.where(placed[:, None], np.array([0.0, 0.0, -1.0]),
                                    ends - np.append(node.pos[c], z[c])[None])
                dist = np.linalg.norm(ends[:, :2] - node.pos[c][None], axis=1)
            else:
                ends = targets
                approach = targets - node.pos[c][None]
                dist = np.linalg.norm(approach, axis=1)
            keep = dist >= 0.75 * block  # a move the learner sees as one
            targets, offs, approach, dist, ends = targets[keep], offs[keep], approach[keep], dist[keep], ends[keep]
            heights, placed = heights[keep], placed[keep]
            if not targets.shape[0]:
                continue
            approach = approach / np.linalg.norm(approach, axis=1)[:, None]
            last_at = np.append(node.pos[last], z[last]) if self.lifts_ else node.pos[last]
            codes = self._pair_codes(last_at, ends, approach, block)
            ok = np.ones(targets.shape[0], dtype=bool)
            for key in self.keys_:
                # a value that the executor's imprecision would flip is not planned on, even
                # where no pattern binds it yet (a later start_end or step compares with it)
                ck = codes[key]
                ok &= np.all(ck[:, 2:] == ck[:, :1], axis=1)
            for p in self.dynamic_:
                key = (p.feature, tuple(p.roles))
                prev = node.values[key]
                for col in range(codes[key].shape[1]):
                    ok &= np.array([self._admits(p, prev, int(v), last_move) for v in codes[key][:, col]])
            for i in np.flatnonzero(ok):
                dev = float(np.linalg.norm(offs[i] - prefer)) if prefer is not None else 0.0
                if placed[i]:
                    # physics, not the patterns: a block put on others is best over the middle
                    # of the blocks below it, so that offsets alternate and the tower stays upright
                    dev += self._lean(targets[i], heights[i], node.pos, z, block)
                scored.append((node.cost + dev + 0.02 * dist[i] / block, c, targets[i], offs[i],
                               {k: int(v[i, 0]) for k, v in codes.items()}, float(heights[i]), bool(placed[i])))
        scored.sort(key=lambda x: x[0])
        children = []
        for cost, c, t, off, vals, height, put in scored:
            if put:
                # picked up and carried above every block: no path along the table to check
                path, legs, onto = [t], [t], last
            else:
                path = self._path(c, t, node.pos, yaw, world)
                if path is None:
                    continue
                legs, onto = self._legs(node.pos[c], path, block), None
            pos = node.pos.copy()
            pos[c] = t
            heights_after = None
            if z is not None:
                heights_after = z.copy()
                heights_after[c] = height
            # a detour costs a little: a straight slide is the plainer way to get there
            children.append(_Node(cost + 0.3 * (len(path) - 1), pos, node.moved + [c],
                                  node.legs + [(c, legs, onto)],
                                  {k: node.values[k] + [vals[k]] for k in self.keys_}, node.offsets + [off],
                                  heights_after))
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
        self._block = world.block_size
        yaw = np.zeros(len(ids)) if world.yaw is None else np.asarray(world.yaw, dtype=float)
        idx = [ids.index(o) for o in chosen]
        # the scene's blocks stand on the table (sim/scene.py): centres half a block up
        frontier = [_Node(0.0, pos0, z=np.full(len(ids), world.block_size / 2))]
        expansions = 0
        for depth in range(len(idx)):
            nxt = []
            for node in frontier:
                expansions += 1
                todo = [i for i in idx if i not in node.moved]
                nxt.extend((self._anchor_children if depth == 0 else self._children)(node, world, todo, yaw))
            if not nxt:
                stuck = self._result(frontier[0] if frontier else None, pos0, ids, False,
                                     self._why_stuck(depth, frontier), expansions)
                return replace(stuck, failed=tuple(p for p in self.dynamic_
                                                   if depth and p.template in ("always", "step", "initial")))
            # random tie-breaking between equally good sequences
            order = np.argsort(np.array([n.cost for n in nxt]) + rng.uniform(0, 1e-6, len(nxt)))
            frontier = [nxt[i] for i in order[: self.beam]]
        complete = [(n, self.failed_at_end(n.values)) for n in frontier]
        good = [n for n, bad in complete if not bad]
        if good:
            return self._result(good[0], pos0, ids, True, "every block moved once", expansions)
        node, bad = complete[0]
        return replace(self._result(node, pos0, ids, False, f"no sequence keeps {bad[0].key}", expansions),
                       failed=tuple(bad))

    def _why_stuck(self, depth: int, frontier: list[_Node]) -> str:
        if depth == 0:
            return "no block can be moved to a free place"
        pats = ", ".join(p.key for p in self.dynamic_ if p.template in ("always", "step", "initial"))
        return f"after {depth} move(s), no free place for another block keeps {pats}"

    def _result(self, node: _Node | None, pos0, ids, ok: bool, reason: str, expansions: int) -> SequencePlan:
        if node is None:
            return SequencePlan((), (), np.zeros((0, 2)), pos0[None], {}, ok, reason, expansions)
        steps, frames, cur = [], [pos0], pos0.copy()
        heights = [np.full(len(ids), self._block / 2)]
        for c, legs, onto in node.legs:
            for w in legs:
                if onto is None:
                    steps.append({"op": "move", "obj": ids[c], "x": float(w[0]), "y": float(w[1])})
                else:
                    steps.append({"op": "place", "obj": ids[c], "x": float(w[0]), "y": float(w[1]), "on": ids[onto]})
            cur = cur.copy()
            cur[c] = legs[-1]
            frames.append(cur)
            h = heights[-1].copy()
            h[c] = heights[-1][onto] + self._block if onto is not None else self._block / 2
            heights.append(h)
        values = {f"{k[0]}({','.join(k[1])})": tuple(F.FEATURES[k[0]].alphabet[v] for v in vs)
                  for k, vs in node.values.items()}
        return SequencePlan(tuple(steps), tuple(ids[c] for c in node.moved),
                            np.array([node.pos[c] for c in node.moved]), np.asarray(frames), values,
                            ok, reason, expansions, np.asarray(heights) if self.lifts_ else None)
