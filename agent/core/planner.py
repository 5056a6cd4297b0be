"""Performing a learned concept by search (paper section 3.4, DESIGN.md section 4).

Beam search (or best-first with `beam=None`) over steps Move(obj, x, y): a step moves
one bound block about one key-frame distance (half a block) in one of a set of
headings. Every new frame is scored against the concept's confirmed patterns with the
learner's own features and thresholds: durative patterns (always, step) may fail on
at most the fraction of frames that recognition tolerates; punctual ones (initial,
final, start_end) and the extent of change the demonstrations showed decide when the
plan is complete. Nothing here knows a concept's name: it reads patterns only.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agent.core import features as F
from agent.core.concepts import DYNAMIC_ROLES, VALUE_TEMPLATES, Concept, Pattern
from agent.core.learner import RECOGNITION_FRACTION
from agent.core.patterns import compare, domain_of, learn_params
from agent.core.preprocess import Preprocess


class PlanError(ValueError):
    """No plan: the scene or the concept cannot be performed, with the reason."""


@dataclass(frozen=True, slots=True)
class World2D:
    """What the planner knows of a scene: block centres on the table plane."""

    objects: tuple[str, ...]
    """Object ids."""
    pos: np.ndarray
    """Metres, shape (n_objects, 2)."""
    block_size: float = 0.05
    """Edge of a block in metres."""
    table: tuple[float, float] = (1.2, 0.9)
    """Table width (x) and depth (y) in metres, centred on the origin."""


@dataclass(frozen=True, slots=True)
class Plan:
    """A sequence of Move steps and the key frames they pass through."""

    steps: tuple[Mapping[str, Any], ...]
    """Steps {"op": "move", "obj", "x", "y"} in execution order."""
    frames: np.ndarray
    """Planned key frames, shape (n_frames, n_objects, 2), the first is the start."""
    ok: bool
    """Whether every punctual pattern holds and the extent was reached."""
    reason: str
    """Why the search stopped."""
    expansions: int = 0


@dataclass(order=True)
class _Node:
    priority: float
    seq: int
    frames: list = field(compare=False)
    first: dict = field(compare=False)
    last: dict = field(compare=False)
    viol: np.ndarray = field(compare=False)
    n_obs: np.ndarray = field(compare=False)
    path: float = field(compare=False)
    heading: float = field(compare=False)
    turning: float = field(compare=False)
    unusual: float = field(compare=False, default=0.0)


def _keys(patterns: Sequence[Pattern]) -> list[tuple[str, tuple[str, ...]]]:
    return sorted({(p.feature, tuple(p.roles)) for p in patterns})


def _value(codes: Mapping[str, np.ndarray], key, index: Mapping[str, int], frame: int):
    name, roles = key
    c = codes[name]
    if F.FEATURES[name].arity == 1:
        return c[frame, index[roles[0]]]
    return c[frame, index[roles[0]], index[roles[1]]]


def _holds_value(p: Pattern, v: int) -> bool:
    return v in domain_of(F.FEATURES[p.feature], p.op, p.value)


class Planner:
    """Plans performances of one concept; parameters as given (scikit-learn style)."""

    def __init__(self, concept: Concept, beam: int | None = 16, n_headings: int = 16, max_steps: int = 120,
                 max_expansions: int = 4000, clearance: float = 1.08, min_fraction: float = RECOGNITION_FRACTION):
        self.concept = concept
        self.beam = beam
        self.n_headings = n_headings
        self.max_steps = max_steps
        self.max_expansions = max_expansions
        self.clearance = clearance
        self.min_fraction = min_fraction
        params = concept.params or {}
        self.params_ = learn_params(params.get("features"))
        self.pp_ = Preprocess.from_json(params.get("preprocess"))
        self.durative_ = [p for p in concept.confirmed if p.template in ("always", "step")]
        self.punctual_ = [p for p in concept.confirmed if p.template not in ("always", "step")]
        if any(r in DYNAMIC_ROLES for p in concept.confirmed for r in p.roles):
            raise PlanError("this planner performs two-object concepts; dynamic bindings are planned by plan_sequence")
        self.keys_ = _keys(concept.confirmed)
        self.ratio_ = float((concept.extent or {}).get("path_ratio") or 0.0)
        self.usual_ = self._usual_values()

    def _usual_values(self) -> dict:
        """Where a confirmed `step f =` pattern leaves the value free, the value the
        demonstrations kept (clockwise, say): performing prefers it."""
        from agent.core.concepts import Demonstration
        from agent.core.patterns import demo_series

        keys = {(p.feature, tuple(p.roles)) for p in self.durative_ if p.template == "step" and p.op == "="}
        if not keys or not self.concept.demos:
            return {}
        roles = tuple(r for r in self.concept.roles if r not in DYNAMIC_ROLES)
        counts: dict = {}
        for doc in self.concept.demos:
            try:
                ds = demo_series(Demonstration.from_json(doc), roles, params=self.params_, pp=self.pp_)
            except ValueError:
                continue
            for key in keys:
                s = ds.series.get(key)
                if s is not None:
                    vals, n = np.unique(s[s != F.UNDEFINED], return_counts=True)
                    for v, c in zip(vals, n):
                        counts.setdefault(key, {}).setdefault(int(v), 0)
                        counts[key][int(v)] += int(c)
        return {k: max(c, key=c.get) for k, c in counts.items() if c}

    # -- evaluation ------------------------------------------------------------

    def _codes(self, windows: np.ndarray, block: float) -> dict[str, np.ndarray]:
        """Features of candidate windows (n_cand, 3, n_objects, 2): values at index 2."""
        n_cand, w, n_obj, _ = windows.shape
        flat = F.Track(pos=windows.reshape(n_cand * w, n_obj, 2))
        names = sorted({k[0] for k in self.keys_})
        codes = F.compute_all(flat, {n: self.params_.get(n, {}) for n in names}, block_size=block, names=names)
        return {n: c.reshape((n_cand, w) + c.shape[1:]) for n, c in codes.items()}

    def _score_new(self, node: _Node, cand: np.ndarray, block: float, index):
        """For each candidate frame: new first/last values, violations, observations."""
        prev = np.asarray(node.frames[-2] if len(node.frames) > 1 else node.frames[-1])
        last = np.asarray(node.frames[-1])
        windows = np.stack([np.broadcast_to(prev, cand.shape), np.broadcast_to(last, cand.shape), cand], axis=1)
        codes = self._codes(windows, block)
        out = []
        for c in range(cand.shape[0]):
            first, lastv = dict(node.first), dict(node.last)
            viol, n_obs = node.viol.copy(), node.n_obs.copy()
            per_c = {n: v[c] for n, v in codes.items()}
            for key in self.keys_:
                v = int(_value(per_c, key, index, 2))
                if v == F.UNDEFINED:
                    continue
                for i, p in enumerate(self.durative_):
                    if (p.feature, tuple(p.roles)) != key:
                        continue
                    if p.template == "always":
                        n_obs[i] += 1
                        viol[i] += not _holds_value(p, v)
                    elif key in lastv:
                        n_obs[i] += 1
                        viol[i] += not bool(compare(p.op, np.array([lastv[key]]), np.array([v]))[0])
                first.setdefault(key, v)
                lastv[key] = v
            unusual = sum(lastv.get(k) != v for k, v in self.usual_.items() if k in lastv)
            out.append((first, lastv, viol, n_obs, unusual))
        return out

    def _punctual_ok(self, first, last) -> bool:
        for p in self.punctual_:
            key = (p.feature, tuple(p.roles))
            if key not in first:
                return False
            if p.template == "initial" and not _holds_value(p, first[key]):
                return False
            if p.template == "final" and not _holds_value(p, last[key]):
                return False
            if p.template == "start_end" and not bool(compare(p.op, np.array([first[key]]), np.array([last[key]]))[0]):
                return False
        return True

    def _durative_ok(self, viol, n_obs, final: bool) -> bool:
        allowed = (1 - self.min_fraction) * np.maximum(n_obs, 1)
        return bool(np.all(viol <= (allowed if final else allowed + 1)))

    # -- search ----------------------------------------------------------------

    def plan(self, world: World2D, binding: Mapping[str, str], rng: np.random.Generator) -> Plan:
        """A plan performing the concept in `world` with roles bound by `binding`."""
        block = world.block_size
        missing = [r for r in self.concept.roles if r not in binding and r not in DYNAMIC_ROLES]
        if missing:
            raise PlanError(f"say which block plays the role {missing[0]!r}")
        index = {}
        for role, obj in binding.items():
            if obj not in world.objects:
                raise PlanError(f"there is no block {obj!r} in the scene; it has {', '.join(world.objects)}")
            index[role] = world.objects.index(obj)
        static = {p.roles[0] for p in self.concept.confirmed
                  if p.template == "always" and p.feature == "mos" and p.value == "s"}
        movers = [index[r] for r in self.concept.roles if r in index and r not in static][:1]
        if not movers:
            raise PlanError("the concept keeps every block still: there is nothing to perform")
        mover = movers[0]
        others = [i for i in range(len(world.objects)) if i != mover]
        start = np.asarray(world.pos, dtype=float)
        d0 = min(np.linalg.norm(start[mover] - start[i]) for i in others) / block if others else 1.0
        target = max(self.ratio_ * max(d0, 1.0), 2.0) * block
        step = self.pp_.key_step * block * 1.1
        half_w, half_d = world.table[0] / 2 - 0.6 * block, world.table[1] / 2 - 0.6 * block
        headings = np.linspace(-math.pi, math.pi, self.n_headings, endpoint=False)
        n_d = len(self.durative_)
        root = _Node(0.0, 0, [start], {}, {}, np.zeros(n_d), np.zeros(n_d), 0.0, float("nan"), 0.0)
        # the first frame gives the initial values of state features
        init = self._codes(np.stack([start, start, start])[None], block)
        for key in self.keys_:
            v = int(_value({n: c[0] for n, c in init.items()}, key, index, 2))
            if v != F.UNDEFINED:
                root.first[key] = v
                root.last[key] = v
        frontier = [root]
        best: _Node | None = None
        seq = 1
        expansions = 0
        while frontier and expansions < self.max_expansions:
            nxt: list[_Node] = []
            for node in (frontier if self.beam else [heapq.heappop(frontier)]):
                expansions += 1
                if len(node.frames) > self.max_steps:
                    continue
                jitter = rng.uniform(-0.5, 0.5) * (2 * math.pi / self.n_headings)
                hs = headings + jitter
                cur = node.frames[-1]
                cands = np.repeat(cur[None], hs.shape[0], axis=0).copy()
                cands[:, mover] = cur[mover] + step * np.stack([np.cos(hs), np.sin(hs)], axis=1)
                ok = (np.abs(cands[:, mover, 0]) <= half_w) & (np.abs(cands[:, mover, 1]) <= half_d)
                for i in others:
                    for s in (0.25, 0.5, 0.75, 1.0):
                        # blocks slide without turning: square footprints are apart when
                        # their centres are a block apart along x or along y
                        mid = cur[mover] + s * (cands[:, mover] - cur[mover])
                        ok &= np.abs(mid - cur[i]).max(axis=1) >= self.clearance * block
                if not ok.any():
                    continue
                cands, hs = cands[ok], hs[ok]
                for cand, h, (first, last, viol, n_obs, unusual) in zip(cands, hs, self._score_new(node, cands, block, index)):
                    if not self._durative_ok(viol, n_obs, final=False):
                        continue
                    turn = 0.0 if math.isnan(node.heading) else abs(math.remainder(h - node.heading, 2 * math.pi))
                    child = _Node(0.0, seq, node.frames + [cand], first, last, viol, n_obs,
                                  node.path + step, h, node.turning + turn, node.unusual + unusual)
                    seq += 1
                    progress = min(child.path / target, 1.0)
                    done = (progress >= 1.0 and self._punctual_ok(first, last)
                            and self._durative_ok(viol, n_obs, final=True))
                    if done:
                        return self._result(child, world, mover, True, "complete", expansions)
                    pending = sum(not self._punctual_ok_one(p, first, last) for p in self.punctual_)
                    child.priority = -(progress - 0.25 * pending / max(len(self.punctual_), 1)
                                       - 0.1 * child.turning / max(len(child.frames), 1)
                                       - 2.0 * float(viol.sum()) / max(float(n_obs.sum()), 1.0)
                                       - 0.3 * child.unusual / max(len(child.frames), 1))
                    if best is None or child.priority < best.priority:
                        best = child
                    if self.beam:
                        nxt.append(child)
                    else:
                        heapq.heappush(frontier, child)
            if self.beam:
                nxt.sort()
                frontier = nxt[: self.beam]
        if best is None:
            return Plan((), start[None], False, "no step keeps the confirmed patterns from the start", expansions)
        return self._result(best, world, mover, False, "no complete plan within the search budget", expansions)

    def _punctual_ok_one(self, p: Pattern, first, last) -> bool:
        saved = self.punctual_
        try:
            self.punctual_ = [p]
            return self._punctual_ok(first, last)
        finally:
            self.punctual_ = saved

    def _result(self, node: _Node, world: World2D, mover: int, ok: bool, reason: str, expansions: int) -> Plan:
        frames = np.asarray(node.frames)
        steps = tuple({"op": "move", "obj": world.objects[mover], "x": float(f[mover, 0]), "y": float(f[mover, 1])}
                      for f in frames[1:])
        return Plan(steps, frames, ok, reason, expansions)
