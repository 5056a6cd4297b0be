"""Performing a learned two-block concept by search (paper section 3.4, DESIGN.md section 4).

A beam search over slides of the moving block, vectorised over the whole beam. From each
kept state the mover may slide in one of `n_headings` directions by one key-frame distance
(half a block, as the learner's key frames are), a shorter step that lands in narrow goals,
or a straight run of several key steps (so that a far start is crossed in a few levels);
every key frame of a run is scored, so a long slide is judged exactly as the learner would
judge its key frames. It may also turn while it slides: squared up with the block it acts
on (as a person sets blocks side by side), or by the turns the demonstrations showed when a
pattern is about turning.

Every new key frame is scored against the concept with the learner's own features and
thresholds. The confirmed patterns are hard constraints: a durative one (always, step) that
breaks prunes the candidate; the punctual ones (initial, final, start_end) and the extent of
change the demonstrations showed decide when the plan is complete. The preferred patterns
(held on the demonstrations, never asked) are soft: breaking them costs, never prunes.
Blocks are squares at their own yaw: a slide is kept only if the separating-axis gap to every
other block stays open over the whole slide (computed exactly, agent.core.footprint).

Before searching, the start is checked: a start from which the confirmed patterns cannot
hold (a distance the concept says is never reached, a relation that must stay the same and
is not the one it must end in) is not searched from; `starts` proposes places (and yaws)
to begin from that do satisfy them. Nothing here knows a concept's or a feature's name: it
reads patterns, their feature types and the demonstrations' extent only.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agent.core import features as F
from agent.core.concepts import DYNAMIC_ROLES, Concept, Pattern
from agent.core.footprint import slide_gap, square_gap, squared_with, turn_gap
from agent.core.patterns import compare, domain_of, learn_params, turn_dependent
from agent.core.preprocess import Preprocess

NONE = -9
"""No value seen yet (features use F.UNDEFINED = -1 for a value that does not exist)."""

READING_TURN = math.radians(8.0)
"""How far (radians) a slide may be read turned: where the learner's key frames fall on what is
executed is not where the plan put its corners, and a short slide is read together with the next.
A confirmed start_end pattern that asks for a change (the mover heads another way at the end)
must hold however the first and the last slides are read, as one and turned within this: the
change must be clear. One that asks for the same value, or a value, is judged on the slides as
planned (its first or last two key frames, as before): a turn of even 3 degrees over a key step
takes a block nearer or farther by more than the motion relations' threshold, and reading two
slides as one made plans for "keeps doing the same at the end as at the start" fragile that
executed well (bench/perform.py around, tuning demos 2 and 3)."""
MONOTONE_SLACK = 0.1
"""Blocks a distance confirmed never to shrink (or grow) may still go back on the plan: what a
key frame's corner or a slide's heading costs, well under what a person sees as coming back.
A preferred one the demonstrations kept as a distance (Planner._soft_monotone) costs, as broken,
at each key frame that goes back by more."""
EDGE_MARGIN = 0.1
"""Blocks a plan's end may be off once executed and tracked: a state relation a confirmed
start_end pattern compares (ends on another side, on the same side) must read the same at
every pose this far from the end."""
END_SLACK = 0.25
"""How far (in start distances) a complete plan may end from where the demonstrations ended,
seen from where they began, before that departs from them as a broken preference does. At 0.5 a
pass from a start beside the landmark ended a quarter of the way short of the demonstration's
shape and was no pass (bench/perform.py past, tuning seed 1004)."""
ALONG_SLACK = 0.05
"""How far (as a fraction of the way) a complete plan that goes part of the way round the landmark
(Planner._end_side) comes abeam of it elsewhere than the demonstrations did, to depart from them as
much as by a broken preference (less costs less). Held only to end within END_SLACK of where they
ended, a pass shown by the typed '8 blocks to the right' (abeam at 0.75 of its way) ended abeam
at 0.81-0.94 of a shorter, straighter way (bench/typed.py past): by the landmark but hardly beyond
it, where every real recording of a pass is abeam at 0.30-0.60 of its way."""
MAX_REFUSED = 4
"""Complete plans Planner.plan's `accept` may refuse before the search returns the best of them
(and it is asked twice as many times at most: each asking costs a reading of the plan)."""
_READINGS = 5
"""Readings per slide (_take_readings): with the key frame before left out (the two slides as
one), then each slide and those two turned either way."""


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

    @property
    def yaws(self) -> np.ndarray:
        return np.zeros(len(self.objects)) if self.yaw is None else np.asarray(self.yaw, dtype=float)

    def moved(self, obj: str, x: float, y: float, yaw: float | None = None) -> "World2D":
        """The same world with one block put elsewhere (and turned)."""
        i = self.objects.index(obj)
        pos = np.array(self.pos, dtype=float)
        pos[i] = (x, y)
        yaws = self.yaws.copy()
        if yaw is not None:
            yaws[i] = yaw
        return World2D(self.objects, pos, self.block_size, self.table, yaws)


@dataclass(frozen=True, slots=True)
class Plan:
    """A sequence of Move (and Rotate) steps and the key frames they pass through."""

    steps: tuple[Mapping[str, Any], ...]
    """Steps {"op": "move", "obj", "x", "y"} and {"op": "rotate", "obj", "angle"} in order."""
    frames: np.ndarray
    """Planned frames after each step, shape (n_frames, n_objects, 2), the first is the start."""
    ok: bool
    """Whether every confirmed pattern holds on the plan and it went far enough."""
    reason: str
    """Why the search stopped: "complete", "start" (the confirmed patterns cannot hold from
    this start), "blocked" (no slide keeps them), "time" or "steps" (the search ran out)."""
    expansions: int = 0
    """Candidate key frames scored."""
    yaws: np.ndarray | None = None
    """Planned yaw per frame, shape (n_frames, n_objects)."""
    failed: tuple[Pattern, ...] = ()
    """The confirmed patterns the best plan found breaks or does not reach (none when ok)."""
    progress: float = 0.0
    """How much of the demonstrations' extent the plan covers, in [0, 1]."""
    soft_cost: float = 0.0
    """How much the plan departs from the preferred patterns (0: keeps them all)."""
    short: bool = False
    """Whether the best plan keeps the patterns but does not go as far as the demonstrations."""
    fragile: bool = False
    """Whether a confirmed change of motion between start and end (start_end, not `=`) holds on
    the plan only as it is read exactly (a first or last slide read a little turned, or two read
    as one, breaks it): no plan without that was found, and what is executed may not keep it."""


class Budget:
    """How long a search may take: CPU seconds of the searching thread (what the search costs,
    the same on a busy machine as on a quiet one, so that what is found does not depend on the
    load), capped by wall-clock seconds (how long a person waits)."""

    def __init__(self, cpu_s: float, wall_s: float | None = None):
        self.cpu_s = float(cpu_s)
        self.wall_s = float(3 * cpu_s if wall_s is None else wall_s)
        self.cpu0 = time.thread_time()
        self.wall0 = time.perf_counter()

    def cpu_used(self) -> float:
        return time.thread_time() - self.cpu0

    def wall_used(self) -> float:
        return time.perf_counter() - self.wall0

    def left(self) -> float:
        """Seconds left on the tighter of the two clocks."""
        return min(self.cpu_s - self.cpu_used(), self.wall_s - self.wall_used())

    def over(self) -> bool:
        return self.left() <= 0

    def part(self, fraction: float, least: float = 0.05) -> "Budget":
        """A budget of `fraction` of what is left on both clocks (at least `least` seconds)."""
        cpu = max(self.cpu_s - self.cpu_used(), 0.0)
        wall = max(self.wall_s - self.wall_used(), 0.0)
        return Budget(min(max(cpu * fraction, least), cpu), min(max(wall * fraction, least), wall))


# -- reachability over one feature's alphabet --------------------------------------------------

_OPS = ("=", "!=", "<", "<=", ">", ">=")


def _op(op: str, a, b):
    return compare(op, np.asarray(a), np.asarray(b))


def _key(p: Pattern) -> tuple[str, tuple[str, ...]]:
    return (p.feature, tuple(p.roles))


class _Checks:
    """The patterns of one kind (hard or soft) as vectorised checks over key indices."""

    def __init__(self, patterns: Sequence[Pattern], index: Mapping[tuple, int]):
        self.patterns = tuple(patterns)
        self.durative: list[tuple[int, str, Any]] = []
        self.punctual: list[tuple[int, str, Any]] = []
        self.dur_patterns: list[Pattern] = []
        self.punct_patterns: list[Pattern] = []
        self.motion: list[bool] = []
        """Per punctual pattern, whether it is on a relation of motion (one that needs a previous
        frame): the learner smooths such a series at its ends too (a value seen at one key frame
        only is noise)."""
        self.asks_change: list[bool] = []
        """Per punctual pattern, whether it asks for a change of motion between the start and the
        end (start_end on a motion relation, not `=`): it must hold however the first and the last
        slides are read (punctual_fail's startv/endv, Planner._take_readings)."""
        for p in patterns:
            feature = F.FEATURES[p.feature]
            k = index[_key(p)]
            if p.template in ("always", "initial", "final"):
                mask = np.zeros(len(feature.alphabet), dtype=bool)
                mask[list(domain_of(feature, p.op, p.value))] = True
                entry = (k, p.template, mask)
            else:
                entry = (k, p.template, p.op)
            if p.template in ("always", "step"):
                self.durative.append(entry)
                self.dur_patterns.append(p)
            else:
                self.punctual.append(entry)
                self.punct_patterns.append(p)
                self.motion.append(bool(feature.undefined_first))
                self.asks_change.append(bool(feature.undefined_first) and p.template == "start_end" and p.op != "=")

    def update(self, values, first, last, viol, obs):
        """Count observations and violations of the durative patterns for new key-frame values
        (before first/last take them in)."""
        for i, (k, kind, x) in enumerate(self.durative):
            v = values[:, k]
            d = v >= 0
            if kind == "always":
                ok = x[np.clip(v, 0, None)]
                obs[:, i] += d
                viol[:, i] += d & ~ok
            else:
                has = d & (last[:, k] >= 0)
                ok = _op(x, last[:, k], v)
                obs[:, i] += has
                viol[:, i] += has & ~ok

    def punctual_fail(self, first, last, second=None, before=None, startv=None, endv=None) -> np.ndarray:
        """Per row and punctual pattern, whether it does not hold (yet): shape (n, n_punctual).
        With `second` and `before` (the values at the second and the next-to-last key frame), a
        pattern on motion must hold whichever of the first two values the learner reads as the
        first, and whichever of the last two as the last (it smooths away a value that lasts
        one key frame, and where the samples fall decides whether one does). With `startv` and
        `endv` (n, K, V: the first and the last two slides read turned a little either way, and
        read with the key frame between them left out), it must hold however the learner reads
        them: where its key frames fall on what is really executed is not where the plan put its
        corners, and an executed slide does not head exactly where it was aimed."""
        out = np.zeros((first.shape[0], len(self.punctual)), dtype=bool)
        for i, (k, kind, x) in enumerate(self.punctual):
            fs, ls = [first[:, k]], [last[:, k]]
            if second is not None and self.motion[i]:
                fs.append(np.where(second[:, k] == NONE, first[:, k], second[:, k]))
                ls.append(np.where(before[:, k] == NONE, last[:, k], before[:, k]))
                if startv is not None and self.asks_change[i]:
                    # a change asked for must be clear however the first and last slides are read
                    fs.extend(np.where(startv[:, k, j] == NONE, first[:, k], startv[:, k, j])
                              for j in range(startv.shape[2]))
                    ls.extend(np.where(endv[:, k, j] == NONE, last[:, k], endv[:, k, j])
                              for j in range(endv.shape[2]))
            # every reading of the first against every reading of the last, at once
            f, l_ = np.stack(fs), np.stack(ls)
            if kind == "initial":
                holds = ((f >= 0) & x[np.clip(f, 0, None)]).all(axis=0)
            elif kind == "final":
                holds = ((l_ >= 0) & x[np.clip(l_, 0, None)]).all(axis=0)
            else:
                holds = (f >= 0).all(axis=0) & (l_ >= 0).all(axis=0) & _op(x, f[:, None], l_[None]).all(axis=(0, 1))
            out[:, i] = ~holds
        return out


def reachable(feature: F.FeatureType, start: int, patterns: Sequence[Pattern]) -> set[int]:
    """The values a series of `feature` starting at `start` can end in while keeping the
    given patterns on it (always: every value in the domain; step: every change allowed by
    the operator): empty when the start itself breaks them."""
    n = len(feature.alphabet)
    allowed = np.ones(n, dtype=bool)
    steps = []
    for p in patterns:
        if p.template == "always":
            mask = np.zeros(n, dtype=bool)
            mask[list(domain_of(feature, p.op, p.value))] = True
            allowed &= mask
        elif p.template == "step":
            steps.append(p.op)
    if not allowed[start]:
        return set()
    seen, todo = {start}, [start]
    while todo:
        v = todo.pop()
        for w in range(n):
            if w not in seen and allowed[w] and all(bool(_op(op, v, w)) for op in steps):
                seen.add(w)
                todo.append(w)
    return seen


def start_breaks(feature: F.FeatureType, start: int, patterns: Sequence[Pattern]) -> list[Pattern]:
    """The patterns (on one feature and binding) that cannot hold on a plan whose series
    starts at `start`: the start breaks an always or initial pattern, or no value it can
    reach satisfies a final or start_end one."""
    ends = reachable(feature, start, patterns)
    bad = [p for p in patterns if p.template in ("always", "step")] if not ends else []
    for p in patterns:
        if p.template in ("initial", "final"):
            dom = domain_of(feature, p.op, p.value)
            if (p.template == "initial" and start not in dom) or (p.template == "final" and not ends & dom):
                bad.append(p)
        elif p.template == "start_end" and not any(bool(_op(p.op, start, e)) for e in ends):
            bad.append(p)
    finals = [p for p in patterns if p.template == "final"]
    if ends and finals and not bad:
        # the final patterns together, with start_end ones, on one end value
        doms = set(ends)
        for p in finals:
            doms &= domain_of(feature, p.op, p.value)
        doms = {e for e in doms if all(bool(_op(p.op, start, e)) for p in patterns if p.template == "start_end")}
        if not doms:
            bad.extend(finals)
    return bad


