"""A truthful teacher program for `showme learn --teacher`: it says yes to a pattern
when the pattern holds on at least 80% of the other demonstrations of the action
(recordings that tracking mostly did not see are no witnesses and are left out).

    showme learn REAL.csv#SlideAround:Session1:0 --teacher \
        "python -m agent.teacher REAL.csv#SlideAround --exclude SlideAround:Session1:0"

It reads one JSON line per question ({"pattern": {...}, "text": ...}) on stdin and
writes one line back: yes or no. A grouped question ({"patterns": [...], ...}) gets yes when
every part holds, else "no" and the numbers of the parts that do not (counted from 1).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence

from agent.core.concepts import Pattern
from agent.core.learner import RECOGNITION_FRACTION, truthful_answer
from agent.core.patterns import DemoSeries, demo_series
from agent.core.preprocess import unobserved_fraction
from agent.demo_files import load_demos

ORDINALS = ("first", "second", "third", "fourth", "fifth", "sixth")

TEACHER_FRACTION = 0.8
"""Yes when the pattern holds on at least this fraction of the witnesses."""

MAX_UNOBSERVED = 0.4
"""A recording whose frames were mostly never observed (interpolated upstream, or one
marker read at the other block's place) is not used as a witness."""


class TruthfulTeacher:
    """Answers from evidence: the demos a person would have in mind for the action."""

    def __init__(self, series: Sequence[DemoSeries], min_fraction: float = RECOGNITION_FRACTION,
                 min_demos: float = TEACHER_FRACTION):
        self.series = list(series)
        self.min_fraction = min_fraction
        self.min_demos = min_demos

    @classmethod
    def from_demos(cls, demos, roles, dynamic=False, params=None, pp=None, min_fraction=RECOGNITION_FRACTION,
                   max_unobserved: float = MAX_UNOBSERVED):
        witnesses = [d for d in demos if unobserved_fraction(d, pp) < max_unobserved] or list(demos)
        return cls([demo_series(d, roles, dynamic=dynamic, params=params, pp=pp) for d in witnesses], min_fraction)

    def __call__(self, pattern: Pattern) -> bool:
        return truthful_answer(pattern, self.series, self.min_fraction, self.min_demos)

    def reply(self, question: dict) -> str:
        """What a truthful person says to one of the agent's questions (the `question` object
        of a dialogue turn, docs/api.md): "Yes." or "No." to a pattern or a grouped question,
        and the wrong parts by their order ("The second and the fourth.") when asked which."""
        if dataclasses.is_dataclass(question):  # agent.bus.messages.Question, as a client decodes it
            question = dataclasses.asdict(question)
        patterns = [Pattern.from_json(p) for p in question.get("patterns") or [question]]
        wrong = [k for k, p in enumerate(patterns) if not self(p)]
        if question.get("kind") == "which":
            part_of = question.get("part_of")  # the parts as said: one may say two patterns
            if part_of:
                wrong = sorted({part_of[k] for k in wrong})
            if not wrong:
                return "None of them."
            return "The " + " and the ".join(ORDINALS[k] for k in wrong) + "."
        return "No." if wrong else "Yes."

    def all(self, patterns):
        """A question about one or several patterns ("So around means: A, B and C. Is that
        right?"): yes when every part is true, else the parts that are wrong (the answer to
        "which part is wrong?"; for a single pattern, no)."""
        wrong = [p for p in patterns if not self(p)]
        if not wrong:
            return True
        return wrong if len(patterns) > 1 else False


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agent.teacher", description=__doc__.split("\n\n")[0])
    ap.add_argument("demos", nargs="+", help="demonstration specs, as for showme learn")
    ap.add_argument("--exclude", action="append", default=[], help="selector of a demo to leave out (the one taught)")
    args = ap.parse_args(argv)
    demos = [d for spec in args.demos for d in load_demos(spec)]
    demos = [d for d in demos if not any(d.source.endswith("#" + x) for x in args.exclude)]
    roles = tuple(r for r in ("theme", "landmark") if all(r in d.binding for d in demos))
    teacher = TruthfulTeacher.from_demos(demos, roles)
    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            doc = json.loads(line)
            if doc.get("patterns"):
                wrong = [k for k, p in enumerate(doc["patterns"], start=1) if not teacher(Pattern.from_json(p))]
                print("no " + " ".join(map(str, wrong)) if wrong else "yes", flush=True)
                continue
            pattern = Pattern.from_json(doc["pattern"])
            print("yes" if teacher(pattern) else "no", flush=True)
        except (ValueError, KeyError, TypeError) as err:
            print(f"teacher: bad question line: {err}", file=sys.stderr)
            print("unknown", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
