"""From demonstrations to a question queue, from answers to a concept, and back again:
recognising which learned concepts a new demonstration is an instance of."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from agent.core.concepts import DYNAMIC_ROLES, Concept, Demonstration, DemoError, Pattern
from agent.core.features import UNDEFINED
from agent.core.patterns import DemoSeries, Mined, compare, demo_series, holds, learn_params, mine
from agent.core.preprocess import Preprocess
from agent.core.scoring import DEFAULT_THRESHOLD, QuestionQueue

RECOGNITION_FRACTION = 0.9
"""An always/step pattern holds on a demo when it holds on this fraction of its frames
(the rest is what noise handling could not remove)."""


def fraction_ok(p: Pattern, fraction: float, min_fraction: float = RECOGNITION_FRACTION) -> bool:
    """Whether p counts as holding on a demo where it held on `fraction` of it:
    durative patterns on at least `min_fraction` of the frames, punctual ones exactly."""
    if fraction is None or np.isnan(fraction):
        return False
    return fraction >= min_fraction if p.template in ("always", "step") else fraction == 1.0


INSTANCE_SCORE = 0.8
"""A demo is an instance of a concept when this fraction of its confirmed patterns hold."""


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
) -> Lesson:
    """Preprocess, mine and queue: everything up to the first question."""
    if not demos:
        raise DemoError("a lesson needs at least one demonstration")
    pp = pp or Preprocess()
    merged = learn_params(params)
    roles = tuple(roles)
    series = [demo_series(d, roles, dynamic=dynamic, params=merged, pp=pp) for d in demos]
    mined = mine(series)
    known = tuple(known)
    queue = QuestionQueue.build(mined, threshold=threshold, known=known, known_false=known_false)
    return Lesson(list(demos), roles, dynamic, merged, pp, series, mined, queue, known)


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
            rel = pos[:, mover] - pos[:, near]
            bearing = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
            sweep.append(float(abs(bearing[-1] - bearing[0])))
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
    violated_rejections: int = 0

    @property
    def is_instance(self) -> bool:
        return self.score >= INSTANCE_SCORE - 1e-9

    def to_json(self) -> dict[str, Any]:
        return {"concept": self.concept, "score": round(self.score, 4), "is_instance": self.is_instance,
                "patterns": [{**p.to_json(), "fraction": round(f, 4)} for p, f in self.held]}


def concept_roles(concept: Concept) -> tuple[tuple[str, ...], bool]:
    static = tuple(r for r in concept.roles if r not in DYNAMIC_ROLES)
    return static, any(r in DYNAMIC_ROLES for r in concept.roles)


def recognize(concept: Concept, demo: Demonstration, min_fraction: float = RECOGNITION_FRACTION) -> Recognition:
    """Which of the concept's confirmed patterns hold on `demo`, under the concept's own
    noise handling; the score is the fraction that hold."""
    roles, dynamic = concept_roles(concept)
    params = concept.params or {}
    pp = Preprocess.from_json(params.get("preprocess"))
    ds = demo_series(demo, roles, dynamic=dynamic, params=params.get("features"), pp=pp)
    held = []
    n_ok = 0
    for p in concept.confirmed:
        s = ds.series.get((p.feature, tuple(p.roles)))
        frac, obs = holds(p, s) if s is not None else (0.0, 0)
        if obs == 0 and s is not None:
            frac, obs = _one_pair(p, s)
        frac = 0.0 if obs == 0 or np.isnan(frac) else frac
        n_ok += fraction_ok(p, frac, min_fraction)
        held.append((p, frac))
    score = n_ok / len(concept.confirmed) if concept.confirmed else 0.0
    return Recognition(concept.name, score, tuple(held))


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
