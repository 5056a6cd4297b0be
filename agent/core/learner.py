"""From demonstrations to a question queue, from answers to a concept, and back again:
recognising which learned concepts a new demonstration is an instance of."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from agent.core.concepts import DYNAMIC_ROLES, Concept, Demonstration, DemoError, Pattern
from agent.core.contrast import contrasts
from agent.core.features import FEATURES, UNDEFINED, swept
from agent.core.patterns import (STEADY_TURN, DemoSeries, Mined, compare, demo_series, holds, learn_params, mine,
                                 scaled_params, turn_dependent, turned)
from agent.core.preprocess import Preprocess, renoised
from agent.core.scoring import DEFAULT_THRESHOLD, QuestionQueue, implies

RECOGNITION_FRACTION = 0.9
"""An always/step pattern holds on a demo when it holds on this fraction of its frames
(the rest is what noise handling could not remove)."""


def fraction_ok(p: Pattern, fraction: float, min_fraction: float = RECOGNITION_FRACTION) -> bool:
    """Whether p counts as holding on a demo where it held on `fraction` of it:
    durative patterns on at least `min_fraction` of the frames, punctual ones exactly."""
    if fraction is None or np.isnan(fraction):
        return False
    return fraction >= min_fraction if p.template in ("always", "step") else fraction == 1.0


CONTRAST_MARGIN = 0.1
"""A pattern tells a contrast (agent.core.contrast) from the demonstration when recognition
rejects the contrast and the pattern holds on a fraction of it at least this much smaller than
on the demonstration: broken by the alternative, not by the demonstration's own noise."""

RECOGNITION_TOLERANCE = 0.7
"""Recognition: a confirmed durative pattern holds on a demonstration judged against the concept
when it holds on this fraction of its key frames (people are not as exact as a plan)."""

RECOGNITION_MARGIN = 0.05
"""Recognition: a confirmed pattern holds when it holds with every length threshold of the
features (distance bands, motion quanta) this fraction larger or smaller: a person who starts
2.9 blocks away and comes back to 3.1 came back "about the same distance", though the bands'
bound is 3. Calibrated on the tuning recordings (bench/teach.py --calibrate).
"""

FIRM_KEY_STEPS = (0.8,)
"""Firm evidence: a pattern is a question only when the demonstration keeps it on every key
frame also when its key frames are taken at these multiples of the key step (a relation that
only one grid of key frames kept is not what the person showed). Only finer grids: a coarser
one drops key frames a short demonstration needs (a three-frame stack lost its "always under")."""

FIRM_NOISE_DRAWS = 3
"""Firm evidence: ... and on each of this many readings of the recording with its own tracking
noise drawn again (agent.core.preprocess.renoised). bench/teach.py --perturbed, before and after
both: questions per lesson mean 3.5 -> 3.3 as recorded, 5.1 -> 4.4 with 4 mm more jitter, 4.1 ->
3.6 at half the frame rate, 3.9 -> 3.6 turned; recognition among known concepts 0.92/0.05 both."""

FIRM_TURNS = (-STEADY_TURN, STEADY_TURN)
"""Firm evidence: ... and with the whole recording turned by these angles (radians), when some
candidate is about a relation to the compass (patterns.turn_dependent) and the lesson is not about
where each block was put (the dynamic binding, read as it stands): that the block "ends up on
a different side" of the other than it started, read off a circle that closed 4 degrees short of
its start across a compass sector's edge, is a fact of how the table stood, not of what was shown.
bench/teach.py --perturbed before/after (median (max, mean)): as recorded 3 (8, 3.4) -> 3 (8, 3.2),
turned 4 (8, 3.7) -> 3 (8, 3.5), 4 mm more jitter 4.5 (10, 4.5) -> 4 (10, 4.3), half the frame rate
3 (8, 3.6) -> 3 (8, 3.8), half speed 4 (8, 3.8) -> 4 (8, 4.0); recognition among known concepts
0.92/0.05 -> 0.92/0.06, held out 0.84/0.07 -> 0.84/0.09."""

