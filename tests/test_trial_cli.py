"""Plausible wrong uses of the subcommands, as the trial tried them off the default path: each is
one clear stderr line naming the problem, a non-zero exit status and no traceback."""

from __future__ import annotations

import io
import shlex
import sys

import pytest

from agent import realdata
from agent.cli import main
from agent.commands.learn import learn

REAL = str(realdata.default_path())
AROUND = f"{REAL}#SlideAround:Session1:0"


@pytest.fixture
def files(tmp_path):
    junk = tmp_path / "junk.json"
    junk.write_bytes(b"\xe1\x00\xff binary, not text")
    (tmp_path / "junk.csv").write_bytes(junk.read_bytes())
    (tmp_path / "empty.json").write_text("{}\n")
    return tmp_path


def _fails(capsys, argv, *expect, status=None):
    rc = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert rc != 0, err
    if status is not None:
        assert rc == status, err
    assert "Traceback" not in err and err.count("\n") == 1, err
    for word in expect:
        assert word in err, err
    return err


def test_a_binary_file_given_as_json_or_csv_is_named_not_a_traceback(capsys, files):
    junk, junk_csv = files / "junk.json", files / "junk.csv"
    _fails(capsys, ["recognize", AROUND, "--concept", junk], "junk.json", "not UTF-8")
    _fails(capsys, ["learn", junk, "--theme", "a"], "junk.json", "not UTF-8")
    _fails(capsys, ["learn", junk_csv, "--theme", "a"], "junk.csv", "not UTF-8")
    _fails(capsys, ["perform", "--concept", junk, "--scene", junk, "--out", files / "t.csv"], "junk.json")


def test_a_json_file_that_is_not_a_demonstration_names_the_file_and_what_it_lacks(capsys, files):
    err = _fails(capsys, ["render", files / "empty.json", "--out", files / "x.png"], status=2)
    assert "empty.json" in err and "'t'" not in err and '"t"' in err


def test_a_picture_into_a_folder_that_does_not_exist_is_an_error_line(capsys, files):
    _fails(capsys, ["render", AROUND, "--out", files / "no" / "such" / "x.png"], "x.png", "No such file")


def test_a_teacher_program_that_exits_or_says_nonsense_is_an_error_line(capsys, files):
    _fails(capsys, ["learn", AROUND, "--teacher", "false", "--out", files / "c.json"], "exited before answering",
           status=2)
    # it reads the question, says something else and exits: the pipe it left must not be a traceback
    nonsense = f"{shlex.quote(sys.executable)} -c 'import sys; sys.stdin.readline(); print(\"maybe\")'"
    _fails(capsys, ["learn", AROUND, "--teacher", nonsense, "--out", files / "c.json"], "'maybe'", status=2)


def test_status_with_a_malformed_endpoint_says_what_one_looks_like(capsys):
    _fails(capsys, ["status", "--connect", "garbage", "--timeout", "1"], "tcp/127.0.0.1:7447", status=2)


def test_roles_given_for_a_real_recording_must_name_its_blocks(capsys):
    """The real recordings bind theme and landmark themselves; --landmark nope was silently ignored."""
    err = _fails(capsys, ["learn", AROUND, "--theme", "red", "--landmark", "nope"], status=2)
    assert "red" in err and "shell" in err
    out = io.StringIO()
    assert learn([AROUND], "stella_artois", "shell", out=out) == 0
    assert "Is the stella artois block" in out.getvalue()


def test_replaying_the_real_recordings_without_select_says_how_to_pick_one(capsys):
    _fails(capsys, ["tracker", "--replay", REAL], "--select", "SlideAround:Session1:0", status=2)


def test_a_client_that_comes_back_sees_what_the_agent_waits_for(agent_node):
    """docs/api.md: a client that lost its connection starts the session again by its id "and carries
    on from prompt"; the client library dropped `resumed` and `prompt`, so a program coming back
    could not show the pending question without sending something first."""
    from agent.bus.keys import Keys
    from agent.client import Client
    from agent.core import synthetic
    from sim.capture import demo_message

    node, session = agent_node
    client = Client(session, Keys(), timeout_s=20)
    first = client.conversation()
    assert first.resumed is False and first.prompt is None
    first.say("Can you move the red block around the green block?")
    asked = first.show(demo_message(synthetic.around(wobble=0.25)))
    first.close()  # the laptop's lid closes: no dialogue/end
    with client.conversation(session_id=first.sid) as back:
        assert back.resumed is True
        assert back.prompt.text == asked.text and back.prompt.expects.value == "yes_no"
        assert back.prompt.question == asked.question
        assert back.say("yes").expects.value in ("yes_no", "utterance")


@pytest.mark.parametrize("argv,word", [
    (["lesson", "--seed", "-1", "--text"], "seed"),          # numpy's generator raised
    (["lesson", "--speed", "0", "--text"], "--speed"),       # the tracker's error, as a traceback
    (["perform", "--concept", "c.json", "--scene", "s.json", "--out", "t.csv", "--seed", "-2"], "seed"),
    (["tracker", "--replay", "t.csv", "--seed", "-3"], "seed"),
    (["learn", "t.csv", "--theme", "red", "--threshold", "5"], "between 0 and 1"),  # asked nothing, exit 0
    (["run", "--web", "--web-port", "99999"], "0..65535"),  # an OverflowError from bind() once all was loaded
    (["web", "--port", "-1"], "0..65535"),
])
def test_numbers_out_of_range_are_refused_before_anything_runs(capsys, argv, word):
    with pytest.raises(SystemExit) as done:
        main(argv)
    err = capsys.readouterr().err
    assert done.value.code == 2 and word in err and "Traceback" not in err, err


