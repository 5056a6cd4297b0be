"""`showme learn`: mine patterns from demonstrations, rank the questions, ask a teacher."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

from agent import cli
from agent.cli import UsageError
from agent.core.concepts import DemoError, Pattern, PatternError
from agent.core.learner import Lesson, finish, start_lesson
from agent.core.patterns import Mined
from agent.core.scoring import DEFAULT_THRESHOLD
from agent.demo_files import load_demos
from nlg.questions import group_question, names_for, question, statement, which_part
from nlu.parts import parse_parts

HELP = "learn a concept from demonstration files: print the question queue, or ask a teacher and save the concept"

Teacher = Callable[[Sequence[Mined], str, Sequence[str]], Any]
"""Given the patterns asked about (one, or the parts of a grouped question), the question and
the parts in words: True (yes), False (no), None (don't know), 'stop', or for a grouped
question the 0-based indices of the wrong parts (a set)."""

ANSWERS = {"yes": True, "y": True, "no": False, "n": False, "unknown": None, "dont_know": None,
           "don't know": None, "?": None, "stop": "stop", "enough": "stop"}


def add_arguments(p) -> None:
    p.add_argument("demos", nargs="+", metavar="DEMO",
                   help="FILE.csv (frame,object,x,y), REAL.csv#Action[:Session[:index]], or FILE.json")
    p.add_argument("--theme", help="object id of the theme (the moved block)")
    p.add_argument("--landmark", help="object id of the landmark")
    p.add_argument("--dynamic", action="store_true",
                   help="multi-object action: also mine the last-moved / next-moved dynamic binding")
    p.add_argument("--name", default=None, help="concept name written with --out (default: from --out's file name)")
    p.add_argument("--threshold", type=cli.fraction, default=DEFAULT_THRESHOLD, help="confidence threshold t (default %(default)s)")
    p.add_argument("--block-size", type=float, default=None, help="block edge in the CSV's units (default 0.05)")
    p.add_argument("--ask", action="store_true", help="ask the questions on the terminal")
    p.add_argument("--teacher", metavar="CMD", help="ask a program: one JSON line per question in, one answer line out")
    p.add_argument("--out", metavar="CONCEPT.json", help="write the learned concept (needs --ask or --teacher)")
    p.add_argument("--no-group", action="store_true",
                   help="ask about one pattern at a time (default: several at once where they can be judged together)")
    p.add_argument("--all-patterns", action="store_true",
                   help="ask about every pattern above the threshold, also those whose answer would change nothing")


def parse_answer(line: str, parts: Sequence[str] = ()) -> Any:
    """A teacher's line: yes / no / unknown / stop, or JSON {"answer": ..., "wrong": [numbers]};
    for a grouped question also "no 2 3" (the wrong parts, counted from 1)."""
    text = line.strip()
    wrong = None
    if text.startswith("{"):
        try:
            doc = json.loads(text)
            text, wrong = str(doc.get("answer", "")), doc.get("wrong")
        except (json.JSONDecodeError, AttributeError):
            raise UsageError(f"teacher answered {line.strip()!r}; expected yes, no, unknown or stop") from None
    key = text.lower().strip(" .!")
    head, _, rest = key.partition(" ")
    if parts and head in ("no", "n") and rest:
        wrong = rest
    if wrong is not None and parts:
        found = parse_parts(" ".join(str(w) for w in wrong) if isinstance(wrong, list) else str(wrong), parts)
        if found is None:
            raise UsageError(f"teacher answered {line.strip()!r}; the wrong parts are numbers from 1 to {len(parts)}")
        return found
    if key not in ANSWERS:
        raise UsageError(f"teacher answered {line.strip()!r}; expected yes, no, unknown or stop")
    return ANSWERS[key]


def terminal_teacher(inp: IO[str], out: IO[str]) -> Teacher:
    def ask(ms: Sequence[Mined], text: str, parts: Sequence[str]):
        while True:
            out.write(f"{text} [yes/no/unknown/stop] ")
            out.flush()
            line = inp.readline()
            if not line:
                return "stop"
            try:
                verdict = parse_answer(line, parts)
            except UsageError:
                out.write("Please answer yes, no, unknown or stop.\n")
                continue
            if verdict is False and len(ms) > 1:
                out.write(which_part_text(parts) + " ")
                out.flush()
                found = parse_parts(inp.readline(), parts)
                return found if found is not None else False
            return verdict
    return ask


def which_part_text(parts: Sequence[str]) -> str:
    return "Which part is wrong? " + "; ".join(f"{k}: {t}" for k, t in enumerate(parts, start=1)) + "."


class ProgramTeacher:
    """A teacher program: a JSON line per question on its stdin, an answer line back. A grouped
    question carries "patterns" (every part) and "parts" (each in words) besides "pattern" (the
    first part); the program answers yes, no, or "no" with the wrong parts' numbers."""

    def __init__(self, cmd: str):
        self.cmd = cmd
        try:
            self.proc = subprocess.Popen(shlex.split(cmd), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         text=True, bufsize=1)
        except OSError as err:
            raise UsageError(f"cannot start teacher {cmd!r}: {err}") from None

    def __call__(self, ms: Sequence[Mined], text: str, parts: Sequence[str]):
        assert self.proc.stdin and self.proc.stdout
        line = {"pattern": ms[0].pattern.to_json(), "q": round(ms[0].q, 4), "text": text}
        if len(ms) > 1:
            line.update(patterns=[m.pattern.to_json() for m in ms], parts=list(parts))
        try:
            self.proc.stdin.write(json.dumps(line) + "\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            raise UsageError(f"teacher {self.cmd!r} exited before answering") from None
        answer = self.proc.stdout.readline()
        if not answer:
            raise UsageError(f"teacher {self.cmd!r} exited before answering")
        return parse_answer(answer, parts if len(ms) > 1 else ())

    def close(self) -> None:
        if self.proc.stdin:
            try:
                self.proc.stdin.close()
            except BrokenPipeError:  # it exited already (said so by __call__)
                pass
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def question_record(m: Mined, names) -> dict[str, Any]:
    return {**m.to_json(), "question": question(m.pattern, names)}


def converse(lesson: Lesson, teacher: Teacher, names, log: IO[str] | None = None, group: bool = True,
             concept: str | None = None) -> list[dict[str, Any]]:
    """Ask the lesson's questions (grouped where the queue groups them) until none is left or
    the teacher says stop."""
    transcript = []
    q = lesson.queue
    while True:
        ms = q.group() if group else []
        if not ms:
            head = q.peek()
            if head is None:
                break
            ms = [head]
        patterns = [m.pattern for m in ms]
        parts = [statement(p, names) for p in patterns]
        text = group_question(patterns, names, concept) if len(ms) > 1 else question(patterns[0], names)
        verdict = teacher(ms, text, parts)
        if verdict == "stop":
            q.stop()
            transcript.append({"question": text, "answer": "stop"})
            break
        record: dict[str, Any] = {"question": text}
        if len(ms) > 1:
            wrong = verdict if isinstance(verdict, set) else None
            q.answer_group(patterns, False if wrong else verdict, wrong=[patterns[k] for k in sorted(wrong)]
                           if wrong is not None else None)
            record.update(answer="yes" if verdict is True or wrong == set() else
                          ("unknown" if verdict is None else "no"),
                          patterns=[p.key for p in patterns], wrong=[patterns[k].key for k in sorted(wrong or ())])
        else:
            verdict = False if isinstance(verdict, set) else verdict
            q.answer(patterns[0], verdict)
            record.update(answer={True: "yes", False: "no", None: "unknown"}[verdict], pattern=patterns[0].key)
        transcript.append(record)
        if log:
            log.write(f"{text} {record['answer']}\n")
    return transcript


def learn(demo_specs: Sequence[str], theme: str | None, landmark: str | None, dynamic: bool = False,
          threshold: float = DEFAULT_THRESHOLD, block_size: float | None = None, teacher: Teacher | None = None,
          out_path: str | None = None, name: str | None = None, out: IO[str] = sys.stdout, group: bool = True,
          decisive: bool = True) -> int:
    binding = {k: v for k, v in (("theme", theme), ("landmark", landmark)) if v}
    demos = []
    for spec in demo_specs:
        try:
            demos.extend(load_demos(spec, binding=binding or None, block_size=block_size))
        except DemoError as err:
            raise UsageError(str(err)) from None
    roles = tuple(r for r in ("theme", "landmark") if all(r in d.binding for d in demos))
    if not roles and not dynamic:
        raise UsageError("say which objects the roles bind to: --theme ID [--landmark ID], or --dynamic")
    try:
        lesson = start_lesson(demos, roles, dynamic=dynamic, threshold=threshold, decisive=decisive)
    except (DemoError, PatternError, KeyError) as err:
        raise UsageError(str(err)) from None
    names = names_for(demos[0].binding)
    if teacher is None:
        for m in lesson.queue.open:
            out.write(json.dumps(question_record(m, names)) + "\n")
        sys.stderr.write(_queue_hint(lesson, names, group))
        return 0
    concept_name = name or (Path(out_path).stem.replace("_", " ") if out_path else None)
    transcript = converse(lesson, teacher, names, group=group, concept=concept_name)
    for record in transcript:
        out.write(json.dumps(record) + "\n")
    if out_path:
        concept = finish(lesson, concept_name, provenance={"demos": [d.source for d in demos],
                                                           "transcript": transcript})
        Path(out_path).write_text(json.dumps(concept.to_json(), indent=1) + "\n")
    return 0


def _queue_hint(lesson: Lesson, names, group: bool) -> str:
    """What the printed queue is, for a person reading it: every pattern a question could be about,
    not the questions a lesson asks (a few at a time, several at once, and none about what the
    answers settle), and how to be asked them."""
    n = len(lesson.queue.open)
    if not n:
        return "showme learn: nothing to ask about.\n"
    ms = (lesson.queue.group() if group else []) or [lesson.queue.peek()]
    patterns = [m.pattern for m in ms]
    first = group_question(patterns, names, None) if len(ms) > 1 else question(patterns[0], names)
    return (f"showme learn: {n} pattern{'s' if n > 1 else ''} a question could be about; a lesson asks a few of them, "
            f"several at once, and skips what the answers settle. It would begin: \"{first}\" "
            "Add --ask to answer on the terminal, or --teacher CMD.\n")


def run(args) -> int:
    if args.out and not (args.ask or args.teacher):
        raise UsageError("--out needs answers: add --ask (terminal) or --teacher CMD")
    if args.ask and args.teacher:
        raise UsageError("choose one of --ask and --teacher")
    teacher = None
    program = None
    if args.teacher:
        teacher = program = ProgramTeacher(args.teacher)
    elif args.ask:
        teacher = terminal_teacher(sys.stdin, sys.stderr)
    try:
        return learn(args.demos, args.theme, args.landmark, dynamic=args.dynamic, threshold=args.threshold,
                     block_size=args.block_size, teacher=teacher, out_path=args.out, name=args.name,
                     group=not args.no_group, decisive=not args.all_patterns)
    finally:
        if program:
            program.close()