PREFERRED_AGREEMENT = 0.3
"""Recognition: of the patterns the demonstration showed but nobody was asked about
(Concept.preferred), at least this fraction must hold too: a demonstration that keeps what
was confirmed and breaks most of what was shown is not the same action.

The values were chosen with bench/teach.py --calibrate on the Session1 recordings of the real
development set (their lessons judging each other among known concepts, recognize_among),
with Session2 kept out: the most accepted of their own action with at most 10% of the others,
of equals the largest agreement. The bench prints the acceptance rates on all 40 and on
Session2 alone."""

SWEEP_FACTOR = 2.0
"""Recognition: a demonstration goes round the landmark about as far as the teaching ones went
(the concept's extent.sweep) when neither is more than this factor of the other, each counted
as at least SWEEP_FLOOR. A demonstration of "past" (65-110 degrees round the landmark in the
development recordings) is no "around" (270-360), whatever patterns both keep; a "toward" that
bends a little is still a "toward".

Chosen with bench/teach.py --calibrate on the Session1 recordings (Session2 kept out): with no
such check a concept alone accepted 16% of the other actions' recordings there ("past" took most
of the "around" ones); a factor of 2 at every floor from 45 to 150 degrees, 2.5 up to 120 and 1.5
from 90 gave the same best figures (own 1.00, others 0.00 among known concepts and 0.07 alone);
this is the middle of that region. On the held-out Session2: own 0.84 -> 0.87 and others 0.08 ->
0.04 among known concepts, 0.87 / 0.14 -> 0.87 / 0.08 alone (a "next to" there swept 142
degrees: a floor under 75 degrees would have lost it)."""

SWEEP_FLOOR = float(np.pi / 2)
"""See SWEEP_FACTOR: going less than a quarter turn round the landmark counts as a quarter turn
(a straight slide past a block sweeps some angle too; only a clear difference in how far round
tells actions apart)."""


def sweep_of(demo: Demonstration) -> float | None:
    """How far (radians, unsigned) the theme goes round the landmark in `demo`, as the
    concept's extent.sweep measures its teaching demonstrations; None without both roles."""
    theme, landmark = demo.binding.get("theme"), demo.binding.get("landmark")
    if theme not in demo.objects or landmark not in demo.objects or theme == landmark:
        return None
    pos = np.asarray(demo.pos, dtype=float)
    if pos.shape[0] < 2:
        return None
    return abs(swept(pos[:, demo.objects.index(theme), :2] - pos[:, demo.objects.index(landmark), :2]))


def taught_sweep(concept: Concept) -> float | None:
    """How far the concept's teaching demonstrations went round the landmark (extent.sweep), or
    None for a concept without a landmark or from before extents had a sweep."""
    return (concept.extent or {}).get("sweep") if "landmark" in concept.roles else None


def sweep_agrees(taught: float | None, shown: float | None, factor: float | None = SWEEP_FACTOR,
                 floor: float = SWEEP_FLOOR) -> bool:
    """Whether a demonstration that went `shown` round the landmark went about as far as the
    teaching ones (`taught`, the concept's extent.sweep): SWEEP_FACTOR. True when either is unknown."""
    if factor is None or taught is None or shown is None:
        return True
    a, b = max(shown, floor), max(taught, floor)
    return max(a / b, b / a) <= factor + 1e-9


@dataclass
class Lesson:
    """One learning episode: the demos, what was mined from them, and the queue."""

    demos: list[Demonstration]
    roles: tuple[str, ...]
    dynamic: bool
    params: dict[str, dict[str, Any]]
    pp: Preprocess
    series: list[DemoSeries]
    mined: list[Mined]
    queue: QuestionQueue
    known: tuple[Pattern, ...] = ()
    """Patterns already confirmed for a parent concept: true here, never asked again."""