def test_run_help_says_where_the_simulator_runs(capsys):
    """The simulator peer moved to a child process (--sim-in-process keeps the old way); the help
    still said "in-process unless --no-sim"."""
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "child process, unless --no-sim" in text and "in-process unless" not in text


def test_talk_without_speech_still_writes_the_transcript_to_out(tmp_path, utterance_wav, capsys):
    """`--out DIR`: "write the agent's spoken replies and transcript.txt here"; with --no-speech the
    folder was dropped altogether, so the transcript was nowhere but on the terminal."""
    out = tmp_path / "talk"
    rc = main(["talk", str(utterance_wav("move the red block around the green block")), "--no-speech",
               "--no-perform", "--out", str(out), "--store", str(tmp_path / "c.db")])
    printed = capsys.readouterr().out.splitlines()
    assert rc == 0 and (out / "transcript.txt").read_text().splitlines() == printed[1:]
    assert not list(out.glob("agent-*.wav"))


def test_web_page_shows_what_it_knows_as_soon_as_it_opens(web_factory, chromium, tmp_path):
    """A page opened on an agent that has learned something said "Nothing learned yet." until the
    first lesson or a click on Refresh: it asked for the concepts only after certain turns."""
    import json
    from pathlib import Path

    from agent.core.concepts import Concept
    from agent.store import ConceptStore

    concept = Concept.from_json(json.loads((Path(__file__).parent / "data" / "around_dragged_1.json").read_text()))
    with ConceptStore(tmp_path / "web-0.db") as known:  # the store web_factory gives its first page
        known.put(concept)
    _, ready = web_factory("--no-voice")
    page = chromium().new_page()
    page.goto(ready["url"])
    page.wait_for_function("window.showme && window.showme.connected", timeout=30_000)
    page.wait_for_function("document.querySelector('#concepts').innerText.includes('around')", timeout=30_000)
    assert "Nothing learned yet" not in page.locator("#concepts").inner_text()


def test_web_a_drag_without_show_me_while_it_waits_for_one_says_it_was_not_recorded(web_factory, chromium):
    """A newcomer asked, was asked to show, and dragged the block at once: the block moved, the
    agent got nothing and the page said nothing about it."""
    import webpage

    _, ready = web_factory("--no-voice")
    user = webpage.PageUser(chromium(has_touch=True).new_page())
    user.open(ready["url"])
    assert user.page.locator("#speak").is_disabled()  # --no-voice: nothing would speak the replies
    user.type("move the red block toward the green block")
    user.wait("s.expects === 'demonstration'")
    red = user.block("red")
    user.touch_drag((red["x"], red["y"]), (red["x"] + 0.1, red["y"] - 0.05), seconds=0.5)
    events = user.page.locator("#log li.event")
    events.filter(has_text="not recorded as a demonstration").wait_for(timeout=10_000)
    assert "press Show me" in events.last.inner_text() and user.state("expects") == "demonstration"


def test_lesson_with_a_folder_that_is_no_vosk_model_or_a_missing_data_file_says_so(capsys, tmp_path):
    _fails(capsys, ["lesson", "--vosk-model", tmp_path, "--out", tmp_path / "out"], "not a Vosk model", status=2)
    _fails(capsys, ["lesson", "--text", "--data", tmp_path / "none.csv"], "none.csv: no such file", status=2)


def test_router_given_a_folder_that_is_no_secure_profile_says_how_to_make_one(capsys, tmp_path):
    """It said "…/router.json5 does not exist (users: see …/profile.json)", naming a file that is not there either."""
    err = _fails(capsys, ["router", "--secure", tmp_path / "none", "--listen", "tcp/127.0.0.1:1"], status=2)
    assert "is not a secure profile" in err and "showme secure" in err and "users: see" not in err


@pytest.mark.slow
def test_ctrl_c_stops_showme_run_quietly(tmp_path):
    """Ctrl-C in a terminal signals the whole process group: the performing child died on it
    with a KeyboardInterrupt traceback, and the simulator child printed pybullet's "argv[0]="
    on every start (its quieting silenced the data descriptor, not the C stdout). The children
    now run in process groups of their own and leave when the agent tells them."""
    import json
    import os
    import signal
    import subprocess
    import time
    from pathlib import Path

    from agent.bus.config import free_port

    cmd = [str(Path(sys.executable).with_name("showme")), "run", "--listen", f"tcp/127.0.0.1:{free_port()}",
           "--store", str(tmp_path / "c.db"), "--instance", "ctrl-c"]
    # A suite started in the background (`pytest &` in a script) ignores SIGINT, and so would the
    # service it starts (a program keeps an ignored SIGINT ignored): give it Ctrl-C's default.
    from agent.app import start_interruptible

    proc = start_interruptible(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "ready" in json.loads(proc.stdout.readline())
        deadline = time.monotonic() + 60
        group = []
        while time.monotonic() < deadline:  # the agent, its simulator child and its performing child
            group = subprocess.run(["ps", "-o", "args=", "-g", str(proc.pid)], capture_output=True, text=True).stdout
            if "agent.sim_process" in group and "agent.perform_worker" in group:
                break
            time.sleep(0.5)
        assert "agent.perform_worker" in group and "agent.sim_process" in group, group
        os.killpg(proc.pid, signal.SIGINT)
        # a bound against a hang, not a timing: the agent tells both children at once and gives them
        # one 30 s deadline together (agent.app.stop_children; bench/shutdown.py measures it)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    assert proc.returncode == 0, err[-3000:]
    assert "Traceback" not in err and "KeyboardInterrupt" not in err and "argv[0]" not in err, err[-3000:]
