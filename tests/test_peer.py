"""The simulator peer (sim/peer.py) on real zenoh sessions with a pybullet DIRECT world."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import zenoh

from agent.bus import messages as m
from agent.bus.config import loopback_config
from agent.bus.keys import Keys
from agent.bus.node import Caller, Inbox, RemoteError, alive_peers, request, wait_until
from sim.peer import DEFAULT_SCENE, SimPeer
from sim.world import World

KEYS = Keys()
SCENE = {"schema": 1, "table": {"size": [1.2, 0.9]}, "block_size": 0.05,
         "objects": [{"id": "red", "colour": "red", "position": [-0.2, 0.0]},
                     {"id": "green", "colour": "green", "position": [0.1, 0.0]}]}
MOVE = m.Step(op=m.StepOp.MOVE, obj="red", x=-0.2, y=0.15)


def _execute(client, steps, **kwargs):
    with Caller(client, KEYS.sim_execute(), timeout_s=60) as caller:
        return caller.call(m.SimExecute(steps=tuple(steps)), **kwargs)


def _check_move(client, inbox):
    (state,) = request(client, KEYS.sim_reset(), m.SimReset(scene=SCENE))
    assert state.type == "sim.state"
    assert [o["id"] for o in state.data.scene["objects"]] == ["red", "green"]
    inbox.drain()
    replies = _execute(client, [MOVE])
    assert [e.type for e in replies[:-1]] == ["sim.progress"]
    result = replies[-1].data
    assert isinstance(result, m.SimResult) and result.status == "ok"
    assert result.steps[0].status == "ok" and result.steps[0].step == MOVE
    red = np.array([[o.position[:2] for o in f.objects if o.id == "red"][0] for f in result.trajectory])
    assert len(red) > 10
    assert np.allclose(red[0], [-0.2, 0.0], atol=1e-3) and np.allclose(red[-1], [-0.2, 0.15], atol=5e-3)
    assert np.all(np.diff([f.t for f in result.trajectory]) > 0)
    wait_until(lambda: inbox.n_received >= len(result.trajectory), what="the 30 Hz pose frames")
    seen = [r.message(m.ScenePoses).data for r in inbox.drain()]
    assert any(abs(f.objects[0].position[1] - 0.15) < 5e-3 for f in seen)
    return result


@pytest.fixture
def sim_peer(zenoh_pair):
    server, client = zenoh_pair
    with SimPeer(server, World(), KEYS, instance="test", idle_poses_s=None) as peer:
        yield peer, client


def test_peer_reset_execute_progress_poses_and_trajectory(sim_peer):
    peer, client = sim_peer
    with Inbox(client, KEYS.scene_poses()) as inbox:
        _check_move(client, inbox)
    (state,) = request(client, KEYS.sim_state())
    red = [o for o in state.data.scene["objects"] if o["id"] == "red"][0]
    assert red["position"][1] == pytest.approx(0.15, abs=5e-3)


def test_peer_collision_is_a_step_status_not_an_error(sim_peer):
    _, client = sim_peer
    request(client, KEYS.sim_reset(), m.SimReset(scene=SCENE))
    replies = _execute(client, [m.Step(op=m.StepOp.MOVE, obj="red", x=0.3, y=0.0), MOVE])
    result = replies[-1].data
    assert result.status == "collision"
    assert [s.status for s in result.steps] == ["collision", "skipped"]
    assert result.steps[0].collided_with == "green"
    assert [e.data.step for e in replies[:-1]] == [0]


def test_peer_unknown_object_is_a_step_error(sim_peer):
    _, client = sim_peer
    request(client, KEYS.sim_reset(), m.SimReset(scene=SCENE))
    result = _execute(client, [m.Step(op=m.StepOp.ROTATE, obj="blue", angle=0.3)])[-1].data
    assert result.status == "error" and "blue" in result.steps[0].message


def test_peer_liveliness_and_info(sim_peer):
    peer, client = sim_peer
    wait_until(lambda: ("sim", "test") in alive_peers(client, KEYS), what="sim token")
    (info,) = request(client, KEYS.info("sim", "test"))
    assert info.data.role == "sim" and "sim_execute" in info.data.capabilities


def test_peer_starts_with_the_default_scene(sim_peer):
    _, client = sim_peer
    (state,) = request(client, KEYS.sim_state())
    assert [o["id"] for o in state.data.scene["objects"]] == [o["id"] for o in DEFAULT_SCENE["objects"]]


def _env_bytes(type_name, data):
    return json.dumps({"type": type_name, "schema": 1, "id": "f", "ts_ms": 0, "session_id": None, "turn": None,
                       "reply_to": None, "source": None, "data": data}).encode()


def _fuzz_cases():
    rng = np.random.default_rng(7)
    cases = [(KEYS.sim_execute(), bytes(rng.integers(0, 256, size=n, dtype=np.uint8)), "bad_json") for n in (1, 17, 300)]
    cases += [
        (KEYS.sim_execute(), b"", "bad_json"),
        (KEYS.sim_execute(), b"null", "bad_envelope"),
        (KEYS.sim_execute(), _env_bytes("sim.execute", {"steps": "move red"}), "bad_payload"),
        (KEYS.sim_execute(), _env_bytes("sim.execute", {"steps": [{"op": "move", "obj": "red", "x": "1", "y": 0}]}), "bad_payload"),
        (KEYS.sim_execute(), _env_bytes("sim.execute", {"steps": [{"op": "move", "obj": "red", "x": 0, "y": 0, "angle": 1}]}), "bad_payload"),
        (KEYS.sim_execute(), _env_bytes("sim.execute", {"steps": [{"op": "move", "obj": "red", "x": 0, "y": 0}] * 501}), "too_many_steps"),
        (KEYS.sim_execute(), _env_bytes("sim.reset", {"scene": {}}), "wrong_type"),
        (KEYS.sim_execute(), _env_bytes("sim.execute", {"steps": [{"op": "move", "obj": "red", "x": 0.0, "y": 0.0}] * 40000}), "too_large"),
        (KEYS.sim_reset(), b"\xff" * 64, "bad_json"),
        (KEYS.sim_reset(), _env_bytes("sim.reset", {"scene": []}), "bad_payload"),
        (KEYS.sim_reset(), _env_bytes("sim.reset", {"scene": {"schema": 1, "objects": [{"id": "Red!", "colour": "red", "position": [0, 0]}]}}), "bad_scene"),
        (KEYS.sim_reset(), _env_bytes("sim.reset", {"scene": {"schema": 1, "objects": [
            {"id": "a", "colour": "red", "position": [0, 0]}, {"id": "b", "colour": "green", "position": [0.01, 0]}]}}), "bad_scene"),
        (KEYS.sim_reset(), _env_bytes("sim.reset", {"scene": {"schema": 7}}), "bad_scene"),
        (KEYS.sim_reset(), b"{" * 2_000_000, "too_large"),
        (KEYS.sim_state(), b"anything", "bad_payload"),
    ]
    return cases


def test_peer_fuzzed_requests_get_coded_error_replies_and_the_peer_still_answers(sim_peer):
    peer, client = sim_peer
    for key, payload, code in _fuzz_cases():
        with pytest.raises(RemoteError) as info:
            request(client, key, payload=payload, timeout_s=30)
        assert info.value.code == code, (key, payload[:60], info.value.message)
    (state,) = request(client, KEYS.sim_state())
    assert state.type == "sim.state"
    assert _execute(client, [MOVE])[-1].data.status == "ok"


def test_peer_no_scene_until_reset(zenoh_pair):
    server, client = zenoh_pair
    with SimPeer(server, World(), KEYS, instance="empty", scene=None, idle_poses_s=None):
        for key, msg in ((KEYS.sim_state(), None), (KEYS.sim_execute(), m.SimExecute(steps=(MOVE,)))):
            with pytest.raises(RemoteError) as info:
                request(client, key, msg)
            assert info.value.code == "no_scene"


def test_peer_in_a_separate_process(zenoh_endpoint):
    """`showme sim --listen ...` in a child process; this process connects, resets, executes a move."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "agent.cli", "sim", "--listen", zenoh_endpoint, "--instance", "child"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        with zenoh.open(loopback_config(connect=[zenoh_endpoint])) as client:
            wait_until(lambda: proc.poll() is not None or ("sim", "child") in alive_peers(client, KEYS, timeout_s=0.5),
                       timeout_s=30, what="the sim child process")
            assert proc.poll() is None, proc.stderr.read()
            with Inbox(client, KEYS.scene_poses()) as inbox:
                result = _check_move(client, inbox)
            assert result.trajectory[0].objects[0].id == "red"
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            out, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:  # never leave the child behind
            proc.kill()
            out, err = proc.communicate()
            pytest.fail(f"the sim child did not stop within 30 s of SIGTERM: {err}")
    assert proc.returncode == 0, err
    assert json.loads(out.splitlines()[0])["ready"] == "sim/child"