def start_lesson(
    demos: Sequence[Demonstration],
    roles: Sequence[str],
    dynamic: bool = False,
    params: Mapping[str, Mapping[str, Any]] | None = None,
    pp: Preprocess | None = None,
    threshold: float = DEFAULT_THRESHOLD,
    known: Iterable[Pattern] = (),
    known_false: Iterable[Pattern] = (),
    decisive: bool = True,
) -> Lesson:
    """Preprocess, mine and queue: everything up to the first question.

    With `decisive` (the default) a pattern is asked only when its answer changes what the
    agent does: it held on every demonstration and fails on a contrast that no answer has
    settled (agent.core.contrast, scoring.QuestionQueue); without, every pattern above the
    threshold is asked (the paper's queue as it stands)."""
    if not demos:
        raise DemoError("a lesson needs at least one demonstration")
    pp = pp or Preprocess()
    merged = learn_params(params)
    roles = tuple(roles)
    series = [demo_series(d, roles, dynamic=dynamic, params=merged, pp=pp) for d in demos]
    mined = mine(series)
    known = tuple(known)
    signatures = shown = firm = None
    if decisive:
        candidates = [m.pattern for m in mined if m.q > threshold]
        signatures, shown = contrast_signatures(candidates + list(known), series, roles, dynamic, merged, pp)
        # firm evidence: kept on every key frame as the thresholds read it, and RECOGNITION_MARGIN larger
        # or smaller (a start 2.9 blocks away is "within 3 blocks" only by a hair's breadth)
        near = [demo_series(d, roles, dynamic=dynamic, params=scaled_params(merged, 1.0 + m), pp=pp)
                for m in (-RECOGNITION_MARGIN, RECOGNITION_MARGIN) for d in demos]
        # ... and read at other key steps and with the recording's own tracking noise drawn again:
        # what a key frame's grid or one reading of the tracker decides is not what was shown
        near += [demo_series(d, roles, dynamic=dynamic, params=merged, pp=dataclasses.replace(pp, key_step=pp.key_step * f))
                 for f in FIRM_KEY_STEPS for d in demos]
        rng = np.random.default_rng(0)  # the same lesson asks the same questions every time
        near += [demo_series(renoised(d, rng), roles, dynamic=dynamic, params=merged, pp=pp)
                 for _ in range(FIRM_NOISE_DRAWS) for d in demos]
        # ... and with the whole table turned a little either way: a relation to the compass that a
        # turn of the table by STEADY_TURN reads otherwise is not what the person showed (not in the
        # dynamic binding: where each block was put is read as it stands, without the hysteresis)
        if not dynamic and any(turn_dependent(p.feature) for p in candidates):
            near += [demo_series(turned(d, a), roles, dynamic=dynamic, params=merged, pp=pp)
                     for a in FIRM_TURNS for d in demos]
        firm = {p: all(_fraction(p, ds.series.get((p.feature, tuple(p.roles)))) >= 1.0 - 1e-9 for ds in series + near)
                for p in candidates}
    queue = QuestionQueue.build(mined, threshold=threshold, known=known, known_false=known_false,
                                signatures=signatures, shown=shown, firm=firm)
    return Lesson(list(demos), roles, dynamic, merged, pp, series, mined, queue, known)


def _fraction(p: Pattern, s: np.ndarray | None) -> float:
    """The fraction of a series on which p holds (nan: nothing observed)."""
    if s is None:
        return float("nan")
    frac, obs = holds(p, s)
    return float("nan") if obs == 0 else float(frac)


def contrast_signatures(patterns: Sequence[Pattern], series: Sequence[DemoSeries], roles: Sequence[str],
                        dynamic: bool, params: Mapping[str, Mapping[str, Any]], pp: Preprocess,
                        ) -> tuple[dict[Pattern, np.ndarray], dict[Pattern, bool]]:
    """For each pattern: on which contrasts of the demonstrations recognition would reject it
    while it accepts the demonstration itself (the fraction below RECOGNITION_FRACTION, and at
    least CONTRAST_MARGIN below the demonstration's: broken by the alternative, not by noise),
    and whether it held on every demonstration."""
    alt = [(k, demo_series(c.demo, roles, dynamic=dynamic, params=params, pp=pp, is_preprocessed=True))
           for k, ds in enumerate(series) for c in contrasts(ds.demo, pp)]
    signatures, shown = {}, {}
    for p in dict.fromkeys(patterns):
        key = (p.feature, tuple(p.roles))
        own = [_fraction(p, ds.series.get(key)) for ds in series]
        shown[p] = all(fraction_ok(p, f) for f in own)
        signatures[p] = np.array([not fraction_ok(p, f := _fraction(p, a.series.get(key))) and not np.isnan(f)
                                  and f <= own[k] - CONTRAST_MARGIN for k, a in alt], dtype=bool)
    return signatures, shown


