"""Writes docs/questions.md: every question form the agent can ask, each with a picture of an
example where the true answer is yes and one where it is no (nlg/question_examples.py, drawn
by sim/render.py), and prints how many forms were checked.

Each example's truth is computed as the learner computes it (the pattern's fraction on the
demonstration after the noise handling); a form whose yes example does not hold, or whose no
example does, stops the script (tests/test_questions.py checks the same).

    .venv/bin/python bench/questions.py [--out docs]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agent.core.concepts import Pattern  # noqa: E402
from nlg import question_examples as qe  # noqa: E402
from nlg.questions import group_question, question, which_part  # noqa: E402

PANEL_PX = (560, 400)
"""One example's picture (pixels); a form's picture puts the yes and the no example side by side."""


def _picture(yes: str, no: str, folder: Path, demos: dict) -> Path:
    """The yes and no examples side by side in one PNG (cached by the pair of names)."""
    from PIL import Image

    from sim.render import render_png

    out = folder / f"{yes}--{no}.png"
    if out.exists():
        return out
    panels = []
    with tempfile.TemporaryDirectory() as tmp:
        for word, name in (("yes", yes), ("no", no)):
            path = render_png(Path(tmp) / f"{word}.png", demos[name], title=f"{word}: {name.replace('_', ' ')}",
                              size_px=PANEL_PX, dpi=70)
            panels.append(Image.open(path).convert("RGB"))
        both = Image.new("RGB", (sum(p.width for p in panels) + 12, max(p.height for p in panels)), "white")
        x = 0
        for p in panels:
            both.paste(p, (x, 0))
            x += p.width + 12
        both = both.quantize(colors=64)
        both.save(out, optimize=True)
    return out


GROUP_EXAMPLE = (Pattern("always", "mos", ("landmark",), "=", "s"), Pattern("always", "mos", ("theme",), "=", "m"),
                 Pattern("step", "qdc", ("theme", "landmark"), "="), Pattern("step", "qtc_c3", ("theme", "landmark"), "="))
"""The paper's four patterns of 'around', as the agent confirms them in one question."""