def ends_from(feature: F.FeatureType, start: int, patterns: Sequence[Pattern]) -> set[int]:
    """The values a series of `feature` from `start` can end in keeping the given patterns: what it
    can reach (reachable) that every final and start_end pattern allows."""
    ends = reachable(feature, start, patterns)
    for p in patterns:
        if p.template == "final":
            ends &= set(domain_of(feature, p.op, p.value))
        elif p.template == "start_end":
            ends = {e for e in ends if bool(_op(p.op, start, e))}
    return ends


def possible(feature: F.FeatureType, patterns: Sequence[Pattern]) -> bool:
    """Whether some series of `feature` keeps all the given patterns (on one feature and
    binding) together: from some start value, an end value it can reach that every final and
    start_end pattern allows at once."""
    n = len(feature.alphabet)
    for start in range(n):
        if any(p.template == "initial" and start not in domain_of(feature, p.op, p.value) for p in patterns):
            continue
        if ends_from(feature, start, patterns):
            return True
    return False


def contradicted(soft: Sequence[Pattern], hard: Sequence[Pattern]) -> list[Pattern]:
    """The preferences that cannot hold together with the confirmed patterns from any start:
    with the confirmed ones on the same feature and binding possible, the preference added
    makes them impossible (a step 'keeps its value' beside a confirmed 'ends with another
    value': the demonstration kept it on most of its key frames, not on all). Worked out from
    the operators and domains alone, nothing per feature."""
    by_key: dict = {}
    for p in hard:
        by_key.setdefault(_key(p), []).append(p)
    out = []
    for p in soft:
        same = by_key.get(_key(p))
        if not same:
            continue
        feature = F.FEATURES[p.feature]
        if possible(feature, same) and not possible(feature, same + [p]):
            out.append(p)
    return out


# -- the planner -----------------------------------------------------------------------------------

@dataclass
class _Beam:
    """Search states, one row each (numpy arrays of equal first length)."""

    pos: np.ndarray        # (n, 2) mover position
    yaw: np.ndarray        # (n,) mover yaw
    prev_pos: np.ndarray   # (n, 2) the key frame before (the mover's position)
    first: np.ndarray      # (n, K) first defined value per key, NONE if none yet
    last: np.ndarray       # (n, K)
    second: np.ndarray     # (n, K) the second defined value per key
    before: np.ndarray     # (n, K) the defined value before the last
    startv: np.ndarray     # (n, K, 2V) motion values of the first two slides as they may be read
    endv: np.ndarray       # (n, K, 2V) and of the last two (the latest first)
    hviol: np.ndarray      # (n, Dh)
    hobs: np.ndarray
    sviol: np.ndarray      # (n, Ds)
    sobs: np.ndarray
    cnt: np.ndarray        # (n, C) lasting changes so far
    held: np.ndarray
    pending: np.ndarray
    run: np.ndarray
    path: np.ndarray       # (n,) metres slid
    heading: np.ndarray    # (n,) heading of the last slide (nan at the start)
    turning: np.ndarray    # (n,) radians of heading change so far
    rotations: np.ndarray  # (n,) turns made
    turned: np.ndarray     # (n,) signed radians round the landmark
    unusual: np.ndarray    # (n,) key frames off the usual value of a kept relation
    depth: np.ndarray      # (n,) key frames so far
    hid: np.ndarray        # (n,) history id of the last committed step
    extreme: np.ndarray    # (n, M) farthest (or nearest) so far, per never-nearer (-farther) pattern
    # read as a distance (Planner.orders_: the confirmed ones, then the preferred ones)

    def take(self, idx) -> "_Beam":
        return _Beam(**{k: v[idx] for k, v in self.__dict__.items()})

    @staticmethod
    def concat(parts: Sequence["_Beam"]) -> "_Beam":
        return _Beam(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in parts[0].__dict__})

    def __len__(self) -> int:
        return int(self.pos.shape[0])


@dataclass
class _Context:
    """One plan() call: the scene, the bound indices, and what the search measures against."""

    world: World2D
    mover: int
    near: int
    others: list[int]
    block: float
    step: float
    d0: float
    target_path: float
    half: np.ndarray
    start: np.ndarray
    start_yaw: np.ndarray
    index: Mapping[str, int]
    bound: list[int]
    goal_d: float = 0.0
    """The distance (metres) from the landmark to end at: the demonstrations' ratio to the start,
    no nearer than touching and no farther than the table allows."""
    cramped: bool = False
    """The table leaves less than half the way farther the demonstrations went from a start like
    this one (goal_d is what it leaves): a complete plan from here is short of them."""
    net: np.ndarray | None = None
    """Per change target, the net change of an ordered relation to reach from this start (as
    the demonstrations' but no more than its alphabet allows from the start value)."""
    history: list = field(default_factory=list)
    soft_dead: np.ndarray | None = None
    """Per preferred punctual pattern, whether no plan from this start can keep it (with the
    confirmed patterns on its relation): it costs every plan alike, so it is left out."""
    soft_dead_dur: np.ndarray | None = None
    """The same per preferred durative pattern (a 'keeps its distance' that the confirmed 'ends
    nearer' rules out from this start: no plan keeps it, and keeping it as long as possible is
    no reason to stay away from where the action must go)."""
    dead_dur_off: bool = False
    """Whether soft_dead_dur no longer steers the search: set when it stalls before any plan is
    complete (Planner.plan)."""


