"""`showme chat` (agent/commands/chat.py): a typed conversation against the embedded stack."""

import io
import json
import subprocess
import sys
from pathlib import Path

from agent.bus.config import loopback_config
from agent.commands.chat import chat
from agent.core import synthetic
from paper import paper_group

SHOWME = str(Path(sys.executable).with_name("showme"))
"""The installed console script (a test runs it once by subprocess, STYLE.md section 9)."""

TYPED = ["Can you move the red block around the green block?",
         "move the red block to the east of the green block", "now to its north", "now to its west",
         "now to its south", "done", "yes", "yes", "that's enough questions",
         "What does around mean?", "What do you know?", "move the block around the green block", "forget around"]


def agent_lines(text):
    return [line[len("agent: "):] for line in text.splitlines() if line.startswith("agent: ")]


def test_chat_typed_demonstration_end_to_end(tmp_path):
    out = io.StringIO()
    # performing plans in pybullet, which a loaded machine slows: the turn may take longer than a person's
    assert chat(TYPED, out, config=loopback_config(), store_path=tmp_path / "c.db", pictures=tmp_path / "pics",
                timeout_s=240) == 0
    said = agent_lines(out.getvalue())
    # each demonstration and each performance is drawn, and the chat names the file
    pictures = [line.split(": ", 2)[2] for line in out.getvalue().splitlines() if line.startswith("chat: picture of")]
    assert [Path(p).name for p in pictures] == ["01-demonstration.png", "02-performance.png"]
    assert all(Path(p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pictures)
    assert said[0] == "Can you show me what around means?"
    sides = ["east", "north", "west", "south"]
    assert said[1:5] == [f"OK, the red block slides to the {side} of the green block, 2 blocks from it ({n} "
                         f"move{'s' if n > 1 else ''} so far). What next? Say 'done' when you have finished."
                         for n, side in enumerate(sides, start=1)]
    assert said[5].startswith("So around means: the green block is always stationary")
    assert "OK. Let me slide the red block around the green block." in said
    assert any(s.startswith("To slide X around Y: Y is always stationary; X is always moving") for s in said)
    assert "I know around. I can learn more: ask me to do something I don't know, and show me how." in said
    assert "Which block do you mean, the red one or the blue one?" in said
    assert said[-1] == "OK. I have forgotten what around means."


def test_chat_installed_script_with_demo_file(tmp_path):
    demo = tmp_path / "around.json"
    demo.write_text(json.dumps(synthetic.around(clockwise=True, wobble=0.25).to_json()))
    script = tmp_path / "script.txt"
    script.write_text(f"Can you move the red block around the green block?\n/demo {demo}\n/demo missing.json\n"
                      "/frobnicate\n/record\n/stop\ncancel\nExit.\nWhat do you know?\n")
    out = subprocess.run([SHOWME, "chat", "--store", str(tmp_path / "c.db"),
                          "--script", str(script)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    # a line that is just "exit" leaves, as /quit does: the question after it is never said
    assert agent_lines(out.stdout) == ["Can you show me what around means?", paper_group(), "OK, never mind."]
    assert "What do you know?" not in out.stdout
    assert "chat: missing.json: no such file" in out.stdout  # the file named once
    # a line starting with '/' the chat has no command for is not said to the agent as words
    assert "chat: there is no command /frobnicate; the commands are /demo, /record, /stop, /help, /quit, /exit" \
        in out.stdout
    # /record ... /stop with nothing publishing poses (no simulator here) says so and what to do instead
    assert "chat: nothing arrived on scene/poses between /record and /stop: no simulator or tracker" in out.stdout


def test_chat_remote_says_when_no_agent_listens(tmp_path):
    from agent.bus.config import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    out = subprocess.run([SHOWME, "chat", "--remote", "--connect", endpoint], capture_output=True, text=True,
                         timeout=60, stdin=subprocess.DEVNULL)
    assert out.returncode == 2
    assert out.stderr.strip().startswith(f"showme chat: cannot reach {endpoint} (is `showme run` running there?)")


def test_chat_sim_says_what_to_do_and_the_scene_and_shows_pictures_where_it_can(tmp_path):
    """`showme chat --sim` starts with one paragraph of what the person can do and the scene in
    words; `--show` opens each picture, or, with no display (none here), prints where it is."""
    import os

    script = tmp_path / "script.txt"
    script.write_text("hello\nmove the red block around the green block\nmove it to the east of the green block\n"
                      "now to its north\nnow to its west\nnow to its south\ndone\ncancel\nwhere is the red block?\n")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess.run([SHOWME, "chat", "--sim", "--show", "--pictures", str(tmp_path / "pics"),
                          "--store", str(tmp_path / "c.db"), "--script", str(script)],
                         capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    first, scene = out.stdout.splitlines()[:2]
    assert first.startswith("Talk to me in plain English.") and "/demo FILE" in first and "/record" in first
    assert scene.startswith("I see three blocks: a red, a green and a blue one.")
    table = tmp_path / "pics" / "01-scene.png"  # the scene, drawn with its words
    assert out.stdout.splitlines()[2] == f"chat: picture of the scene: {table}"
    picture = tmp_path / "pics" / "02-demonstration.png"
    assert f"chat: picture of the demonstration: {picture}" in out.stdout
    assert f"chat: no display here: the picture is {picture.resolve()}" in out.stdout
    assert picture.exists() and table.exists()
    # "where is the red block?" draws the table too
    assert f"chat: picture of the scene: {tmp_path / 'pics' / '03-scene.png'}" in out.stdout


def test_chat_remote_draws_what_the_agent_understood_and_did(service_factory, tmp_path):
    """`showme chat --remote` against `showme run`: the typed demonstration (as the agent
    understood it) and the performance are drawn as in the embedded chat (nothing was drawn: the
    pictures came only from an embedded agent's session)."""
    from agent.bus.config import free_port
    from agent.client import client_config

    port = free_port()
    proc = service_factory(port, tmp_path / "c.db")
    assert json.loads(proc.stdout.readline())["endpoints"] == [f"tcp/127.0.0.1:{port}"]
    out = io.StringIO()
    lines = ["move the red block toward the blue block", "it moves 3 blocks closer to the blue block", "done",
             "yes", "that's enough questions"]
    assert chat(lines, out, config=client_config(f"tcp/127.0.0.1:{port}"), embedded=False,
                pictures=tmp_path / "pics", timeout_s=240) == 0
    pictures = [line.split(": ", 2)[2] for line in out.getvalue().splitlines() if line.startswith("chat: picture of")]
    assert [Path(p).name for p in pictures] == ["01-demonstration.png", "02-performance.png"], out.getvalue()
    assert all(Path(p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pictures)
