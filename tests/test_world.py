"""Tests of sim/world.py and sim/executor.py against real pybullet in DIRECT mode."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from agent.core.concepts import Demonstration
from sim.executor import Execution, Move, Rotate, StepStatus, execute, poses_frame
from sim.scene import Block, Scene, SceneError, random_scene
from sim.world import SimError, World


def _scene(*blocks):
    return Scene(objects=tuple(Block(i, c, 0.05, (x, y), yaw) for i, c, x, y, yaw in blocks))


RED_GREEN = _scene(("red", "red", 0.0, 0.0, 0.0), ("green", "green", 0.2, 0.0, 0.0))


def test_world_reset_and_state_round_trip(world):
    world.reset(RED_GREEN)
    state = world.state()
    assert state.ids == ("red", "green")
    for got, want in zip(state.objects, RED_GREEN.objects):
        assert math.dist(got.position, want.position) < 1e-9
        assert got.colour == want.colour
    pose = world.pose("red")
    assert pose.position[2] == pytest.approx(0.025)
    assert isinstance(pose.orientation, tuple) and len(pose.orientation) == 4


def test_world_reset_keeps_body_ids_and_does_not_leak(world):
    world.reset(RED_GREEN)
    ids = (world.body_id("red"), world.body_id("green"))
    n_bodies = world.n_bodies
    client = world.client
    rng = np.random.default_rng(0)
    for _ in range(20):
        execute(world, [Move("red", float(rng.uniform(-0.3, -0.1)), float(rng.uniform(-0.3, 0.3)))])
        world.reset(RED_GREEN)
        assert (world.body_id("red"), world.body_id("green")) == ids
        assert world.n_bodies == n_bodies
        assert world.n_constraints == 0
    assert world.client is client  # never reconnected
    assert math.dist(world.pose("red").xy, (0.0, 0.0)) < 1e-9


def test_world_reset_with_other_scenes_reuses_bodies(world):
    rng = np.random.default_rng(1)
    sizes = set()
    for n in (5, 2, 5, 3, 5):
        world.reset(random_scene(rng, n))
        assert len(world.state().objects) == n
        sizes.add(world.n_bodies)
    # floor + one table + at most 5 block bodies, whatever the order of scenes
    assert max(sizes) <= 1 + 1 + 5


def test_world_reset_rejects_impossible_scene(world):
    overlapping = _scene(("red", "red", 0.0, 0.0, 0.0), ("green", "green", 0.01, 0.0, 0.0))
    with pytest.raises(SceneError, match="overlap"):
        world.reset(overlapping)


def test_world_closed_world_raises_sim_error():
    world = World()
    with pytest.raises(SimError, match="not open"):
        world.state()
    with world:
        with pytest.raises(SimError, match="no scene yet"):
            world.state()
        with pytest.raises(SimError, match="no block 'blue'"):
            world.reset(RED_GREEN)
            world.pose("blue")


@pytest.mark.parametrize("target", [(0.0, 0.25), (-0.3, -0.2), (0.1, 0.1)])
def test_executor_move_reaches_target(world, target):
    world.reset(RED_GREEN)
    result = execute(world, [{"op": "move", "obj": "red", "x": target[0], "y": target[1]}])
    assert result.steps[0].status is StepStatus.OK, result.steps[0].message
    assert math.dist(world.pose("red").xy, target) < 0.005
    assert math.dist(world.pose("green").xy, (0.2, 0.0)) < 0.001
    assert result.steps[0].pushed == ()


def test_executor_move_through_block_is_collision(world):
    world.reset(RED_GREEN)
    result = execute(world, [Move("red", 0.4, 0.0), Move("red", 0.0, 0.2)])
    first = result.steps[0]
    assert first.status is StepStatus.COLLISION
    assert first.collided_with == "green"
    assert "'green' is in the way" in first.message
    red_x = world.pose("red").position[0]
    assert 0.14 < red_x < 0.15  # stopped short: green's west face is at 0.175, red's half size 0.025
    assert math.dist(world.pose("green").xy, (0.2, 0.0)) < 0.001
    assert result.steps[1].status is StepStatus.SKIPPED


def test_executor_rotate_into_neighbour_is_collision(world):
    world.reset(_scene(("red", "red", 0.0, 0.0, 0.0), ("green", "green", 0.055, 0.0, 0.0)))
    result = execute(world, [Rotate("red", math.pi / 4)])
    assert result.steps[0].status is StepStatus.COLLISION
    assert result.steps[0].collided_with == "green"
    assert math.dist(world.pose("green").xy, (0.055, 0.0)) < 0.001


def test_executor_move_away_from_touching_block_is_ok(world):
    world.reset(_scene(("red", "red", 0.0, 0.0, 0.0), ("green", "green", 0.05, 0.0, 0.0)))
    result = execute(world, [Move("red", -0.2, 0.0)])
    assert result.steps[0].status is StepStatus.OK, result.steps[0].message


@pytest.mark.parametrize("target", [(0.9, 0.0), (0.0, -0.44), (0.59, 0.0)])
def test_executor_off_table_target_is_unreachable(world, target):
    world.reset(RED_GREEN)
    result = execute(world, [Move("red", *target)])
    assert result.steps[0].status is StepStatus.UNREACHABLE
    assert "off the table" in result.steps[0].message
    assert math.dist(world.pose("red").xy, (0.0, 0.0)) < 1e-6  # not executed


@pytest.mark.parametrize("angle", [0.7, -1.2, math.pi / 2])
def test_executor_rotate_reaches_yaw(world, angle):
    world.reset(RED_GREEN)
    result = execute(world, [Rotate("red", angle)])
    assert result.steps[0].status is StepStatus.OK, result.steps[0].message
    assert abs(math.remainder(world.pose("red").yaw - angle, 2 * math.pi)) < 0.01
    assert math.dist(world.pose("red").xy, (0.0, 0.0)) < 0.002


@pytest.mark.parametrize(("step", "message"), [
    ({"op": "move", "obj": "blue", "x": 0, "y": 0}, "no block 'blue'; the scene has red, green"),
    ({"op": "jump", "obj": "red"}, "unknown op 'jump'"),
    ({"op": "move", "obj": "red", "x": 0}, "lacks field 'y'"),
    ({"op": "move", "obj": "red", "x": "far", "y": 0}, "x must be a finite number"),
    ({"op": "rotate", "obj": "red", "angle": 1, "speed": 2}, "unknown key(s) 'speed'"),
])
def test_executor_bad_steps_are_errors_not_crashes(world, step, message):
    world.reset(RED_GREEN)
    result = execute(world, [step, Move("red", 0.0, 0.1)], stop_on_failure=False)
    assert result.steps[0].status is StepStatus.ERROR
    assert message in result.steps[0].message
    assert result.steps[1].status is StepStatus.OK


def test_executor_trajectory_is_sampled_at_30_hz(world):
    world.reset(RED_GREEN)
    calls = []
    result = execute(world, [Move("red", 0.0, 0.25), Move("red", -0.2, 0.25)],
                     on_progress=lambda i, n, frame: calls.append((i, n, frame)))
    assert isinstance(result, Execution)
    assert result.objects == ("red", "green")
    assert result.pos.shape == (result.n_frames, 2, 2)
    assert result.yaw.shape == (result.n_frames, 2)
    np.testing.assert_allclose(np.diff(result.t), 1 / 30, atol=1e-9)
    assert result.t[0] == 0.0
    # 0.45 m at 0.25 m/s is 1.8 s of motion, plus settling
    assert 1.8 <= result.t[-1] < 3.0
    np.testing.assert_allclose(result.pos[0, 0], (0.0, 0.0), atol=1e-9)
    np.testing.assert_allclose(result.pos[-1, 0], (-0.2, 0.25), atol=0.005)
    speeds = np.linalg.norm(np.diff(result.pos[:, 0], axis=0), axis=1) * 30
    assert speeds.max() == pytest.approx(0.25, rel=0.15)
    assert len(calls) == result.n_frames
    assert {c[0] for c in calls} == {0, 1} and all(c[1] == 2 for c in calls)
    frame = calls[-1][2]
    assert [o["id"] for o in frame["objects"]] == ["red", "green"]


def test_executor_poses_frame_shape(world):
    world.reset(_scene(("red", "red", 0.1, -0.1, 0.5)))
    frame = json.loads(json.dumps(poses_frame(world)))
    assert set(frame) == {"t", "objects"}
    (obj,) = frame["objects"]
    assert set(obj) == {"id", "colour", "size", "position", "orientation", "yaw"}
    assert obj["position"] == pytest.approx([0.1, -0.1, 0.025])
    assert obj["orientation"] == pytest.approx([0, 0, math.sin(0.25), math.cos(0.25)])
    assert obj["yaw"] == pytest.approx(0.5)


def test_executor_execution_to_demonstration(world):
    world.reset(RED_GREEN)
    result = execute(world, [Move("red", 0.0, 0.2)])
    demo = result.to_demonstration({"theme": "red", "landmark": "green"})
    assert isinstance(demo, Demonstration)
    assert demo.binding == {"theme": "red", "landmark": "green"}
    assert demo.pos.shape == result.pos.shape and demo.yaw.shape == result.yaw.shape
    assert demo.block_size == 0.05
    doc = json.loads(json.dumps(result.to_json()))
    assert doc["ok"] is True and doc["steps"][0]["status"] == "ok"


def test_world_is_confined_to_its_thread(world):
    import threading

    world.reset(RED_GREEN)
    errors = []

    def other_thread():
        try:
            world.state()
        except SimError as err:
            errors.append(str(err))

    thread = threading.Thread(target=other_thread)
    thread.start()
    thread.join(timeout=10)
    assert errors == ["a World is confined to the thread that opened it"]
