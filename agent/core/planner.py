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
import operator
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agent.core import features as F
from agent.core.concepts import DYNAMIC_ROLES, Concept, Pattern
from agent.core.patterns import domain_of, learn_params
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
    yaw: np.ndarray | None = None
    """Radians about the vertical axis, shape (n_objects,), or None for all zero."""


@dataclass(frozen=True, slots=True)
class Plan:
    """A sequence of Move steps and the key frames they pass through."""

    steps: tuple[Mapping[str, Any], ...]
    """Steps {"op": "move", "obj", "x", "y"} and {"op": "rotate", "obj", "angle"} in order."""
    frames: np.ndarray
    """Planned key frames, shape (n_frames, n_objects, 2), the first is the start."""
    ok: bool
    """Whether every confirmed pattern holds on the plan and it went far enough."""
    reason: str
    """Why the search stopped."""
    expansions: int = 0
    yaws: np.ndarray | None = None
    """Planned yaw per key frame, shape (n_frames, n_objects)."""


@dataclass(order=True)
class _Node:
    priority: float
    seq: int
    frames: list = field(compare=False)
    yaws: list = field(compare=False)
    first: dict = field(compare=False)
    last: dict = field(compare=False)
    viol: np.ndarray = field(compare=False)
    n_obs: np.ndarray = field(compare=False)
    path: float = field(compare=False)
    heading: float = field(compare=False)
    turning: float = field(compare=False)
    unusual: float = field(compare=False, default=0.0)
    rotations: int = field(compare=False, default=0)
    changes: dict = field(compare=False, default_factory=dict)
    turned: float = field(compare=False, default=0.0)
    """Radians the mover has gone round the nearest block so far (signed)."""


def _keys(patterns: Sequence[Pattern]) -> list[tuple[str, tuple[str, ...]]]:
    return sorted({(p.feature, tuple(p.roles)) for p in patterns})


def _bearing_step(a: np.ndarray, b: np.ndarray, mover: int, near: int) -> float:
    """Signed change of the mover's bearing around `near` from frame a to frame b."""
    if mover == near:
        return 0.0
    ra, rb = a[mover] - a[near], b[mover] - b[near]
    return math.remainder(math.atan2(rb[1], rb[0]) - math.atan2(ra[1], ra[0]), 2 * math.pi)


def _is_square(yaw: float) -> bool:
    """Whether a block's yaw is a whole number of quarter turns (its sides along the axes)."""
    r = math.remainder(float(yaw), math.pi / 2)
    return abs(r) < 1e-6



