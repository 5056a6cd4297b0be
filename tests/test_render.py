"""Tests of sim/render.py and `showme render`: PNG and GIF files a person can look at."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from agent.cli import UsageError
from agent.commands.render import render
from agent.core.concepts import Demonstration
from sim.executor import Move, Rotate, execute
from sim.render import has_moved, render_gif, render_png
from sim.scene import Block, Scene


@pytest.fixture
def execution(world):
    world.reset(Scene(objects=(Block("red", "red", 0.05, (-0.2, 0.0)), Block("green", "green", 0.05, (0.0, 0.0)))))
    result = execute(world, [Move("red", -0.2, 0.15), Move("red", 0.15, 0.15), Rotate("red", 0.5)])
    assert result.is_ok
    return result


def _write_csv(path, n=20):
    rows = ["frame,object,x,y"]
    for f in range(n):
        a = np.pi * f / (n - 1)
        rows.append(f"{f},red,{0.15 * np.cos(a):.4f},{0.15 * np.sin(a):.4f}")
        rows.append(f"{f},green,0.0,0.0")
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("with_timeline", [False, True])
def test_render_png_has_requested_size(tmp_path, execution, with_timeline):
    n = execution.n_frames
    timeline = {"qdc(red,green)": ["close"] * (n // 2) + ["far"] * (n - n // 2),
                "mos(green)": [None] + ["s"] * (n - 1)} if with_timeline else None
    out = render_png(tmp_path / "traj.png", execution, title="red around green", timeline=timeline,
                     size_px=(900, 600))
    with Image.open(out) as img:
        assert img.format == "PNG"
        assert img.size == (900, 600)
        pixels = np.asarray(img.convert("RGB"))
    # the red block's colour is drawn (path and end square)
    red = np.all(np.abs(pixels.astype(int) - (217, 31, 31)) < 40, axis=2)
    assert red.sum() > 200


def test_render_png_of_demonstration_without_table(tmp_path):
    demo = Demonstration(t=np.arange(3) / 30, pos=np.array([[[0, 0]], [[0.1, 0]], [[0.2, 0.1]]]), objects=("a",))
    out = render_png(tmp_path / "demo.png", demo)
    assert out.stat().st_size > 5000


def test_a_block_that_stayed_put_under_tracking_jitter_is_drawn_as_static():
    """A typed demonstration samples every block the way the tracker does: 4 s of 1 mm jitter
    on a block that stayed put add up to centimetres of path, which must not be drawn as a move."""
    rng = np.random.default_rng(0)
    still = rng.normal(0.0, 0.001, (120, 2))
    assert float(np.sum(np.linalg.norm(np.diff(still, axis=0), axis=1))) > 0.1
    assert not has_moved(still, 0.05)
    slid = np.linspace([0.0, 0.0], [0.03, 0.0], 120) + still  # a slide of 0.6 block
    assert has_moved(slid, 0.05)
    assert not has_moved(np.zeros((1, 2)), 0.05)


def test_render_gif_replays_execution(tmp_path, world, execution):
    out = render_gif(tmp_path / "traj.gif", world, trajectory=execution, fps=10)
    with Image.open(out) as img:
        assert img.size == (320, 240)
        assert img.n_frames >= int(execution.t[-1] * 10)
        img.seek(0)
        first = np.asarray(img.convert("RGB")).copy()
        img.seek(img.n_frames - 1)
        last = np.asarray(img.convert("RGB")).copy()
    assert np.abs(first.astype(int) - last).sum() > 0  # the red block moved between them
    # the replay put the blocks back where the execution left them
    assert np.allclose(world.pose("red").xy, execution.pos[-1, 0], atol=1e-6)


def test_render_gif_from_frames(tmp_path, world, execution):
    frames = []
    for x in (-0.3, -0.2, -0.1):
        world.place("red", x, 0.0, 0.0)
        frames.append(world.camera_image(160, 120))
    out = render_gif(tmp_path / "still.gif", frames)
    with Image.open(out) as img:
        assert img.n_frames == 3 and img.size == (160, 120)


def test_render_command_writes_png_and_gif(tmp_path):
    csv_path = _write_csv(tmp_path / "traj.csv")
    out = io.StringIO()
    assert render(str(csv_path), tmp_path / "p.png", gif=tmp_path / "p.gif", stdout=out) == 0
    assert out.getvalue().split() == [str(tmp_path / "p.png"), str(tmp_path / "p.gif")]
    with Image.open(tmp_path / "p.png") as img:
        assert img.size == (1000, 700)
    with Image.open(tmp_path / "p.gif") as img:
        assert img.n_frames >= 5


@pytest.mark.parametrize(("text", "message"), [
    ("frame,object,x\n0,red,0\n", "bad.csv:1: missing column y"),
    ("frame,object,x,y\n0,red,0,zero\n", "bad.csv:2: y is not a number"),
    ("frame,object,x,y\n0,red,0,0\n0,green,1,0\n1,red,0,0\n", "object 'green' missing in frame 1"),
])
def test_render_command_bad_csv_is_usage_error(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(UsageError) as err:
        render(str(path), tmp_path / "x.png", stdout=io.StringIO())
    assert message in str(err.value)
    assert not (tmp_path / "x.png").exists()


def test_render_installed_script_keeps_stdout_for_data(tmp_path):
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    script = shutil.which("showme", path=str(Path(sys.executable).parent))
    assert script, "the showme console script is not installed in this venv (pip install -e .)"
    csv_path = _write_csv(tmp_path / "traj.csv", n=8)
    done = subprocess.run([script, "render", str(csv_path), "--out", str(tmp_path / "s.png"), "--gif",
                           str(tmp_path / "s.gif")], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    # pybullet's own "argv[0]=" chatter must not reach stdout
    assert done.stdout.split() == [str(tmp_path / "s.png"), str(tmp_path / "s.gif")]
    bad = subprocess.run([script, "render", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "m.png")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert bad.stderr.strip() == f"showme render: {tmp_path / 'missing.csv'}: no such file"


def test_render_a_name_is_not_written_across_the_block_next_to_it(tmp_path):
    """Red right next to blue, on its south side (a typed 'next to' move): red's name goes below
    red, not above it across blue; a block with room above keeps its name there."""
    from sim.render import _label_place

    size = 0.05
    red, blue, green = np.array([0.3, 0.145]), np.array([0.3, 0.2]), np.array([0.0, 0.0])
    (x, y), ha, va = _label_place(red, size, [blue, green])
    assert va == "top" and y < red[1] - size / 2  # below red
    (x, y), ha, va = _label_place(blue, size, [red, green])
    assert va == "bottom" and y > blue[1] + size / 2  # above blue: nothing there
    demo = Demonstration(t=np.array([0.0]), pos=np.array([[red, blue, green]]), objects=("red", "blue", "green"),
                         binding={})
    assert render_png(tmp_path / "scene.png", demo).stat().st_size > 0


def test_render_names_of_blocks_side_by_side_do_not_run_together():
    """Green and blue face to face east-west: their names, both above, read 'greenblue'."""
    from sim.render import _label_place

    size, placed = 0.05, []
    green, blue = np.array([0.0, 0.0]), np.array([0.055, 0.0])
    _, _, va_green = _label_place(green, size, [blue], placed)
    _, _, va_blue = _label_place(blue, size, [green], placed)
    assert {va_green, va_blue} == {"bottom", "top"}


def test_a_performance_picture_shows_the_setup_moves_before_the_action(world):
    """"First I moved the blue block out of the way, then I put the red block where it could begin":
    the picture showed only the action, the blue block drawn as static where the setup had put it
    and the red block's start where the action began, not where it stood in the scene."""
    import matplotlib.pyplot as plt

    from sim.render import _draw_table_view, _track

    world.reset(Scene(objects=(Block("red", "red", 0.05, (0.4, 0.3)), Block("green", "green", 0.05, (0.0, 0.0)),
                               Block("blue", "blue", 0.05, (-0.1, 0.0)))))
    setup = execute(world, [Move("blue", -0.1, -0.3), Move("red", -0.2, 0.0)])
    action = execute(world, [Move("red", -0.2, 0.15), Move("red", 0.15, 0.15)])
    assert setup.is_ok and action.is_ok
    for with_setup in (False, True):
        fig, ax = plt.subplots()
        try:
            _draw_table_view(ax, _track(action, None), "around", _track(setup, None) if with_setup else None)
            labels = ax.get_legend_handles_labels()[1] + [t.get_text() for t in ax.get_legend().get_texts()]
            dotted = [p.get_xy()[:4].mean(axis=0) for p in ax.patches if p.get_linestyle() == ":"]
        finally:
            plt.close(fig)
        shown = "red: moved before the action" in labels and "blue: moved before the action" in labels
        assert shown is with_setup, labels
        # where red and blue stood in the scene, before the setup moved them
        stood = sorted(tuple(float(v) for v in np.round(c, 2)) for c in dotted)
        assert stood == ([(-0.1, 0.0), (0.4, 0.3)] if with_setup else []), stood
