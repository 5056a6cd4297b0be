"""The learning commands end to end: learn, recognize, lesson, and the installed script."""

from __future__ import annotations

import io
import json
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from agent import realdata
from agent.cli import UsageError, main
from agent.core import synthetic
from agent.commands.learn import learn
from agent.commands.recognize import recognize_files
from agent.core.concepts import Concept

REAL = str(realdata.default_path())
SHOWME = str(Path(sys.executable).parent / "showme")


def test_commands_learn_prints_the_ranked_queue_as_json(capsys):
    out = io.StringIO()
    assert learn([f"{REAL}#SlideAround:Session1:0"], None, None, out=out) == 0
    rows = [json.loads(line) for line in out.getvalue().splitlines()]
    assert rows[0]["question"] == "Is the shell block always stationary?"
    assert {"template", "feature", "roles", "op", "value", "q", "question"} <= set(rows[0])
    assert all(r["q"] > 0.6 for r in rows)
    # a person reading the lines is told they are not the questions a lesson asks (a few, grouped)
    hint = capsys.readouterr().err
    assert hint.startswith(f"showme learn: {len(rows)} patterns a question could be about; a lesson asks a few"), hint
    assert 'It would begin: "So: the shell block is always stationary' in hint and "--ask" in hint


def test_commands_learn_with_a_teacher_program_writes_a_concept(tmp_path):
    out_path = tmp_path / "around.json"
    teacher = (f"{shlex.quote(sys.executable)} -m agent.teacher {shlex.quote(REAL + '#SlideAround')} "
               "--exclude SlideAround:Session1:0")
    assert main(["learn", f"{REAL}#SlideAround:Session1:0", "--teacher", teacher, "--out", str(out_path)]) == 0
    concept = Concept.from_json(json.loads(out_path.read_text()))
    keys = {p.key for p in concept.confirmed}
    # one question confirms several patterns at once; the teacher names the wrong parts
    assert "always mos(landmark) = s" in keys and "step qtc_c3(theme,landmark) =" in keys
    assert concept.demos and concept.name == "around" and concept.preferred
    transcript = concept.provenance["transcript"]
    assert transcript[0]["question"].startswith("So around means: the shell block is always stationary")
    assert all(set(t["wrong"]) <= set(t["patterns"]) for t in transcript if "patterns" in t)
    assert {p.key for p in concept.rejected} == {w for t in transcript for w in t.get("wrong", [])} | \
        {t["pattern"] for t in transcript if t.get("answer") == "no" and "pattern" in t}
    # what the demonstration itself broke on some key frames (the distance going in and out as it
    # goes round, which the other recordings do not share) is not asked: a soft preference
    asked = {k for t in transcript for k in t.get("patterns", [t.get("pattern")])}
    assert "step qtc_c1(theme,landmark) =" in {p.key for p in concept.preferred} - asked
    assert len(transcript) <= 4
    out = io.StringIO()
    recognize_files([f"{REAL}#SlideAround:Session1:1", f"{REAL}#SlideToward:Session1:1"], [str(out_path)], out=out)
    rows = [json.loads(line) for line in out.getvalue().splitlines()]
    assert rows[0]["instance_of"] == ["around"] and rows[1]["instance_of"] == []
    # what did not hold, in plain words
    (toward,) = rows[1]["scores"]
    assert toward["why_not"] and all(w.startswith("the ") and "(" not in w for w in toward["why_not"])
    assert len(toward["why_not"]) >= len(toward["failed"]) and rows[0]["scores"][0]["why_not"] == []


def test_commands_learn_bad_input_names_the_problem(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("frame,object,x\n0,a,1\n")
    with pytest.raises(UsageError, match="bad.csv"):
        learn([str(bad)], "a", None)
    with pytest.raises(UsageError, match="no demonstration matches"):
        learn([f"{REAL}#SlideZigzag"], None, None)
    with pytest.raises(UsageError, match="--theme"):
        good = tmp_path / "good.csv"
        good.write_text("frame,object,x,y\n0,a,0,0\n0,b,1,1\n1,a,0.2,0\n1,b,1,1\n")
        learn([str(good)], None, None)


def test_commands_installed_script_runs_the_readme_lesson(tmp_path):
    proc = subprocess.run([SHOWME, "lesson", "--out", str(tmp_path), "--speed", "8", "--text"], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Robot: So around means: the green block is always stationary" in proc.stdout
    assert (tmp_path / "concept.json").exists() and (tmp_path / "performance.png").exists()
    bad = subprocess.run([SHOWME, "learn", str(tmp_path / "missing.csv"), "--theme", "a"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "missing.csv" in bad.stderr


def test_learn_from_a_trajectory_file_in_millimetres_says_so(tmp_path, capfd):
    """A tracker's CSV in millimetres read as metres would put the blocks thousands of block
    sizes apart: `showme learn` names the file and the units; with the block size in the file's
    units (--block-size 50) it is read."""
    from agent.trajectory_io import write_trajectory_csv

    demo = synthetic.around(clockwise=True, wobble=0.25)
    path = tmp_path / "mm.csv"
    write_trajectory_csv(path, range(demo.n_frames), demo.objects, 1000 * demo.pos)
    assert main(["learn", str(path), "--theme", "red", "--landmark", "green"]) == 2
    err = capfd.readouterr().err
    assert "mm.csv: the blocks are spread over 4529 block sizes" in err and "millimetres" in err, err
    queue = io.StringIO()
    assert learn([str(path)], "red", "green", block_size=50, out=queue) == 0  # what --block-size 50 gives
    assert '"question": "Is the green block always stationary?"' in queue.getvalue()