def _grouped(names: dict, demos: dict, pictures: Path, yes: str = "round_ccw", no: str = "toward_next") -> list:
    """The grouped question and its follow-up, as the agent asks them, with an example where
    every part is true and one where some are not ([..., None] when the examples say otherwise)."""
    truth = {d: [qe.truth(p, demos[d]) for p in GROUP_EXAMPLE] for d in (yes, no)}
    holds = {d: [qe.is_yes(p, v) for p, v in zip(GROUP_EXAMPLE, truth[d])] for d in (yes, no)}
    if not all(holds[yes]) or all(holds[no]):
        print(f"the grouped example: {yes} holds {holds[yes]}, {no} holds {holds[no]}", file=sys.stderr)
        return [None]
    pic = _picture(yes, no, pictures, demos)
    wrong = [str(k) for k, ok in enumerate(holds[no], start=1) if not ok]
    parts = ", ".join(f"{k}: {v:.0%}" for k, v in enumerate(truth[no], start=1))
    return [
        "## Several at once",
        "",
        "When several things each decide something and none follows from another, the agent",
        "confirms them in one question; a no is followed by the numbered parts (the answer names",
        "the wrong ones: '2', 'the first two', 'the distance', or 'I don't know' to be asked about",
        "each on its own). Each part is said as in the forms below. For 'around':",
        "",
        f"> {group_question(list(GROUP_EXAMPLE), names, 'around')}",
        "",
        f"> {which_part(list(GROUP_EXAMPLE), names)}",
        "",
        f"Yes: {qe.SCENARIOS[yes].caption} (every part true) No: {qe.SCENARIOS[no].caption} (the parts "
        f"{parts}: part{'s' if len(wrong) > 1 else ''} {' and '.join(wrong)} wrong)",
        "",
        f"![yes: {yes.replace('_', ' ')}; no: {no.replace('_', ' ')}](questions/{pic.name})",
        "",
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "docs"),
                    help="the docs folder: writes questions.md and questions/*.png there")
    args = ap.parse_args()
    docs = Path(args.out)
    pictures = docs / "questions"
    pictures.mkdir(parents=True, exist_ok=True)
    for old in pictures.glob("*.png"):
        old.unlink()
    t0 = time.perf_counter()
    demos = {name: qe.demo(name) for name in qe.SCENARIOS}
    names = qe.names()
    forms = qe.forms()
    lines = [
        "# The questions the agent asks",
        "",
        "Written by `bench/questions.py` (do not edit by hand). Every question form the agent can",
        "ask, as it asks it about a request's two blocks (here the red block is the one that moves,",
        "the green block the other one), with an example where the true answer is **yes** (left) and",
        "one where it is **no** (right), so that a reader can judge each wording by looking. The",
        "examples are made from what the words say (`nlg/question_examples.py`); the number after each",
        "is the share of the demonstration on which the learner finds the pattern true, after its",
        "noise handling: a pattern over the whole time counts as true at 90% or more, one at the",
        "start or the end exactly. `tests/test_questions.py` checks every pair.",
        "",
        "A form is a template (at the start, at the end, always, the whole time, from start to end),",
        "a relation between the blocks and a comparison; the other values of a relation read the",
        "same way with another word (north for east, clockwise for counterclockwise). Distances are",
        "said in blocks, centre to centre: right next to is up to 1.2 blocks, then 3 and 6 blocks.",
        "The pictures are seen from above, north up; a dashed square is where a block started.",
        "Heights do not show from above: the captions say when a block is lifted.",
        "",
    ]
    lines += _grouped(names, demos, pictures)
    if lines[-1] is None:
        return 1
    asked = [f for f in forms if f.never is None]
    never = [f for f in forms if f.never is not None]
    checked = 0
    for f in asked:
        q = question(f.pattern, names)
        yes, no = qe.truth(f.pattern, demos[f.yes]), qe.truth(f.pattern, demos[f.no])
        if not (qe.is_yes(f.pattern, yes) and np.isfinite(no) and not qe.is_yes(f.pattern, no)):
            print(f"{f.pattern.key}: the yes example holds on {yes:.2f}, the no example on {no:.2f}",
                  file=sys.stderr)
            return 1
        checked += 1
        pic = _picture(f.yes, f.no, pictures, demos)
        lines += [
            f"### {q}",
            "",
            f"`{f.pattern.key}`. Yes: {qe.SCENARIOS[f.yes].caption} ({yes:.0%}) "
            f"No: {qe.SCENARIOS[f.no].caption} ({no:.0%})",
            "",
            f"![yes: {f.yes.replace('_', ' ')}; no: {f.no.replace('_', ' ')}](questions/{pic.name})",
            "",
        ]
    lines += ["## Never asked", "",
              "These forms exist in the pattern templates, but no demonstration can make them true:",
              "", f"- {qe.NEVER_STEP.capitalize()}.", ""]
    for f in never:
        most = max((v for d in demos.values() if np.isfinite(v := qe.truth(f.pattern, d))), default=0.0)
        lines.append(f"- {question(f.pattern, names)} (`{f.pattern.key}`; at most {most:.0%} over the examples)")
    lines.append("")
    (docs / "questions.md").write_text("\n".join(lines))
    n_pics = len(list(pictures.glob("*.png")))
    size = sum(p.stat().st_size for p in pictures.glob("*.png"))
    print(f"question forms: {len(forms)} ({len(asked)} asked, {len(never)} never asked)")
    print(f"yes and no examples checked: {checked} of {len(asked)} forms, from {len(demos)} example demonstrations")
    print(f"pictures: {n_pics}, {size / 1e6:.1f} MB; {time.perf_counter() - t0:.0f} s")
    print(f"wrote {docs / 'questions.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
