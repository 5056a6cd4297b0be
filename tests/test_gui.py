"""Demonstrating by dragging a block with the mouse: `showme sim --gui` under Xvfb, driven by xdotool.

The sim peer runs as its own process with a real pybullet GUI window (Mesa llvmpipe); this
process presses the left button on the red block and drags it, as a person would, and reads
what the capture sees on scene/poses.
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
from sim.capture import Recorder
from sim.peer import DEFAULT_SCENE
from sim.world import GuiCamera

KEYS = Keys()
BINDING = {"theme": "red", "landmark": "green"}
SIZE = DEFAULT_SCENE["block_size"]


def _xdotool(env, *args):
    out = subprocess.run(["xdotool", *args], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, f"xdotool {' '.join(args)}: {out.stderr}"
    return out.stdout


def _window(env):
    """The pybullet window's X id (its title starts with 'Bullet Physics')."""
    ids = wait_until(lambda: _xdotool(env, "search", "--name", "Bullet Physics").split(), timeout_s=30,
                     what="the pybullet window")
    return ids[0]


def _drag(env, window, path, *, pause_s=0.04):
    """Press the left button at path[0], move through the rest, release at path[-1] (window pixels)."""
    cmd = ["mousemove", "--window", window, str(round(path[0][0])), str(round(path[0][1])), "sleep", "0.3",
           "mousedown", "1", "sleep", "0.3"]
    for x, y in path[1:]:
        cmd += ["mousemove", "--window", window, str(round(x)), str(round(y)), "sleep", str(pause_s)]
    cmd += ["sleep", "0.5", "mouseup", "1"]
    _xdotool(env, *cmd)


def _track(frames, obj):
    return np.array([[o.position[0], o.position[1], o.position[2]] for f in frames for o in f.objects if o.id == obj])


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
    ready, proc, env = gui_sim
    assert ready["ready"] == "sim/gui"
    camera = GuiCamera.from_json(ready["gui_camera"])
    red0 = next(o for o in DEFAULT_SCENE["objects"] if o["id"] == "red")["position"]
    green0 = next(o for o in DEFAULT_SCENE["objects"] if o["id"] == "green")["position"]
    goal = (red0[0], red0[1] + 0.25)  # north, away from green
    # Press on the red block's top face, a little off its centre (the offset is kept while dragging).
    press = camera.pixel((red0[0] + 0.01, red0[1] - 0.01, SIZE))
    release = camera.pixel((goal[0] + 0.01, goal[1] - 0.01, SIZE))
    path = [tuple(np.add(press, np.subtract(release, press) * s)) for s in np.linspace(0, 1, 26)]
    window = _window(env)
    endpoint = [e for e in proc.args if e.startswith("tcp/")][0]
    with zenoh.open(loopback_config(connect=[endpoint])) as client, Recorder(client, KEYS) as rec:
        wait_until(lambda: ("sim", "gui") in alive_peers(client, KEYS, timeout_s=0.5), timeout_s=30, what="the GUI sim")
        # At rest the peer publishes at the idle rate (1 Hz), not 30 Hz.
        wait_until(lambda: rec.n_seen >= 1, timeout_s=10, what="an idle frame")
        seen = rec.n_seen
        time.sleep(2.0)
        assert rec.n_seen - seen <= 4
        rec.start()
        t0 = time.monotonic()
        _drag(env, window, path)
        drag_s = time.monotonic() - t0
        time.sleep(1.5)  # the block settles; frames keep their idle rate
        capture = rec.stop_frames()
        demo = rec_demo = None
        from sim.capture import frames_to_demonstration

        rec_demo = frames_to_demonstration(capture.frames, BINDING)
    frames = capture.frames
    red, green = _track(frames, "red"), _track(frames, "green")
    # The red block went where the mouse took it, flat on the table (never lifted, never thrown) ...
    assert np.allclose(red[0, :2], red0, atol=2e-3)
    assert math.dist(red[-1, :2], goal) < 0.01, f"red ended at {red[-1, :2]}, the mouse at {goal}"
    assert np.all(np.abs(red[:, 2] - SIZE / 2) < 2e-3), f"red left the table top: z in [{red[:, 2].min()}, {red[:, 2].max()}]"
    t = np.array([f.t for f in frames])
    assert np.all(np.diff(t) > 0)
    speed = np.linalg.norm(np.diff(red[:, :2], axis=0), axis=1) / np.diff(t)
    assert speed.max() < 0.6, f"red moved at up to {speed.max():.2f} m/s"
    # ... the green block did not move ...
    assert np.abs(green[:, :2] - green0).max() < 1e-3
    # ... and the motion came as a steady stream: about 30 frames a second while it moved.
    moving = np.linalg.norm(np.diff(red[:, :2], axis=0), axis=1) > 1e-4
    motion_s = t[1:][moving].max() - t[:-1][moving].min()
    rate = moving.sum() / motion_s
    assert rate > 15, f"{moving.sum()} frames over {motion_s:.2f} s of motion"
    # The capture turns it into a usable demonstration: red moved north, green stayed.
    demo = rec_demo
    assert demo.objects[:2] == ("red", "green") and demo.binding == BINDING
    assert demo.pos[-1, 0, 1] - demo.pos[0, 0, 1] == pytest.approx(0.25, abs=0.01)
    assert np.abs(demo.pos[:, 1] - demo.pos[0, 1]).max() < 1e-3
    print(f"drag {drag_s:.1f} s, {len(frames)} frames, {rate:.1f} Hz while moving, max speed {speed.max():.2f} m/s, "
          f"red ended {math.dist(red[-1, :2], goal) * 1000:.1f} mm from the mouse")
