"""The browser page (agent/web): its pure parts, and the paper's lesson taught through the page in a
real headless Chromium (Debian's, driven by Playwright) against `showme web` in another process:
typed and clicked, then spoken through Chromium's fake microphone."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from agent.bus.messages import ObjectPose, ScenePoses

REQUEST = "move the red block around the green block"


def _frame(t: float, red_xy=(0.0, -0.1)) -> ScenePoses:
    return ScenePoses(t=t, objects=(ObjectPose(id="red", colour="red", size=0.05, position=(*red_xy, 0.025)),
                                    ObjectPose(id="green", colour="green", size=0.05, position=(0.0, 0.0, 0.025))))


# --- pure parts ------------------------------------------------------------------------------------


def test_web_timeline_rows_are_the_questions_over_the_demonstration():
    from agent.core.learner import start_lesson
    from agent.core.synthetic import around
    from agent.web.timeline import UNKNOWN, timeline
    from nlg.questions import group_question, names_for, statement

    demo = around()
    lesson = start_lesson([demo], ("theme", "landmark"))
    names = names_for(demo.binding)
    parts = [m.pattern for m in lesson.queue.group()]  # the first question: several patterns at once
    asked = [(group_question(parts, names, "around"),
              {**parts[0].to_json(), "binding": demo.binding, "kind": "group",
               "patterns": [p.to_json() for p in parts], "parts": [statement(p, names) for p in parts]})]
    plot = timeline(demo, asked)
    assert plot["duration"] == pytest.approx(demo.t[-1])
    titles = [row["title"] for row in plot["rows"]]
    assert titles[0] == "the green block is always stationary" and "the red block is always moving" in titles
    by_title = {row["title"]: row for row in plot["rows"]}
    assert {s["label"] for s in by_title["the green block is always stationary"]["segments"]} <= {"stationary", UNKNOWN}
    for row in plot["rows"]:
        segs = row["segments"]
        assert segs[0]["t0"] == 0.0 and segs[-1]["t1"] == pytest.approx(demo.t[-1], abs=0.05)
        assert all(a["t1"] == b["t0"] for a, b in zip(segs, segs[1:]))
        for s in segs:  # plain English: no feature names or codes
            assert not re.search(r"qtc|qdc|mos|cardir|_", s["label"]), s["label"]
    clockwise = [r for r in plot["rows"] if "same direction relative to" in r["title"]]
    assert clockwise and clockwise[0]["segments"][-1]["label"] == "goes clockwise round the green block"


def test_web_last_performance_starts_at_the_reset_that_set_up_its_scene():
    from agent.web.server import last_performance

    history = [(float(i), _frame(10.0 + 0.5 * i)) for i in range(6)]           # a drag before
    history += [(6.0, _frame(0.0)), (6.1, _frame(0.0))]                         # sim/reset, an idle repeat
    history += [(6.2 + 0.01 * i, _frame(i / 30, (0.1, -0.1))) for i in range(1, 31)]  # the execution
    frames = last_performance(history, since=7.0)  # perform_start announced after the motion
    assert frames[0].t == 0.0 and len(frames) == 31
    assert all(b.t > a.t for a, b in zip(frames, frames[1:]))
    assert last_performance(history[:6], since=3.0)[0].t == 11.5  # no reset: from perform_start on


def test_web_a_performance_that_moved_nothing_leaves_nothing_to_replay():
    """The page enabled "Replay the last performance" after a performance that moved nothing (the
    scene set up, then no plan): it would replay a still table, or the performance before it."""
    from agent.web.server import moved_anything

    still = [_frame(i / 30) for i in range(40)]
    assert not moved_anything(still)
    nudged = still[:20] + [_frame(i / 30, (0.004, -0.1)) for i in range(20, 40)]  # under a fifth of a block
    assert not moved_anything(nudged)
    slid = still[:20] + [_frame(i / 30, (0.002 * (i - 19), -0.1)) for i in range(20, 40)]
    assert moved_anything(slid)
    assert not moved_anything(still[:1])


def test_web_what_it_knows_names_a_concept_in_words_not_by_its_id():
    """The page's "What it knows" card says 'next to', not 'next_to' (the concept's id)."""
    from agent.core.concepts import Concept
    from agent.web.server import _explained

    (shown,) = _explained([Concept(name="next_to", roles=("theme", "landmark"), parent="close_to").to_json()])
    assert (shown["title"], shown["parent_title"]) == ("next to", "close to")
    assert shown["name"] == "next_to"  # the id stays for programs
    assert "_" not in shown["explanation"]


@pytest.mark.parametrize("host", ["0.0.0.0", "192.0.2.7", "::"])
def test_web_listens_beyond_loopback_only_with_authentication(host):
    from agent.web.address import NotLoopback, check_host

    assert check_host("127.0.0.1", authenticated=False) == "127.0.0.1"
    with pytest.raises(NotLoopback, match="loopback"):
        check_host(host, authenticated=False)
    assert check_host(host, authenticated=True) == host
    done = subprocess.run([str(Path(sys.executable).with_name("showme")), "web", "--host", host, "--no-voice"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.startswith("showme web: ") and "loopback" in done.stderr and done.stdout == ""


def test_web_basic_auth_admits_only_a_known_user_with_its_password(zenoh_pair):
    """The page's check for the secure profile: no credentials, an unknown user or a wrong password
    get 401 (on the page, its status and its WebSocket); the right ones get the page."""
    import base64
    import urllib.error
    import urllib.request

    from agent.bus.keys import Keys
    from agent.web.bus import WebBus
    from agent.web.server import WebServer, basic_auth

    _, client = zenoh_pair
    opened = []

    def factory(*, user="", **callbacks):
        opened.append(user)
        return WebBus(client, Keys(), **callbacks)

    def get(url, user=None, password=None):
        req = urllib.request.Request(url)
        if user is not None:
            req.add_header("Authorization", "Basic " + base64.b64encode(f"{user}:{password}".encode()).decode())
        try:
            with urllib.request.urlopen(req, timeout=10) as resp:
                return resp.status, resp.read()
        except urllib.error.HTTPError as err:
            return err.code, err.read()

    with WebServer(factory, port=0, authenticate=basic_auth({"alice": "s3cret:x", "bob": "other"})) as web:
        assert get(web.url)[0] == 401
        assert get(web.url, "alice", "wrong")[0] == 401
        assert get(web.url, "mallory", "s3cret:x")[0] == 401
        assert get(web.url + "status", "bob", "s3cret:x")[0] == 401
        code, body = get(web.url, "alice", "s3cret:x")
        assert code == 200 and b'<canvas id="table"' in body
        code, body = get(web.url + "status", "alice", "s3cret:x")
        assert code == 200 and b'"agent":false' in body
    assert opened == ["alice"]  # a bus only for the user who logged in


def test_web_commands_parse_without_the_web_framework():
    """Regression: every `showme` command broke in an environment set up before the web page's
    dependencies (the options imported Starlette); the options and --help load without it."""
    code = ("import sys; sys.modules.update(starlette=None, uvicorn=None, websockets=None); "
            "from agent.cli import build_parser; p = build_parser(); "
            "a = p.parse_args(['web', '--port', '0']); b = p.parse_args(['run', '--web']); print(a.port, b.web_port)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["0", "7480"]


def test_web_says_at_once_when_its_port_is_taken():
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run([str(Path(sys.executable).with_name("showme")), "web", "--port", str(port), "--no-voice"],
                              capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stdout == ""
    assert f"cannot serve the page on 127.0.0.1:{port}" in done.stderr and "--port 0" in done.stderr
    assert "serving under" not in done.stderr  # said before the agent started


def test_web_says_when_its_bus_port_is_taken_and_the_tests_draw_another(web_factory, monkeypatch):
    """`showme web --listen` on a port another process took says so plainly; the tests' children
    told a port by free_port() are started again on a new one when that happens (tests/ports.py)."""
    import socket

    import agent.bus.config

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run([str(Path(sys.executable).with_name("showme")), "web", "--port", "0", "--no-voice",
                               "--remote", "--connect", "tcp/127.0.0.1:9", "--listen", f"tcp/127.0.0.1:{port}"],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and done.stdout == ""
        assert f"cannot listen on tcp/127.0.0.1:{port}: the port is taken" in done.stderr, done.stderr[-2000:]
        draws = [port, agent.bus.config.free_port()]
        monkeypatch.setattr(agent.bus.config, "free_port", lambda: draws.pop(0))
        _, ready = web_factory("--remote", "--no-voice", "--connect", "tcp/127.0.0.1:9", "--listen",
                               "tcp/127.0.0.1:{port}")
    assert not draws and ready["port"] != port and ready["url"].startswith("http://127.0.0.1:")


def test_web_page_ships_with_the_package_and_loads_nothing_from_elsewhere():
    from importlib import resources

    static = resources.files("agent.web") / "static"
    names = {p.name for p in static.iterdir()}
    assert {"index.html", "app.js", "style.css", "mic-worklet.js"} <= names
    for name in names:
        text = (static / name).read_text(encoding="utf-8")
        assert not re.search(r"""(src|href)=["']?(https?:)?//""", text), name
        assert "import " not in text or name != "app.js" or not re.search(r"import .* from ['\"]http", text)
        assert not re.search(r"https?://(?!www\.w3\.org/2000/svg)", text), name


