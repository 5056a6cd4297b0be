"""Demonstrating by dragging a block with the mouse: `showme sim --gui` under Xvfb, driven by xdotool.

The sim peer runs as its own process with a real pybullet GUI window (Mesa llvmpipe); this
process presses the left button on a block and drags it, as a person would, and reads what
the capture (sim.capture.Recorder) sees on scene/poses.
"""

from __future__ import annotations

import math
import subprocess
import time

import numpy as np
import pytest
import zenoh

from agent.bus.config import loopback_config
from agent.bus.keys import Keys
from agent.bus.node import alive_peers, wait_until
from agent.client import Client
from sim.capture import demo_message
from sim.capture import Recorder, frames_to_demonstration
from sim.peer import DEFAULT_SCENE
from sim.world import GuiCamera

KEYS = Keys()
BINDING = {"theme": "red", "landmark": "green"}
SIZE = DEFAULT_SCENE["block_size"]
START = {o["id"]: tuple(o["position"]) for o in DEFAULT_SCENE["objects"]}
TABLE_HALF = (DEFAULT_SCENE["table"]["size"][0] / 2, DEFAULT_SCENE["table"]["size"][1] / 2)


def _xdotool(env, *args):
    out = subprocess.run(["xdotool", *args], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, f"xdotool {' '.join(args[:8])} ...: {out.stderr}"
    return out.stdout


def _window(env):
    """The pybullet window's X id (its title starts with 'Bullet Physics')."""
    ids = wait_until(lambda: _xdotool(env, "search", "--name", "Bullet Physics").split(), timeout_s=30,
                     what="the pybullet window")
    return ids[0]


def _drag(env, camera, start, goal, *, n_moves=25, pause_s=0.04, grip=(0.01, -0.01)):
    """Press the left button on the top face of the block at `start` (a little off its centre, at
    `grip`), move the mouse in n_moves steps to where that point would be over `goal`, release."""
    window = _window(env)
    press = camera.pixel((start[0] + grip[0], start[1] + grip[1], SIZE))
    release = camera.pixel((goal[0] + grip[0], goal[1] + grip[1], SIZE))
    cmd = ["mousemove", "--window", window, str(round(press[0])), str(round(press[1])), "sleep", "0.3",
           "mousedown", "1", "sleep", "0.3"]
    for s in np.linspace(0, 1, n_moves + 1)[1:]:
        x, y = np.add(press, np.subtract(release, press) * s)
        cmd += ["mousemove", "--window", window, str(round(x)), str(round(y)), "sleep", str(pause_s)]
    cmd += ["sleep", "0.5", "mouseup", "1"]
    _xdotool(env, *cmd)


def _record_drag(gui_sim, goal, **drag):
    """Drag red to `goal` while recording scene/poses; (frames, Recorder counts before the drag)."""
    ready, endpoint, env = gui_sim
    camera = GuiCamera.from_json(ready["gui_camera"])
    with zenoh.open(loopback_config(connect=[endpoint])) as client, Recorder(client, KEYS) as rec:
        wait_until(lambda: ("sim", "gui") in alive_peers(client, KEYS, timeout_s=0.5), timeout_s=30, what="the GUI sim")
        wait_until(lambda: rec.n_seen >= 1, timeout_s=10, what="an idle frame")
        seen = rec.n_seen
        time.sleep(2.0)
        n_at_rest = rec.n_seen - seen  # frames in 2 s with nothing moving
        rec.start()
        _drag(env, camera, START["red"], goal, **drag)
        time.sleep(1.5)  # the block is put down; on a loaded machine it may still be following the drag:
        deadline = time.monotonic() + 20.0  # until the peer is back at its idle rate (1 frame a second)
        while time.monotonic() < deadline:
            n = rec.n_seen
            time.sleep(1.2)
            if rec.n_seen - n <= 2:
                break
        frames = rec.stop_frames().frames
    return frames, n_at_rest


def _track(frames, obj):
    return np.array([o.position for f in frames for o in f.objects if o.id == obj])


def _check_sane(frames):
    """Red stayed flat on the table top and never went faster than the drag speed; green never moved."""
    red, green = _track(frames, "red"), _track(frames, "green")
    t = np.array([f.t for f in frames])
    assert np.all(np.diff(t) > 0)
    assert np.all(np.abs(red[:, 2] - SIZE / 2) < 2e-3), f"red left the table top: z in [{red[:, 2].min()}, {red[:, 2].max()}]"
    speed = np.linalg.norm(np.diff(red[:, :2], axis=0), axis=1) / np.diff(t)
    assert speed.max() < 0.6, f"red moved at up to {speed.max():.2f} m/s"
    assert np.abs(green[:, :2] - START["green"]).max() < 1e-3
    return red, t, speed


def test_gui_camera_pixel_and_ray_agree():
    view = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -0.6], [0, 0, 0, 1]], dtype=float)
    proj = np.array([[0.75, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1.00002, -0.02], [0, 0, -1, 0]], dtype=float)
    cam = GuiCamera.from_json(GuiCamera(1024, 768, view, proj).to_json())
    assert np.allclose(cam.view, view) and np.allclose(cam.proj, proj)
    px = cam.pixel((0.1, 0.2, 0.05))
    near, far = cam.ray(*px)
    f = (0.05 - near[2]) / (far[2] - near[2])
    assert np.allclose(near + f * (far - near), [0.1, 0.2, 0.05], atol=1e-6)
    assert cam.pixel((0, 0, 0)) == pytest.approx((512, 384))


