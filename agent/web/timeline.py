"""The timeline of a demonstration for the page: the features the agent's questions were about,
value by value over time, in English (pure: numpy and the learning core).

The series are the learner's own (agent.core.patterns.demo_series: the preprocessed key frames,
debounced), bound as each question was; each row is a feature under one binding, titled by the
questions asked about it, and cut into segments where its value holds, labelled by
nlg.questions.value_phrase ("stationary", "close to the green block").
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from agent.core import features as F
from agent.core.concepts import DYNAMIC_ROLES, Demonstration, DemoError
from agent.core.patterns import demo_series
from nlg.questions import names_for, value_phrase

UNKNOWN = "not seen"
"""Label of a stretch where the value is undefined (the first frame of a motion feature, a gap)."""


def _segments(codes: Any, t: Any, alphabet: Sequence[str], feature: str, x: str, y: str) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    n = len(codes)
    for i in range(n):
        code = int(codes[i])
        t0 = float(t[i])
        t1 = float(t[i + 1]) if i + 1 < n else float(t[i])
        label = UNKNOWN if code < 0 else value_phrase(feature, alphabet[code], x, y)
        if out and out[-1]["code"] == code:
            out[-1]["t1"] = t1
        else:
            out.append({"t0": t0, "t1": t1, "code": code, "label": label})
    return [s for s in out if s["t1"] > s["t0"] or len(out) == 1]


def timeline(demo: Demonstration, questions: Sequence[tuple[str, Mapping[str, Any]]]) -> dict[str, Any]:
    """Rows for the features that `questions` ((text, question object of a dialogue.turn) in the
    order asked) were about, over `demo`.

    Returns {"duration": seconds, "rows": [{"title", "questions": [text...], "values":
    [label...], "segments": [{"t0", "t1", "code", "label"}]}], "skipped": [text...]} where
    `skipped` are questions about relations between successive moves (no single timeline).
    Raises DemoError when the demonstration cannot be read as the agent reads it."""
    rows: dict[tuple[str, tuple[str, ...], tuple[tuple[str, str], ...]], dict[str, Any]] = {}
    skipped: list[str] = []
    cache: dict[tuple[tuple[str, str], ...], Any] = {}
    # a grouped question ("So around means: A, B and C. Is that right?") is about each of its parts
    questions = [(part, {**p, "binding": q.get("binding")}) for text, q in questions
                 for part, p in (zip(q.get("parts") or [], q.get("patterns") or []) if q.get("patterns")
                                 else [(text, q)])]
    for text, q in questions:
        feature, roles = q.get("feature"), tuple(q.get("roles") or ())
        binding = {str(k): str(v) for k, v in (q.get("binding") or {}).items()}
        if feature not in F.FEATURES.names() or not roles or any(r in DYNAMIC_ROLES for r in roles) \
                or any(r not in binding for r in roles):
            skipped.append(text)
            continue
        bound = tuple(sorted(binding.items()))
        key = (feature, roles, bound)
        if key in rows:
            if text not in rows[key]["questions"]:  # "which part is wrong?" says the group's parts again
                rows[key]["questions"].append(text)
            continue
        if bound not in cache:
            if any(obj not in demo.objects for obj in binding.values()):
                raise DemoError(f"the demonstration shows {', '.join(demo.objects)}, not "
                                f"{', '.join(sorted(set(binding.values()) - set(demo.objects)))}")
            bound_roles = tuple(binding)
            cache[bound] = demo_series(dataclasses.replace(demo, binding=dict(binding)), bound_roles)
        series = cache[bound]
        codes = series.series.get((feature, roles))
        if codes is None:  # a feature the demonstration cannot show (heights of a flat one)
            skipped.append(text)
            continue
        names = names_for(binding)
        x = names[roles[0]]
        y = names[roles[1]] if len(roles) > 1 else ""
        alphabet = F.FEATURES[feature].alphabet
        rows[key] = {"title": text, "questions": [text],
                     "values": [value_phrase(feature, v, x, y) for v in alphabet],
                     "segments": _segments(codes, series.demo.t, alphabet, feature, x, y)}
    duration = float(demo.t[-1] - demo.t[0]) if demo.n_frames else 0.0
    return {"duration": duration, "rows": list(rows.values()), "skipped": skipped}


__all__ = ["UNKNOWN", "timeline"]