# --- in a real browser ---------------------------------------------------------------------------


def _swept_angle(frames, theme="red", landmark="green") -> tuple[float, np.ndarray]:
    """Total signed angle (radians, counter-clockwise positive) theme went round landmark, and the distances."""
    rel = np.array([[o["x"], o["y"]] for f in frames for o in f["objects"] if o["id"] == theme]) - \
        np.array([[o["x"], o["y"]] for f in frames for o in f["objects"] if o["id"] == landmark])
    angles = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    return float(angles[-1] - angles[0]), np.linalg.norm(rel, axis=1)


def _truthful(text: str, n_answered: int, question: dict | None = None) -> str:
    """The teacher who showed a clockwise circle: yes to what it showed, 'that's enough' after four."""
    return "that's enough" if n_answered >= 4 else "yes"


class _MovingDoesNotMatter:
    """The teacher who showed a clockwise circle but does not mean "the red block keeps moving" (it
    may stop on the way): no to the grouped question that says so, and in the "which part is
    wrong?" panel clicks that part (after changing its mind once about another); yes to the rest."""

    def __init__(self) -> None:
        self.picked: list[int] | None = None

    def __call__(self, text: str, n_answered: int, question: dict | None) -> str | list[int]:
        moving = [k for k, part in enumerate((question or {}).get("parts") or [], start=1)
                  if "red block is always moving" in part]
        if question and question["kind"] == "which" and moving:
            self.picked = moving
            other = next(k for k in range(1, len(question["parts"]) + 1) if k not in moving)
            return [other, *moving, other]  # clicked, then clicked again: not wrong after all
        if question and question["kind"] == "group" and moving and self.picked is None:
            return "no"
        return _truthful(text, n_answered)


