"""Child process of tests/test_gui.py: a real GUI World (pybullet GUI on the Xvfb display in
DISPLAY) whose BulletClient logs the calls that add bodies and that turn drawing on or off; it
opens, resets to scenes that need new bodies and to one that needs none, and prints the log as
JSON lines, one per reset (the first line is the opening)."""

from __future__ import annotations

import json
import sys

import pybullet
from pybullet_utils import bullet_client

import sim.world
from sim.peer import DEFAULT_SCENE
from sim.scene import scene_from_json

ADDS = ("loadURDF", "createMultiBody")
LOG: list[str] = []


class LoggingClient(bullet_client.BulletClient):
    def __getattr__(self, name):
        attr = super().__getattr__(name)
        if name not in ADDS and name != "configureDebugVisualizer":
            return attr

        def logged(*args, **kwargs):
            if name == "configureDebugVisualizer":
                flag, on = (list(args) + [kwargs.get("flag"), kwargs.get("enable")])[:2]
                if flag == pybullet.COV_ENABLE_RENDERING:
                    LOG.append(f"draw {int(on)}")
            else:
                LOG.append("add")
            return attr(*args, **kwargs)
        return logged


def main() -> int:
    sim.world.bullet_client.BulletClient = LoggingClient
    lines = []
    with sim.world.World(gui=True) as world:
        lines.append(list(LOG))
        scenes = [scene_from_json(DEFAULT_SCENE),
                  scene_from_json({"schema": 1, "table": {"size": [1.0, 0.8]}, "block_size": 0.05, "objects": [
                      {"id": "red", "colour": "red", "position": [-0.1, 0.0]},
                      {"id": "blue", "colour": "blue", "position": [0.1, 0.1]},
                      {"id": "tiny", "colour": "green", "size": 0.03, "position": [0.2, -0.2]}]}),
                  scene_from_json(DEFAULT_SCENE)]
        for scene in scenes:
            LOG.clear()
            world.reset(scene)
            lines.append(list(LOG))
        world.setup_gui()
    for line in lines:
        print(json.dumps(line))
    return 0


if __name__ == "__main__":
    sys.exit(main())