def test_gui_drag_a_block_with_the_mouse_is_a_pose_stream_and_a_demonstration(gui_sim):
    ready, _, _ = gui_sim
    assert ready["ready"] == "sim/gui"
    goal = (START["red"][0], START["red"][1] + 0.25)  # north, away from green
    # 50 mouse moves 10 ms apart (xdotool adds its own time): the mouse moves more often than the
    # peer ticks, so the block moves in every tick and every tick should give a frame.
    frames, n_at_rest = _record_drag(gui_sim, goal, n_moves=50, pause_s=0.01)
    assert n_at_rest <= 4, f"{n_at_rest} frames in 2 s at rest: the idle rate is 1 Hz"
    red, t, speed = _check_sane(frames)
    # The red block went where the mouse took it ...
    assert np.allclose(red[0, :2], START["red"], atol=2e-3)
    assert math.dist(red[-1, :2], goal) < 0.01, f"red ended at {red[-1, :2]}, the mouse at {goal}"
    # ... as a stream of frames while it moved (30 Hz on an idle machine; each pybullet call of
    # the GUI waits for the window's thread, so a loaded machine gives fewer).
    moving = np.linalg.norm(np.diff(red[:, :2], axis=0), axis=1) > 1e-4
    gaps = np.diff(t)[moving]  # simulated seconds between a frame and the one before, while red moved
    rate = 1.0 / np.median(gaps)
    assert moving.sum() >= 5 and rate > 5, f"{moving.sum()} frames while moving, {rate:.1f} a second"
    # The capture turns it into a usable demonstration: red moved north, green stayed.
    demo = frames_to_demonstration(frames, BINDING)
    assert demo.objects[:2] == ("red", "green") and demo.binding == BINDING
    assert demo.pos[-1, 0, 1] - demo.pos[0, 0, 1] == pytest.approx(0.25, abs=0.01)
    assert np.abs(demo.pos[:, 1] - demo.pos[0, 1]).max() < 1e-3
    print(f"{len(frames)} frames, {moving.sum()} while moving, {rate:.1f} Hz (median gap), max speed {speed.max():.2f} m/s, "
          f"red ended {math.dist(red[-1, :2], goal) * 1000:.1f} mm from the mouse")


def test_gui_a_flick_past_the_table_edge_keeps_the_block_on_the_table(gui_sim):
    """A fast drag (5 mouse moves, 10 ms apart) to beyond the west edge: the block follows at the
    drag speed, flat, and stops at the edge instead of falling off or flying."""
    goal = (-TABLE_HALF[0] - 0.03, START["red"][1])
    frames, _ = _record_drag(gui_sim, goal, n_moves=5, pause_s=0.01)
    red, _, speed = _check_sane(frames)
    assert red[-1, 0] == pytest.approx(-TABLE_HALF[0] + SIZE / 2, abs=3e-3)
    assert abs(red[-1, 1] - START["red"][1]) < 3e-3