Teacher = Callable[[Sequence[Pattern]], Any]
"""Answers a question about one or several patterns at once: True (yes, all of them), False
(no), None (don't know), "stop" (enough questions), or, for several, the parts that are wrong
(a collection of patterns: the answer to "which part is wrong?")."""


def teach(lesson: Lesson, teacher: Teacher, group: bool = True, limit: int | None = None) -> list[tuple]:
    """Run a lesson's questions against a teacher until the queue is empty, the teacher says
    stop, or `limit` questions were asked; grouped questions when `group` (QuestionQueue.group).
    Returns what was asked: (patterns, answer) per question, in order."""
    q = lesson.queue
    log: list[tuple] = []
    while limit is None or q.n_asked < limit:
        parts = q.group() if group else []
        patterns = tuple(m.pattern for m in parts)
        if not patterns:
            head = q.peek()
            if head is None:
                break
            patterns = (head.pattern,)
        verdict = teacher(patterns)
        log.append((patterns, verdict))
        if isinstance(verdict, str) and verdict == "stop":
            q.stop()
            break
        if len(patterns) > 1:
            if isinstance(verdict, (list, tuple, set, frozenset)):
                q.answer_group(patterns, False, wrong=verdict)
            else:
                q.answer_group(patterns, verdict)
        else:
            q.answer(patterns[0], verdict if not isinstance(verdict, (list, tuple, set, frozenset)) else False)
    return log


def extent(series: Sequence[DemoSeries]) -> dict[str, Any]:
    """How much each qualitative series changed (number of changes, and for ordered
    alphabets the net change from first to last value), averaged over the demos: the amount
    of change a performance must reproduce (a path that never leaves the start is no
    performance of the action), the mover's path length in block sizes, and that path
    over the mover's initial distance to the nearest other block (scale-free)."""
    changes: dict[str, list[int]] = {}
    net: dict[str, list[int]] = {}
    for ds in series:
        for (feature, roles), s in ds.series.items():
            d = s[s >= 0].astype(int)
            key = f"{feature}({','.join(roles)})"
            changes.setdefault(key, []).append(int(np.count_nonzero(np.diff(d))))
            net.setdefault(key, []).append(int(d[-1] - d[0]) if d.size else 0)
    path, ratio, start, dratio, sweep = [], [], [], [], []
    for ds in series:
        pos = ds.demo.pos
        steps = np.linalg.norm(np.diff(pos, axis=0), axis=2).sum(axis=0) / ds.demo.block_size
        if not steps.size:
            continue
        objects, binding = ds.demo.objects, ds.demo.binding
        bound = binding.get("theme") in objects and binding.get("landmark") in objects
        # the request's roles when it has them: a recording may show other blocks too, and
        # the block nearest to the mover at the start need not be the landmark
        mover = objects.index(binding["theme"]) if bound else int(np.argmax(steps))
        path.append(float(steps[mover]))
        others = [i for i in range(pos.shape[1]) if i != mover]
        if others:
            near = objects.index(binding["landmark"]) if bound else \
                min(others, key=lambda i: float(np.linalg.norm(pos[0, mover] - pos[0, i])))
            d0 = float(np.linalg.norm(pos[0, mover] - pos[0, near])) / ds.demo.block_size
            ratio.append(float(steps[mover]) / max(d0, 1.0))
            start.append(round(d0, 3))
            d_end = float(np.linalg.norm(pos[-1, mover] - pos[-1, near])) / ds.demo.block_size
            dratio.append(d_end / max(d0, 1e-9))
            sweep.append(abs(swept(pos[:, mover] - pos[:, near])))
    return {
        "changes": {k: float(np.mean(v)) for k, v in sorted(changes.items())},
        "net": {k: float(np.mean(v)) for k, v in sorted(net.items())},
        "path_blocks": float(np.mean(path)) if path else 0.0,
        "path_ratio": float(np.mean(ratio)) if ratio else 0.0,
        "start_blocks": start,
        "distance_ratio": float(np.exp(np.mean(np.log(np.maximum(dratio, 1e-6))))) if dratio else 1.0,
        "sweep": float(np.mean(sweep)) if sweep else 0.0,
        "n_demos": len(series),
    }