class Planner:
    """Plans performances of one two-block concept; parameters as given (scikit-learn style)."""

    def __init__(self, concept: Concept, beam: int = 24, n_headings: int = 16, max_levels: int = 160,
                 max_run: int | None = None, clearance: float = 0.05, time_budget_s: float = 2.0):
        self.concept = concept
        self.beam = beam
        self.n_headings = n_headings
        self.max_levels = max_levels
        self.clearance = clearance
        """Least gap kept between the sliding block and any other, in block sizes."""
        self.time_budget_s = time_budget_s
        """CPU seconds a plan() call searches when it is given no budget."""
        self.min_progress = 0.75
        self.patience = 8
        """Levels without getting nearer to done before the search gives up."""
        self.polish = 6
        """Levels searched on after a complete plan that breaks a preferred pattern, at most."""
        self.polish_patience = 3
        """Levels searched on after the last that lowered what the best complete plan breaks of
        the preferred patterns (polishing that no longer pays stops)."""
        self.short_scale = 0.6
        params = concept.params or {}
        self.params_ = learn_params(params.get("features"))
        self.pp_ = Preprocess.from_json(params.get("preprocess"))
        self.step_blocks_ = self.pp_.key_step * 1.1
        # a straight run shorter than the learner's interpolated-gap length (preprocess.max_gap)
        longest = max(self.pp_.max_gap - 0.5, self.step_blocks_)
        self.max_run = max_run if max_run is not None else max(1, int(longest // self.step_blocks_))
        hard = tuple(concept.confirmed)
        soft = tuple(p for p in (getattr(concept, "preferred", ()) or ()) if p not in set(hard))
        self.contradicted_ = tuple(contradicted(soft, hard))
        """Preferences the confirmed patterns rule out from every start: they do not steer."""
        soft = tuple(p for p in soft if p not in set(self.contradicted_))
        said = {(p.template, _key(p)) for p in hard + soft}
        soft = soft + tuple(p for p in self._end_values(hard) if (p.template, _key(p)) not in said)
        if any(r in DYNAMIC_ROLES for p in hard + soft for r in p.roles):
            raise PlanError("this planner performs two-object concepts; dynamic bindings are planned by plan_sequence")
        self.hard_, self.soft_ = hard, soft
        ext = concept.extent or {}
        self.ratio_ = float(ext.get("path_ratio") or 0.0)
        self.distance_ratio_ = float(ext.get("distance_ratio") or 1.0)
        self.sweep_ = float(ext.get("sweep") or 0.0)
        self.start_blocks_ = [float(d) for d in (ext.get("start_blocks") or [])]
        self.framed_starts_ = self._framed_starts()
        """Where the demonstrations began in the frame of two grounds (_framed_starts), or ()."""
        self.path_blocks_ = float(ext.get("path_blocks") or 0.0)
        self.distance_goal_ = self._distance_goal()
        """Whether getting nearer to (or farther from) the landmark measures the action (_distance_goal)."""
        self.changes_ = self._change_targets()
        keys = {_key(p) for p in hard + soft} | set(self.changes_)
        self.keys_ = sorted(keys)
        self.kindex_ = {k: i for i, k in enumerate(self.keys_)}
        self.hardc_ = _Checks(hard, self.kindex_)
        self.softc_ = _Checks(soft, self.kindex_)
        self.change_keys_ = [self.kindex_[k] for k in self.changes_]
        self.confirmed_keys_ = {_key(p) for p in hard}
        self.usual_ = self._usual_values()
        self.end_ = self._end_target()
        self.shown_ends_ = self._shown_ends()
        self.mover_role_ = self._mover_role()
        self.round_ = self._goes_round()
        self.turns_ = (0.3, -0.3) if self._turn_sensitive() else ()
        self.names_ = sorted({k[0] for k in self.keys_})
        self.fparams_ = {n: self.params_.get(n, {}) for n in self.names_}
        self.changes_asked_ = np.array(self.hardc_.asks_change, dtype=bool)
        self.monotone_ = self._monotone()
        self.soft_monotone_ = self._soft_monotone()
        self.orders_ = [roles for roles, _, _ in self.monotone_] + [roles for roles, _, _ in self.soft_monotone_]
        """The pairs whose distance the search follows as a distance (_Beam.extreme), not only by
        its classes: the confirmed never-nearer (-farther) patterns, then the preferred ones."""
        self.chord_names_ = sorted({self.keys_[k][0] for (k, _, _), asks in zip(self.hardc_.punctual, self.changes_asked_)
                                    if asks})
        """Motion features of confirmed start_end patterns that ask for a change: their first and
        last slides are also read as the learner may read them once executed (_take_readings)."""
        self.edge_keys_ = sorted({k for (k, kind, op), p in zip(self.hardc_.punctual, self.hardc_.punct_patterns)
                                  if kind == "start_end" and not F.FEATURES[p.feature].undefined_first})
        """State relations of confirmed start_end patterns (ends on another side, or on the same
        side): a plan must not end on the edge of the value it ends in (_on_edge), or a hair's
        breadth of execution decides the pattern."""
        self.breaks_: dict = {}

    # -- what the demonstrations showed -----------------------------------------------------------

    def _distance_goal(self) -> bool:
        """Whether the demonstrations' way went into getting nearer or farther: their distance to
        the landmark changed more than 1.3 times, or by at least a block and by more than half the
        way they slid. A typed 'away' of 3 blocks straight out from 8.5 blocks off gains 2.3 blocks
        (a ratio of 1.27): performed from 4.5 blocks off without a distance to reach, it gained 1.4."""
        ratio = self.distance_ratio_
        if abs(math.log(max(ratio, 1e-6))) > math.log(1.3):
            return True
        if not self.start_blocks_ or self.path_blocks_ <= 0:
            return False
        change = abs(float(np.median(self.start_blocks_)) * (ratio - 1.0))
        return change >= 1.0 and change > 0.5 * self.path_blocks_

    def _end_values(self, hard: Sequence[Pattern]) -> list[Pattern]:
        """Preferences for the values a confirmed start_end pattern compares: what the
        demonstrations began and ended with (a person who confirmed "doing the same at the end as
        at the start" showed which), when every demonstration agrees and the relation does not
        depend on which way the table is turned (a probe: a track and the same track turned give
        the same values). A state relation's start is where the scene puts the mover, so only
        its end is preferred; a relation of motion is preferred at both ends. Where a pattern
        already says how the relation begins or ends, it is not added."""
        from agent.core.concepts import Demonstration
        from agent.core.patterns import demo_series, holds

        keys = sorted({_key(p) for p in hard if p.template == "start_end"})
        if not keys or not self.concept.demos:
            return []
        roles = tuple(r for r in self.concept.roles if r not in DYNAMIC_ROLES)
        series = []
        for doc in self.concept.demos:
            try:
                series.append(demo_series(Demonstration.from_json(doc), roles, params=self.params_, pp=self.pp_))
            except ValueError:
                continue
        out = []
        for key in keys:
            feature = F.FEATURES[key[0]]
            if turn_dependent(key[0]):
                continue
            for template in (("initial", "final") if feature.undefined_first else ("final",)):
                seen = set()
                for ds in series:
                    sv = ds.series.get(key)
                    d = [] if sv is None else sv[sv != F.UNDEFINED]
                    if len(d):
                        seen.add(int(d[0] if template == "initial" else d[-1]))
                if len(seen) == 1:
                    p = Pattern(template, key[0], key[1], "=", feature.alphabet[seen.pop()])
                    if all(holds(p, ds.series[key])[0] == 1.0 for ds in series if key in ds.series):
                        out.append(p)
        return out

    def _change_targets(self) -> dict:
        """How often each qualitative relation between the roles changed in the demonstrations
        (at least once): a performance must change it as often, so that it goes as far round,
        as close or as far past as the teacher did. A relation a pattern says keeps its value
        (confirmed or preferred) is no measure of progress."""
        roles = [r for r in self.concept.roles if r not in DYNAMIC_ROLES]
        out = {}
        ext = self.concept.extent or {}
        nets = ext.get("net") or {}
        fixed = self._kept_keys()
        for key, n in (ext.get("changes") or {}).items():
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
                net = float(nets.get(key, 0.0))
                if abs(net) >= 0.5:
                    out[(name, args)] = ("net", net)
            elif n >= 1:
                out[(name, args)] = ("changes", float(n))
        return out

    def _monotone(self) -> list[tuple[tuple[str, ...], float, Pattern]]:
        """The confirmed step patterns that order a distance relation ('never nearer', 'never
        farther'): (roles, sign: +1 the distance may not shrink, -1 may not grow). A person who
        confirmed that the block never comes nearer meant it of the distance, not of its class:
        within a class it may not come back by more than MONOTONE_SLACK blocks either
        (comes_back checks the same of what was executed)."""
        out = []
        for p in self.hard_:
            feature = F.FEATURES[p.feature]
            if p.template != "step" or p.op not in ("<=", "<", ">=", ">") or not feature.ordered \
                    or "bounds" not in feature.defaults or len(set(p.roles)) != 2:
                continue
            # the step's operator holds between each value and the next (_Checks.update: op(last, now))
            out.append((tuple(p.roles), 1.0 if p.op in ("<=", "<") else -1.0, p))
        return out

    def _soft_monotone(self) -> list[tuple[tuple[str, ...], float, int]]:
        """The preferred step patterns that order a distance and that the demonstrations kept as
        a distance, not only by its classes: (roles, sign as in _monotone, index among the soft
        durative checks). Kept as a distance: on every demonstration's key frames it never went
        back by more than a key step (what a key frame resolves; a hand's wobble), and the
        demonstrations changed it that way as part of the action (distance_goal_, as the progress
        measure counts it). A plan that goes back by more than
        MONOTONE_SLACK breaks it then, as if its class had gone back: a plan that wobbles out
        and in again within a class departs from the demonstrations, though no class shows it."""
        from agent.core.concepts import Demonstration
        from agent.core.preprocess import preprocess

        if not self.distance_goal_ or not self.concept.demos:
            return []
        orders = []
        for i, p in enumerate(self.softc_.dur_patterns):
            feature = F.FEATURES[p.feature]
            if p.template != "step" or p.op not in ("<=", "<", ">=", ">") or not feature.ordered \
                    or "bounds" not in feature.defaults or len(set(p.roles)) != 2:
                continue
            sign = 1.0 if p.op in ("<=", "<") else -1.0
            if sign * math.log(max(self.distance_ratio_, 1e-6)) > 0:  # else the demonstrations went the other way
                orders.append((i, p, sign))
        if not orders:
            return []
        seen = []
        for doc in self.concept.demos:
            try:
                seen.append(preprocess(Demonstration.from_json(doc), self.pp_))
            except ValueError:
                continue
        if not seen:
            return []
        out = []
        for i, p, sign in orders:
            kept = True
            for demo in seen:
                try:
                    a, c = (demo.index(demo.binding[r]) for r in p.roles)
                except (KeyError, ValueError):
                    kept = False
                    break
                d = sign * np.linalg.norm(demo.pos[:, a] - demo.pos[:, c], axis=1) / demo.block_size
                if float(np.max(np.maximum.accumulate(d) - d)) > self.pp_.key_step:
                    kept = False
                    break
            if kept:
                out.append((tuple(p.roles), sign, i))
        return out

    def comes_back(self, pos: np.ndarray, objects: Sequence[str], binding: Mapping[str, str],
                   slack_blocks: float, block: float) -> list[Pattern]:
        """The confirmed never-nearer (never-farther) patterns whose distance, over positions `pos`
        (T, objects, 2: an executed trajectory), goes back by more than `slack_blocks`."""
        out = []
        for roles, sign, p in self.monotone_:
            if any(binding.get(r) not in objects for r in roles):
                continue
            a, c = (list(objects).index(binding[r]) for r in roles)
            d = sign * np.linalg.norm(pos[:, a] - pos[:, c], axis=1)
            if float(np.max(np.maximum.accumulate(d) - d)) > slack_blocks * block:
                out.append(p)
        return out

    def _distances(self, ctx: _Context, pos: np.ndarray) -> np.ndarray:
        """(n, M) distances (metres) of the pairs of self.orders_ with the mover at `pos` (n, 2)."""
        out = np.zeros((pos.shape[0], len(self.orders_)))
        for m, roles in enumerate(self.orders_):
            a, c = (ctx.index.get(r) for r in roles)
            if a is None or c is None:
                continue
            pa = pos if a == ctx.mover else np.broadcast_to(ctx.start[a], pos.shape)
            pc = pos if c == ctx.mover else np.broadcast_to(ctx.start[c], pos.shape)
            out[:, m] = np.linalg.norm(pa - pc, axis=1)
        return out

    def _mover_role(self) -> str:
        """The role whose block the demonstrations moved (the longest way); the other bound
        blocks stand still while it is performed."""
        from agent.core.concepts import Demonstration

        roles = [r for r in self.concept.roles if r not in DYNAMIC_ROLES]
        if not roles:
            raise PlanError("the concept has no roles to perform with")
        from agent.core.preprocess import preprocess

        paths = dict.fromkeys(roles, 0.0)
        for doc in self.concept.demos:
            try:
                demo = Demonstration.from_json(doc)
                seen = preprocess(demo, self.pp_)  # tracking jitter and glitches are no motion
            except ValueError:
                continue
            for r in roles:
                if r in seen.binding:
                    track = seen.pos[:, seen.index(seen.binding[r])]
                    paths[r] += float(np.linalg.norm(np.diff(track, axis=0), axis=1).sum()) / seen.block_size
        return max(roles, key=lambda r: (paths[r], -roles.index(r)))

    def _turn_sensitive(self) -> bool:
        """Whether a relation the patterns are about changes when a block turns as it slides (a
        probe: the same slide with and without turning): then the plan may turn too."""
        names = sorted({k[0] for k in self.keys_})
        if not names:
            return False
        pos = np.zeros((4, 2, 2))
        pos[:, 0, 0] = np.arange(4) * 0.5
        pos[:, 1] = (3.0, 1.0)
        still = np.zeros((4, 2))
        turning = still.copy()
        turning[:, 0] = np.arange(4) * 0.3
        params = {n: self.params_.get(n, {}) for n in names}
        a = F.compute_all(F.Track(pos=pos, yaw=still), params, block_size=1.0, names=names)
        b = F.compute_all(F.Track(pos=pos, yaw=turning), params, block_size=1.0, names=names)
        return any(not np.array_equal(a[n], b[n]) for n in names)

    def _goes_round(self) -> bool:
        """Whether the confirmed patterns ask the mover to go round the landmark: one of them says
        that a relation which changes as a block goes round another (a probe: a circle round it)
        ends otherwise than it began, or the demonstrations went more than half-way round (a full
        circle ends where it began; no detour of the hand goes that far). Then how far round they
        went (extent.sweep) measures the action; else going round is no part of it."""
        if self.sweep_ > math.pi:
            return True
        n = 16
        ang = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        pos = np.zeros((n, 2, 2))
        pos[:, 0] = 2.5 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        asks = [p for p in self.hard_ if p.template == "start_end" and p.op in ("!=", "<", ">")
                and F.FEATURES[p.feature].arity == 2]
        names = sorted({p.feature for p in asks})
        if not names:
            return False
        codes = F.compute_all(F.Track(pos=pos, yaw=np.zeros((n, 2))), {m: self.params_.get(m, {}) for m in names},
                              block_size=1.0, names=names)
        for p in asks:
            c = codes[p.feature]
            values = {int(v) for v in np.concatenate([c[:, 0, 1], c[:, 1, 0]]) if v >= 0}
            if len(values) > 1:
                return True
        return False

    def _kept_keys(self) -> set:
        """The relations the patterns (confirmed or preferred) say keep their value from start to
        end: from every start value, the patterns on it reach that value only, or a start_end
        pattern says the end equals the start."""
        by_key: dict = {}
        for p in self.hard_ + self.soft_:
            by_key.setdefault(_key(p), []).append(p)
        out = set()
        for key, ps in by_key.items():
            feature = F.FEATURES[key[0]]
            if any(p.template == "start_end" and p.op == "=" for p in ps):
                out.add(key)
            elif all(reachable(feature, v, ps) <= {v} for v in range(len(feature.alphabet))):
                out.add(key)
        return out

    def _end_target(self) -> np.ndarray | None:
        """Where the demonstrations ended, seen from where they began: the mover's end in the
        frame of its start with x towards the landmark, in units of the start distance (x, and
        |y| as passing left or right is alike); the median over the demonstrations. When they went
        round the landmark (extent.sweep, _end_side), y is signed: positive on the side they went
        round by, as a plan's is read against the way it goes round."""
        from agent.core.concepts import Demonstration

        roles = [r for r in self.concept.roles if r not in DYNAMIC_ROLES]
        if len(roles) < 2 or not self.concept.demos:
            return None
        out = []
        for doc in self.concept.demos:
            try:
                demo = Demonstration.from_json(doc)
                a, b = (demo.index(demo.binding[r]) for r in roles[:2])
            except (ValueError, KeyError):
                continue
            s, e, l_ = demo.pos[0, a], demo.pos[-1, a], demo.pos[0, b]
            d0 = float(np.linalg.norm(l_ - s))
            if d0 <= 0:
                continue
            x = (l_ - s) / d0
            side = float((e - s) @ np.array([-x[1], x[0]])) / d0
            if self._end_side():
                side = side * (1.0 if F.swept(demo.pos[:, a] - demo.pos[:, b]) >= 0 else -1.0)
            else:
                side = abs(side)
            out.append([float((e - s) @ x) / d0, side])
        return np.median(np.asarray(out), axis=0) if out else None

    def _end_side(self) -> bool:
        """Whether where a plan ends is read on the side it went round by (_end_target): the
        demonstrations went round the landmark (extent.sweep beyond the half radian the turn cap and
        the overshoot read as going round) and stayed short of half-way round. Read unsigned, a pass
        that went on round the far side ended as near the demonstrations' end as one that passed:
        the typed 'past' from two blocks off went 190 degrees round (theirs 153). A demonstration
        that went more than half-way round needs no signed end (its end is reached going on round
        the same way), and signing it cost an around its match at the end (bench/perform.py tuning,
        SlideAround:Session1:4, scene seed 4000: "does not quite match ... at the end")."""
        return 0.5 < self.sweep_ < math.pi

    def _shown_series(self):
        """The concept's demonstrations as feature series under its own parameters (one whose
        document does not read is left out): what _usual_values and _shown_ends count on."""
        from agent.core.concepts import Demonstration
        from agent.core.patterns import demo_series

        roles = tuple(r for r in self.concept.roles if r not in DYNAMIC_ROLES)
        for doc in self.concept.demos:
            try:
                ds = demo_series(Demonstration.from_json(doc), roles, params=self.params_, pp=self.pp_)
            except ValueError:
                continue
            yield ds

    def _usual_values(self) -> dict:
        """Where a `step f =` pattern leaves the value free, the value the demonstrations kept
        (clockwise, say): performing prefers it."""
        keys = {_key(p) for p in self.hard_ + self.soft_ if p.template == "step" and p.op == "="}
        if not keys or not self.concept.demos:
            return {}
        counts: dict = {}
        for ds in self._shown_series():
            for key in keys:
                s = ds.series.get(key)
                if s is not None:
                    vals, n = np.unique(s[s != F.UNDEFINED], return_counts=True)
                    for v, c in zip(vals, n):
                        counts.setdefault(key, {}).setdefault(int(v), 0)
                        counts[key][int(v)] += int(c)
        return {self.kindex_[k]: max(c, key=c.get) for k, c in counts.items() if c}

    # -- features ---------------------------------------------------------------------------------

    def _values(self, ctx: _Context, cur, cur_yaw, cand, cand_yaw,
                names: Sequence[str] | None = None) -> np.ndarray:
        """Feature values of candidate key frames (n, K) from the mover's pose at the key frame
        before (`cur`) and at the candidate (every feature is of one frame or of a frame and the
        one before it); the other bound blocks stand where they are (the patterns are about bound
        blocks only, so the rest are left out). With `names`, only those features are computed
        (the other keys are UNDEFINED)."""
        n = cand.shape[0]
        if n == 0:
            return np.empty((0, len(self.keys_)), dtype=np.int16)
        bound = ctx.bound
        col = {i: c for c, i in enumerate(bound)}
        base, base_yaw = ctx.start[bound], ctx.start_yaw[bound]
        m = col[ctx.mover]
        wanted = self.names_ if names is None else names
        codes = {}
        # a feature of one frame needs the candidate only, one of motion the key frame before too
        # (every feature is of one frame or of a frame and the one before it)
        for window, group in (((cand, cand_yaw),), [w for w in wanted if not F.FEATURES[w].undefined_first]), \
                (((cur, cur_yaw), (cand, cand_yaw)), [w for w in wanted if F.FEATURES[w].undefined_first]):
            if not group:
                continue
            W = len(window)
            pos = np.broadcast_to(base, (n, W) + base.shape).copy()
            yaw = np.broadcast_to(base_yaw, (n, W) + base_yaw.shape).copy()
            for w, (p, y) in enumerate(window):
                pos[:, w, m] = p
                yaw[:, w, m] = y
            track = F.Track(pos=pos.reshape(n * W, -1, 2), yaw=yaw.reshape(n * W, -1))
            for name, c in F.compute_all(track, self.fparams_, block_size=ctx.block, names=group).items():
                codes[name] = c.reshape((n, W) + c.shape[1:])[:, W - 1]
        index = {r: col[i] for r, i in ctx.index.items() if i in col}
        out = np.full((n, len(self.keys_)), F.UNDEFINED, dtype=np.int16)
        for k, (name, roles) in enumerate(self.keys_):
            if name not in codes:
                continue
            c = codes[name]
            if F.FEATURES[name].arity == 1:
                out[:, k] = c[:, index[roles[0]]]
            else:
                out[:, k] = c[:, index[roles[0]], index[roles[1]]]
        return out

    def start_values(self, world: World2D, binding: Mapping[str, str], mover_pos: np.ndarray,
                     mover_yaw: np.ndarray) -> np.ndarray:
        """Values of the state features (those defined on a single frame) with the mover at
        each of the given poses, shape (n, K); motion features are UNDEFINED."""
        ctx = self._context(world, binding)
        state = [n for n in self.names_ if not F.FEATURES[n].undefined_first]
        return self._values(ctx, mover_pos, mover_yaw, mover_pos, mover_yaw, names=state)

    def start_failures(self, values: np.ndarray, patterns: Sequence[Pattern] | None = None) -> list[list[Pattern]]:
        """Per start (rows of start_values), the patterns that cannot hold on a plan from it."""
        patterns = self.hard_ if patterns is None else patterns
        by_key: dict = {}
        for p in patterns:
            by_key.setdefault(_key(p), []).append(p)
        groups = [(self.kindex_[key], tuple(ps)) for key, ps in by_key.items()]
        # what a start value breaks depends on the value and the patterns only: each is worked out once
        cache = self.breaks_
        out = []
        for row in values:
            bad: list[Pattern] = []
            for k, ps in groups:
                v = int(row[k])
                if v < 0:
                    continue
                found = cache.get((ps, v))
                if found is None:
                    found = cache[(ps, v)] = tuple(start_breaks(F.FEATURES[ps[0].feature], v, ps))
                bad.extend(found)
            out.append(bad)
        return out

    # -- geometry ---------------------------------------------------------------------------------

    def _free(self, ctx: _Context, a0, a1, yaw0, yaw1) -> np.ndarray:
        """Which slides from a0 to a1 (then turning from yaw0 to yaw1) stay on the table and keep
        clear of every other block."""
        block = ctx.block
        turning = np.abs(yaw1 - yaw0) > 1e-9
        # a square reaches out to half its diagonal while it turns
        ext = np.where(turning, block / math.sqrt(2), block / 2 * (np.abs(np.cos(yaw1)) + np.abs(np.sin(yaw1))))
        ok = np.all(np.abs(a1) + ext[:, None] <= ctx.half[None], axis=1)
        need = self.clearance * block
        reach = math.sqrt(2) * block + need  # centres farther apart than this cannot touch
        v = a1 - a0
        vv = np.maximum((v * v).sum(axis=1), 1e-18)
        for i in ctx.others:
            q, qy = ctx.start[i], ctx.start_yaw[i]
            # only the slides that pass near this block need the exact test
            t = np.clip(((q - a0) * v).sum(axis=1) / vv, 0.0, 1.0)
            close = ok & (np.linalg.norm(a0 + t[:, None] * v - q, axis=1) < reach)
            if close.any():
                idx = np.flatnonzero(close)
                g0 = square_gap(a0[idx], yaw0[idx], q, qy, block)
                g1 = square_gap(a1[idx], yaw0[idx], q, qy, block)
                # a block that starts closer than the clearance (touching) may part, never close in
                thr = np.minimum(need, g0 - 1e-9)
                # the gap along a slide is convex and changes no faster than the slide: its least
                # value is at least (g0 + g1 - length) / 2; only the doubtful ones need the exact test
                lb = (g0 + g1 - np.sqrt(vv[idx])) / 2
                fine = (g1 >= thr) & (g1 >= 0.0)
                doubt = fine & (lb < thr)
                if doubt.any():
                    d = idx[doubt]
                    fine[doubt] = slide_gap(a0[d], a1[d], yaw0[d], q, qy, block) >= thr[doubt]
                ok[idx] = fine
            near_turn = ok & turning & (np.linalg.norm(a1 - q, axis=1) < reach)
            if near_turn.any():
                idx = np.flatnonzero(near_turn)
                thr = np.minimum(need, square_gap(a1[idx], yaw0[idx], q, qy, block) - 1e-9)
                ok[idx] = turn_gap(a1[idx], yaw0[idx], yaw1[idx], q, qy, block) >= thr
        return ok

    # -- search -----------------------------------------------------------------------------------

    def _context(self, world: World2D, binding: Mapping[str, str]) -> _Context:
        block = world.block_size
        missing = [r for r in self.concept.roles if r not in binding and r not in DYNAMIC_ROLES]
        if missing:
            raise PlanError(f"say which block plays the role {missing[0]!r}")
        index = {}
        for role, obj in binding.items():
            if obj not in world.objects:
                raise PlanError(f"there is no block {obj!r} in the scene; it has {', '.join(world.objects)}")
            index[role] = world.objects.index(obj)
        if self.mover_role_ not in index:
            raise PlanError(f"say which block plays the role {self.mover_role_!r}")
        mover = index[self.mover_role_]
        start = np.asarray(world.pos, dtype=float)
        others = [i for i in range(len(world.objects)) if i != mover]
        bound_others = [index[r] for r in self.concept.roles if r in index and index[r] != mover]
        near = bound_others[0] if bound_others else (
            min(others, key=lambda i: np.linalg.norm(start[mover] - start[i])) if others else mover)
        d0 = float(np.linalg.norm(start[mover] - start[near])) if near != mover else block
        target = max(self.ratio_ * max(d0 / block, 1.0), 2.0) * block
        half = np.asarray(world.table, dtype=float) / 2 - 0.02 * block
        ctx = _Context(world, mover, near, others, block, self.step_blocks_ * block, d0, target, half, start,
                       world.yaws.copy(), index, sorted(set(index.values()) | {mover}))
        touch = None
        if near != mover and d0 > 0:
            # coming straight in, the two footprints as they are turned touch at this distance
            u = (start[mover] - start[near])[None] / d0
            touch = self._contact(ctx, u, ctx.start_yaw[mover][None], near)[0]
        ctx.goal_d = self._goal_distance(world, start[near], d0, touch)
        if self.distance_goal_ and self.distance_ratio_ > 1.0 and near != mover:
            wanted = float(self._goal_distance(world, start[near], d0, touch, room=False))
            ctx.cramped = float(ctx.goal_d) - d0 < 0.5 * (wanted - d0)
        if near != mover and d0 > 0 and not ctx.cramped:
            ctx.cramped = self._end_out_of_reach(ctx)
        if self.shown_ends_ and not ctx.cramped:
            p, y = start[mover][None], ctx.start_yaw[mover][None]
            state = [n for n in self.names_ if not F.FEATURES[n].undefined_first]
            ctx.cramped = not self._ends_as_shown(self._values(ctx, p, y, p, y, names=state))[0]
        return ctx

    def _shown_ends(self) -> dict:
        """For each relation a confirmed start_end pattern asks to change (ends nearer, farther,
        otherwise), the values the demonstrations ended in, when it is a state relation that does
        not turn with the table (as _end_values reads them), and the demonstrations went round the
        landmark (extent.sweep, as _end_out_of_reach reads it: then where it ends is the shape; a
        way straight in or out is measured by its distance goal, and a toward asked from nearer
        than it was shown is no reason to move the block out first)."""
        keys = sorted({_key(p) for p in self.hard_ if p.template == "start_end" and p.op in ("!=", "<", ">")
                       and not F.FEATURES[p.feature].undefined_first and not turn_dependent(p.feature)})
        if not keys or not self.concept.demos or self.sweep_ <= 0.5:
            return {}
        out: dict = {}
        for ds in self._shown_series():
            for key in keys:
                sv = ds.series.get(key)
                d = [] if sv is None else sv[sv != F.UNDEFINED]
                if len(d):
                    out.setdefault(key, set()).add(int(d[-1]))
        return out

    def _ends_as_shown(self, values: np.ndarray) -> np.ndarray:
        """Per row of start values (n, K), whether every relation of shown_ends_ can still end as a
        demonstration ended it, keeping the confirmed patterns (_ends). A typed 'past' from 7.2
        blocks off ('very far') that ended 4.5 off ('far'), with 'ends closer' confirmed, begun
        5.8 off ('far') must end 'close' or nearer: the pass it makes hugs the landmark and ends
        abeam of it. From there a plan is short (Plan.short): a start like theirs is tried first."""
        ok = np.ones(values.shape[0], dtype=bool)
        for key, shown in self.shown_ends_.items():
            k = self.kindex_[key]
            for j, v in enumerate(values[:, k]):
                if v >= 0 and not set(self._ends(key, int(v))) & shown:
                    ok[j] = False
        return ok

    def _end_out_of_reach(self, ctx: _Context) -> bool:
        """Whether the way the demonstrations went round the landmark cannot be kept from this
        start: they went round it (extent.sweep, as _goal_distance reads it) and where they ended,
        seen from their start and scaled to this start's distance (_end_target), lies at a
        distance from the landmark that a confirmed final distance pattern rules out. From a start
        three times as far as theirs, a pass that must end within a few blocks of the landmark can
        only end abeam of it (it may go round no farther than _turn_cap): a start like theirs
        keeps the shape. The typed 'past' taught 7 blocks off, asked from 16."""
        if self.end_ is None or self.sweep_ <= 0.5:
            return False
        x = (ctx.start[ctx.near] - ctx.start[ctx.mover]) / ctx.d0
        y = np.array([-x[1], x[0]])
        end = ctx.start[ctx.mover] + ctx.d0 * (self.end_[0] * x + self.end_[1] * y)
        d = float(np.linalg.norm(end - ctx.start[ctx.near])) / ctx.block
        pair = {ctx.mover, ctx.near}
        for p in self.hard_:
            feature = F.FEATURES[p.feature]
            if p.template != "final" or not feature.ordered or "bounds" not in feature.defaults \
                    or {ctx.index.get(r) for r in p.roles} != pair:
                continue
            lo, hi = self._admitted(p)
            if not lo <= d <= hi:
                return True
        return False

    def _admitted(self, p: Pattern, far: float = math.inf) -> tuple[float, float]:
        """The distances (blocks) a value pattern on an ordered distance relation admits: from the
        lower edge of its first class to the upper edge of its last, the farthest class ending at
        `far` times the last bound (unbounded by default)."""
        feature = F.FEATURES[p.feature]
        bounds = F.resolve_params(feature, self.params_.get(p.feature), 1.0)["bounds"]
        edges = [0.0, *bounds, bounds[-1] * far]
        dom = sorted(domain_of(feature, p.op, p.value))
        return edges[dom[0]], edges[dom[-1] + 1]

    def _goal_distance(self, world: World2D, near_pos: np.ndarray, d0, touch=None, room: bool = True) -> np.ndarray:
        """Where to end, as a distance from the landmark, for starts at distance d0 (metres);
        `touch`: where the footprints would touch coming straight in (default: face to face);
        `room`: farther no more than the table leaves room for."""
        block = world.block_size
        ratio = self.distance_ratio_
        goal = np.asarray(d0, dtype=float) * ratio
        # as much nearer (or farther) as the demonstrations went relative to their start, or to
        # where they ended, whichever changes more: from a start nearer (or farther) than theirs,
        # their own end is the measure
        if self.start_blocks_ and self.distance_goal_ and self.sweep_ <= 0.5:
            ended = float(np.median(self.start_blocks_)) * ratio * block
            goal = np.minimum(goal, ended) if ratio < 1 else np.maximum(goal, ended)
        if self.start_blocks_ and self.distance_goal_ and ratio > 1:
            # and at least as much farther as they went: going out has no contact to stop at, and
            # the demonstrations' gain does not shrink with their start (bench/perform.py's aways
            # gained 2.1-6.1 blocks from starts 1.0-2.4 off, the most from the nearest); by the
            # ratio alone an away shown 2.4 -> 4.6 blocks (29 degrees round: past the half radian
            # that keeps the shape of a way round) went 1.9 -> 3.8 (seed 106004)
            gained = float(np.median(self.start_blocks_)) * (ratio - 1.0) * block
            goal = np.maximum(goal, np.asarray(d0, dtype=float) + gained)
        if ratio < 1:
            # never nearer than touching (and the clearance kept) on the way straight in
            touch = block if touch is None else touch
            return np.maximum(goal, np.asarray(touch) + (self.clearance + 0.1) * block)
        if not room:
            return goal
        hx, hy = np.asarray(world.table, dtype=float) / 2 - block
        far = max(math.hypot(cx - near_pos[0], cy - near_pos[1]) for cx in (-hx, hx) for cy in (-hy, hy))
        return np.minimum(goal, d0 + 0.8 * np.maximum(far - d0, 0.0))

    def _within_reach(self, ctx: _Context, first: np.ndarray, net: np.ndarray) -> np.ndarray:
        """The net changes to reach (a row of _net_targets) no nearer than the footprints leave: a
        distance relation between the mover and the block it acts on can come down no further
        than its value with the mover come straight in until the two, turned as they are, touch
        (a demonstration that ended right next to a block, in a scene where the blocks are
        turned so that they cannot come that near, asks only as near as they can)."""
        if ctx.near == ctx.mover or ctx.d0 <= 0:
            return net
        u = (ctx.start[ctx.mover] - ctx.start[ctx.near])[None] / ctx.d0
        yaw = ctx.start_yaw[ctx.mover][None]
        pos = ctx.start[ctx.near] + u * (self._contact(ctx, u, yaw, ctx.near)[0] + (self.clearance + 0.1) * ctx.block)
        nearest = self._values(ctx, pos, yaw, pos, yaw)[0]
        pair = {ctx.mover, ctx.near}
        out = net.copy()
        for c, (key, (how, _)) in enumerate(self.changes_.items()):
            feature = F.FEATURES[key[0]]
            if how != "net" or not net[c] < 0 or not feature.ordered or "bounds" not in feature.defaults \
                    or {ctx.index.get(r) for r in key[1]} != pair:
                continue
            k = self.change_keys_[c]
            if first[k] >= 0 and nearest[k] >= 0:
                out[c] = max(net[c], min(float(nearest[k] - first[k]), 0.0))
        return out

    def _as_measured(self, ctx: _Context, first: np.ndarray, net: np.ndarray) -> np.ndarray:
        """The net changes to reach (a row of _net_targets), no more than the distance the
        extent asks to end at implies: a distance relation between the mover and the block it
        acts on changes by the classes between its start and ctx.goal_d (as much nearer or
        farther as the demonstrations went, from this start). From a start in another class than
        the demonstrations began in (the confirmed patterns may ask for it) their count of classes
        is no measure, unless a confirmed pattern asks the relation to change between the start
        and the end; when none is crossed while the distance still has to change, the metric
        goal measures the progress alone (nan: no target)."""
        if ctx.near == ctx.mover or ctx.d0 <= 0:
            return net
        pair = {ctx.mover, ctx.near}
        out = net.copy()
        for c, (key, (how, _)) in enumerate(self.changes_.items()):
            feature = F.FEATURES[key[0]]
            if how != "net" or not np.isfinite(net[c]) or net[c] == 0 or not feature.ordered \
                    or "bounds" not in feature.defaults or {ctx.index.get(r) for r in key[1]} != pair:
                continue
            k = self.change_keys_[c]
            if first[k] < 0 or any(p.template == "start_end" and p.op in ("!=", "<", ">") and _key(p) == key
                                   for p in self.hard_):
                continue  # a confirmed pattern asks it to change class: the class count stays the target
            bounds = np.asarray(F.resolve_params(feature, self.params_.get(key[0]), 1.0)["bounds"], dtype=float)
            if not self.start_blocks_ or \
                    np.searchsorted(bounds, float(np.median(self.start_blocks_)), side="left") == first[k]:
                continue  # begun where the demonstrations began: their count of classes is the measure
            implied = float(np.searchsorted(bounds, float(ctx.goal_d) / ctx.block, side="left")) - float(first[k])
            if implied * net[c] < 0:
                implied = 0.0
            if abs(implied) < abs(net[c]):
                moves = np.sign(net[c]) * (float(ctx.goal_d) - ctx.d0) > 0.05 * ctx.block
                out[c] = implied if implied != 0 or not moves else np.nan
        return out

    def _net_targets(self, first: np.ndarray) -> np.ndarray:
        """Per row of start values (n, K) and change target, the net change to reach: the
        demonstrations' for an ordered relation, as much of it as the confirmed patterns on that
        relation leave from the start value (0: none can be made); nan for counted changes. What
        they leave is the end values a series from the start can reach keeping them (_ends): a
        demonstration from right next to the landmark out to 'far' went two classes out, and
        from a start one class out, with 'always no farther than far' confirmed, one class is
        all there is (two would ask for a class the concept rules out, and no plan completes)."""
        out = np.full((first.shape[0], len(self.changes_)), np.nan)
        for c, (key, (how, n)) in enumerate(self.changes_.items()):
            if how != "net":
                continue
            v = first[:, self.change_keys_[c]].astype(int)
            room = np.zeros(len(v))
            for j, s in enumerate(v):
                ends = self._ends(key, int(s)) if s >= 0 else ()
                room[j] = max([(e - s) * np.sign(n) for e in ends], default=0)
            out[:, c] = np.where(v >= 0, np.sign(n) * np.minimum(abs(n), np.maximum(room, 0)), n)
        return out

    def _ends(self, key: tuple[str, tuple[str, ...]], start: int) -> tuple[int, ...]:
        """The values a series of relation `key` begun at `start` can end in keeping the confirmed
        patterns on it (reachable, then what their final and start_end patterns admit)."""
        cache = self.breaks_
        found = cache.get(("ends", key, start))
        if found is None:
            feature = F.FEATURES[key[0]]
            ps = [p for p in self.hard_ if _key(p) == key]
            found = cache[("ends", key, start)] = tuple(sorted(ends_from(feature, start, ps)))
        return found

    def _root(self, ctx: _Context) -> _Beam:
        K, Dh, Ds, C = len(self.keys_), len(self.hardc_.durative), len(self.softc_.durative), len(self.change_keys_)
        p, y = ctx.start[ctx.mover][None], ctx.start_yaw[ctx.mover][None]
        vals = self._values(ctx, p, y, p, y)
        for k, (name, _) in enumerate(self.keys_):
            if F.FEATURES[name].undefined_first:
                vals[:, k] = F.UNDEFINED
        first = np.full((1, K), NONE, dtype=np.int16)
        last = first.copy()
        beam = _Beam(p.copy(), y.copy(), p.copy(), first, last, first.copy(), first.copy(),
                     np.full((1, K, 2 * _READINGS), NONE, np.int16), np.full((1, K, 2 * _READINGS), NONE, np.int16),
                     np.zeros((1, Dh), int), np.zeros((1, Dh), int), np.zeros((1, Ds), int), np.zeros((1, Ds), int),
                     np.zeros((1, C), int), np.full((1, C), NONE, np.int16), np.full((1, C), NONE, np.int16),
                     np.zeros((1, C), int), np.zeros(1), np.full(1, np.nan), np.zeros(1), np.zeros(1, int),
                     np.zeros(1), np.zeros(1), np.zeros(1, int), np.zeros(1, int),
                     self._distances(ctx, p))
        self._take_values(beam, vals)
        ctx.history = [(-1, p[0].copy(), float(y[0]))]
        return beam

    def _take_values(self, b: _Beam, vals: np.ndarray) -> None:
        """Advance the rows' pattern state by one key frame of values (in place)."""
        self.hardc_.update(vals, b.first, b.last, b.hviol, b.hobs)
        self.softc_.update(vals, b.first, b.last, b.sviol, b.sobs)
        defined = vals >= 0
        b.second[:] = np.where((b.second == NONE) & (b.first != NONE) & defined, vals, b.second)
        b.before[:] = np.where(defined, b.last, b.before)
        b.first[:] = np.where((b.first == NONE) & defined, vals, b.first)
        b.last[:] = np.where(defined, vals, b.last)
        for c, k in enumerate(self.change_keys_):
            v = b.last[:, k]
            has = v != NONE
            held = np.where(b.held[:, c] == NONE, b.first[:, k], b.held[:, c])
            same = v == held
            again = (v == b.pending[:, c]) & ~same
            pending = np.where(same, NONE, np.where(again, b.pending[:, c], v))
            run = np.where(same, 0, np.where(again, b.run[:, c] + 1, 1))
            promote = (pending != NONE) & (run >= self.pp_.min_run)
            b.cnt[:, c] = np.where(has & promote, b.cnt[:, c] + 1, b.cnt[:, c])
            b.held[:, c] = np.where(has, np.where(promote, pending, held), b.held[:, c])
            b.pending[:, c] = np.where(has, np.where(promote, NONE, pending), b.pending[:, c])
            b.run[:, c] = np.where(has, np.where(promote, 0, run), b.run[:, c])
        for k, v in self.usual_.items():
            b.unusual += (b.last[:, k] != NONE) & (b.last[:, k] != v)

    def _take_readings(self, ctx: _Context, b: _Beam, cand: np.ndarray, cand_yaw: np.ndarray) -> None:
        """The motion values of the slide the rows are taking (b.pos -> cand) as the learner may
        read them on what is executed: from the key frame before (the two slides as one: the
        learner's key frames fall between the plan's corners), and, with READING_TURN, each turned
        a little either way; kept for the first two slides and the last two (in place)."""
        n = len(b)
        if n == 0:
            return
        starts, ends = [b.prev_pos], [cand]
        c, s = math.cos(READING_TURN), math.sin(READING_TURN)
        for r in (np.array([[c, -s], [s, c]]), np.array([[c, s], [-s, c]])):
            starts += [b.pos, b.prev_pos]
            ends += [b.pos + (cand - b.pos) @ r.T, b.prev_pos + (cand - b.prev_pos) @ r.T]
        a = np.concatenate(starts)
        ay = np.tile(b.yaw, _READINGS)
        e = np.concatenate(ends)
        ey = np.tile(cand_yaw, _READINGS)
        vals = self._values(ctx, a, ay, e, ey, names=self.chord_names_)
        vals = np.where(vals >= 0, vals, NONE).reshape(_READINGS, n, -1).transpose(1, 2, 0).astype(np.int16)
        V = _READINGS
        d = b.depth[:, None, None]
        b.startv[:, :, :V] = np.where(d == 0, vals, b.startv[:, :, :V])
        b.startv[:, :, V:] = np.where(d == 1, vals, b.startv[:, :, V:])
        b.endv[:, :, V:] = b.endv[:, :, :V]
        b.endv[:, :, :V] = vals

    def _on_edge(self, ctx: _Context, pos: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """Per pose of the mover, whether a relation of self.edge_keys_ would read otherwise with the
        mover EDGE_MARGIN blocks off in some direction (what execution and tracking may move it)."""
        n = pos.shape[0]
        ang = np.arange(8) * math.pi / 4
        off = EDGE_MARGIN * ctx.block * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        around = (pos[:, None, :] + off[None]).reshape(-1, 2)
        names = sorted({self.keys_[k][0] for k in self.edge_keys_})
        here = self._values(ctx, pos, yaw, pos, yaw, names=names)[:, self.edge_keys_]
        y8 = np.repeat(yaw, 8)
        there = self._values(ctx, around, y8, around, y8, names=names)[:, self.edge_keys_]
        return np.any(there.reshape(n, 8, -1) != here[:, None, :], axis=(1, 2))

    def _progress(self, ctx: _Context, b: _Beam) -> np.ndarray:
        """How far each row has come, in [0, 1]: as many lasting changes of the relations as
        the demonstrations showed, as far round the landmark and as much nearer or farther
        (relative to the start) as they went; the path length only when none of these applies."""
        terms, hints = [], []
        for c, (key, (how, n)) in enumerate(self.changes_.items()):
            k = self.change_keys_[c]
            if how == "net":
                f, l_ = b.first[:, k], b.last[:, k]
                n = ctx.net[c]
                if not np.isfinite(n):
                    continue  # the distance the extent asks to end at measures it (_as_measured)
                term = np.where((f >= 0) & (l_ >= 0), np.maximum(0.0, (l_ - f) / n), 0.0)
            else:
                term = (b.cnt[:, c] + (b.pending[:, c] != NONE)) / n
            # a relation the teacher confirmed something about measures the action; one nobody
            # asked about (it changed in the demonstrations, perhaps by chance) only guides
            (terms if key in self.confirmed_keys_ else hints).append(term)
        if self.round_ and self.sweep_ > 0.5 and ctx.mover != ctx.near:
            terms.append(np.abs(b.turned) / self.sweep_)
        if self.distance_goal_ and ctx.mover != ctx.near and abs(ctx.d0 - float(ctx.goal_d)) > 1e-6:
            d = np.linalg.norm(b.pos - ctx.start[ctx.near], axis=1)
            terms.append(np.maximum(0.0, (ctx.d0 - d) / (ctx.d0 - ctx.goal_d)))
        if not terms and hints:
            # nothing confirmed measures it: what the demonstrations showed changing does
            terms, hints = hints, []
        if not terms:
            terms.append(b.path / ctx.target_path)
        stacked = np.minimum(np.stack(terms), 1.0)
        guide = np.minimum(np.stack(terms + hints), 1.0)
        return stacked.min(axis=0), guide.mean(axis=0)

    def _final_gap(self, ctx: _Context, b: _Beam) -> np.ndarray:
        """How far (blocks) each row is from the distances its hard `final` distance patterns
        admit: it guides the search into narrow goals (right next to a block)."""
        gap = np.zeros(len(b))
        for p in self.hard_:
            if p.template != "final" or not F.FEATURES[p.feature].ordered or "bounds" not in F.FEATURES[p.feature].defaults:
                continue
            lo, hi = self._admitted(p)
            a, c = (ctx.index[r] for r in p.roles)
            pa = b.pos if a == ctx.mover else ctx.start[a][None]
            pc = b.pos if c == ctx.mover else ctx.start[c][None]
            d = np.linalg.norm(pa - pc, axis=1) / ctx.block
            gap += np.maximum(0.0, np.maximum(lo - d, d - hi))
        return gap

    def _score(self, ctx: _Context, b: _Beam):
        """Progress, validity (a complete plan), and priority (lower is better) of each row."""
        progress, guide = self._progress(ctx, b)
        hp = self.hardc_.punctual_fail(b.first, b.last)
        pending = hp.sum(axis=1)
        # a confirmed pattern on motion that holds only as the samples happen to fall (on a value
        # at one key frame at the start or the end) departs from it as a preferred one broken does
        read = self.hardc_.punctual_fail(b.first, b.last, b.second, b.before, b.startv, b.endv) & ~hp
        fragile = read.sum(axis=1)
        # a change asked for (start_end !=) that is not clear however the ends are read: only
        # as a last resort (Plan.fragile); the rest stays a cost
        robust = ~(read & self.changes_asked_).any(axis=1)
        dur_ok = np.all(b.hviol == 0, axis=1)
        valid = dur_ok & (pending == 0)
        if ctx.mover != ctx.near:
            # not much farther round the landmark than the demonstrations went (half round for
            # a pass, not the whole way; hardly at all for a way straight to or from it)
            valid &= np.abs(b.turned) <= self._turn_cap()
        # each preferred pattern counts on its own (a mean would let many kept ones hide a broken one);
        # a durative one broken at one key frame is broken as much as a punctual one, and more the
        # more key frames break it (a plan that keeps a turn by going back out broke 'never farther')
        soft = 0.5 * fragile
        dead_cost = 0.0
        if self.softc_.durative:
            broken_dur = 0.5 * (b.sviol > 0) + 0.5 * b.sviol / np.maximum(b.sobs, 1)
            if ctx.soft_dead_dur is not None and ctx.dead_dur_off:
                # no plan from this start keeps them: once the search stalls they no longer steer
                # it (it would stay short of a class edge it must cross), but of two complete
                # plans the one that breaks them less still departs less from the demonstrations
                dead_cost = (broken_dur * ctx.soft_dead_dur).sum(axis=1)
                broken_dur = broken_dur * ~ctx.soft_dead_dur
            soft += broken_dur.sum(axis=1)
        if self.softc_.punctual:
            broken = self.softc_.punctual_fail(b.first, b.last)
            if ctx.soft_dead is not None:
                broken &= ~ctx.soft_dead  # no plan from this start keeps them: they rank nothing
            soft += 0.5 * broken.sum(axis=1)
        depth = np.maximum(b.depth, 1)
        d_now = np.linalg.norm(b.pos - ctx.start[ctx.near], axis=1) if ctx.mover != ctx.near else np.full(len(b), ctx.d0)
        off_ratio = np.abs(np.log(np.maximum(d_now, 1e-9) / max(float(ctx.goal_d), 1e-9)))
        overshoot = (np.maximum(0.0, np.abs(b.turned) / self.sweep_ - 1.2) if self.sweep_ > 0.5
                     else np.maximum(0.0, np.abs(b.turned) - self.sweep_ - 0.1) if ctx.mover != ctx.near else 0.0)
        gap = np.where((pending > 0) & (progress >= 1.0), self._final_gap(ctx, b), 0.0)
        n_p = max(len(self.hardc_.punctual), 1)
        end = 0.0
        if self.end_ is not None and ctx.mover != ctx.near and ctx.d0 > 0:
            # ending where the demonstrations ended, relative to their start, once nearly done
            rel = b.pos - ctx.start[ctx.mover]
            x = (ctx.start[ctx.near] - ctx.start[ctx.mover]) / ctx.d0
            side = rel @ np.array([-x[1], x[0]])
            side = side * np.where(b.turned >= 0, 1.0, -1.0) if self._end_side() else np.abs(side)
            local = np.stack([rel @ x, side], axis=1) / ctx.d0
            miss = np.minimum(np.linalg.norm(local - self.end_, axis=1), 3.0)
            # a complete plan ending far from where they did departs from the demonstrations, as
            # one breaking a preferred pattern does
            off = np.maximum(miss - END_SLACK, 0.0)
            if self._end_side():
                # and so does one that comes abeam of the landmark elsewhere along its way (the
                # landmark stands at (1, 0) in these units, the start at the origin): by ALONG_SLACK
                # as much as a preference broken
                abeam = np.clip(local[:, 0] / np.maximum(np.sum(local ** 2, axis=1), 1e-9), -1.0, 2.0)
                shown = float(self.end_[0]) / max(float(self.end_ @ self.end_), 1e-9)
                miss = miss + np.abs(abeam - shown)
                off = off + np.minimum(np.abs(abeam - shown) / ALONG_SLACK, 2.0)
            end = np.clip((progress - 0.7) / 0.3, 0.0, 1.0) * miss
            soft = soft + np.where(progress >= 1.0, 0.5 * off, 0.0)
        # the least advanced measure decides completion; all of them guide the search
        priority = -(0.5 * (progress + guide) - 0.25 * pending / n_p - 0.3 * end - 0.2 * gap - 0.1 * off_ratio - 0.5 * overshoot
                     - 0.1 * b.turning / depth - 0.3 * b.unusual / depth - 0.3 * b.rotations / depth
                     - 0.4 * soft)
        return progress, valid, priority, soft + dead_cost, robust

    def _turn_cap(self) -> float:
        """How far round the landmark (radians) a plan may go: a little farther than the
        demonstrations went, about a third of a right angle more when they went hardly round at all."""
        if self.sweep_ > 0.5:
            return max(1.25 * self.sweep_, self.sweep_ + 0.4)
        return self.sweep_ + 0.6

    def _expand(self, ctx: _Context, b: _Beam, rng: np.random.Generator):
        """All candidate first key frames from each row: (parent row, heading, length, turn, and
        how many key frames the slide may run to in a straight line)."""
        n = len(b)
        jitter = rng.uniform(-0.5, 0.5) * (2 * math.pi / self.n_headings)
        hs = np.linspace(-math.pi, math.pi, self.n_headings, endpoint=False) + jitter
        parents, heads, lengths, dyaw, runs = [], [], [], [], []
        H = hs.shape[0]
        rows = np.arange(n)
        # full key steps (may run on) and short ones
        for scale, run in ((1.0, self.max_run), (self.short_scale, 1)):
            parents.append(np.repeat(rows, H))
            heads.append(np.tile(hs, n))
            lengths.append(np.full(n * H, scale * ctx.step))
            dyaw.append(np.zeros(n * H))
            runs.append(np.full(n * H, run, dtype=int))
        # turning while sliding: squared up with the block acted on, or the demonstrated turns
        near_yaw = ctx.start_yaw[ctx.near]
        square = np.array([squared_with(y, near_yaw) - y for y in b.yaw])
        options = [square] + [np.full(n, t) for t in self.turns_]
        for dy in options:
            use = np.abs(dy) > 0.02
            if not use.any():
                continue
            r = rows[use]
            hh = hs[::2]
            parents.append(np.repeat(r, hh.shape[0]))
            heads.append(np.tile(hh, r.shape[0]))
            lengths.append(np.full(r.shape[0] * hh.shape[0], ctx.step))
            dyaw.append(np.repeat(dy[use], hh.shape[0]))
            runs.append(np.ones(r.shape[0] * hh.shape[0], dtype=int))
        # landing: a slide of just the length that ends inside the distance a final pattern asks
        # for (in two equal key frames when it is longer than a key step: a key frame too short
        # to count as motion would break what is said about moving)
        for q_index, targets in self._landings(ctx):
            q = ctx.start[q_index]
            rel = b.pos - q
            direct = np.arctan2(-rel[:, 1], -rel[:, 0])
            hh = np.concatenate([np.broadcast_to(hs, (n, H)), direct[:, None]], axis=1)  # (n, H + 1)
            u = np.stack([np.cos(hh), np.sin(hh)], axis=-1)
            bq = (u * rel[:, None, :]).sum(axis=-1)
            cc = (rel * rel).sum(axis=1)[:, None]
            for t in targets:
                disc = bq * bq - (cc - t * t)
                root = np.sqrt(np.maximum(disc, 0.0))
                s1, s2 = -bq - root, -bq + root
                length = np.where(s1 > 1e-6, s1, s2)
                use = (disc >= 0) & (length > 1e-6) & (length <= 2 * ctx.step)
                if not use.any():
                    continue
                r, h = np.nonzero(use)
                two = length[r, h] > ctx.step
                parents.append(r)
                heads.append(hh[r, h])
                lengths.append(np.where(two, length[r, h] / 2, length[r, h]))
                dyaw.append(np.zeros(r.shape[0]))
                runs.append(np.where(two, 2, 1))
            # and straight onto the middle of one of its sides, at those distances (face to face)
            qy = ctx.start_yaw[q_index]
            normals = qy + np.arange(4) * math.pi / 2
            for t in targets:
                goal = q + t * np.stack([np.cos(normals), np.sin(normals)], axis=1)  # (4, 2)
                way = goal[None] - b.pos[:, None]  # (n, 4, 2)
                length = np.linalg.norm(way, axis=2)
                use = (length > 1e-6) & (length <= 2 * ctx.step)
                if not use.any():
                    continue
                r, k = np.nonzero(use)
                two = length[r, k] > ctx.step
                parents.append(r)
                heads.append(np.arctan2(way[r, k, 1], way[r, k, 0]))
                lengths.append(np.where(two, length[r, k] / 2, length[r, k]))
                dyaw.append(np.zeros(r.shape[0]))
                runs.append(np.where(two, 2, 1))
        return (np.concatenate(parents), np.concatenate(heads), np.concatenate(lengths), np.concatenate(dyaw),
                np.concatenate(runs))

    def _landings(self, ctx: _Context, goal: bool = True) -> list[tuple[int, list[float]]]:
        """For each final pattern (confirmed or preferred) on a distance between the mover and
        another bound block: that block and distances (metres) just inside what it admits."""
        out = []
        for p in self.hard_ + self.soft_:
            feature = F.FEATURES[p.feature]
            if p.template != "final" or not feature.ordered or "bounds" not in feature.defaults:
                continue
            idx = [ctx.index.get(r) for r in p.roles]
            if ctx.mover not in idx or None in idx:
                continue
            other = idx[1] if idx[0] == ctx.mover else idx[0]
            if other == ctx.mover:
                continue
            lo, hi = self._admitted(p, far=4.0)
            lo = max(lo, 1.0 + self.clearance)
            if hi <= lo:
                continue
            targets = sorted({min(max(hi - 0.04, lo + 0.02), hi), min(max(hi - 0.12, lo + 0.02), hi),
                              (lo + hi) / 2})
            out.append((other, [t * ctx.block for t in targets]))
        ratio = self.distance_ratio_
        if goal and self.distance_goal_ and ctx.mover != ctx.near:
            # and just past the distance the extent asks to end at (near touching, often)
            g = float(ctx.goal_d) / ctx.block
            targets = [g - 0.02, g - 0.1] if ratio < 1 else [g + 0.02, g + 0.1]
            out.append((ctx.near, [t * ctx.block for t in targets if t > 1.0]))
        return out

    def _advance(self, ctx: _Context, b: _Beam, parent, heads, lengths, dyaw):
        """The rows after one more key frame of each slide (parent rows of b) that stay on the
        table and clear of every block (`free`, over the slides), and which of them keep every
        hard durative pattern (`keep`, over the rows)."""
        cur, cur_yaw = b.pos[parent], b.yaw[parent]
        cand = cur + lengths[:, None] * np.stack([np.cos(heads), np.sin(heads)], axis=1)
        cand_yaw = cur_yaw + dyaw
        free = self._free(ctx, cur, cand, cur_yaw, cand_yaw)
        child = b.take(parent[free])
        cand, cand_yaw, heads, lengths, dyaw = cand[free], cand_yaw[free], heads[free], lengths[free], dyaw[free]
        vals = self._values(ctx, child.pos, child.yaw, cand, cand_yaw)
        soft_before = child.sviol.copy() if self.soft_monotone_ else None
        self._take_values(child, vals)
        if self.chord_names_:
            self._take_readings(ctx, child, cand, cand_yaw)
        keep = np.all(child.hviol == 0, axis=1)
        if self.orders_:
            d = self._distances(ctx, cand)
            sign = np.array([s for _, s, _ in self.monotone_] + [s for _, s, _ in self.soft_monotone_])
            back = sign * (d - child.extreme) < -MONOTONE_SLACK * ctx.block
            M = len(self.monotone_)
            keep &= ~back[:, :M].any(axis=1)
            for m, (_, _, i) in enumerate(self.soft_monotone_):
                # gone back as a distance: broken at this key frame, if its class did not already say so
                child.sviol[:, i] += back[:, M + m] & (child.sviol[:, i] == soft_before[:, i])
            child.extreme = np.where(sign > 0, np.maximum(child.extreme, d), np.minimum(child.extreme, d))
        turn = np.where(np.isnan(child.heading), 0.0, np.abs(np.remainder(heads - child.heading + math.pi,
                                                                          2 * math.pi) - math.pi))
        rel0 = child.pos - ctx.start[ctx.near]
        rel1 = cand - ctx.start[ctx.near]
        bearing = np.remainder(np.arctan2(rel1[:, 1], rel1[:, 0]) - np.arctan2(rel0[:, 1], rel0[:, 0]) + math.pi,
                               2 * math.pi) - math.pi
        child.prev_pos = child.pos
        child.pos, child.yaw = cand, cand_yaw
        child.path = child.path + lengths
        child.turning = child.turning + turn
        child.heading = heads
        child.rotations = child.rotations + (np.abs(dyaw) > 0)
        child.turned = child.turned + (bearing if ctx.mover != ctx.near else 0.0)
        child.depth = child.depth + 1
        return child, keep, free

    def plan(self, world: World2D, binding: Mapping[str, str], rng: np.random.Generator,
             budget: Budget | None = None, accept: Callable[[Plan], bool] | None = None) -> Plan:
        """A plan performing the concept in `world` with roles bound by `binding`, searched
        within `budget` (default: time_budget_s of CPU time from now). With `accept` (the
        caller's check of a complete plan: the learner's own reading of it as it will be
        executed), a complete plan it refuses is no end of the search: the search goes on from
        the same start for one it accepts (its key frames are the plan's corners, the learner's
        fall wherever the path length puts them, and a plan one slide longer or otherwise bent
        may read as planned), at most MAX_REFUSED times; after that the best one found is
        returned as without `accept`."""
        budget = Budget(self.time_budget_s) if budget is None else budget
        ctx = self._context(world, binding)
        vals = self.start_values(world, binding, ctx.start[ctx.mover][None], ctx.start_yaw[ctx.mover][None])
        start_bad = self.start_failures(vals)[0]
        if start_bad:
            return Plan((), ctx.start[None], False, "start", 0, ctx.start_yaw[None], tuple(dict.fromkeys(start_bad)))
        if self.softc_.punct_patterns:
            # each preference on its own with the confirmed patterns (two preferences that cannot
            # hold together still each rank plans)
            ctx.soft_dead = np.array([p in self.start_failures(vals, self.hard_ + (p,))[0]
                                      for p in self.softc_.punct_patterns], dtype=bool)
        if self.softc_.dur_patterns:
            # a durative preference is dead when, with it, the confirmed patterns could not hold
            # from this start (a step 'keeps its class' against a confirmed 'ends nearer')
            ctx.soft_dead_dur = np.array([bool(self.start_failures(vals, self.hard_ + (p,))[0])
                                          for p in self.softc_.dur_patterns], dtype=bool)
        frontier = self._root(ctx)
        net = self._as_measured(ctx, frontier.first[0], self._net_targets(frontier.first)[0])
        ctx.net = self._within_reach(ctx, frontier.first[0], net)
        if np.any(ctx.net == 0):
            # the relation the demonstrations changed cannot change that way from here
            return Plan((), ctx.start[None], False, "start", 0, ctx.start_yaw[None], ())
        scored = 0
        best_valid: tuple[float, float, int, _Beam] | None = None  # (progress, -soft, row, beam)
        best_any: tuple[float, int, _Beam] | None = None
        reason = "steps"
        n_p = max(len(self.hardc_.punctual), 1)
        best_measure, improved = -np.inf, 0
        complete: tuple | None = None  # (soft cost, priority, row, progress) of the best complete plan
        loose: tuple | None = None  # the same of the best complete plan that is fragile (Plan.fragile)
        polish_end: int | None = None
        first_complete = lowered = 0
        loose_end: int | None = None
        refused, refused_best = 0, None  # complete plans `accept` refused, and the best of them
        accepted, checks = False, 0  # whether `complete` is one `accept` accepted; calls of `accept`
        for level in range(self.max_levels):
            if complete is not None and (level > polish_end or budget.over()):
                break
            if complete is None and loose is not None and level > loose_end:
                break  # a plan that keeps the patterns however it is read is not near: the fragile one
            if budget.over():
                reason = "time"
                break
            if complete is None and not ctx.dead_dur_off and ctx.soft_dead_dur is not None \
                    and ctx.soft_dead_dur.any() and level - improved > self.patience // 2:
                # stalled, nothing complete: the preferences no plan from here keeps may be what
                # holds it back (each row put off the class edge it must cross): on without them
                ctx.dead_dur_off = True
                best_measure, improved = -np.inf, level
            if level - improved > self.patience:
                reason = "blocked"  # nothing got nearer to done for a while: the way is shut
                break
            parent, heads, lengths, dyaw, runs = self._expand(ctx, frontier, rng)
            children: list[tuple[_Beam, np.ndarray]] = []
            cur_beam, cur_parent, cur_heads, cur_lengths, cur_dyaw = frontier, parent, heads, lengths, dyaw
            cur_runs = runs
            for j in range(1, self.max_run + 1):
                child, keep, free = self._advance(ctx, cur_beam, cur_parent, cur_heads, cur_lengths, cur_dyaw)
                scored += len(child)
                run_on, run_len = cur_runs[free][keep] > j, cur_lengths[free][keep]
                child = child.take(keep)
                if not len(child):
                    break
                # a committed step from the row it started at (a straight run is one slide)
                new_hids = np.arange(len(ctx.history), len(ctx.history) + len(child))
                for r in range(len(child)):
                    ctx.history.append((int(child.hid[r]), child.pos[r].copy(), float(child.yaw[r])))
                carried = child.hid.copy()
                child.hid = new_hids
                progress, valid, priority, soft, robust = self._score(ctx, child)
                done = valid & (progress >= 1.0 - 1e-9)
                if self.edge_keys_ and done.any():
                    # what a confirmed start_end compares must be clear at the end: not a hair's breadth
                    rows = np.flatnonzero(done)
                    robust[rows] &= ~self._on_edge(ctx, child.pos[rows], child.yaw[rows])
                if (done & ~robust).any():
                    # complete, but a confirmed pattern on motion holds only as read exactly: kept
                    # in case no plan that keeps it however it is read is found
                    rows = np.flatnonzero(done & ~robust)
                    r = rows[np.lexsort((priority[rows], soft[rows]))[0]]
                    found = (float(soft[r]), float(priority[r]), child.take([r]), float(progress[r]))
                    if loose is None or found[:2] < loose[:2]:
                        loose = found
                done &= robust
                found = None
                if done.any():
                    rows = np.flatnonzero(done)
                    r = rows[np.lexsort((priority[rows], soft[rows]))[0]]
                    found = (float(soft[r]), float(priority[r]), child.take([r]), float(progress[r]))
                passed = False
                if found is not None and accept is not None and (complete is None or found[:2] < complete[:2]):
                    if refused >= MAX_REFUSED or checks >= 2 * MAX_REFUSED:
                        if accepted:
                            found = None  # no more checks: the one accepted stays
                    elif accept(self._result(ctx, found[2], 0, True, "complete", scored, found[3], found[0])):
                        passed = True
                        checks += 1
                    else:
                        refused += 1
                        checks += 1
                        improved = level  # the search goes on: this is no dead end
                        if refused_best is None or found[:2] < refused_best[:2]:
                            refused_best = found
                        if refused == MAX_REFUSED and complete is None:
                            complete = refused_best  # none accepted: the best refused, as without accept
                            lowered = level
                        found = None
                if found is not None and (complete is None or found[:2] < complete[:2]):
                    if complete is None or found[0] < complete[0] - 1e-9:
                        lowered = level
                    complete, accepted = found, passed
                cand_valid = np.flatnonzero(valid & (progress >= self.min_progress))
                if cand_valid.size:
                    # as far as it can go, what it breaks of the preferred patterns weighed in
                    worth = progress[cand_valid] - 0.5 * soft[cand_valid]
                    r = int(cand_valid[int(np.argmax(worth))])
                    key = (float(progress[r] - 0.5 * soft[r]), -float(soft[r]))
                    if best_valid is None or key > best_valid[:2]:
                        best_valid = (key[0], key[1], r, child.take([r]))
                measure = -float(np.min(priority))
                if measure > best_measure + 0.005:
                    best_measure, improved = measure, level
                r = int(np.argmin(priority))
                if best_any is None or priority[r] < best_any[0]:
                    best_any = (float(priority[r]), 0, child.take([r]))
                children.append((child, priority))
                # run on: the rows that may, from their own position, keeping the parent row
                if j >= self.max_run or not run_on.any():
                    break
                nxt = np.flatnonzero(run_on)
                cont = child.take(nxt)
                cont.hid = carried[nxt]
                cur_runs = cur_runs[free][keep][nxt]
                cur_beam = cont
                cur_parent = np.arange(len(cont))
                cur_heads = cont.heading.copy()
                cur_lengths = run_len[nxt]
                cur_dyaw = np.zeros(len(cont))
            if complete is not None:
                # the best complete plan of this level (every run length was tried)
                if complete[0] <= 1e-9:
                    return self._result(ctx, complete[2], 0, True, "complete", scored, complete[3], 0.0)
                if polish_end is None:
                    first_complete = level
                # complete, but breaking a preferred pattern: look a little further for a plan that
                # keeps more of them, while that still lowers what it breaks
                polish_end = min(first_complete + self.polish, lowered + self.polish_patience)
            if loose is not None and loose_end is None:
                loose_end = level + 2 * self.polish
            if not children:
                reason = "blocked"
                break
            allc = _Beam.concat([c for c, _ in children])
            pr = np.concatenate([p for _, p in children])
            frontier = self._select(ctx, allc, pr)
        if complete is None and refused_best is not None:
            complete = refused_best
        if complete is not None:
            return self._result(ctx, complete[2], 0, True, "complete", scored, complete[3], complete[0])
        if loose is not None:
            return self._result(ctx, loose[2], 0, True, "complete", scored, loose[3], loose[0], fragile=True)
        if best_valid is not None:
            beam = best_valid[3]
            progress, _, _, soft, _ = self._score(ctx, beam)
            return self._result(ctx, beam, 0, True, "complete, not as far as the demonstrations", scored,
                                progress[0], soft[0], short=True)
        if best_any is None:
            return Plan((), ctx.start[None], False, "blocked", scored, ctx.start_yaw[None], self._missing_all())
        beam = best_any[2]
        progress, _, _, soft, _ = self._score(ctx, beam)
        return self._result(ctx, beam, 0, False, reason, scored, progress[0], soft[0])

    def _missing_all(self) -> tuple[Pattern, ...]:
        return tuple(p for p in self.hard_ if p.template not in ("always",))

    def _select(self, ctx: _Context, b: _Beam, priority: np.ndarray) -> _Beam:
        """The best `beam` rows, one per place (a quarter-block cell), way round and progress."""
        cell = np.floor(b.pos / (0.35 * ctx.block)).astype(np.int64)
        loops = np.floor(b.turned / (math.pi / 4)).astype(np.int64)
        changes = b.cnt.sum(axis=1) if b.cnt.shape[1] else np.zeros(len(b), dtype=np.int64)
        key = ((cell[:, 0] * 100003 + cell[:, 1]) * 131 + loops) * 97 + changes
        order = np.argsort(priority, kind="stable")
        _, first = np.unique(key[order], return_index=True)
        chosen = order[np.sort(first)]
        chosen = chosen[np.argsort(priority[chosen], kind="stable")][: self.beam]
        return b.take(chosen)

    def _result(self, ctx: _Context, b: _Beam, r: int, ok: bool, reason: str, scored: int, progress: float,
                soft: float, short: bool = False, fragile: bool = False) -> Plan:
        chain = []
        h = int(b.hid[r])
        while h >= 0:
            parent, p, y = ctx.history[h]
            chain.append((p, y))
            h = parent
        chain.reverse()
        obj = ctx.world.objects[ctx.mover]
        frames = np.repeat(ctx.start[None], len(chain), axis=0)
        yaws = np.repeat(ctx.start_yaw[None], len(chain), axis=0)
        steps: list[dict[str, Any]] = []
        for k, (p, y) in enumerate(chain):
            frames[k, ctx.mover] = p
            yaws[k, ctx.mover] = y
            if k == 0:
                continue
            steps.append({"op": "move", "obj": obj, "x": float(p[0]), "y": float(p[1])})
            if abs(y - chain[k - 1][1]) > 1e-9:
                steps.append({"op": "rotate", "obj": obj, "angle": float(math.remainder(y, 2 * math.pi))})
        failed: tuple[Pattern, ...] = ()
        if not ok:
            row = b.take([r])
            bad_dur = [p for p, v in zip(self.hardc_.dur_patterns, row.hviol[0]) if v > 0]
            bad_p = [p for p, f in zip(self.hardc_.punct_patterns, self.hardc_.punctual_fail(row.first, row.last)[0]) if f]
            failed = tuple(bad_dur + bad_p)
        short = short or (ok and ctx.cramped)  # as far as the table let it: another start may go farther
        return Plan(tuple(steps), frames, ok, reason, scored, yaws, failed, float(progress), float(soft), short,
                    fragile)

    # -- where to begin -----------------------------------------------------------------------------

    def _framed_starts(self) -> tuple[tuple[float, float], ...]:
        """Where each demonstration began, for a concept with two grounds ('between the red block and
        the green block': landmark and landmark2): the mover's first position as (u, v) in the frame
        the two define: u along from the landmark to the second (1 = at it), v how far across the
        line through them (|v|), both in units of the two blocks' distance. A start proposed there in
        another scene is where the teaching began as seen from both blocks (its directions from
        each), whatever their distance and bearing; one on a ring round the landmark is not."""
        from agent.core.concepts import Demonstration

        if not {"theme", "landmark", "landmark2"} <= set(self.concept.roles):
            return ()
        out = []
        for doc in self.concept.demos:
            try:
                demo = Demonstration.from_json(doc)
                i, a, b = (demo.objects.index(demo.binding[r]) for r in ("theme", "landmark", "landmark2"))
            except (ValueError, KeyError):
                continue
            p0 = np.asarray(demo.pos)[0, :, :2]
            d = p0[b] - p0[a]
            gap = float(d @ d)
            if gap <= 0:
                continue
            rel = p0[i] - p0[a]
            out.append((float(rel @ d / gap), abs(float(rel @ np.array([-d[1], d[0]]))) / gap))
        return tuple(out)

    def starts(self, world: World2D, binding: Mapping[str, str], n: int = 6) -> list[tuple[float, float, float]]:
        """Poses (x, y, yaw) to put the mover at first when the action cannot begin where it is:
        from which the confirmed patterns can hold, at about the distance from the landmark the
        demonstrations began at (nearer or farther when the patterns ask), as it stands or squared
        up with the landmark, on the table, reachable by one straight slide that touches nothing;
        the ones that also keep the preferred patterns, are like the demonstrations and are
        nearest first."""
        ctx = self._context(world, binding)
        if ctx.mover == ctx.near:
            return []
        block = ctx.block
        base = float(np.median(self.start_blocks_)) if self.start_blocks_ else 3.0
        scales = np.array([1.0, 0.9, 1.12, 0.8, 1.25, 0.7, 1.45, 0.6, 1.7, 0.5, 2.0, 0.4])
        dists = np.maximum(base * scales, 1.15)
        n_b = 24
        here = math.atan2(*(ctx.start[ctx.mover] - ctx.start[ctx.near])[::-1])
        # and straight off each face of the landmark (where the two can come nearest)
        bearings = np.concatenate([here + np.arange(n_b) * 2 * math.pi / n_b,
                                   ctx.start_yaw[ctx.near] + np.arange(4) * math.pi / 2])
        my_yaw = ctx.start_yaw[ctx.mover]
        yaws = np.unique(np.round([my_yaw, squared_with(my_yaw, ctx.start_yaw[ctx.near])], 9))
        D, B, Y = np.meshgrid(dists, bearings, yaws, indexing="ij")
        D, B, Y = D.ravel(), B.ravel(), Y.ravel()
        pts = ctx.start[ctx.near] + (D * block)[:, None] * np.stack([np.cos(B), np.sin(B)], axis=1)
        framed = np.zeros(len(D), dtype=bool)
        second = ctx.index.get("landmark2")
        if self.framed_starts_ and second is not None and second != ctx.near:
            # and where the teaching began in the frame of the two grounds, on either side of them
            # and a little nearer or farther across (a scene's two blocks stand otherwise apart)
            d = ctx.start[second] - ctx.start[ctx.near]
            across = np.array([-d[1], d[0]])
            uv = np.array([(u, s * v * k) for u, v in self.framed_starts_ for s in (1.0, -1.0)
                           for k in (1.0, 0.8, 1.25, 0.6)])
            extra = ctx.start[ctx.near] + uv[:, :1] * d + uv[:, 1:] * across
            extra = np.repeat(extra, len(yaws), axis=0)
            rel = extra - ctx.start[ctx.near]
            pts = np.concatenate([pts, extra])
            D = np.concatenate([D, np.linalg.norm(rel, axis=1) / block])
            B = np.concatenate([B, np.arctan2(rel[:, 1], rel[:, 0])])
            Y = np.concatenate([Y, np.tile(yaws, len(uv))])
            framed = np.concatenate([framed, np.ones(len(extra), dtype=bool)])
            keep = D > 1.15
            pts, D, B, Y, framed = pts[keep], D[keep], B[keep], Y[keep], framed[keep]
        via = self._ways(ctx, pts, my_yaw, Y)
        free = np.array([w is not None for w in via], dtype=bool)
        if not free.any():
            return []
        pts, D, B, Y, framed = pts[free], D[free], B[free], Y[free], framed[free]
        via = [w for w in via if w is not None]
        vals = self.start_values(world, binding, pts, Y)
        hard_bad = self.start_failures(vals)
        ok = np.array([not bad for bad in hard_bad])
        if not ok.any():
            return []
        pts, D, B, Y, vals, framed = pts[ok], D[ok], B[ok], Y[ok], vals[ok], framed[ok]
        via = [w for w, k in zip(via, ok) if k]
        net = self._net_targets(vals)
        ok = ~np.any(net == 0, axis=1)
        if not ok.any():
            return []
        pts, D, B, Y, vals, framed = pts[ok], D[ok], B[ok], Y[ok], vals[ok], framed[ok]
        via = [w for w, k in zip(via, ok) if k]
        # a distance the end must reach must be reachable on the way in from here: the two
        # footprints, as they stand turned, must fit within it face to face
        reach = np.ones(len(D), dtype=bool)
        u = np.stack([np.cos(B), np.sin(B)], axis=1)
        touch = self._contact(ctx, u, Y, ctx.near) + self.clearance * block
        for other, targets in self._landings(ctx, goal=False):
            if other == ctx.near:
                # as plan() reads it (_within_reach): come straight in, with a tenth of a block kept
                reach &= touch + 0.1 * block <= max(targets) + 1e-9
        if self.distance_goal_ and self.distance_ratio_ < 1:
            # the end the extent asks for, from this start, must leave room for the two blocks
            reach &= touch <= self._goal_distance(world, ctx.start[ctx.near], D * block, touch - self.clearance * block) + 1e-9
        if not reach.any():
            return []
        pts, D, B, Y, vals, framed = pts[reach], D[reach], B[reach], Y[reach], vals[reach], framed[reach]
        via = [w for w, k in zip(via, reach) if k]
        # where it can, begin as the end must be (a relation the slide does not change stays)
        finals = [p for p in self.hard_ if p.template == "final"]
        unmet = np.zeros(len(D))
        for p in finals:
            k = self.kindex_[_key(p)]
            dom = domain_of(F.FEATURES[p.feature], p.op, p.value)
            unmet += ~np.isin(vals[:, k], list(dom))
        soft_bad = np.array([len(bad) for bad in self.start_failures(vals, self.soft_)]) if self.soft_ else np.zeros(len(D))
        travel = np.array([sum(math.dist(p[:2], q[:2]) for p, q in zip([ctx.start[ctx.mover], *w], [*w, t]))
                           for w, t in zip(via, pts)]) / block
        turn = np.abs(Y - my_yaw)
        # where a relation can still end as the demonstrations ended it (_ends_as_shown)
        unlike = ~self._ends_as_shown(vals) if self.shown_ends_ else np.zeros(len(D), dtype=bool)
        # a start in the frame of two grounds is where the teaching began as seen from both blocks,
        # one on a ring round the landmark only as seen from the landmark: the framed ones first (the
        # preferred patterns, which hold one teaching scene's distances, do not rank them)
        like = np.where(framed, 0.0, np.abs(np.log(D / base)) * 2 + soft_bad + (100.0 if framed.any() else 0.0))
        cost = like + 0.5 * unmet + 0.05 * travel + 0.2 * turn + 1.0 * unlike
        # a few proposals, spread out: each next one the cheapest that lies another eighth of a
        # turn round or at another distance, and a second at the same distance costs more
        out, used = [], []
        cost = cost.astype(float).copy()
        for _ in range(n):
            i = int(np.argmin(cost))
            if not np.isfinite(cost[i]):
                break
            used.append((B[i], D[i]))
            out.append((float(pts[i, 0]), float(pts[i, 1]), float(Y[i]), tuple(via[i])))
            same_d = np.abs(np.log(D / D[i])) < 0.2
            near_b = np.abs(np.remainder(B - B[i] + math.pi, 2 * math.pi) - math.pi) < math.pi / 4 - 1e-6
            cost[same_d & near_b & (np.abs(Y - Y[i]) < 1e-6)] = np.inf
            cost[same_d & near_b] += 0.4
            cost[same_d] += 0.4
        return out

    def _contact(self, ctx: _Context, u: np.ndarray, yaw: np.ndarray, other: int) -> np.ndarray:
        """Centre distance (metres) at which the mover, at `yaw`, coming straight in along -u
        (unit vectors, (n, 2), from the other block towards the mover), touches block `other`."""
        q, qy = ctx.start[other], ctx.start_yaw[other]
        lo = np.zeros(u.shape[0])
        hi = np.full(u.shape[0], 2.0 * ctx.block)
        for _ in range(20):  # the gap grows with the distance along a ray from the centre (to 1e-6 blocks)
            mid = (lo + hi) / 2
            gap = square_gap(q + mid[:, None] * u, yaw, q, qy, ctx.block)
            lo, hi = np.where(gap < 0, mid, lo), np.where(gap < 0, hi, mid)
        return hi

    def _ways(self, ctx: _Context, targets: np.ndarray, yaw: float, target_yaw: np.ndarray) -> list:
        """For each target, the waypoints of a way there that touches nothing: () for a straight
        slide turned at the end, one waypoint round what is in the way, or None when none is free.
        A waypoint is (x, y), or (x, y, yaw) when the block turns there before it slides on: a
        block set right next to the landmark, squared up with it, cannot turn there (a square
        reaches out to half its diagonal while it turns), so it turns where it stands, or at the
        waypoint, and slides in already turned."""
        block = ctx.block
        src = ctx.start[ctx.mover]
        n = targets.shape[0]
        turns = np.abs(target_yaw - yaw) > 1e-9
        direct = self._free(ctx, np.broadcast_to(src, targets.shape), targets, np.full(n, yaw), target_yaw)
        out: list = [() if ok else None for ok in direct]
        todo = np.flatnonzero(~direct & turns)
        if todo.size:
            # turned where it stands, then one slide in
            here = np.broadcast_to(src, (todo.size, 2))
            ty = target_yaw[todo]
            first = self._free(ctx, here, here, np.full(todo.size, yaw), ty)
            ok = first & self._free(ctx, here, targets[todo], ty, ty)
            for t, y in zip(todo[ok], ty[ok]):
                out[t] = ((float(src[0]), float(src[1]), float(y)),)
        todo = np.flatnonzero([w is None for w in out])
        if not todo.size:
            return out
        # waypoints on rings round the mover: the first leg is the same for every target
        ang = np.arange(16) * math.pi / 8
        ring = np.concatenate([src + r * block * np.stack([np.cos(ang), np.sin(ang)], axis=1) for r in (2.5, 5.0)])
        m = ring.shape[0]
        leg1 = self._free(ctx, np.broadcast_to(src, ring.shape), ring, np.full(m, yaw), np.full(m, yaw))
        ring = ring[leg1]
        if not ring.shape[0]:
            return out
        tt = targets[todo]
        a0 = np.repeat(ring, tt.shape[0], axis=0)
        a1 = np.tile(tt, (ring.shape[0], 1))
        ty = np.tile(target_yaw[todo], ring.shape[0])
        leg2 = self._free(ctx, a0, a1, np.full(a0.shape[0], yaw), ty).reshape(ring.shape[0], tt.shape[0])
        # or turned at the waypoint, then slid in turned
        spun = (self._free(ctx, a0, a0, np.full(a0.shape[0], yaw), ty) & self._free(ctx, a0, a1, ty, ty)) \
            .reshape(ring.shape[0], tt.shape[0]) & ~leg2 & turns[todo][None]
        length = (np.linalg.norm(ring - src, axis=1)[:, None] + np.linalg.norm(tt[None] - ring[:, None], axis=2))
        length = np.where(leg2 | spun, length, np.inf)
        best = np.argmin(length, axis=0)
        for j, t in enumerate(todo):
            if np.isfinite(length[best[j], j]):
                w = tuple(float(v) for v in ring[best[j]])
                out[t] = ((*w, float(target_yaw[t])),) if spun[best[j], j] else (w,)
        return out

    def like_demos(self, world: World2D, binding: Mapping[str, str]) -> bool:
        """Whether the mover stands about as far from the landmark as the demonstrations began
        (within a factor of two)."""
        ctx = self._context(world, binding)
        if not self.start_blocks_ or ctx.mover == ctx.near:
            return True
        return abs(math.log(ctx.d0 / ctx.block / float(np.median(self.start_blocks_)))) <= math.log(2.0)

    def start_ok(self, world: World2D, binding: Mapping[str, str], preferred: bool = False) -> list[Pattern]:
        """The confirmed patterns (with preferred: the preferred ones) that cannot hold on any
        plan from the scene as it is (none: it may begin here)."""
        ctx = self._context(world, binding)
        vals = self.start_values(world, binding, ctx.start[ctx.mover][None], ctx.start_yaw[ctx.mover][None])
        return list(dict.fromkeys(self.start_failures(vals, self.soft_ if preferred else None)[0]))

    def clearing(self, world: World2D, binding: Mapping[str, str]) -> list[tuple[str, float, float]]:
        """Moves that take the blocks no role binds out of the action's way: each one near the
        landmark (within the reach of the demonstrations) to the nearest free place beyond that
        reach, by a straight slide that touches nothing (a block that stands nearer another than
        the gap kept may part from it: one right beside the landmark is what most needs moving).
        The patterns say nothing about these blocks, so moving them first changes nothing learned."""
        block = world.block_size
        if "landmark" not in binding:
            return []
        near = world.objects.index(binding["landmark"])
        bound = {world.objects.index(o) for o in binding.values() if o in world.objects}
        pos = np.asarray(world.pos, dtype=float).copy()
        yaws = world.yaws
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
            others = [j for j in range(len(world.objects)) if j != i]

            def clear(a, b):
                # a block that starts nearer another than the gap kept may part from it, never close in
                return all(slide_gap(a, b, yaws[i], pos[j], yaws[j], block)
                           >= min(0.25 * block, float(square_gap(a, yaws[i], pos[j], yaws[j], block)) - 1e-9)
                           for j in others)

            targets = [pos[near] + r * np.array([math.cos(base + off), math.sin(base + off)])
                       for off in sorted((k * math.pi / 8 for k in range(16)),
                                         key=lambda a: abs(math.remainder(a, 2 * math.pi)))
                       for r in (reach + block, reach + 3 * block)]
            targets = [t for t in targets if not np.any(np.abs(t) > half)]
            target = next((t for t in targets if clear(pos[i], t)), None)
            if target is not None:
                moves.append((world.objects[i], float(target[0]), float(target[1])))
                pos[i] = target
        return moves

    def on_the_way_round(self, world: World2D, binding: Mapping[str, str], objs: Sequence[str]) -> bool:
        """Whether one of the blocks `objs` stands on the way round the landmark from where the
        mover is (for a concept that goes round it): about as far from the landmark as the mover
        (the patterns keep that distance about the same), so that going round must bend past it."""
        if not self.round_:
            return False
        ctx = self._context(world, binding)
        if ctx.mover == ctx.near:
            return False
        q = ctx.start[ctx.near]
        r = ctx.d0
        for obj in objs:
            if obj in world.objects:
                d = float(np.linalg.norm(ctx.start[world.objects.index(obj)] - q))
                if abs(d - r) < (1.0 + self.clearance + 0.5) * ctx.block:
                    return True
        return False

    def overshoot(self, plan: Plan, world: World2D, binding: Mapping[str, str]) -> float:
        """How much farther round the landmark a plan goes than the demonstrations did (0 when it
        does not): a plan that had to detour round another block."""
        if self.sweep_ <= 0.5 or "theme" not in binding or "landmark" not in binding or plan.frames.shape[0] < 2:
            return 0.0
        mover, near = world.objects.index(binding["theme"]), world.objects.index(binding["landmark"])
        rel = plan.frames[:, mover] - plan.frames[:, near]
        ang = np.arctan2(rel[:, 1], rel[:, 0])
        turned = float(np.sum(np.remainder(np.diff(ang) + math.pi, 2 * math.pi) - math.pi))
        return max(0.0, abs(turned) / self.sweep_ - 1.2)


def driven_points(plan: Plan, speed: float, rate: float, angular_speed: float, *, keep: float,
                  physics_hz: float, reached_m: float, reached_rad: float, settle_s: float,
                  at_rest_m_s: float, at_rest_rad_s: float,
                  offset: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plan as a driven executor slides and records it: times, positions (n, n_objects, 2)
    and yaws (n, n_objects) sampled at `rate` Hz. Each step's commanded pose advances at `speed`
    m/s (or turns at `angular_speed` rad/s) once a physics step (`physics_hz`); the block follows
    it with a lag of which it keeps the fraction `keep` each physics step, so it gathers speed
    from rest and runs on after the last command; then it settles until it is within
    `reached_m` (`reached_rad`) of the last command and at rest (`at_rest_m_s`,
    `at_rest_rad_s`), for at most `settle_s`. A sample is taken every physics_hz / rate physics
    steps counted from the start of the whole plan (`offset` physics steps already counted), as
    a recorder does: the samples do not fall on the plan's corners, and how long a block settles
    moves them for the steps after.

    Read as slid at an even speed from corner to corner instead, a plan whose relation changes
    on the edge of its threshold over the first or the last slide read as planned and was
    executed the other way (perform.plan_check); this recording's key frames fall where the
    executed action's will."""
    frames = np.asarray(plan.frames, dtype=float)
    yaws = np.asarray(plan.yaws, dtype=float) if plan.yaws is not None else np.zeros(frames.shape[:2])
    dt = 1.0 / physics_hz
    every = max(1, int(round(physics_hz / rate)))
    pos, yaw = frames[0].copy(), yaws[0].copy()
    out_pos, out_yaw = [pos.copy()], [yaw.copy()]
    count = int(offset)

    def tick(goal_p: np.ndarray, goal_y: np.ndarray) -> tuple[float, float]:
        """One physics step towards the commanded pose: the block's speed over it."""
        nonlocal pos, yaw, count
        nxt_p, nxt_y = goal_p + keep * (pos - goal_p), goal_y + keep * (yaw - goal_y)
        v_p = float(np.max(np.linalg.norm(nxt_p - pos, axis=1))) / dt
        v_y = float(np.max(np.abs(nxt_y - yaw))) / dt
        pos, yaw = nxt_p, nxt_y
        count += 1
        if count % every == 0:
            out_pos.append(pos.copy())
            out_yaw.append(yaw.copy())
        return v_p, v_y

    for k in range(1, frames.shape[0]):
        a, b, ya, yb = frames[k - 1], frames[k], yaws[k - 1], yaws[k]
        for start_p, end_p, start_y, end_y, size, pace in ((a, b, ya, ya, float(np.max(np.linalg.norm(b - a, axis=1))), speed),
                                                           (b, b, ya, yb, float(np.max(np.abs(yb - ya))), angular_speed)):
            if size <= 1e-9:
                continue
            n = max(1, int(math.ceil(size / (pace * dt))))
            v_p = v_y = math.inf
            for i in range(1, n + 1):
                v_p, v_y = tick(start_p + (end_p - start_p) * (i / n), start_y + (end_y - start_y) * (i / n))
            for _ in range(int(round(settle_s / dt))):
                if (float(np.max(np.linalg.norm(pos - end_p, axis=1))) < reached_m and v_p < at_rest_m_s
                        and float(np.max(np.abs(yaw - end_y))) < reached_rad and v_y < at_rest_rad_s):
                    break
                v_p, v_y = tick(end_p, end_y)
    pos_arr, yaw_arr = np.asarray(out_pos), np.asarray(out_yaw)
    return np.arange(pos_arr.shape[0]) / rate, pos_arr, yaw_arr
