"""`showme recognize`: which learned concepts is a demonstration an instance of?"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import IO

import numpy as np

from agent.cli import UsageError
from agent.core.concepts import Concept, DemoError, PatternError
from agent.core.learner import recognize_among
from agent.demo_files import load_demos
from nlg.questions import names_for, statement

HELP = ("score demonstrations against learned concepts (how many confirmed patterns hold, and in words what did not;"
        " of two concepts that both fit, the more specific one)")


def add_arguments(p) -> None:
    p.add_argument("demos", nargs="+", metavar="DEMO", help="demonstration specs, as for showme learn")
    p.add_argument("--concept", action="append", required=True, metavar="CONCEPT.json",
                   help="a concept file written by showme learn --out (repeatable)")
    p.add_argument("--theme", help="object id of the theme")
    p.add_argument("--landmark", help="object id of the landmark")
    p.add_argument("--block-size", type=float, default=None)


def load_concept(path: str) -> Concept:
    try:
        return Concept.from_json(json.loads(Path(path).read_text()))
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file") from None
    except json.JSONDecodeError as err:
        raise UsageError(f"{path}:{err.lineno}: not JSON: {err.msg}") from None
    except UnicodeDecodeError:
        raise UsageError(f"{path}: not UTF-8 text; a concept is a JSON file") from None
    except PatternError as err:
        raise UsageError(f"{path}: {err}") from None


def recognize_files(demo_specs: Sequence[str], concept_paths: Sequence[str], theme=None, landmark=None,
                    block_size=None, out: IO[str] = sys.stdout) -> int:
    concepts = [load_concept(p) for p in concept_paths]
    binding = {k: v for k, v in (("theme", theme), ("landmark", landmark)) if v}
    for spec in demo_specs:
        try:
            demos = load_demos(spec, binding=binding or None, block_size=block_size)
        except DemoError as err:
            raise UsageError(str(err)) from None
        for demo in demos:
            try:
                # each concept's own verdict, then the more specific of two that both fit keeps it
                results = recognize_among(concepts, demo)
            except DemoError as err:
                raise UsageError(f"{demo.source}: {err}") from None
            results.sort(key=lambda r: -r.score)
            names = names_for(demo.binding)
            # what did not hold, in the words the questions used ("the red block is not always moving")
            scores = [{**r.to_json(), "why_not": [statement(p, names, negative=True) for p in r.failed]
                       + ([f"it keeps only {r.agreement:.0%} of what the teaching showed but nobody was asked about"]
                          if r.agreement < r.min_agreement - 1e-9 else [])
                       + ([_sweep_words(r, names)] if not r.sweep_ok else [])
                       + ([f"{' and '.join(repr(b) for b in r.beaten_by)} fits it too and is more specific"]
                          if r.fits and r.beaten_by else []),
                       "not_judged": (["the recording shows no orientations, so what was confirmed about how "
                                       "the blocks turn or line up was not judged"] if r.not_shown else [])}
                      for r in results]
            out.write(json.dumps({"demo": demo.source,
                                  "instance_of": [r.concept for r in results if r.is_instance],
                                  "scores": scores}) + "\n")
    return 0


def _sweep_words(r, names) -> str:
    """'the red block goes about 320 degrees round the green block, and about 90 in the teaching'."""
    return (f"{names.get('theme', 'the block')} goes about {_degrees(r.sweep)} degrees round "
            f"{names.get('landmark', 'the other block')}, and about {_degrees(r.taught_sweep)} in the teaching")


def _degrees(radians: float) -> int:
    return int(round(float(np.degrees(radians)) / 5.0) * 5)


def run(args) -> int:
    return recognize_files(args.demos, args.concept, args.theme, args.landmark, args.block_size)