def finish(lesson: Lesson, name: str, parent: str | None = None,
           provenance: Mapping[str, Any] | None = None) -> Concept:
    """The concept the lesson taught: confirmed and rejected patterns, parameters,
    demos (with provenance), and the extent of change the demos showed."""
    q = lesson.queue
    return Concept(
        name=name,
        roles=lesson.roles if not lesson.dynamic else lesson.roles + DYNAMIC_ROLES,
        confirmed=tuple(m.pattern for m in q.confirmed) + tuple(lesson.known),
        rejected=tuple(m.pattern for m in q.rejected),
        preferred=tuple(m.pattern for m in q.unasked
                        if not any(implies(c.pattern, m.pattern) for c in q.confirmed)),
        params={"features": lesson.params, "preprocess": lesson.pp.to_json(), "dynamic": lesson.dynamic},
        demos=tuple(d.to_json() for d in lesson.demos),
        extent=extent(lesson.series),
        parent=parent,
        provenance=dict(provenance or {}),
    )


@dataclass(frozen=True, slots=True)
class Recognition:
    """How well a demonstration fits a concept."""

    concept: str
    score: float
    """Fraction of the concept's confirmed patterns that hold on the demo."""
    held: tuple[tuple[Pattern, float], ...]
    """Each confirmed pattern with the fraction of frames (or 0/1) on which it held."""
    failed: tuple[Pattern, ...] = ()
    """The confirmed patterns that did not hold."""
    agreement: float = 1.0
    """Fraction of the concept's preferred patterns (shown, never asked) that hold (1: none)."""
    min_agreement: float = PREFERRED_AGREEMENT
    beaten_by: tuple[str, ...] = ()
    """Other known concepts that fit the demo too and are more specific (recognize_among)."""
    not_shown: tuple[Pattern, ...] = ()
    """Confirmed patterns the demo cannot show (about turning or lining up, from a recording
    without orientations: shows): neither kept nor broken, so not in `held`."""
    sweep: float | None = None
    """How far (radians) the demo's theme went round its landmark (sweep_of), or None."""
    taught_sweep: float | None = None
    """How far the concept's teaching demonstrations went round it (extent.sweep), or None."""
    sweep_ok: bool = True
    """Whether the two agree (sweep_agrees); always True when the check was not asked for."""

    @property
    def fits(self) -> bool:
        """The concept's own verdict: every confirmed pattern holds, enough of the preferred do,
        and it goes round the landmark about as far as the teaching did."""
        return bool(self.held) and not self.failed and self.agreement >= self.min_agreement - 1e-9 and self.sweep_ok

    @property
    def is_instance(self) -> bool:
        """It fits, and no more specific known concept fits it too."""
        return self.fits and not self.beaten_by

    def to_json(self) -> dict[str, Any]:
        return {"concept": self.concept, "score": round(self.score, 4), "is_instance": self.is_instance,
                "fits": self.fits, "beaten_by": list(self.beaten_by),
                "failed": [p.key for p in self.failed], "not_shown": [p.key for p in self.not_shown],
                "agreement": round(self.agreement, 4), "sweep_ok": self.sweep_ok,
                **({"sweep_degrees": round(float(np.degrees(self.sweep)), 1)} if self.sweep is not None else {}),
                **({"taught_sweep_degrees": round(float(np.degrees(self.taught_sweep)), 1)}
                   if self.taught_sweep is not None else {}),
                "patterns": [{**p.to_json(), "fraction": round(f, 4)} for p, f in self.held]}