def _wait_done(user) -> None:
    """Until the performance's "Done" turn; what was said so far when it does not come."""
    try:
        user.wait("s.turns.filter(t => t.who === 'agent').slice(-1)[0].text.startsWith('Done')")
    except Exception as err:
        said = [f"{t['who']}: {t['text']}" for t in user.state("turns")]
        raise AssertionError(f"no 'Done' ({type(err).__name__}); the conversation:\n" + "\n".join(said)) from None


def test_web_teach_around_by_typing_dragging_and_the_answer_buttons(web_factory, chromium, tmp_path):
    """The paper's lesson in the page: type the request, drag red round green, answer with the
    buttons, watch the performance on the table; screenshots of each state."""
    import webpage

    _, ready = web_factory("--no-voice")
    context = chromium()
    user = webpage.PageUser(context.new_page(), shots=tmp_path)
    user.open(ready["url"])
    assert user.state("status.agent") and user.state("status.sim") and not user.state("status.asr")
    assert user.page.locator("#notes").inner_text().count("Speech recognition is off") == 1

    user.type(REQUEST)
    user.wait("s.expects === 'demonstration'")
    assert user.last_agent_text() == "Can you show me what around means?"
    assert user.state("mode") == "waiting"
    user.screenshot("waiting")

    user.page.click("#demo")
    user.wait("s.recording")
    user.drag_around("red", "green", halfway="demonstrating")
    time.sleep(0.6)  # the block comes to rest
    demo_trail = user.state("trail.red")
    user.page.click("#demo")
    user.wait("s.expects === 'yes_no'")
    assert user.page.locator("#answers").is_visible()
    swept, dist = _swept_angle([{"objects": [{"id": "red", "x": x, "y": y}, {"id": "green", "x": 0.0, "y": 0.0}]}
                                for x, y in demo_trail])
    assert swept < -1.8 * math.pi and np.ptp(dist) < 0.03  # the page saw red go round clockwise
    assert user.state("mode") == "asking"
    user.screenshot("question")

    # the paper's first questions, asked at once, shown as a list of parts
    first = user.state("question")
    assert first["kind"] == "group" and len(first["parts"]) >= 2
    assert user.page.locator("#log > li.question").last.locator("ul.parts > li").all_inner_texts() == first["parts"]
    assert user.page.locator("#which").is_hidden()
    teacher = _MovingDoesNotMatter()
    asked = user.answer_questions(teacher, which_shot="which")
    assert asked[0].startswith("So around means: the green block is always stationary, and the red block ")
    assert asked[1].startswith("Which part is wrong?") and teacher.picked
    said = [t["text"] for t in user.state("turns")]
    wrong = said.index(asked[1]) + 1
    assert said[wrong] == " and ".join(map(str, teacher.picked))  # what the clicks sent
    assert said[wrong + 1].startswith("I see: the red block does not have to be moving"), said[wrong + 1]
    # the reply is complete with its expecting turn (docs/api.md); the state reaches idle before the
    # "Done" turn arrives, and the performance's own record comes just before it
    _wait_done(user)
    user.wait("s.playing === 'performing'", 10_000)
    time.sleep(1.5)
    user.screenshot("performing")
    performance = user.state("performance")
    swept, dist = _swept_angle(performance)
    assert abs(swept) > 1.5 * math.pi, f"the performance went {math.degrees(swept):.0f} degrees round green"
    user.wait("s.playing === null", 60_000)

    user.wait("s.knows && s.knows.concepts.length === 1 && s.knows.timeline")
    knows = user.state("knows")
    assert knows["concepts"][0]["name"] == "around" and "stationary" in knows["concepts"][0]["explanation"]
    assert user.page.locator("#concepts li .name").first.inner_text() == knows["concepts"][0]["title"] == "around"
    assert [r["title"] for r in knows["timeline"]["rows"]][:2] == ["the green block is always stationary",
                                                                   "the red block is always moving"]
    assert user.page.locator("#timeline svg rect").count() >= 5
    user.page.click("#replay")
    user.wait("s.playing === 'replaying'", 10_000)
    assert not user.errors