def test_gui_dragged_demonstration_answers_the_agents_request(gui_sim, agent_node):
    """End to end: the agent asks to be shown "toward"; the person drags red toward green in the
    window; the recording, sent on demo/<sid>, is taken as the demonstration (the agent asks its
    first question about it)."""
    _, agent_session = agent_node
    with Client(agent_session, KEYS, timeout_s=30).conversation() as client:
        (ask,) = client.say("Can you move the red block toward the green block?")
        assert ask.text == "Can you show me what toward means?" and ask.expects.value == "demonstration"
        goal = (START["green"][0] - 2 * SIZE, START["red"][1])
        frames, _ = _record_drag(gui_sim, goal)
        _check_sane(frames)
        demo = frames_to_demonstration(frames, BINDING, source="mouse drag")
        turns = client.show(demo_message(demo))
    assert turns[-1].act.value == "ask_confirm" and turns[-1].expects.value == "yes_no", [t.text for t in turns]
    assert "green" in turns[-1].text


def test_gui_without_a_display_is_a_usage_error(monkeypatch, capsys):
    from agent.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    assert main(["sim", "--gui", "--listen", "tcp/127.0.0.1:1"]) == 2
    assert "DISPLAY is not set" in capsys.readouterr().err


def test_gui_chat_records_a_drag_between_record_and_stop(gui_sim, tmp_path):
    """The person's path: `showme chat --connect <the GUI sim>` asks what "toward" means; /record,
    the drag in the window, /stop; the recording is the demonstration the agent asks about."""
    import io

    from agent.commands.chat import chat

    ready, endpoint, env = gui_sim
    camera = GuiCamera.from_json(ready["gui_camera"])
    goal = (START["green"][0] - 2 * SIZE, START["red"][1])

    def lines():
        yield "Can you move the red block toward the green block?"
        yield "/record"
        _drag(env, camera, START["red"], goal)
        time.sleep(1.0)
        yield "/stop"

    out = io.StringIO()
    assert chat(lines(), out, config=loopback_config(connect=[endpoint]), store_path=tmp_path / "c.db",
                timeout_s=60) == 0
    text = out.getvalue().splitlines()
    said = [line[len("agent: "):] for line in text if line.startswith("agent: ")]
    assert said[0] == "Can you show me what toward means?"
    assert any(line.startswith("chat: recorded ") for line in text), text
    assert said[-1].endswith("?") and "green" in said[-1], text


def test_gui_recorded_binding_guesses_theme_and_landmark():
    from agent.bus import messages as m
    from agent.commands.chat import recorded_binding

    def frame(t, red, green, blue=(0.3, 0.3)):
        return m.ScenePoses(t=t, objects=tuple(m.ObjectPose(id=i, colour=i, size=SIZE, position=(*xy, SIZE / 2))
                                               for i, xy in (("red", red), ("green", green), ("blue", blue))))

    frames = [frame(0.0, (-0.15, 0.0), (0.1, 0.0)), frame(1.0, (0.0, 0.0), (0.1, 0.0))]
    assert recorded_binding(frames) == {"theme": "red", "landmark": "green"}
    frames = [frame(0.0, (-0.15, 0.0), (0.1, 0.0)), frame(1.0, (-0.15, 0.0), (0.25, 0.3))]
    assert recorded_binding(frames) == {"theme": "green", "landmark": "blue"}
    assert recorded_binding([]) == {}


def test_gui_bodies_are_added_only_while_the_window_does_not_draw(xvfb_display):
    """pybullet's GUI thread walks the world's bodies as it draws, unlocked; a body added meanwhile
    (the array moves, the old one is freed) is the likely cause of CI's one abort of the GUI sim
    with "free(): corrupted unsorted chunks". A real GUI World: every body added on opening and
    on reset comes after drawing was turned off, drawing is back on after, and a reset that adds
    nothing leaves it alone."""
    import json
    import os
    import sys
    from pathlib import Path

    env = dict(os.environ, DISPLAY=xvfb_display, LIBGL_ALWAYS_SOFTWARE="1")
    out = subprocess.run([sys.executable, str(Path(__file__).with_name("gui_world_calls.py"))], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    opening, first, other_sizes, same = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("[")]
    assert opening == ["draw 0", "add", "draw 1"]  # the floor
    assert first == ["draw 0"] + ["add"] * 3 + ["draw 1"]  # the table and two blocks
    assert other_sizes == ["draw 0", "add", "add", "draw 1"]  # a new table and the small block (blue takes green's)
    assert same == []  # the bodies are all there: the window keeps drawing
