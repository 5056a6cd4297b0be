"""`showme learn`: mine patterns from demonstrations, rank the questions, ask a teacher."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

from agent.cli import UsageError
from agent.core.concepts import DemoError, PatternError
from agent.core.learner import Lesson, finish, start_lesson
from agent.core.patterns import Mined
from agent.core.scoring import DEFAULT_THRESHOLD
from agent.demo_files import load_demos
from nlg.questions import names_for, question

HELP = "learn a concept from demonstration files: print the question queue, or ask a teacher and save the concept"

Teacher = Callable[[Mined, str], "bool | None | str"]
"""Given a pattern and its question, the answer: True (yes), False (no), None (don't know), 'stop'."""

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
    p.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD, help="confidence threshold t (default %(default)s)")
    p.add_argument("--block-size", type=float, default=None, help="block edge in the CSV's units (default 0.05)")
    p.add_argument("--ask", action="store_true", help="ask the questions on the terminal")
    p.add_argument("--teacher", metavar="CMD", help="ask a program: one JSON line per question in, one answer line out")
    p.add_argument("--out", metavar="CONCEPT.json", help="write the learned concept (needs --ask or --teacher)")


def parse_answer(line: str) -> bool | None | str:
    """A teacher's line: yes / no / unknown / stop, or JSON {"answer": ...}."""
    text = line.strip()
    if text.startswith("{"):
        try:
            text = str(json.loads(text).get("answer", ""))
        except (json.JSONDecodeError, AttributeError):
            raise UsageError(f"teacher answered {line.strip()!r}; expected yes, no, unknown or stop") from None
    key = text.lower().strip(" .!")
    if key not in ANSWERS:
        raise UsageError(f"teacher answered {line.strip()!r}; expected yes, no, unknown or stop")
    return ANSWERS[key]


def terminal_teacher(inp: IO[str], out: IO[str]) -> Teacher:
    def ask(m: Mined, text: str):
        while True:
            out.write(f"{text} [yes/no/unknown/stop] ")
            out.flush()
            line = inp.readline()
            if not line:
                return "stop"
            try:
                return parse_answer(line)
            except UsageError:
                out.write("Please answer yes, no, unknown or stop.\n")
    return ask


class ProgramTeacher:
    """A teacher program: a JSON line per question on its stdin, an answer line back."""

    def __init__(self, cmd: str):
        self.cmd = cmd
        try:
            self.proc = subprocess.Popen(shlex.split(cmd), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         text=True, bufsize=1)
        except OSError as err:
            raise UsageError(f"cannot start teacher {cmd!r}: {err}") from None

    def __call__(self, m: Mined, text: str):
        assert self.proc.stdin and self.proc.stdout
        try:
            self.proc.stdin.write(json.dumps({"pattern": m.pattern.to_json(), "q": round(m.q, 4), "text": text}) + "\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            raise UsageError(f"teacher {self.cmd!r} exited before answering") from None
        line = self.proc.stdout.readline()
        if not line:
            raise UsageError(f"teacher {self.cmd!r} exited before answering")
        return parse_answer(line)

    def close(self) -> None:
        if self.proc.stdin:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def question_record(m: Mined, names) -> dict[str, Any]:
    return {**m.to_json(), "question": question(m.pattern, names)}


def converse(lesson: Lesson, teacher: Teacher, names, log: IO[str] | None = None) -> list[dict[str, Any]]:
    """Ask the queue's questions in order until it is empty or the teacher says stop."""
    transcript = []
    while (m := lesson.queue.peek()) is not None:
        text = question(m.pattern, names)
        verdict = teacher(m, text)
        if verdict == "stop":
            lesson.queue.stop()
            transcript.append({"question": text, "answer": "stop"})
            break
        lesson.queue.answer(m.pattern, verdict)
        word = {True: "yes", False: "no", None: "unknown"}[verdict]
        transcript.append({"question": text, "answer": word, "pattern": m.pattern.key})
        if log:
            log.write(f"{text} {word}\n")
    return transcript


def learn(demo_specs: Sequence[str], theme: str | None, landmark: str | None, dynamic: bool = False,
          threshold: float = DEFAULT_THRESHOLD, block_size: float | None = None, teacher: Teacher | None = None,
          out_path: str | None = None, name: str | None = None, out: IO[str] = sys.stdout) -> int:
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
        lesson = start_lesson(demos, roles, dynamic=dynamic, threshold=threshold)
    except (DemoError, PatternError, KeyError) as err:
        raise UsageError(str(err)) from None
    names = names_for(demos[0].binding)
    if teacher is None:
        for m in lesson.queue.open:
            out.write(json.dumps(question_record(m, names)) + "\n")
        return 0
    transcript = converse(lesson, teacher, names)
    for record in transcript:
        out.write(json.dumps(record) + "\n")
    if out_path:
        concept_name = name or Path(out_path).stem.replace("_", " ")
        concept = finish(lesson, concept_name, provenance={"demos": [d.source for d in demos],
                                                           "transcript": transcript})
        Path(out_path).write_text(json.dumps(concept.to_json(), indent=1) + "\n")
    return 0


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
                     block_size=args.block_size, teacher=teacher, out_path=args.out, name=args.name)
    finally:
        if program:
            program.close()
