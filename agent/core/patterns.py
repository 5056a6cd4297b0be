"""The paper's five pattern templates, evaluated on feature series, and pattern mining.

A *series* is one feature under one binding in one demonstration: int codes over the
key frames, shape (n_frames,), UNDEFINED where the feature has no value. Bindings are
static (request roles such as theme and landmark) or the paper's dynamic binding
(last moved block, block moved next) for multi-object actions (section 3.2).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from agent.core import features as F
from agent.core.concepts import (
    DYNAMIC_ROLES,
    ORDERING_OPERATORS,
    VALUE_TEMPLATES,
    Demonstration,
    DemoError,
    Pattern,
    PatternError,
    binding_objects,
)
from agent.core.preprocess import Preprocess, debounce, points, preprocess_with_gaps

UNDEFINED = F.UNDEFINED

LEARN_PARAMS: Mapping[str, Mapping[str, Any]] = {
    # Per key frame (about half a block of motion apart, see Preprocess.key_step),
    # in block sizes: a block that moved less than a quarter block between key frames
    # is still, and QTC and motion direction ignore drift under the same quarter
    # block, so that a still block also has no direction and approaches nothing.
    "mos": {"q": 0.25},
    "qtc_c1": {"q": 0.25},
    "qtc_c2": {"q": 0.25},
    "qtc_c3": {"q": 0.25},
    "qtc_c4": {"q": 0.25},
    "move_dir": {"q": 0.25},
    # a turn of under 0.1 rad (6 degrees) between key frames is the tracker's jitter
    "turn": {"threshold": 0.1},
}
"""Feature parameters the learner uses on key frames (block sizes), over the defaults."""


def learn_params(overrides: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, dict[str, Any]]:
    """LEARN_PARAMS with per-feature overrides merged in (unknown features fail)."""
    out = {name: dict(v) for name, v in LEARN_PARAMS.items()}
    for name, params in (overrides or {}).items():
        F.FEATURES[name]  # raises UnknownName listing the known ones
        out.setdefault(name, {}).update(params)
    return out


def scaled_params(overrides: Mapping[str, Mapping[str, Any]] | None, factor: float) -> dict[str, dict[str, Any]]:
    """learn_params(overrides) with every length parameter of every feature (distance bounds,
    motion quanta; FeatureType.length_params) multiplied by `factor`."""
    out = learn_params(overrides)
    for feature in F.FEATURES:
        for name in feature.length_params:
            value = out.get(feature.name, {}).get(name, feature.defaults[name])
            value = tuple(v * factor for v in value) if isinstance(value, (tuple, list)) else value * factor
            out.setdefault(feature.name, {})[name] = value
    return out


# -- operators on codes -------------------------------------------------------

def compare(op: str, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Elementwise `a op b` on int codes (ordered alphabets compare by code)."""
    if op == "=":
        return a == b
    if op == "!=":
        return a != b
    if op == "<":
        return a < b
    if op == "<=":
        return a <= b
    if op == ">":
        return a > b
    if op == ">=":
        return a >= b
    raise PatternError(f"unknown operator {op!r}")


def domain_of(feature: F.FeatureType, op: str, value: str) -> frozenset[int]:
    """The codes a value pattern `f op value` admits."""
    codes = np.arange(len(feature.alphabet))
    v = feature.code(value)
    return frozenset(int(c) for c in codes[compare(op, codes, np.full_like(codes, v))])


def check_pattern(p: Pattern) -> F.FeatureType:
    """Validate a pattern against its feature type; return the feature type."""
    feature = F.FEATURES[p.feature]
    if p.op in ORDERING_OPERATORS and not feature.ordered:
        raise PatternError(f"operator {p.op!r} needs an ordered alphabet; {feature.name} is unordered")
    if len(p.roles) != feature.arity:
        raise PatternError(f"{feature.name} takes {feature.arity} object(s), the pattern binds {len(p.roles)}")
    if p.value is not None:
        feature.code(p.value)
    return feature


# -- series -------------------------------------------------------------------

@dataclass(frozen=True, slots=True, eq=False)
class DemoSeries:
    """All feature series of one preprocessed demonstration, keyed by (feature, roles)."""

    series: Mapping[tuple[str, tuple[str, ...]], np.ndarray]
    """Codes over key frames (or over movement segments for dynamic bindings)."""
    demo: Demonstration
    """The preprocessed demonstration the series came from."""