def test_web_typed_moves_are_shown_on_the_table_once_done(web_factory, chromium, tmp_path):
    """A person who types the demonstration sees it on the table once it is done (the moves as the
    agent understood them, played and left as a trail): the table showed the red block where it
    stood all along, as if nothing had been shown."""
    import webpage

    _, ready = web_factory("--no-voice")
    user = webpage.PageUser(chromium().new_page(), shots=tmp_path)
    user.open(ready["url"])
    user.type("move the red block around the blue block")
    user.wait("s.expects === 'demonstration'")
    start = user.block("red")
    for line in ("it moves to the north of the blue block", "now to its west", "now to its south",
                 "now to its east"):
        n = user.n_agent_turns()
        user.type(line)
        user.wait(f"s.turns.filter(t => t.who === 'agent').length > {n}")
        assert user.last_agent_text().startswith("OK, the red block slides"), user.last_agent_text()
    user.type("done")
    user.wait("s.expects === 'yes_no'")
    user.wait("s.understood && s.understood.length >= 3", 10_000)
    user.wait("s.playing === 'showing'", 10_000)
    assert user.page.locator("#mode").inner_text() == "Your demonstration, as I understood it"
    user.wait("s.playing === null", 60_000)
    user.screenshot("typed_shown")
    blue = user.block("blue")
    trail = np.array(user.state("trail.red"))
    size = start["size"]
    for dx, dy in ((0, 2), (-2, 0), (0, -2), (2, 0)):  # it went to each side of the blue block, 2 blocks out
        place = np.array([blue["x"] + dx * size, blue["y"] + dy * size])
        assert np.linalg.norm(trail - place, axis=1).min() < 0.5 * size, (dx, dy)
    assert user.block("red")["x"] == pytest.approx(start["x"])  # the table itself: the block never moved
    assert not user.errors


def test_web_where_a_typed_demonstration_begins_is_shown_at_once(web_factory, chromium, tmp_path):
    """"it starts to the north of the blue block" puts the red block there before the typed moves:
    the page shows the table so at once, with the badge saying so, until the demonstration is
    played from there (the page showed nothing of it: the table stayed as it was)."""
    import webpage

    _, ready = web_factory("--no-voice")
    user = webpage.PageUser(chromium().new_page(), shots=tmp_path)
    user.open(ready["url"])
    user.type("move the red block around the blue block")
    user.wait("s.expects === 'demonstration'")
    start, blue = user.block("red"), user.block("blue")
    size = start["size"]
    user.type("it starts to the north of the blue block")
    user.wait("s.setup !== null", 10_000)
    assert user.last_agent_text().startswith("OK, I put the red block to the north of the blue block, 2 blocks "
                                             "from it. That is where your demonstration begins"), user.last_agent_text()
    assert user.page.locator("#mode").inner_text() == "Where your demonstration begins"
    red = user.block("red")
    assert (red["x"], red["y"]) == (pytest.approx(blue["x"], abs=0.01 * size),
                                    pytest.approx(blue["y"] + 2 * size, abs=0.01 * size))
    time.sleep(1.0)  # live frames from the simulator keep coming: the table stays held
    assert user.block("red")["y"] == pytest.approx(blue["y"] + 2 * size, abs=0.01 * size)
    user.screenshot("typed_setup")
    for line in ("now to its west", "now to its south", "now to its east"):
        n = user.n_agent_turns()
        user.type(line)
        user.wait(f"s.turns.filter(t => t.who === 'agent').length > {n}")
    user.type("done")
    user.wait("s.playing === 'showing'", 20_000)
    assert user.state("setup") is None
    first = user.state("understood[0].objects.find(o => o.id === 'red')")
    assert math.hypot(first["x"] - blue["x"], first["y"] - blue["y"]) / size == pytest.approx(2, abs=0.15)
    user.wait("s.playing === null", 60_000)
    assert user.block("red")["x"] == pytest.approx(start["x"])  # the table itself: the block never moved
    assert not user.errors