def concept_roles(concept: Concept) -> tuple[tuple[str, ...], bool]:
    static = tuple(r for r in concept.roles if r not in DYNAMIC_ROLES)
    return static, any(r in DYNAMIC_ROLES for r in concept.roles)


def _held_fraction(p: Pattern, ds: DemoSeries) -> float:
    s = ds.series.get((p.feature, tuple(p.roles)))
    frac, obs = holds(p, s) if s is not None else (0.0, 0)
    if obs == 0 and s is not None:
        frac, obs = _one_pair(p, s)
    return 0.0 if obs == 0 or np.isnan(frac) else float(frac)


def held_fractions(concept: Concept, demo: Demonstration, margin: float = RECOGNITION_MARGIN,
                   series: Callable[[float], DemoSeries] | None = None
                   ) -> tuple[tuple[tuple[Pattern, float], ...], tuple[tuple[Pattern, float], ...]]:
    """On how much of `demo` each confirmed pattern holds (the best of the features' length
    thresholds as they are and `margin` larger or smaller), and each preferred one (as they are).
    `series(factor)` may give the demo's series with the thresholds scaled by factor, computed once."""
    if series is None:
        roles, dynamic = concept_roles(concept)
        params = concept.params or {}
        pp = Preprocess.from_json(params.get("preprocess"))

        def series(factor: float) -> DemoSeries:
            return demo_series(demo, roles, dynamic=dynamic, params=scaled_params(params.get("features"), factor), pp=pp)
    ds = series(1.0)
    confirmed = [p for p in concept.confirmed if shows(demo, p)]
    near = [series(1.0 + m) for m in ((-margin, margin) if margin > 0 and confirmed else ())]
    held = tuple((p, max(_held_fraction(p, d) for d in (ds, *near))) for p in confirmed)
    return held, tuple((p, _held_fraction(p, ds)) for p in concept.preferred if shows(demo, p))


def shows(demo: Demonstration, p: Pattern) -> bool:
    """Whether `demo` can show pattern p at all: a recording without orientations (a trajectory
    CSV with no yaw column) says nothing about how the blocks turned or lined up, so a pattern
    about that is neither kept nor broken by it (as the learner never asks about it from one)."""
    return not (FEATURES[p.feature].needs_yaw and demo.yaw is None)


def recognize(concept: Concept, demo: Demonstration, min_fraction: float = RECOGNITION_TOLERANCE,
              min_agreement: float = PREFERRED_AGREEMENT, margin: float = RECOGNITION_MARGIN,
              sweep_factor: float | None = SWEEP_FACTOR) -> Recognition:
    """Whether `demo` is an instance of the concept, under the concept's own noise handling:
    every confirmed pattern holds (durative ones on `min_fraction` of the key frames, with the
    features' length thresholds `margin` either way), so do at least `min_agreement` of the
    patterns the teaching demonstrations showed but nobody was asked about, and the theme goes
    round the landmark about as far as in the teaching (within `sweep_factor`: SWEEP_FACTOR;
    None leaves that out)."""
    held, pref = held_fractions(concept, demo, margin)
    failed = tuple(p for p, f in held if not fraction_ok(p, f, min_fraction))
    pref_ok = [fraction_ok(p, f, min_fraction) for p, f in pref]
    score = (len(held) - len(failed)) / len(held) if held else 0.0
    taught = taught_sweep(concept)
    shown = sweep_of(demo) if taught is not None else None
    return Recognition(concept.name, score, held, failed, float(np.mean(pref_ok)) if pref_ok else 1.0, min_agreement,
                       not_shown=tuple(p for p in concept.confirmed if not shows(demo, p)),
                       sweep=shown, taught_sweep=taught, sweep_ok=sweep_agrees(taught, shown, sweep_factor))