def movement_segments(demo: Demonstration, q: float) -> list[tuple[int, int, int]]:
    """Segments (mover index, first frame, last frame) of one object moving at a time.

    The mover of a frame transition is the object that moved most, if it moved more
    than `q` (position units); consecutive transitions with one mover form a segment.
    With heights, motion is in space: lifting a block and setting it down are part of its move.
    """
    steps = np.linalg.norm(np.diff(points(demo), axis=0), axis=2)  # (n_frames-1, n_objects)
    segs: list[tuple[int, int, int]] = []
    for i in range(steps.shape[0]):
        k = int(np.argmax(steps[i]))
        if steps[i, k] <= q:
            continue
        if segs and segs[-1][0] == k and segs[-1][2] == i:
            segs[-1] = (k, segs[-1][1], i + 1)
        else:
            segs.append((k, i, i + 1))
    return segs


def _turned(demo: Demonstration, params: Mapping[str, Mapping[str, Any]]) -> np.ndarray:
    """Which objects turned while they were shown (more than twice the turn feature's threshold
    from their first orientation, a square's quarter-turn symmetry allowed for), shape (n_objects,)."""
    if demo.yaw is None or demo.n_frames == 0:
        return np.zeros(demo.n_objects, dtype=bool)
    turn = F.resolve_params(F.FEATURES["turn"], params.get("turn"), demo.block_size)
    period = 2 * np.pi / int(turn["symmetry"])
    off = np.mod(demo.yaw - demo.yaw[:1] + period / 2, period) - period / 2
    return np.abs(off).max(axis=0) > 2 * float(turn["threshold"])


STEADY_TURN = math.radians(10.0)
"""Hysteresis of the relations that depend on which way the table is turned (the compass
sectors of a direction): a key frame keeps the value before it while the table turned this
far either way would still read that value. A slide along a sector's edge is not a change of
direction at every key frame, the way a person does not see a block that drifts a degree past
north-east as turning east and back; on rotated recordings, such flicker turned "keeps heading
the same way" false on demonstrations a person calls straight. The last key frame of a state
relation is read as it stands: where a block ends is seen best, and "is it east at the end?" does
not depend on the way it came."""


@functools.lru_cache(maxsize=None)
def turn_dependent(name: str) -> bool:
    """Whether feature `name` reads differently on the same track turned as a whole (a probe:
    a random track and the same track turned, yaws with it)."""
    feature = F.FEATURES[name]
    if feature.needs_z:
        return False
    rng = np.random.default_rng(0)
    pos = np.cumsum(rng.normal(0.0, 0.6, (12, 2, 2)), axis=0)
    yaw = np.cumsum(rng.normal(0.0, 0.2, (12, 2)), axis=0)
    a = F.compute_all(F.Track(pos=pos, yaw=yaw), {}, block_size=1.0, names=[name])[name]
    for angle in (0.7, 2.1):
        b = F.compute_all(F.Track(pos=_turn(pos, angle), yaw=yaw + angle), {}, block_size=1.0, names=[name])[name]
        if not np.array_equal(a, b):
            return True
    return False


