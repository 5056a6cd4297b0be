"""Tests of sim/scene.py: scene values, JSON checks with clear messages, random scenes."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from sim.scene import (PALETTE, SCENE_SCHEMA, Block, Scene, SceneError, add_obstacles, check_scene, load_scene,
                       random_scene, scene_from_json, separation, task_scene)


def _doc(*objects, **top):
    return {"schema": 1, "table": {"size": [1.2, 0.9]}, "block_size": 0.05, "objects": list(objects), **top}


def _obj(obj_id="red", x=0.0, y=0.0, **kw):
    return {"id": obj_id, "colour": kw.pop("colour", obj_id if obj_id in PALETTE else "red"), "position": [x, y], **kw}


def test_scene_json_round_trip():
    doc = _doc(_obj("red", 0.1, 0.0, size=0.05, yaw=0.3), _obj("green", -0.2, 0.1))
    scene = scene_from_json(doc)
    assert scene.ids == ("red", "green")
    assert scene.get("green").size == 0.05  # default block_size
    assert scene.get("red").yaw == pytest.approx(0.3)
    again = scene_from_json(json.loads(json.dumps(scene.to_json())))
    assert again.to_json() == scene.to_json()
    assert scene.to_json()["schema"] == SCENE_SCHEMA


@pytest.mark.parametrize(("doc", "message"), [
    (_doc(_obj("red", 0.0, 0.0), _obj("green", 0.03, 0.0)), "objects 'red' and 'green' overlap by 20.0 mm"),
    (_doc(_obj("red", 0.59, 0.0)), "object 'red' at (0.590, 0.000) is off the table"),
    (_doc(_obj("red", 0.0, -2.0)), "off the table"),
    (_doc(_obj("red", colour="mauve")), "objects[0]: object 'red': colour must be one of red, green"),
    (_doc(_obj("red", size=-0.05)), "size must be in [0.01, 0.3] m, got -0.05"),
    (_doc(_obj("red", size="big")), "size must be a number, got 'big'"),
    (_doc(_obj("red", 0.0, 0.0), _obj("red", 0.3, 0.0)), "duplicate object id 'red'"),
    (_doc(_obj("Red Block", colour="red")), "object id must match [a-z0-9_-]+, got 'Red Block'"),
    (_doc(_obj("red", mass=1.0)), "objects[0]: unknown key 'mass'; allowed: colour, id, position, size, yaw"),
    (_doc(gravity=9.8), "scene: unknown key 'gravity'"),
    ({"schema": 1, "table": {"size": [1.2, 0.9], "height": 0.7}}, "table: unknown key 'height'"),
    ({"schema": 2}, "scene schema 2 is not supported"),
    ({"objects": []}, "scene schema None is not supported"),
    (_doc(_obj("red", float("nan"), 0.0)), "position[0] must be finite"),
    (_doc({"id": "red", "colour": "red"}), "objects[0] lacks field 'position'"),
    (_doc({"id": "red", "colour": "red", "position": [0.1]}), "position must be a pair of numbers"),
    ({"schema": 1, "table": {"size": [0, 0.9]}}, "table.size along x must be in (0, 10.0] m"),
    ([1, 2], "a scene document is a JSON object"),
])
def test_scene_impossible_scenes_rejected_with_clear_message(doc, message):
    with pytest.raises(SceneError) as err:
        scene_from_json(doc)
    assert message in str(err.value)


def test_scene_touching_blocks_are_allowed():
    scene = scene_from_json(_doc(_obj("red", 0.0, 0.0), _obj("green", 0.05, 0.0)))
    assert separation(scene.objects[0], scene.objects[1]) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("yaw", [math.pi / 4])
def test_scene_separation_accounts_for_yaw(yaw):
    # Centres 60 mm apart: clear when aligned, overlapping when one is turned 45 degrees (half diagonal 35 mm).
    a = Block("red", "red", 0.05, (0.0, 0.0))
    b = Block("green", "green", 0.05, (0.06, 0.0))
    assert separation(a, b) == pytest.approx(0.01)
    assert separation(a.moved(0.0, 0.0, yaw), b) < 0
    with pytest.raises(SceneError, match="overlap"):
        check_scene(Scene(objects=(a.moved(0.0, 0.0, yaw), b)))


def test_scene_load_scene_names_the_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": 1,\n "objects": [}')
    with pytest.raises(SceneError, match=r"bad\.json:2: not JSON"):
        load_scene(bad)
    good = tmp_path / "good.json"
    good.write_text(json.dumps(_doc(_obj("red"))))
    assert load_scene(good).ids == ("red",)
    with pytest.raises(SceneError, match="cannot read"):
        load_scene(tmp_path / "missing.json")


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_scene_random_scene_is_valid_and_reproducible(seed):
    scene = random_scene(np.random.default_rng(seed), 6, block_size=0.05)
    check_scene(scene)
    assert len(scene.objects) == 6
    assert all(obj.id == obj.colour and obj.colour in PALETTE for obj in scene.objects)
    for i, a in enumerate(scene.objects):
        for b in scene.objects[i + 1:]:
            assert separation(a, b) >= 0.05 - 1e-9
    again = random_scene(np.random.default_rng(seed), 6, block_size=0.05)
    assert again.to_json() == scene.to_json()


def test_scene_random_scene_too_many_blocks_is_an_error():
    with pytest.raises(SceneError, match="at most 13"):
        random_scene(np.random.default_rng(0), 14)
    with pytest.raises(SceneError, match="do not fit the table"):
        random_scene(np.random.default_rng(0), 10, table_size=(0.3, 0.3), max_tries=50)


@pytest.mark.parametrize("k", [1, 3])
def test_scene_add_obstacles_places_blocks_between_two_blocks(k):
    rng = np.random.default_rng(5)
    base = Scene(objects=(Block("red", "red", 0.05, (-0.3, 0.0)), Block("green", "green", 0.05, (0.3, 0.0))))
    scene = add_obstacles(base, rng, "red", "green", k)
    check_scene(scene)
    extra = scene.objects[2:]
    assert len(extra) == k
    assert {o.id for o in extra}.isdisjoint({"red", "green"})
    for obj in extra:
        assert all(o.id == o.colour for o in extra)
        x, y = obj.position
        assert -0.3 < x < 0.3 and abs(y) <= 0.1 + 1e-9


def test_scene_task_scenes_cover_every_setup():
    # any yaw, the theme from touching to the far side of the table, 0-3 other blocks
    dists, yaws, others = [], [], set()
    for seed in range(120):
        scene, theme, landmark = task_scene(np.random.default_rng(seed))
        check_scene(scene)
        again, _, _ = task_scene(np.random.default_rng(seed))
        assert again.to_json() == scene.to_json()
        a, b = scene.get(theme), scene.get(landmark)
        dists.append(math.dist(a.position, b.position) / scene.block_size)
        yaws.extend(o.yaw for o in scene.objects)
        others.add(len(scene.objects) - 2)
        hx, hy = scene.table.half
        assert abs(b.position[0]) <= hx - 2.5 * scene.block_size and abs(b.position[1]) <= hy - 2.5 * scene.block_size
    assert min(dists) < 1.5 and max(dists) > 15
    assert min(yaws) < -0.6 and max(yaws) > 0.6
    assert others == {0, 1, 2, 3}


def test_scene_module_is_pure():
    code = "import sys, sim.scene; print(sorted({'zenoh', 'pybullet', 'vosk', 'spacy', 'matplotlib'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