def more_specific(fits_on_theirs: Iterable[bool], theirs_fit_mine: Iterable[bool]) -> bool:
    """Whether concept K is more specific than concept C, from their teaching demonstrations:
    `fits_on_theirs`, C's verdict on each of K's; `theirs_fit_mine`, K's on each of C's. K is
    more specific when C accepts all of K's demonstrations and K rejects some of C's (what K
    was shown is a case of C, not the other way round: "next to" of "toward")."""
    return all(fits_on_theirs) and not all(theirs_fit_mine)


def recognize_among(concepts: Sequence[Concept], demo: Demonstration, min_fraction: float = RECOGNITION_TOLERANCE,
                    min_agreement: float = PREFERRED_AGREEMENT, margin: float = RECOGNITION_MARGIN,
                    sweep_factor: float | None = SWEEP_FACTOR) -> list[Recognition]:
    """Recognition by every known concept at once (the relative verdict): each concept's own
    verdict (recognize), then, of the concepts that fit, one is not an instance when another
    concept fits too and is more specific (more_specific, judged on the concepts' teaching
    demonstrations): told "next to" and "toward", a demonstration that ends next to the
    landmark is a "next to", not a "toward". So the instances are the most specific concepts
    that fit; a more general one that fits too keeps `fits` and names the others in
    `beaten_by` (a sub-concept, "around clockwise", takes its demonstrations from "around"
    the same way). Calibrated with bench/teach.py."""
    kw = {"min_fraction": min_fraction, "min_agreement": min_agreement, "margin": margin, "sweep_factor": sweep_factor}
    recs = [recognize(c, demo, **kw) for c in concepts]
    taught: dict[int, list[Demonstration]] = {}
    verdicts: dict[tuple[int, int], list[bool]] = {}

    def fits_on(i: int, j: int) -> list[bool]:
        """Concept i's verdict on each teaching demonstration of concept j."""
        if (i, j) not in verdicts:
            if j not in taught:
                taught[j] = [Demonstration.from_json(d) for d in concepts[j].demos]
            verdicts[(i, j)] = [recognize(concepts[i], d, **kw).fits for d in taught[j]]
        return verdicts[(i, j)]

    fitting = [i for i, r in enumerate(recs) if r.fits]
    out = list(recs)
    for i in fitting:
        beaten = tuple(concepts[j].name for j in fitting
                       if j != i and concepts[j].name != concepts[i].name and concepts[j].demos and concepts[i].demos
                       and more_specific(fits_on(i, j), fits_on(j, i)))
        if beaten:
            out[i] = dataclasses.replace(recs[i], beaten_by=beaten)
    return out


def _one_pair(p: Pattern, s: np.ndarray) -> tuple[float, int]:
    """A pattern over the dynamic binding on a performance with one pair (two blocks moved):
    a step has nothing to compare and holds, a start_end compares the pair with itself, as
    the SequencePlanner judges them (_admits, failed_at_end); anything else, no observation."""
    d = s[s != UNDEFINED]
    if tuple(p.roles) != DYNAMIC_ROLES or d.shape[0] != 1:
        return float("nan"), 0
    if p.template == "step":
        return 1.0, 1
    if p.template == "start_end":
        return float(compare(p.op, d[:1].astype(int), d[:1].astype(int))[0]), 1
    return float("nan"), 0


def truthful_answer(p: Pattern, demos: Sequence[DemoSeries], min_fraction: float = RECOGNITION_FRACTION,
                    min_demos: float = 0.8) -> bool:
    """What a truthful teacher says about p: yes when it holds (on `min_fraction` of
    the frames, for durative patterns) on at least `min_demos` of the given
    demonstrations of the intended action."""
    ok = 0
    for ds in demos:
        s = ds.series.get((p.feature, tuple(p.roles)))
        frac, obs = holds(p, s) if s is not None else (0.0, 0)
        ok += obs > 0 and fraction_ok(p, frac, min_fraction)
    return bool(demos) and ok / len(demos) >= min_demos