def test_web_tabs_have_a_session_each_and_say_what_is_not_running(web_factory, chromium, tmp_path):
    """A page bridged to a bus with only a simulator says the agent is not running; two tabs get a
    session each once an agent comes, and one tab's conversation stays out of the other."""
    import ports
    import webpage

    def start_sim(port):
        log = tmp_path / f"sim-{port}.log"
        proc = subprocess.Popen([str(Path(sys.executable).with_name("showme")), "sim", "--listen", f"tcp/127.0.0.1:{port}"],
                                stdout=subprocess.PIPE, stderr=open(log, "w"), text=True)
        ports.ready_line(proc, log)
        return proc

    sim, sim_port = ports.start_listening(start_sim)
    zenoh_endpoint = f"tcp/127.0.0.1:{sim_port}"
    agent = None
    try:
        # peers do not route for each other: a full mesh (the page listens too, the agent joins both)
        _, ready = web_factory("--remote", "--connect", zenoh_endpoint, "--listen", "tcp/127.0.0.1:{port}")
        web_endpoint = f"tcp/127.0.0.1:{ready['port']}"
        context = chromium(has_touch=True)
        one, two = (webpage.PageUser(context.new_page()) for _ in range(2))
        for tab in (one, two):
            tab.page.goto(ready["url"])
            tab.wait("s.connected && s.shown", 30_000)
            assert not tab.state("status.agent") and tab.state("status.sim")
        assert "The agent is not running" in one.page.locator("#notes").inner_text()
        assert one.page.locator("#talk").is_disabled()
        agent = subprocess.Popen([str(Path(sys.executable).with_name("showme")), "run", "--no-sim", "--store",
                                  str(tmp_path / "agent.db"), "--connect", zenoh_endpoint, "--connect", web_endpoint],
                                 stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        for tab in (one, two):
            tab.wait("s.status.agent && s.sessionId", 60_000)
        assert one.state("sessionId") != two.state("sessionId")
        assert "The agent is not running" not in one.page.locator("#notes").inner_text()
        one.type(REQUEST)
        one.wait("s.expects === 'demonstration'")
        sid = one.state("sessionId")
        one.page.reload()  # a reload takes up the tab's conversation again
        one.wait("s.connected && s.sessionId && s.expects === 'demonstration'", 30_000)
        assert one.state("sessionId") == sid
        assert [t["text"] for t in one.state("turns")] == [REQUEST, "Can you show me what around means?"]
        two.type("what do you know?")
        two.wait("s.turns.filter(t => t.who === 'agent').length === 1")
        assert [t["text"] for t in two.state("turns")][0] == "what do you know?"
        assert REQUEST not in [t["text"] for t in two.state("turns")]
        assert "around" not in " ".join(t["text"] for t in two.state("turns"))
        red = two.block("red")
        goal = (red["x"] - 0.15, red["y"] - 0.1)
        two.touch_drag((red["x"], red["y"]), goal)  # a finger moves a block; both tabs see the one table
        for tab in (one, two):
            tab.wait(f"Math.hypot(s.shown.objects.find(o => o.id === 'red').x - {goal[0]}, "
                     f"s.shown.objects.find(o => o.id === 'red').y - {goal[1]}) < 0.01", 20_000)
        sim.terminate()
        sim.wait(timeout=20)
        one.wait("!s.status.sim", 30_000)
        assert "The simulator is not running" in one.page.locator("#notes").inner_text()
        assert one.page.locator("#demo").is_disabled()
    finally:
        for proc in (sim, agent):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                proc.wait(timeout=20)


def test_web_teach_around_by_voice_through_the_fake_microphone(web_factory, chromium, utterance_wav, tmp_path):
    """The same lesson spoken: the request and every answer through Chromium's fake microphone
    (piper WAVs), the partial and final transcripts on the page, the agent's replies played."""
    import webpage

    _, ready = web_factory()
    mic = tmp_path / "mic.wav"
    webpage.silence(mic)
    context = chromium("--use-fake-ui-for-media-stream", "--use-fake-device-for-media-stream",
                       f"--use-file-for-fake-audio-capture={mic}%noloop")
    user = webpage.PageUser(context.new_page(), shots=tmp_path)
    user.open(ready["url"])
    user.wait("s.status.asr && s.status.tts", 60_000)
    assert user.page.locator("#talk").is_enabled()

    def spoken(text: str) -> None:
        n = user.n_agent_turns()
        user.talk(utterance_wav(text), mic)
        user.wait(f"s.turns.filter(t => t.who === 'agent').length > {n}")

    spoken(REQUEST)
    while user.last_agent_text().startswith("Did you say"):
        spoken("yes")
    user.wait("s.expects === 'demonstration'")
    heard = user.state("heard")
    assert any(not h["final"] for h in heard) and heard[-1]["final"]
    assert [t for t in user.state("turns") if t["who"] == "user"][0]["spoken"]
    assert user.last_agent_text() == "Can you show me what around means?"

    user.page.click("#demo")
    user.wait("s.recording")
    user.drag_around("red", "green")
    time.sleep(0.6)
    user.page.click("#demo")
    user.wait("s.expects === 'yes_no'")
    n_answered = 0
    asked = []
    while user.state("expects") == "yes_no" and len(asked) < 12:
        question = user.last_agent_text()
        asked.append(question)
        if question.startswith("Did you say"):
            spoken("yes")
            continue
        if not asked[:-1]:  # barge-in: talking while the agent reads its question out stops it; and,
            # still holding when the next question comes, let go and press again at once to answer it
            user.wait("s.speaking !== null", 60_000)
            cut = user.state("cut")
            n = user.n_agent_turns()
            then = user.talk_and_again(utterance_wav(_truthful(question, n_answered)),
                                       utterance_wav(_truthful("", n_answered + 1)), mic,
                                       f"s.turns.filter(t => t.who === 'agent').length > {n} && s.expects === 'yes_no'")
            assert user.state("cut") > cut
            assert then is not None, "no second question came while the first answer was held"
            asked.append(then[0])
            n_answered += 1
            user.wait(f"s.turns.filter(t => t.who === 'agent').length > {then[1]}")
        else:
            spoken(_truthful(question, n_answered))
        n_answered += 1
        user.wait("s.expects !== 'none'")
    assert any(q.startswith("So around means: the green block is always stationary") for q in asked)
    # every press sent what the microphone played, also a press at once after the last one's release
    # (the agent's answer often comes before it): none was silence, none went unheard
    talks = user.state("talks")
    print("talks (n, pressed while the last was closing, ms to open, chunks, peak):",
          [(t["n"], t["waited"], t["openMs"], t["chunks"], t["peak"]) for t in talks])
    assert all(t["peak"] > 1000 for t in talks), talks
    assert any(t["waited"] for t in talks)  # the press at once after a release waited for its close
    assert not [t for t in user.state("turns") if t["who"] == "agent" and "did not catch" in t["text"]]
    # the reply is complete with its expecting turn (docs/api.md); the state reaches idle before the
    # "Done" turn arrives, and the performance's own record comes just before it
    user.wait("['Done', 'I could not '].some(w => s.turns.filter(t => t.who === 'agent').slice(-1)[0].text.startsWith(w))")
    assert user.last_agent_text().startswith("Done"), user.last_agent_text()  # heard right, performed and checked
    _wait_done(user)
    user.wait("s.playing === 'performing'", 10_000)
    swept, _ = _swept_angle(user.state("performance"))
    assert abs(swept) > 1.5 * math.pi
    user.wait("s.played >= 3", 60_000)  # the agent's spoken replies came and were played
    assert not user.errors


def test_web_draws_a_block_whose_turn_is_unknown_as_unknown(web_factory, chromium, tmp_path):
    """A pose with yaw null (a tracker saw where the block is, not how it is turned) is drawn as a
    disc marked "?", not as a square at yaw 0: the square's corners are table there, block colour
    for a block whose turn is known; and the disc is still grabbed where it is drawn."""
    import threading

    import zenoh

    import webpage
    from agent.bus import messages as m
    from agent.bus.config import free_port, loopback_config
    from agent.bus.keys import Keys

    frame = ScenePoses(t=0.0, objects=(
        ObjectPose(id="red", colour="red", size=0.06, position=(-0.15, 0.0, 0.03), yaw=0.0),
        ObjectPose(id="blue", colour="blue", size=0.06, position=(0.15, 0.0, 0.03))))  # neither yaw nor orientation
    assert frame.objects[1].yaw is None
    stop = threading.Event()
    bus = f"tcp/127.0.0.1:{free_port()}"
    with zenoh.open(loopback_config(listen=[bus])) as session:  # the bus a tracker publishes on
        _, ready = web_factory("--remote", "--connect", bus)
        pub = session.declare_publisher(Keys().scene_poses())

        def publish():  # as a tracker does, a frame after another
            while not stop.wait(0.2):
                pub.put(m.encode(frame))

        threading.Thread(target=publish, daemon=True).start()
        try:
            context = chromium()
            user = webpage.PageUser(context.new_page(), shots=tmp_path)
            user.page.goto(ready["url"])
            user.wait("s.connected && s.shown && s.shown.objects.length === 2", 30_000)
            assert user.block("blue")["yaw"] is None and user.block("red")["yaw"] == 0.0
            time.sleep(0.5)
            user.screenshot("unknown_turn")
            # no simulator, but a table to show: the page does not say there is none, nor that blocks can be dragged
            assert user.page.locator("#board-hint").is_hidden()
            assert "cannot be moved" in user.page.locator("#demo-info").inner_text()

            def pixel(obj, fx, fy):  # the canvas colour at (fx, fy) block sizes from the block's centre
                o = user.block(obj)
                px, py = user.page_point(o["x"] + fx * o["size"], o["y"] + fy * o["size"])
                return np.array(user.page.evaluate(f"""(() => {{
                    const c = document.getElementById('table'); const r = c.getBoundingClientRect();
                    const x = ({px} - r.left) * c.width / r.width, y = ({py} - r.top) * c.height / r.height;
                    return Array.from(c.getContext('2d').getImageData(Math.round(x), Math.round(y), 1, 1).data.slice(0, 3)); }})()"""),
                                float)

            for obj in ("red", "blue"):
                inside, corner = pixel(obj, 0.3, 0.3), pixel(obj, 0.45, 0.45)
                table = pixel(obj, 1.5, 1.5)
                if obj == "red":  # a square: its corner is the block's colour
                    assert np.linalg.norm(corner - inside) < 40, (obj, inside, corner)
                else:  # a disc: past its rim, where a square's corner would be, the table shows
                    assert np.linalg.norm(corner - inside) > 100 and np.linalg.norm(corner - table) < 60, (inside, corner, table)
            blue = user.block("blue")
            user.page.mouse.move(*user.page_point(blue["x"] + 0.3 * blue["size"], blue["y"]))
            user.wait("document.getElementById('table').style.cursor === 'grab'", 5_000)
            user.page.mouse.move(*user.page_point(blue["x"] + 0.45 * blue["size"], blue["y"] + 0.45 * blue["size"]))
            user.wait("document.getElementById('table').style.cursor === 'default'", 5_000)
            assert not user.errors
        finally:
            stop.set()


def test_web_run_serves_the_page_from_the_service(service_factory, tmp_path):
    """`showme run --web`: the ready line names the page; its /status says the agent and the
    simulator are alive; the page and its files come from the package."""
    import json
    import urllib.request

    import ports

    def start(port):
        proc = service_factory(port, tmp_path / "concepts.db", "--web", "--web-port", "0", "--no-perform")
        return json.loads(ports.ready_line(proc, proc.log))

    ready, _ = ports.start_listening(start)
    url = ready["web"]
    assert url.startswith("http://127.0.0.1:")
    deadline = time.monotonic() + 30
    while True:
        status = json.loads(urllib.request.urlopen(url + "status", timeout=10).read())
        if status["agent"] and status["sim"] or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert status["agent"] and status["sim"] and status["tabs"] == 0
    page = urllib.request.urlopen(url, timeout=10).read().decode()
    assert "<canvas id=\"table\"" in page and "/static/app.js" in page
    assert b"registerProcessor" in urllib.request.urlopen(url + "static/mic-worklet.js", timeout=10).read()


def test_web_with_the_secure_profile_logs_people_in_over_https_to_sessions_of_their_own(web_factory, chromium,
                                                                                        tmp_path):
    """`showme web --secure DIR`: the agent is the profile's router; the page is HTTPS with the profile's
    certificate and admits only the profile's users with their passwords; each person's tabs talk as
    that user (sessions '<user>-...', under the router's ACL), a teacher may move the blocks, a user
    may not."""
    import base64
    import hashlib
    import http.client
    import ssl
    import urllib.error
    import urllib.request

    import webpage
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization

    import ports

    from agent.bus.secure import make_profile, read_passwords

    def start(port):  # the agent is the profile's router: it listens on the profile's endpoint
        profile = tmp_path / f"profile-{port}"
        make_profile(profile, {"alice": "teacher", "bob": "user"}, endpoint=f"tls/127.0.0.1:{port}")
        return profile, web_factory("--secure", str(profile), "--no-voice")[1]

    (profile, ready), _ = ports.start_listening(start)
    passwords = read_passwords(profile)
    url = ready["url"]
    assert url.startswith("https://127.0.0.1:") and ready["users"] == ["alice", "bob"]

    trusted = ssl.create_default_context(cafile=ready["ca"])  # the profile's CA, verified with the host name

    def get(path, user=None, password=None):
        req = urllib.request.Request(url + path)
        if user is not None:
            req.add_header("Authorization", "Basic " + base64.b64encode(f"{user}:{password}".encode()).decode())
        try:
            with urllib.request.urlopen(req, timeout=30, context=trusted) as resp:
                return resp.status
        except urllib.error.HTTPError as err:
            return err.code

    assert get("") == 401 and get("", "alice", passwords["bob"]) == 401
    assert get("status", "agent", passwords["agent"]) == 401  # the service's own logins are not the page's
    assert get("", "alice", passwords["alice"]) == 200
    with pytest.raises((urllib.error.URLError, ConnectionError, http.client.HTTPException)):  # no plain HTTP
        urllib.request.urlopen(url.replace("https:", "http:"), timeout=10)

    # Chromium trusts exactly the profile's certificate (its public key pinned), nothing else
    cert = x509.load_pem_x509_certificate((profile / "router.pem").read_bytes())
    spki = base64.b64encode(hashlib.sha256(cert.public_key().public_bytes(
        serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo)).digest()).decode()
    tabs = {}
    for user in ("alice", "bob"):
        context = chromium(f"--ignore-certificate-errors-spki-list={spki}",
                           has_touch=True, http_credentials={"username": user, "password": passwords[user]})
        tabs[user] = webpage.PageUser(context.new_page(), shots=tmp_path)
        tabs[user].page.goto(url)
        tabs[user].wait("s.connected && s.sessionId && s.shown && s.status.agent && s.status.sim", 60_000)
        assert tabs[user].state("sessionId").startswith(f"{user}-")
    alice, bob = tabs["alice"], tabs["bob"]
    alice.type("move the red block toward the green block")
    alice.wait("s.expects === 'demonstration'")
    assert alice.last_agent_text() == "Can you show me what toward means?"
    bob.type("what do you know?")
    bob.wait("s.turns.filter(t => t.who === 'agent').length === 1")
    assert "toward" not in " ".join(t["text"] for t in bob.state("turns"))  # nothing of alice's session

    red = alice.block("red")
    goal = (red["x"] - 0.12, red["y"] + 0.1)
    alice.touch_drag((red["x"], red["y"]), goal)  # a teacher moves a block (sim/drag through the ACL) ...
    for tab in (alice, bob):
        tab.wait(f"Math.hypot(s.shown.objects.find(o => o.id === 'red').x - {goal[0]}, "
                 f"s.shown.objects.find(o => o.id === 'red').y - {goal[1]}) < 0.01", 30_000)
    # ... a user may not: the page says so and offers no Show me; the server refuses it anyway
    assert bob.state("status.user") == "bob" and bob.state("status.teacher") is False
    assert "only a teacher can move the blocks" in bob.page.locator("#notes").inner_text()
    assert bob.page.locator("#demo").is_disabled() and alice.page.locator("#demo").is_enabled()
    bob.page.evaluate("window.showme.ws.send(JSON.stringify({op: 'record', on: true}))")
    bob.wait("s.notices.some(n => n.startsWith('Only a teacher can move the blocks'))", 10_000)
    assert not bob.state("recording")
    bob.screenshot("secure")
    assert not alice.errors and not bob.errors


def test_web_run_secure_serves_the_page_with_the_profiles_logins(tmp_path):
    """`showme run --secure DIR --web`: the service's own page is HTTPS and logs people in too (never
    the agent's own session for anyone who reaches the port)."""
    import base64
    import json
    import ssl
    import urllib.error
    import urllib.request

    import ports

    from agent.bus.secure import make_profile, read_passwords

    started = []

    def start(port):  # the agent is the profile's router: it listens on the profile's endpoint
        profile, log = tmp_path / f"profile-{port}", tmp_path / f"run-{port}.log"
        make_profile(profile, {"carol": "user"}, endpoint=f"tls/127.0.0.1:{port}")
        proc = subprocess.Popen([str(Path(sys.executable).with_name("showme")), "run", "--secure", str(profile),
                                 "--store", str(tmp_path / f"c-{port}.db"), "--no-perform", "--web", "--web-port", "0"],
                                stdout=subprocess.PIPE, stderr=open(log, "w"), text=True)
        started.append(proc)
        return profile, proc, ports.ready_line(proc, log)

    try:
        (profile, proc, line), _ = ports.start_listening(start)
        url = json.loads(line)["web"]
        assert url.startswith("https://127.0.0.1:")
        trusted = ssl.create_default_context(cafile=str(profile / "ca.pem"))

        def status(password=None):
            req = urllib.request.Request(url + "status")
            if password is not None:
                req.add_header("Authorization", "Basic " + base64.b64encode(f"carol:{password}".encode()).decode())
            try:
                with urllib.request.urlopen(req, timeout=30, context=trusted) as resp:
                    return resp.status, json.loads(resp.read())
            except urllib.error.HTTPError as err:
                return err.code, None

        assert status()[0] == 401 and status("wrong")[0] == 401
        deadline = time.monotonic() + 30
        while True:  # carol's own zenoh session (her login, the ACL) sees the agent and the simulator
            code, body = status(read_passwords(profile)["carol"])
            if code != 200 or body["agent"] and body["sim"] or time.monotonic() > deadline:
                break
            time.sleep(0.3)
        assert code == 200 and body["agent"] and body["sim"], body
    finally:
        for proc in started:
            if proc.poll() is None:
                proc.terminate()
                proc.wait(timeout=30)


def test_web_secure_acl_lets_a_user_follow_its_sessions_and_only_a_teacher_drag():
    """What the page and agent.client need of the profile's ACL: one subscriber on all of a user's
    session (`<root>/v1/*/*/<user>-...`, what reaches it is still only the egress rule's keys), the
    inputs, records and asr errors of its own sessions, and `sim/drag` for teachers only."""
    from agent.bus.secure import acl

    rules = {r["id"]: r for r in acl("showme", {"alice": "teacher", "bob": "user"})["rules"]}
    assert "showme/v1/*/*/bob-$*" in rules["bob-sub"]["key_exprs"]
    assert "showme/v1/*/*/bob-$*" not in rules["bob-heard"]["key_exprs"]
    for key in ("dialogue/input", "dialogue/performance", "dialogue/understood", "error/asr"):
        assert f"showme/v1/{key}/bob-$*" in rules["bob-heard"]["key_exprs"]
    assert "showme/v1/sim/drag" in rules["alice-ask"]["key_exprs"]
    assert "showme/v1/sim/drag" not in rules["bob-ask"]["key_exprs"]