class Planner:
    """Plans performances of one concept; parameters as given (scikit-learn style)."""

    def __init__(self, concept: Concept, beam: int | None = 24, n_headings: int = 16, max_steps: int = 120,
                 max_expansions: int = 4000, clearance: float = 1.08, min_fraction: float = 1.0):
        self.concept = concept
        self.beam = beam
        self.n_headings = n_headings
        self.max_steps = max_steps
        self.max_expansions = max_expansions
        self.clearance = clearance
        self.min_fraction = min_fraction
        self.min_progress = 0.75
        self.step_scales = (1.0, 0.6)
        """Step lengths in key-frame distances: the shorter one lands in narrow goals."""
        params = concept.params or {}
        self.params_ = learn_params(params.get("features"))
        self.pp_ = Preprocess.from_json(params.get("preprocess"))
        self.durative_ = [p for p in concept.confirmed if p.template in ("always", "step")]
        self.punctual_ = [p for p in concept.confirmed if p.template not in ("always", "step")]
        if any(r in DYNAMIC_ROLES for p in concept.confirmed for r in p.roles):
            raise PlanError("this planner performs two-object concepts; dynamic bindings are planned by plan_sequence")
        self.ratio_ = float((concept.extent or {}).get("path_ratio") or 0.0)
        self.distance_ratio_ = float((concept.extent or {}).get("distance_ratio") or 1.0)
        self.sweep_ = float((concept.extent or {}).get("sweep") or 0.0)
        self.changes_ = self._change_targets()
        self.keys_ = sorted(set(_keys(concept.confirmed)) | set(self.changes_))
        self.usual_ = self._usual_values()
        self._prepare_checks()

    def _change_targets(self) -> dict:
        """How often each qualitative relation between the roles changed in the
        demonstrations (at least once): a performance must change it as often, so
        that it goes as far round, as close or as far past as the teacher did."""
        roles = [r for r in self.concept.roles if r not in DYNAMIC_ROLES]
        out = {}
        nets = (self.concept.extent or {}).get("net") or {}
        # where the teacher confirmed that a relation keeps its value, it is no measure of progress
        fixed = {(p.feature, tuple(p.roles)) for p in self.concept.confirmed
                 if (p.template == "step" and p.op == "=") or (p.template == "always" and p.op == "=")}
        for key, n in ((self.concept.extent or {}).get("changes") or {}).items():
            name, _, args = key.partition("(")
            args = tuple(a for a in args.rstrip(")").split(",") if a)
            feature = F.FEATURES[name] if name in F.FEATURES else None
            if feature is None or feature.undefined_first or feature.arity != 2 or not set(args) <= set(roles):
                continue
            if args != tuple(r for r in roles if r in args):  # one order of each pair
                continue
            if (name, args) in fixed:
                continue
            if feature.ordered:
                # an ordered relation (distance) must move as far, and the same way
                net = float(nets.get(key, 0.0))
                if abs(net) >= 0.5:
                    out[(name, args)] = ("net", net)
            elif n >= 1:
                out[(name, args)] = ("changes", float(n))
        return out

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

    def _codes(self, windows: np.ndarray, block: float, yaw: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Features of candidate windows (n_cand, 3, n_objects, 2) with yaw (n_cand, 3,
        n_objects): the values at index 2 are the candidates'."""
        n_cand, w, n_obj, _ = windows.shape
        flat = F.Track(pos=windows.reshape(n_cand * w, n_obj, 2),
                       yaw=None if yaw is None else yaw.reshape(n_cand * w, n_obj))
        names = sorted({k[0] for k in self.keys_})
        codes = F.compute_all(flat, {n: self.params_.get(n, {}) for n in names}, block_size=block, names=names)
        return {n: c.reshape((n_cand, w) + c.shape[1:]) for n, c in codes.items()}

    @staticmethod
    def _windows(node: _Node, cand: np.ndarray, cand_yaw: np.ndarray | None = None):
        """The three-frame windows (previous, last, candidate) of positions and yaws."""
        k = 2 if len(node.frames) > 1 else 1
        prev, last = np.asarray(node.frames[-k]), np.asarray(node.frames[-1])
        windows = np.stack([np.broadcast_to(prev, cand.shape), np.broadcast_to(last, cand.shape), cand], axis=1)
        if cand_yaw is None:
            return windows, None
        pyaw, lyaw = np.asarray(node.yaws[-k]), np.asarray(node.yaws[-1])
        yaws = np.stack([np.broadcast_to(pyaw, cand_yaw.shape), np.broadcast_to(lyaw, cand_yaw.shape), cand_yaw],
                        axis=1)
        return windows, yaws

    def _score_new(self, node: _Node, cand: np.ndarray, cand_yaw: np.ndarray, block: float, index,
                   codes: Mapping[str, np.ndarray] | None = None):
        """For each candidate frame: new first/last values, violations, observations,
        departures from the usual values, and progress of the changes (None when it
        breaks a confirmed durative pattern in an exact plan)."""
        if codes is None:
            windows, yaws = self._windows(node, cand, cand_yaw)
            codes = self._codes(windows, block, yaws)
        columns = {key: self._column(codes, key, index).astype(int) for key in self.keys_}
        keep = np.ones(cand.shape[0], dtype=bool)
        if self.min_fraction >= 1.0:
            # exact plans: a candidate breaking a durative pattern is out, decided for all at once
            for key, checks in self.checks_.items():
                vs = columns[key]
                defined = vs != F.UNDEFINED
                for _, check in checks:
                    if check[0] == "always":
                        keep &= ~defined | np.isin(vs, list(check[1]))
                    elif key in node.last:
                        keep &= ~defined | check[1](node.last[key], vs)
        values = {key: vs.tolist() for key, vs in columns.items()}
        out = []
        for c in range(cand.shape[0]):
            if not keep[c]:
                out.append(None)
                continue
            first, lastv = dict(node.first), dict(node.last)
            viol, n_obs = list(node.viol), list(node.n_obs)
            for key, vs in values.items():
                v = vs[c]
                if v == F.UNDEFINED:
                    continue
                for i, check in self.checks_.get(key, ()):
                    if check[0] == "always":
                        n_obs[i] += 1
                        viol[i] += v not in check[1]
                    elif key in lastv:
                        n_obs[i] += 1
                        viol[i] += not check[1](lastv[key], v)
                first.setdefault(key, v)
                lastv[key] = v
            unusual = sum(lastv.get(key) != v for key, v in self.usual_.items() if key in lastv)
            changes = dict(node.changes)
            for key in self.changes_:
                if key not in lastv:
                    continue
                # a change counts once the new value has lasted min_run key frames, as the
                # learner's debounce counts them: flickering across a boundary is no progress
                n, held, pending, run = changes.get(key, (0, node.first.get(key, lastv[key]), None, 0))
                v = lastv[key]
                if v == held:
                    pending, run = None, 0
                elif v == pending:
                    run += 1
                else:
                    pending, run = v, 1
                if pending is not None and run >= self.pp_.min_run:
                    n, held, pending, run = n + 1, pending, None, 0
                changes[key] = (n, held, pending, run)
            out.append((first, lastv, viol, n_obs, unusual, changes))
        return out

    @staticmethod
    def _column(codes, key, index) -> np.ndarray:
        name, roles = key
        c = codes[name][:, 2]
        if F.FEATURES[name].arity == 1:
            return c[:, index[roles[0]]]
        return c[:, index[roles[0]], index[roles[1]]]

    def _prepare_checks(self) -> None:
        """Scalar checks per pattern, computed once: domains for value patterns and
        comparison functions for relational ones."""
        ops = {"=": operator.eq, "!=": operator.ne, "<": operator.lt, "<=": operator.le,
               ">": operator.gt, ">=": operator.ge}
        self.checks_ = {}
        for i, p in enumerate(self.durative_):
            key = (p.feature, tuple(p.roles))
            check = ("always", domain_of(F.FEATURES[p.feature], p.op, p.value)) if p.template == "always" \
                else ("step", ops[p.op])
            self.checks_.setdefault(key, []).append((i, check))
        self.punctual_checks_ = []
        for p in self.punctual_:
            key = (p.feature, tuple(p.roles))
            if p.template == "start_end":
                self.punctual_checks_.append((key, "start_end", ops[p.op]))
            else:
                self.punctual_checks_.append((key, p.template, domain_of(F.FEATURES[p.feature], p.op, p.value)))

    def _punctual_failures(self, first, last) -> int:
        """How many punctual patterns do not hold (yet) on a plan with these values."""
        bad = 0
        for key, template, check in self.punctual_checks_:
            if key not in first:
                bad += 1
            elif template == "initial":
                bad += first[key] not in check
            elif template == "final":
                bad += last[key] not in check
            else:
                bad += not check(first[key], last[key])
        return bad

    def _final_gap(self, frame: np.ndarray, index, block: float) -> float:
        """How far (in blocks) the last frame is from satisfying the unsatisfied `final`
        distance patterns: the distance to the admitted qdc interval. It guides the
        search into narrow goals (right next to a block) that a yes/no test cannot."""
        gap = 0.0
        for p in self.punctual_:
            if p.template != "final" or p.feature != "qdc":
                continue
            bounds = F.resolve_params(F.FEATURES["qdc"], self.params_.get("qdc"), 1.0)["bounds"]
            edges = [0.0, *bounds, float("inf")]
            dom = sorted(domain_of(F.FEATURES["qdc"], p.op, p.value))
            lo, hi = edges[dom[0]], edges[dom[-1] + 1]
            a, b = (index[r] for r in p.roles)
            d = float(np.linalg.norm(frame[a] - frame[b])) / block
            gap += max(0.0, lo - d, d - hi)
        return gap

    def _punctual_ok(self, first, last) -> bool:
        return self._punctual_failures(first, last) == 0

    def _durative_ok(self, viol, n_obs, final: bool) -> bool:
        # DESIGN.md section 4: every new frame keeps the confirmed durative patterns; the
        # tolerance of recognition is for noisy observation, a plan is exact (min_fraction 1)
        slack = 0.0
        tol = 1 - self.min_fraction
        return all(v <= tol * max(n, 1) + slack for v, n in zip(viol, n_obs))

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
        start_yaw = np.zeros(len(world.objects)) if world.yaw is None else np.asarray(world.yaw, dtype=float)
        turns = (0.0, 0.3, -0.3) if any(k[0] == "turn" for k in self.keys_) else (0.0,)
        # the block the extent is measured against: the other bound block (the landmark),
        # as in the demonstrations; never an obstacle that happens to be nearer
        bound_others = [index[r] for r in self.concept.roles if r in index and index[r] != mover]
        near = bound_others[0] if bound_others else (
            min(others, key=lambda i: np.linalg.norm(start[mover] - start[i])) if others else mover)
        d0 = float(np.linalg.norm(start[mover] - start[near])) / block if near != mover else 1.0
        target = max(self.ratio_ * max(d0, 1.0), 2.0) * block
        d0_m = d0 * block
        step = self.pp_.key_step * block * 1.1
        half_w, half_d = world.table[0] / 2 - 0.75 * block, world.table[1] / 2 - 0.75 * block
        headings = np.linspace(-math.pi, math.pi, self.n_headings, endpoint=False)
        n_d = len(self.durative_)
        root = _Node(0.0, 0, [start], [start_yaw], {}, {}, [0] * n_d, [0] * n_d, 0.0, float("nan"), 0.0)
        # the first frame gives the initial values of state features
        init = self._codes(np.stack([start, start, start])[None], block, np.stack([start_yaw] * 3)[None])
        for key in self.keys_:
            if F.FEATURES[key[0]].undefined_first:
                continue  # motion needs a previous frame: the start has none
            v = int(self._column(init, key, index)[0])
            if v != F.UNDEFINED:
                root.first[key] = v
                root.last[key] = v
        frontier = [root]
        best: _Node | None = None
        best_valid: tuple[float, _Node] | None = None
        seq = 1
        expansions = 0
        while frontier and expansions < self.max_expansions:
            nxt: list[_Node] = []
            level = []  # (node, cur, cands, cand_yaw, hs, scale, dyaw) of every node expanded now
            for node in (frontier if self.beam else [heapq.heappop(frontier)]):
                expansions += 1
                if len(node.frames) > self.max_steps:
                    continue
                jitter = rng.uniform(-0.5, 0.5) * (2 * math.pi / self.n_headings)
                hs, scale, dyaw = self._moves(headings + jitter, turns)
                cur, cur_yaw = node.frames[-1], node.yaws[-1]
                cands = np.repeat(cur[None], hs.shape[0], axis=0).copy()
                cands[:, mover] = cur[mover] + (step * scale)[:, None] * np.stack([np.cos(hs), np.sin(hs)], axis=1)
                cand_yaw = np.repeat(cur_yaw[None], hs.shape[0], axis=0).copy()
                cand_yaw[:, mover] += dyaw
                ok = (np.abs(cands[:, mover, 0]) <= half_w) & (np.abs(cands[:, mover, 1]) <= half_d)
                # blocks slide: square footprints are apart when their centres are a block
                # apart along x or y; a turned (or turning) square reaches out to half a
                # diagonal, so then the centres keep a diagonal apart
                mover_square = (dyaw == 0) & _is_square(cur_yaw[mover])
                for i in others:
                    square = mover_square & _is_square(cur_yaw[i])
                    need = np.where(square, self.clearance, math.sqrt(2) * self.clearance) * block
                    for s in (0.25, 0.5, 0.75, 1.0):
                        d = cur[mover] + s * (cands[:, mover] - cur[mover]) - cur[i]
                        gap = np.where(square, np.abs(d).max(axis=1), np.sqrt((d * d).sum(axis=1)))
                        ok &= gap >= need
                if ok.any():
                    level.append((node, cur, cands[ok], cand_yaw[ok], hs[ok], scale[ok], dyaw[ok]))
            # one feature computation for the whole level: windows of every candidate
            all_codes = self._codes(np.concatenate([self._windows(n, c)[0] for n, _, c, *_ in level]), block,
                                    np.concatenate([self._windows(n, c, y)[1] for n, _, c, y, *_ in level])) \
                if level else {}
            offset = 0
            for node, cur, cands, cand_yaw, hs, scale, dyaw in level:
                part = {k: v[offset: offset + cands.shape[0]] for k, v in all_codes.items()}
                offset += cands.shape[0]
                scored = self._score_new(node, cands, cand_yaw, block, index, codes=part)
                for cand, cy, h, dy, sc, scores in zip(cands, cand_yaw, hs, dyaw, scale, scored):
                    if scores is None:
                        continue
                    first, last, viol, n_obs, unusual, changes = scores
                    if not self._durative_ok(viol, n_obs, final=False):
                        continue
                    turn = 0.0 if math.isnan(node.heading) else abs(math.remainder(h - node.heading, 2 * math.pi))
                    child = _Node(0.0, seq, node.frames + [cand], node.yaws + [cy], first, last, viol, n_obs,
                                  node.path + step * sc, h, node.turning + turn, node.unusual + unusual,
                                  node.rotations + (dy != 0), changes,
                                  node.turned + _bearing_step(cur, cand, mover, near))
                    seq += 1
                    progress = self._progress(child, target, first, last, changes, d0_m, mover, near)
                    valid = self._punctual_ok(first, last) and self._durative_ok(viol, n_obs, final=True)
                    if valid and progress >= 1.0:
                        return self._result(child, world, mover, True, "complete", expansions)
                    if valid and (best_valid is None or progress > best_valid[0]):
                        best_valid = (progress, child)
                    pending = self._punctual_failures(first, last)
                    gap = self._final_gap(cand, index, block) if pending and progress >= 1.0 else 0.0
                    # end about as far from the other block, relative to the start, as the
                    # demonstrations did (a pass ends as far as it began; a slide toward, nearer)
                    d_now = float(np.linalg.norm(cand[mover] - cand[near])) if mover != near else d0_m
                    off_ratio = abs(math.log(max(d_now, 1e-9) / max(d0_m * self.distance_ratio_, 1e-9)))
                    child.priority = -(progress - 0.25 * pending / max(len(self.punctual_), 1) - 0.2 * gap
                                       - 0.1 * off_ratio - 0.5 * self._overshoot(child)
                                       - 0.1 * child.turning / max(len(child.frames), 1)
                                       - 2.0 * sum(viol) / max(sum(n_obs), 1)
                                       - 0.3 * child.unusual / max(len(child.frames), 1)
                                       - 0.3 * child.rotations / max(len(child.frames), 1))
                    if best is None or child.priority < best.priority:
                        best = child
                    if self.beam:
                        nxt.append(child)
                    else:
                        heapq.heappush(frontier, child)
            if self.beam:
                nxt.sort()
                frontier = nxt[: self.beam]
        if best_valid is not None and best_valid[0] >= self.min_progress:
            # the confirmed patterns hold; the demonstrations went further, but nothing
            # that keeps the patterns could (another block, the table edge, a bound)
            return self._result(best_valid[1], world, mover, True,
                                f"complete, {best_valid[0]:.0%} as long as the demonstrations", expansions)
        if best is None:
            return Plan((), start[None], False, "no step keeps the confirmed patterns from the start", expansions)
        return self._result(best, world, mover, False, "no complete plan within the search budget", expansions)

    def _progress(self, node, target, first, last, changes, d0_m, mover, near) -> float:
        """How far the plan has come, in [0, 1]: as many changes of the qualitative
        relations as the demonstrations showed, as far round the other block and as much
        closer or farther (relative to the start) as they went; the path length only
        when none of these says anything."""
        terms = [self._change_progress(k, how, n, first, last, changes) for k, (how, n) in self.changes_.items()]
        ratio = self.distance_ratio_
        if self.sweep_ > 0.5 and mover != near:
            # as far round the other block as the demonstrations went
            terms.append(abs(node.turned) / self.sweep_)
        if abs(math.log(max(ratio, 1e-6))) > math.log(1.3) and mover != near:
            d = float(np.linalg.norm(node.frames[-1][mover] - node.frames[-1][near]))
            goal = d0_m * ratio
            terms.append(max(0.0, (d0_m - d) / (d0_m - goal)) if goal != d0_m else 1.0)
        if not terms:
            terms.append(node.path / target)
        return min(terms + [1.0])

    def overshoot(self, plan: Plan, world: World2D, binding: Mapping[str, str]) -> float:
        """How much farther round the landmark a plan goes than the demonstrations did
        (0 when it does not): a plan that had to detour round another block."""
        if self.sweep_ <= 0.5 or "theme" not in binding or "landmark" not in binding or plan.frames.shape[0] < 2:
            return 0.0
        mover, near = world.objects.index(binding["theme"]), world.objects.index(binding["landmark"])
        turned = sum(_bearing_step(a, b, mover, near) for a, b in zip(plan.frames[:-1], plan.frames[1:]))
        return max(0.0, abs(turned) / self.sweep_ - 1.2)

    def _overshoot(self, node: _Node) -> float:
        """How much farther round the other block the plan has gone than the
        demonstrations did (in their sweeps, beyond a fifth more); 0 when not past."""
        if self.sweep_ <= 0.5:
            return 0.0
        return max(0.0, abs(node.turned) / self.sweep_ - 1.2)

    @staticmethod
    def _change_progress(key, how, n, first, last, changes) -> float:
        if how == "net":
            if key not in first or key not in last:
                return 0.0
            return max(0.0, (last[key] - first[key]) / n)
        # a change still pending would stand if the plan ended here: the learner keeps a
        # final run of a state feature whatever its length
        count, _, pending, _ = changes.get(key, (0, None, None, 0))
        return (count + (pending is not None)) / n

    def _moves(self, headings: np.ndarray, turns: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Candidate steps: every heading at each step length without turning, and, when
        a pattern is about turning, every other heading at full length with each turn."""
        hs = [np.tile(headings, len(self.step_scales))]
        scale = [np.repeat(np.asarray(self.step_scales), headings.shape[0])]
        dyaw = [np.zeros(headings.shape[0] * len(self.step_scales))]
        for t in turns:
            if t == 0.0:
                continue
            hs.append(headings[::2])
            scale.append(np.ones(headings[::2].shape[0]))
            dyaw.append(np.full(headings[::2].shape[0], t))
        return np.concatenate(hs), np.concatenate(scale), np.concatenate(dyaw)

    def starts(self, world: World2D, binding: Mapping[str, str], n: int = 12) -> list[tuple[float, float]]:
        """Places to put the mover first, when it cannot start where it is: as far from
        the other block as in the demonstrations, nearest bearings first, on the table,
        reachable in a straight line without touching another block."""
        block = world.block_size
        d_blocks = (self.concept.extent or {}).get("start_blocks") or []
        if not d_blocks or "theme" not in binding or "landmark" not in binding:
            return []
        mover, near = world.objects.index(binding["theme"]), world.objects.index(binding["landmark"])
        pos = np.asarray(world.pos, dtype=float)
        d = float(np.median(d_blocks)) * block
        here = math.atan2(*(pos[mover] - pos[near])[::-1])
        half = np.asarray(world.table) / 2 - 0.75 * block
        offsets = sorted((k * 2 * math.pi / n for k in range(n)), key=lambda a: abs(math.remainder(a, 2 * math.pi)))
        out = []
        for off in offsets:
            target = pos[near] + d * np.array([math.cos(here + off), math.sin(here + off)])
            if np.any(np.abs(target) > half):
                continue
            path = pos[mover] + np.linspace(0, 1, 12)[:, None] * (target - pos[mover])
            others = [i for i in range(len(world.objects)) if i != mover]
            if all(np.abs(path - pos[i]).max(axis=1).min() >= self.clearance * block for i in others):
                out.append((float(target[0]), float(target[1])))
        return out

    def clearing(self, world: World2D, binding: Mapping[str, str]) -> list[tuple[str, float, float]]:
        """Moves that take the blocks no role binds out of the action's way: each one
        near the landmark (within the reach of the demonstrations) to the nearest free
        place beyond that reach, by a straight slide that touches nothing. The patterns
        say nothing about these blocks, so moving them first changes nothing learned."""
        block = world.block_size
        if "landmark" not in binding:
            return []
        near = world.objects.index(binding["landmark"])
        bound = {world.objects.index(o) for o in binding.values() if o in world.objects}
        pos = np.asarray(world.pos, dtype=float).copy()
        ext = self.concept.extent or {}
        reach_blocks = max(ext.get("start_blocks") or [3.0]) * max(1.0, float(ext.get("distance_ratio") or 1.0))
        reach = (reach_blocks * 1.3 + 1.5) * block
        half = np.asarray(world.table) / 2 - 0.75 * block
        moves = []
        for i in range(len(world.objects)):
            if i in bound or np.linalg.norm(pos[i] - pos[near]) >= reach:
                continue
            away = pos[i] - pos[near]
            base = math.atan2(away[1], away[0]) if np.linalg.norm(away) > 0 else 0.0
            for off in sorted((k * math.pi / 8 for k in range(16)), key=lambda a: abs(math.remainder(a, 2 * math.pi))):
                for r in (reach + block, reach + 3 * block):
                    target = pos[near] + r * np.array([math.cos(base + off), math.sin(base + off)])
                    if np.any(np.abs(target) > half):
                        continue
                    path = pos[i] + np.linspace(0, 1, 32)[:, None] * (target - pos[i])
                    # a wider berth than the planner's own steps: these slides are long
                    if all(np.abs(path - pos[j]).max(axis=1).min() >= 1.25 * self.clearance * block
                           for j in range(len(world.objects)) if j != i):
                        moves.append((world.objects[i], float(target[0]), float(target[1])))
                        pos[i] = target
                        break
                else:
                    continue
                break
        return moves

    def _result(self, node: _Node, world: World2D, mover: int, ok: bool, reason: str, expansions: int) -> Plan:
        frames, yaws = np.asarray(node.frames), np.asarray(node.yaws)
        obj = world.objects[mover]
        steps: list[dict[str, Any]] = []
        for k in range(1, frames.shape[0]):
            steps.append({"op": "move", "obj": obj, "x": float(frames[k, mover, 0]), "y": float(frames[k, mover, 1])})
            if yaws[k, mover] != yaws[k - 1, mover]:
                steps.append({"op": "rotate", "obj": obj, "angle": float(math.remainder(yaws[k, mover], 2 * math.pi))})
        return Plan(tuple(steps), frames, ok, reason, expansions, yaws)