def _turn(pos: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    out = np.array(pos, dtype=float, copy=True)
    out[..., :2] = pos[..., :2] @ np.array([[c, s], [-s, c]])
    return out


def turned(demo: Demonstration, angle: float) -> Demonstration:
    """The recording with the whole table turned by `angle` (radians, counter-clockwise) about the
    middle of what was shown: positions turned, yaws with them."""
    pos = np.asarray(demo.pos, dtype=float)
    centre = np.nanmean(pos[..., :2].reshape(-1, 2), axis=0)
    out = pos.copy()
    out[..., :2] = _turn(pos[..., :2] - centre, angle) + centre
    yaw = None if demo.yaw is None else np.asarray(demo.yaw, dtype=float) + angle
    return dataclasses.replace(demo, pos=out, yaw=yaw)


def _steadied(codes: dict, kd: Demonstration, params, mined) -> dict:
    """The codes of the turn-dependent features with STEADY_TURN hysteresis (see there)."""
    names = [f.name for f in mined if turn_dependent(f.name)]
    if not names or STEADY_TURN <= 0:
        return codes
    readings = [F.compute_all(F.Track(pos=_turn(kd.pos, a), yaw=None if kd.yaw is None else kd.yaw + a, z=kd.z),
                              params, block_size=kd.block_size, names=names) for a in (-STEADY_TURN, STEADY_TURN)]
    out = dict(codes)
    for name in names:
        c = np.array(codes[name], copy=True)
        others = [r[name] for r in readings]
        for t in range(1, c.shape[0]):
            prev = c[t - 1]
            keep = (prev != UNDEFINED) & (c[t] != UNDEFINED) & (c[t] != prev) \
                & np.any([o[t] == prev for o in others], axis=0)
            c[t] = np.where(keep, prev, c[t])
        if not F.FEATURES[name].undefined_first:
            c[-1] = codes[name][-1]  # where a state ends is read as it stands, seen best (as debounce keeps it)
        out[name] = c
    return out


def lifted(demo: Demonstration, rise: float = 0.5) -> bool:
    """Whether some block went up or down by more than `rise` block sizes during the demo
    (only then do relations about heights say anything)."""
    if demo.z is None or demo.n_frames == 0:
        return False
    return bool(np.max(np.ptp(demo.z, axis=0)) > rise * demo.block_size)


def demo_series(
    demo: Demonstration,
    roles: Sequence[str],
    dynamic: bool = False,
    params: Mapping[str, Mapping[str, Any]] | None = None,
    pp: Preprocess | None = None,
    is_preprocessed: bool = False,
) -> DemoSeries:
    """Compute every feature under every binding of `roles` (and the dynamic roles)."""
    pp = pp or Preprocess()
    if is_preprocessed:
        kd, gaps = demo, np.zeros(demo.n_frames, dtype=bool)
    else:
        kd, gaps = preprocess_with_gaps(demo, pp)
    params = learn_params(params)
    track = F.Track(pos=kd.pos, yaw=kd.yaw, z=kd.z)
    # a feature about heights cannot vary in a demo without them, or in one where no block
    # ever left the table (a slide recorded in 3-D); one about orientations cannot be seen in
    # a demo without them: neither is mined there
    mined = [f for f in F.FEATURES if (not f.needs_z or lifted(kd)) and (not f.needs_yaw or kd.yaw is not None)]
    raw = F.compute_all(track, params, block_size=kd.block_size, names=[f.name for f in mined])
    for name, c in raw.items():
        if F.FEATURES[name].undefined_first and gaps.any():
            c = c.copy()
            c[gaps] = UNDEFINED  # motion across an unobserved gap is unknown
            raw[name] = c
    codes = _steadied(raw, kd, params, mined)
    idx = binding_objects(kd, roles)
    turned = _turned(kd, params)
    out: dict[tuple[str, tuple[str, ...]], np.ndarray] = {}
    for feature in mined:
        c = codes[feature.name]
        if feature.arity == 1:
            for role, i in zip(roles, idx):
                out[(feature.name, (role,))] = debounce(c[:, i], pp.min_run, not feature.undefined_first)
        else:
            for (ra, ia), (rb, ib) in itertools.permutations(zip(roles, idx), 2):
                if feature.needs_yaw and turned[ib]:
                    # read off the sides of a block that turned while it was shown, lining up
                    # changes with the turning itself: the relation says nothing on its own
                    continue
                out[(feature.name, (ra, rb))] = debounce(c[:, ia, ib], pp.min_run, not feature.undefined_first)
    if dynamic:
        mos_q = F.resolve_params(F.FEATURES["mos"], params.get("mos"), kd.block_size)["q"]
        segs = movement_segments(kd, mos_q)
        for feature in mined:
            if feature.arity != 2:
                continue
            c = raw[feature.name]  # where each block was put, read as it stands (no hysteresis)
            vals = [c[end, segs[s - 1][0], segs[s][0]] for s, (_, _, end) in enumerate(segs)
                    if s > 0 and segs[s - 1][0] != segs[s][0]]
            out[(feature.name, DYNAMIC_ROLES)] = np.asarray(vals, dtype=np.int8)
    return DemoSeries(series=out, demo=kd)


# -- evaluating one pattern ---------------------------------------------------

def _defined(s: np.ndarray) -> np.ndarray:
    return s[s != UNDEFINED]


def holds(p: Pattern, s: np.ndarray) -> tuple[float, int]:
    """How well pattern `p` holds on one series: (fraction in [0, 1], observations).

    initial/final/start_end are judged once per series (fraction 0 or 1); always is
    the fraction of defined frames in the domain; step the fraction of consecutive
    defined pairs satisfying the operator. No observation gives (nan, 0).
    """
    feature = F.FEATURES[p.feature]
    d = _defined(s).astype(int)
    if d.shape[0] == 0:
        return float("nan"), 0
    if p.template in VALUE_TEMPLATES:
        dom = np.zeros(len(feature.alphabet), dtype=bool)
        dom[list(domain_of(feature, p.op, p.value))] = True
        if p.template == "initial":
            return float(dom[d[0]]), 1
        if p.template == "final":
            return float(dom[d[-1]]), 1
        return float(dom[d].mean()), int(d.shape[0])
    if p.template == "step":
        if d.shape[0] < 2:
            return float("nan"), 0
        ok = compare(p.op, d[:-1], d[1:])
        return float(ok.mean()), int(ok.shape[0])
    if d.shape[0] < 2:
        return float("nan"), 0
    return float(compare(p.op, np.array([d[0]]), np.array([d[-1]]))[0]), 1


def support(p: Pattern, demos: Sequence[DemoSeries]) -> tuple[float, int]:
    """probability(p) over demonstrations (mean of per-demo fractions) and observations."""
    fracs, n = [], 0
    for ds in demos:
        s = ds.series.get((p.feature, tuple(p.roles)))
        if s is None:
            continue
        frac, obs = holds(p, s)
        if obs:
            fracs.append(frac)
            n += obs
    if not fracs:
        return 0.0, 0
    return float(np.mean(fracs)), n


# -- candidates ---------------------------------------------------------------

def value_patterns(feature: F.FeatureType, template: str, roles: tuple[str, ...]) -> list[Pattern]:
    """Every value pattern over `feature`, one per distinct non-empty, non-full domain.

    Equivalent patterns (mos != s and mos = m) are one: the first spelling in the
    order = , <= , >= , < , > , != is kept, so the plainest words describe it.
    """
    ops = ("=", "<=", ">=", "<", ">", "!=") if feature.ordered else ("=", "!=")
    seen: set[frozenset[int]] = set()
    out = []
    for op in ops:
        for value in feature.alphabet:
            dom = domain_of(feature, op, value)
            if not dom or len(dom) == len(feature.alphabet) or dom in seen:
                continue
            seen.add(dom)
            out.append(Pattern(template, feature.name, roles, op, value))
    return out


def relation_patterns(feature: F.FeatureType, template: str, roles: tuple[str, ...]) -> list[Pattern]:
    ops = ("=", "!=", "<", "<=", ">", ">=") if feature.ordered else ("=", "!=")
    return [Pattern(template, feature.name, roles, op) for op in ops]


def candidates(bindings: Iterable[tuple[str, tuple[str, ...]]]) -> list[Pattern]:
    """All patterns of the five templates over the given (feature, roles) bindings."""
    out: list[Pattern] = []
    for name, roles in bindings:
        feature = F.FEATURES[name]
        for template in VALUE_TEMPLATES:
            out.extend(value_patterns(feature, template, roles))
        for template in ("step", "start_end"):
            out.extend(relation_patterns(feature, template, roles))
    return out


@dataclass(frozen=True, slots=True)
class Mined:
    """A candidate pattern with its evidence and confidence."""

    pattern: Pattern
    probability: float
    """Fraction of demonstrations (and frames, for always/step) on which it holds."""
    q: float
    """The paper's confidence q(p) = probability * bias(domain) / |domain|."""
    observations: int
    """Frames or demos behind `probability`: more evidence is asked about first on ties."""

    def to_json(self) -> dict[str, Any]:
        return {**self.pattern.to_json(), "probability": round(self.probability, 4),
                "q": round(self.q, 4), "observations": self.observations}


def confidence(p: Pattern, probability: float) -> float:
    """q(p) of DESIGN.md section 3; value-free patterns have |domain| = 1 and bias 1."""
    if p.template not in VALUE_TEMPLATES:
        return probability
    feature = F.FEATURES[p.feature]
    dom = domain_of(feature, p.op, p.value)
    return probability * sum(feature.bias[v] for v in dom) / len(dom)


def mine(
    demos: Sequence[DemoSeries],
    min_probability: float = 0.0,
) -> list[Mined]:
    """Score every candidate over the bindings the demos share.

    Equivalent patterns (qdc(a,b) and qdc(b,a); qtc_c1(b,a) and qtc_c2(a,b)) are all
    scored here; the question queue keeps one of each (scoring.distinct).
    """
    if not demos:
        raise DemoError("mining needs at least one demonstration")
    keys = [k for k in demos[0].series if all(k in ds.series for ds in demos[1:])]
    out: list[Mined] = []
    for p in candidates(keys):
        prob, obs = support(p, demos)
        if obs == 0 or prob < min_probability:
            continue
        out.append(Mined(p, prob, confidence(p, prob), obs))
    return out
