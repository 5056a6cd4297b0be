"""sim/drag.py in pybullet DIRECT mode: mouse events made up, the camera of a top-down GUI window."""

from __future__ import annotations

import numpy as np
import pytest

from sim.drag import SPEED_M_S, MouseDrag
from sim.scene import Block, Scene
from sim.world import GuiCamera, MouseEvent

SIZE = 0.05
SCENE = Scene(objects=(Block("red", "red", SIZE, (-0.15, 0.0)), Block("green", "green", SIZE, (0.1, 0.0))))
# What World.setup_gui gives for the default table: looking straight down from 0.5175 m,
# x to the right, y up the screen, 90 degrees of vertical field of view, 1024 x 768.
VIEW = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -0.5175], [0, 0, 0, 1]], dtype=float)
PROJ = np.array([[0.75, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1.00002, -0.0200002], [0, 0, -1, 0]], dtype=float)
CAMERA = GuiCamera(1024, 768, VIEW, PROJ)
TICK_STEPS = 8  # 1/30 s at 240 Hz, as the GUI peer's tick


def _drag(world, drag, path_xy, *, settle_ticks=30):
    """Press on the top face at path_xy[0], one move per tick through the rest, release; poses per tick."""
    pixels = [CAMERA.pixel((x, y, SIZE)) for x, y in path_xy]
    ticks = [[MouseEvent(*pixels[0]), MouseEvent(*pixels[0], button=0, down=True)]]
    ticks += [[MouseEvent(*px)] for px in pixels[1:]]
    ticks += [[MouseEvent(*pixels[-1], button=0, down=False)]] + [[] for _ in range(settle_ticks)]
    track = []
    for events in ticks:
        drag.handle(tuple(events))
        drag.step(TICK_STEPS * world.time_step_s)
        world.advance(TICK_STEPS)
        track.append({k: p.position for k, p in world.poses().items()})
    return track


def _line(a, b, n):
    return [tuple(np.add(a, np.subtract(b, a) * s)) for s in np.linspace(0, 1, n)]


def test_drag_follows_the_mouse_flat_and_puts_the_block_down(world):
    world.reset(SCENE)
    drag = MouseDrag(world, camera=lambda: CAMERA)
    track = _drag(world, drag, _line((-0.14, -0.01), (-0.14, 0.24), 26))
    red = np.array([t["red"] for t in track])
    assert drag.held is None and drag.n_drags == 1 and world.n_constraints == 0
    assert np.allclose(red[-1, :2], (-0.15, 0.25), atol=3e-3)  # the offset of the press point is kept
    assert np.abs(red[:, 2] - SIZE / 2).max() < 1e-3
    assert np.allclose(np.array([t["green"] for t in track])[:, :2], (0.1, 0.0), atol=1e-4)
    assert np.allclose(world.velocity("red")[0], 0, atol=1e-3)


def test_drag_speed_is_limited_and_the_block_stays_on_the_table(world):
    world.reset(SCENE)
    drag = MouseDrag(world, camera=lambda: CAMERA)
    track = _drag(world, drag, [(-0.15, 0.0), (-0.9, 0.0)], settle_ticks=60)  # one jump, past the west edge
    red = np.array([t["red"] for t in track])
    speed = np.linalg.norm(np.diff(red[:, :2], axis=0), axis=1) / (TICK_STEPS * world.time_step_s)
    assert speed.max() < SPEED_M_S * 1.2
    assert red[-1, 0] == pytest.approx(-0.6 + SIZE / 2, abs=2e-3)
    assert np.abs(red[:, 2] - SIZE / 2).max() < 1e-3


def test_drag_into_another_block_pushes_it_along_the_table_not_into_the_air(world):
    world.reset(SCENE)
    drag = MouseDrag(world, camera=lambda: CAMERA)
    track = _drag(world, drag, _line((-0.15, 0.0), (0.2, 0.0), 40))
    red, green = np.array([t["red"] for t in track]), np.array([t["green"] for t in track])
    assert green[-1, 0] > 0.2  # pushed east
    assert np.abs(green[:, 2] - SIZE / 2).max() < 5e-3 and np.abs(red[:, 2] - SIZE / 2).max() < 1e-3
    assert world.n_constraints == 0


def test_drag_press_off_any_block_does_nothing_and_cancel_lets_go(world):
    world.reset(SCENE)
    drag = MouseDrag(world, camera=lambda: CAMERA)
    drag.handle((MouseEvent(*CAMERA.pixel((0.3, 0.3, 0.0)), button=0, down=True),))
    assert drag.held is None
    drag.handle((MouseEvent(*CAMERA.pixel((0.1, 0.0, SIZE)), button=0, down=True),))
    assert drag.held == "green" and world.n_constraints == 1
    drag.cancel()
    assert drag.held is None and world.n_constraints == 0


def test_drag_follows_the_pointers_path_when_its_moves_come_before_any_step(world):
    """A busy sim peer may handle a burst of sim/drag moves before its next physics step: the block
    still goes through every point aimed at, round the arc the pointer drew, not straight to the last."""
    world.reset(SCENE)
    drag = MouseDrag(world, camera=lambda: CAMERA)
    assert drag.press(-0.15, 0.0) == "red"
    arc = [(0.1 + 0.25 * np.cos(a), 0.25 * np.sin(a)) for a in np.linspace(np.pi, np.pi / 2, 20)]
    for x, y in arc:  # the whole quarter turn at once, nothing stepped in between
        drag.aim(x, y)
    drag.release(*arc[-1])
    track = []
    for _ in range(200):
        drag.step(TICK_STEPS * world.time_step_s)
        world.advance(TICK_STEPS)
        track.append(world.pose("red").xy)
        if drag.held is None:
            break
    red = np.array(track)
    assert drag.held is None and np.allclose(red[-1], arc[-1], atol=3e-3)
    assert np.allclose(np.linalg.norm(red - (0.1, 0.0), axis=1), 0.25, atol=0.01)  # on the arc all the way


def test_world_advance_is_step_in_one_call(world):
    """advance(n) (one stepSimulation with n sub-steps of time_step_s) moves blocks as step(n) does
    (to 0.1 mm: pybullet's contact cache, kept across resets, warm-starts either)."""
    ends = {}
    for how in ("step", "advance", "step"):
        world.reset(SCENE)
        world.client.resetBaseVelocity(world.body_id("red"), [0.4, 0.1, 0], [0, 0, 0])
        getattr(world, how)(24)
        assert world.n_steps == 24
        ends[how] = world.pose("red").position
    assert ends["step"][0] > -0.14  # it slid
    assert np.allclose(ends["advance"], ends["step"], atol=1e-4)