def test_peer_drag_moves_a_block_in_real_time_and_publishes_its_poses(zenoh_pair):
    """sim/drag in DIRECT mode: press on red, lead it round green with moves, release; the 30 Hz
    frames on scene/poses show red going round, green still, and red at rest at the last point."""
    import time

    server, client = zenoh_pair
    with SimPeer(server, World(), KEYS, instance="drag", scene=SCENE) as peer, \
            Inbox(client, KEYS.scene_poses()) as poses, \
            Caller(client, KEYS.sim_drag(), timeout_s=10) as caller:
        (miss,) = caller.call(m.SimDrag(kind=m.DragKind.PRESS, x=0.4, y=0.3))
        assert miss.data.obj is None  # no block there
        (hit,) = caller.call(m.SimDrag(kind=m.DragKind.PRESS, x=-0.19, y=0.01))
        assert hit.data.obj == "red"
        poses.drain()
        angles = np.linspace(np.pi, np.pi / 2, 20)  # a quarter turn, clockwise from west to north
        for a in angles:
            caller.call(m.SimDrag(kind=m.DragKind.MOVE, x=0.1 + 0.3 * np.cos(a) + 0.01, y=0.3 * np.sin(a) + 0.01))
            time.sleep(0.04)
        (up,) = caller.call(m.SimDrag(kind=m.DragKind.RELEASE, x=0.11, y=0.31))
        assert up.data.obj in ("red", None)
        wait_until(lambda: not peer._pointer, 10, "the dragged block to rest")
        frames = [r.message(m.ScenePoses).data for r in poses.drain()]
    red = np.array([[o.position[:2] for o in f.objects if o.id == "red"][0] for f in frames])
    green = np.array([[o.position[:2] for o in f.objects if o.id == "green"][0] for f in frames])
    assert len(frames) > 20 and np.all(np.diff([f.t for f in frames]) > 0)
    assert np.allclose(red[-1], (0.1, 0.3), atol=5e-3)  # the press point's offset is kept
    assert np.allclose(np.linalg.norm(red[len(red) // 3:] - (0.1, 0.0), axis=1), 0.3, atol=0.03)
    assert np.allclose(green, (0.1, 0.0), atol=1e-3)
