"""Stacks: heights in demonstrations, the feature type `on`, learning "build a stack" from a
synthetic demonstration with the dynamic binding, and performing it with Place steps in pybullet."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agent.bus.messages import SimExecute, Step, StepOp, decode, encode
from agent.core import synthetic
from agent.core.concepts import DYNAMIC_ROLES, Concept, Demonstration, Pattern
from agent.core.learner import finish, recognize, start_lesson
from agent.core.patterns import demo_series
from agent.core.preprocess import preprocess
from agent.core.sequence import SequencePlanner
from agent.perform import perform, world2d
from agent.teacher import TruthfulTeacher
from agent.trajectory_io import read_trajectory_csv, read_trajectory_csv_z, write_trajectory_csv
from sim.executor import Place, StepError, StepStatus, execute, parse_step
from sim.scene import Block, Scene, Table, random_scene

ON_NEXT = Pattern("always", "on", DYNAMIC_ROLES, "=", "under")
"""Each next block ends on the last moved one (the last moved is under the next)."""


def _flat(demo: Demonstration) -> Demonstration:
    """The demo as a table-plane tracker saw it: no heights."""
    return Demonstration(t=demo.t, pos=demo.pos, objects=demo.objects, binding=demo.binding, block_size=demo.block_size,
                         source=demo.source)


def stack_concept(seed: int = 0) -> Concept:
    """Learned from one synthetic stack of four, with a truthful teacher whose evidence is six
    other synthetic stacks of three to five blocks."""
    witnesses = [synthetic.stack(ids=("a", "b", "c", "d", "e")[:n], rng=np.random.default_rng(100 + seed * 10 + s))
                 for s, n in enumerate((3, 4, 5, 3, 4, 5))]
    teacher = TruthfulTeacher.from_demos(witnesses, roles=(), dynamic=True)
    lesson = start_lesson([synthetic.stack(rng=np.random.default_rng(seed))], roles=(), dynamic=True)
    while (m := lesson.queue.peek()) is not None:
        lesson.queue.answer(m.pattern, teacher(m.pattern))
    return finish(lesson, "stack")


def is_stack(pos: np.ndarray, z: np.ndarray, order: list[int], block: float, tol: float = 0.25) -> tuple[bool, str]:
    """Independent checker: in the order the blocks were moved, the first stands on the table
    and each next one's centre is within `tol` blocks (horizontally) of the previous one's and
    about one block (within 0.1) above it."""
    p, h = pos[order] / block, z[order] / block
    if abs(h[0] - 0.5) > 0.1:
        return False, f"the bottom block is {h[0]:.2f} blocks up, not on the table"
    for k in range(1, len(order)):
        off = float(np.linalg.norm(p[k] - p[k - 1]))
        if off > tol:
            return False, f"block {k} is {off:.2f} blocks off the centre of the one below"
        if abs(h[k] - h[k - 1] - 1.0) > 0.1:
            return False, f"block {k} is {h[k] - h[k - 1]:.2f} blocks above the one below"
    return True, "stack"


# -- the data model -------------------------------------------------------------------


def test_stack_demonstration_heights_round_trip_and_old_json_loads():
    demo = synthetic.stack()
    assert demo.z is not None and demo.z.shape == demo.pos.shape[:2]
    doc = json.loads(json.dumps(demo.to_json()))
    back = Demonstration.from_json(doc)
    np.testing.assert_allclose(back.z, demo.z, atol=1e-6)
    del doc["z"]  # a document written before heights existed
    old = Demonstration.from_json(doc)
    assert old.z is None
    np.testing.assert_allclose(old.heights, demo.block_size / 2)
    assert "z" not in synthetic.row().to_json()  # no heights, no key: old readers see what they saw
    assert back.with_binding({"theme": "red"}).z is not None


def test_stack_concept_documents_keep_heights_and_old_ones_load():
    concept = stack_concept()
    again = Concept.from_json(json.loads(json.dumps(concept.to_json())))
    assert Demonstration.from_json(again.demos[0]).z is not None
    old = concept.to_json()
    old["demos"] = [{k: v for k, v in d.items() if k != "z"} for d in old["demos"]]
    assert Demonstration.from_json(Concept.from_json(old).demos[0]).z is None


def test_stack_trajectory_csv_z_column_round_trips_and_the_old_format_reads(tmp_path):
    demo = synthetic.stack()
    path = tmp_path / "stack.csv"
    write_trajectory_csv(path, np.arange(demo.n_frames), demo.objects, demo.pos, demo.z)
    assert path.read_text().splitlines()[0] == "frame,object,x,y,z"
    frames, ids, pos, z = read_trajectory_csv_z(path)
    np.testing.assert_array_equal(z, demo.z)
    assert read_trajectory_csv(path)[2].shape == demo.pos.shape
    flat = tmp_path / "flat.csv"
    write_trajectory_csv(flat, np.arange(demo.n_frames), demo.objects, demo.pos)
    assert read_trajectory_csv_z(flat)[3] is None


# -- noise handling and learning --------------------------------------------------------


def test_stack_preprocessing_keeps_a_block_on_another_and_drops_overlap_in_the_plane():
    demo = synthetic.stack()
    kd = preprocess(demo)
    assert kd.z is not None
    np.testing.assert_allclose(kd.z[-1], demo.z[-1], atol=1e-3)  # the finished stack is seen
    flat = preprocess(_flat(demo))
    # without heights the finished stack is blocks overlapping in the plane: dropped
    assert np.ptp(flat.pos[-1], axis=0).max() > demo.block_size


def test_stack_in_two_dimensions_is_still_not_learnable():
    # as a table-plane tracker sees it, a stack is each next block ending where the last is:
    # noise handling drops frames where two centres are closer than 0.8 block, so at most
    # one pair is left and no step pattern over the dynamic binding is mined; `on` is not
    # mined at all (no heights: it cannot vary)
    lesson = start_lesson([_flat(synthetic.stack())], roles=(), dynamic=True)
    assert lesson.series[0].series[("qdc", DYNAMIC_ROLES)].size <= 1
    assert ("on", DYNAMIC_ROLES) not in lesson.series[0].series
    assert not any(m.pattern.template == "step" and tuple(m.pattern.roles) == DYNAMIC_ROLES
                   for m in lesson.queue.open)


def test_stack_on_is_not_mined_where_nothing_was_lifted():
    row = synthetic.row()
    with_heights = Demonstration(t=row.t, pos=row.pos, objects=row.objects, z=np.full(row.pos.shape[:2], 0.025))
    series = demo_series(with_heights, (), dynamic=True).series
    assert not any(k[0] == "on" for k in series)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stack_demo_yields_each_next_block_on_the_last_one(seed):
    demo = synthetic.stack(rng=np.random.default_rng(seed))
    lesson = start_lesson([demo], roles=(), dynamic=True)
    on = lesson.series[0].series[("on", DYNAMIC_ROLES)]
    assert [int(v) for v in on] == [1, 1, 1]  # under: the last moved is under the next, three times
    top = [m for m in lesson.queue.open if m.q >= 1.0]
    assert ON_NEXT in {m.pattern for m in top}


def test_stack_learned_with_a_truthful_teacher_recognizes_stacks_and_not_rows():
    concept = stack_concept()
    assert ON_NEXT in concept.confirmed
    assert recognize(concept, synthetic.stack(ids=("p", "q", "r"), rng=np.random.default_rng(9))).is_instance
    row = synthetic.row()
    lifted_row = Demonstration(t=row.t, pos=row.pos, objects=row.objects, z=np.full(row.pos.shape[:2], 0.025))
    assert not recognize(concept, row).is_instance
    assert not recognize(concept, lifted_row).is_instance


@pytest.mark.parametrize("seed", range(4))
def test_stack_planner_puts_each_next_block_on_the_last(seed):
    concept = stack_concept()
    scene = random_scene(np.random.default_rng(seed), 3 + seed % 3)
    plan = SequencePlanner(concept).plan(world2d(scene), np.random.default_rng(seed))
    assert plan.ok, plan.reason
    assert [s["op"] for s in plan.steps[1:]] == ["place"] * (len(scene.ids) - 1)
    for prev, step in zip(plan.order, plan.steps[1:]):
        assert step["on"] == prev
    ids = list(scene.ids)
    ok, why = is_stack(plan.frames[-1], plan.heights[-1], [ids.index(o) for o in plan.order], scene.block_size)
    assert ok, why


# -- the executor ------------------------------------------------------------------------


def test_stack_place_step_json_and_wire_form():
    step = parse_step({"op": "place", "obj": "red", "x": 0.1, "y": 0.0, "on": "green"})
    assert step == Place("red", 0.1, 0.0, "green")
    assert parse_step(step.to_json()) == step
    assert parse_step({"op": "place", "obj": "red", "x": 0.1, "y": 0.0}).on is None
    for bad, words in (({"op": "place", "obj": "red", "x": 0.1, "y": 0.0, "on": 3}, "on must be"),
                       ({"op": "place", "obj": "red", "x": 0.1, "y": 0.0, "on": "red"}, "itself"),
                       ({"op": "move", "obj": "red", "x": 0.1, "y": 0.0, "on": "green"}, "unknown key")):
        with pytest.raises(StepError, match=words):
            parse_step(bad)
    wire = Step.from_op(step.to_json())
    assert wire.op is StepOp.PLACE and wire.to_op() == step.to_json()
    env = decode(encode(SimExecute(steps=(wire, Step(op=StepOp.MOVE, obj="red", x=0.0, y=0.1)))))
    assert env.data.steps[0].on == "green" and env.data.steps[1].on is None
    with pytest.raises(ValueError):
        Step(op=StepOp.MOVE, obj="red", x=0.0, y=0.0, on="green")


def _three() -> Scene:
    blocks = (Block("red", "red", 0.05, (-0.2, 0.0)), Block("green", "green", 0.05, (0.0, 0.0)),
              Block("blue", "blue", 0.05, (0.2, 0.0)))
    return Scene(table=Table(size=(1.2, 0.9)), block_size=0.05, objects=blocks)


def test_stack_place_lifts_carries_and_puts_a_block_on_another(world):
    world.reset(_three())
    ex = execute(world, [{"op": "place", "obj": "red", "x": 0.0, "y": 0.0, "on": "green"},
                         {"op": "place", "obj": "blue", "x": 0.0, "y": 0.0, "on": "red"}])
    assert ex.is_ok, [r.message for r in ex.steps]
    np.testing.assert_allclose(ex.z[-1], [0.075, 0.025, 0.125], atol=0.002)
    red = ex.objects.index("red")
    assert ex.z[:, red].max() > 0.05 + 0.05 + 0.025 - 0.002  # bottom a block above the others' tops
    assert ex.to_demonstration().z is not None


def test_stack_place_reports_a_fall_and_refuses_a_covered_block(world):
    world.reset(_three())
    ex = execute(world, [{"op": "place", "obj": "red", "x": 0.035, "y": 0.0, "on": "green"}])
    assert ex.steps[0].status is StepStatus.FELL, ex.steps[0].message
    assert "did not stay" in ex.steps[0].message
    world.reset(_three())
    ex = execute(world, [{"op": "place", "obj": "red", "x": 0.0, "y": 0.0, "on": "green"},
                         {"op": "place", "obj": "green", "x": 0.2, "y": 0.0, "on": "blue"}])
    assert ex.steps[0].is_ok
    assert ex.steps[1].status is StepStatus.ERROR and "'red' is on it" in ex.steps[1].message


# -- performing in pybullet --------------------------------------------------------------


@pytest.mark.parametrize("seed, n", [(21, 3), (22, 4), (23, 5), (24, 4)])
def test_stack_performs_in_pybullet_in_random_scenes(world, seed, n):
    concept = stack_concept()
    scene = random_scene(np.random.default_rng(seed), n)
    result = perform(concept, scene, {}, world, np.random.default_rng(seed))
    assert result.ok, result.message
    ex = result.execution
    assert ex.z is not None
    ok, why = is_stack(ex.pos[-1], ex.z[-1], [ex.objects.index(o) for o in result.plan.order], scene.block_size)
    assert ok, why
    assert recognize(concept, ex.to_demonstration()).is_instance


def test_stack_performs_through_the_sim_peer_on_zenoh(zenoh_pair):
    from agent.bus.keys import Keys
    from sim.peer import SimPeer
    from sim.remote import RemoteWorld
    from sim.world import World

    server, client = zenoh_pair
    keys = Keys()
    concept = stack_concept()
    scene = random_scene(np.random.default_rng(31), 3)
    with SimPeer(server, World(), keys, instance="test", idle_poses_s=None):
        remote = RemoteWorld(client, keys)
        result = perform(concept, scene, {}, remote, np.random.default_rng(31))
        assert result.ok, result.message
        ex = result.execution
        assert [s.step["op"] for s in ex.steps][1:] == ["place", "place"]
        ok, why = is_stack(ex.pos[-1], ex.z[-1], [ex.objects.index(o) for o in result.plan.order], scene.block_size)
        assert ok, why
        # a fall comes back over the wire as its own status
        remote.reset(_three())
        fall = remote.execute([{"op": "place", "obj": "red", "x": 0.035, "y": 0.0, "on": "green"}])
        assert fall.steps[0].status is StepStatus.FELL, fall.steps[0].message


def test_stack_trajectory_csv_carries_yaw_and_a_demo_without_it_asks_nothing_about_orientation(tmp_path):
    from agent.demo_files import load_demos
    from agent.trajectory_io import read_trajectory_csv_all

    demo = synthetic.around(clockwise=True, wobble=0.1)
    yaw = np.linspace(0, 1, demo.n_frames)[:, None] * np.array([[1.0, 0.0]])
    path = tmp_path / "turning.csv"
    write_trajectory_csv(path, np.arange(demo.n_frames), demo.objects, demo.pos, yaw=yaw)
    frames, ids, pos, z, back = read_trajectory_csv_all(path)
    assert z is None and np.array_equal(back, yaw) and np.array_equal(pos, demo.pos)
    (loaded,) = load_demos(str(path), binding={"theme": "red", "landmark": "green"})
    assert loaded.yaw is not None
    with_yaw = {m.pattern.feature for m in start_lesson([loaded], ("theme", "landmark")).mined}
    assert {"turn", "align"} <= with_yaw
    plain = tmp_path / "plain.csv"
    write_trajectory_csv(plain, np.arange(demo.n_frames), demo.objects, demo.pos)
    (no_yaw,) = load_demos(str(plain), binding={"theme": "red", "landmark": "green"})
    assert no_yaw.yaw is None
    assert not {"turn", "align"} & {m.pattern.feature for m in start_lesson([no_yaw], ("theme", "landmark")).mined}
