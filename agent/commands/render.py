"""`showme render`: draw a trajectory as a top-down PNG (and optionally a GIF of the pybullet scene)."""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import IO

from agent.cli import UsageError

HELP = "draw a trajectory (CSV frame,object,x,y, a real-demos selector, or demo JSON) as a PNG, optionally a GIF"

_LOGGER = logging.getLogger(__name__)


def add_arguments(p) -> None:
    p.add_argument("trajectory", metavar="TRAJ",
                   help="TRAJ.csv (frame,object,x,y in metres), REAL.csv#Action[:Session[:index]], or DEMO.json")
    p.add_argument("--out", required=True, metavar="PICTURE.png", help="the PNG to write")
    p.add_argument("--gif", metavar="OUT.gif", help="also write an animated GIF of the blocks in pybullet")
    p.add_argument("--title", help="title of the picture (default: the file name)")
    p.add_argument("--index", type=int, default=0, help="which demonstration when TRAJ holds several (default 0)")
    p.add_argument("--table", nargs=2, type=float, metavar=("WIDTH", "DEPTH"),
                   help="table size in metres (default 1.2 x 0.9, grown to hold the trajectory)")
    p.add_argument("--block-size", type=float, default=0.05, help="block edge in metres (default %(default)s)")
    p.add_argument("--fps", type=float, default=10.0, help="GIF frames per second (default %(default)s)")


def load_trajectory(spec: str, *, index: int = 0, block_size: float = 0.05):
    """The Demonstration that `spec` names (agent.demo_files.load_demos); UsageError for bad input."""
    from agent.demo_files import load_demos

    path = Path(spec.partition("#")[0])
    if not path.exists():
        raise UsageError(f"{path}: no such file")
    try:
        demos = load_demos(spec, block_size=block_size)
    except ValueError as err:  # DemoError, TrajectoryError: they name the file and line
        raise UsageError(str(err)) from None
    if not demos:
        raise UsageError(f"{spec}: no demonstration found")
    if not 0 <= index < len(demos):
        raise UsageError(f"{spec}: --index {index} is out of range; it holds {len(demos)} demonstration(s)")
    return demos[index]


def render(spec: str, out: str | Path, *, gif: str | Path | None = None, title: str | None = None,
           index: int = 0, table_size: tuple[float, float] | None = None, block_size: float = 0.05,
           fps: float = 10.0, stdout: IO[str] = sys.stdout) -> int:
    """Draw the trajectory `spec` to `out` (PNG) and optionally `gif`; prints the paths written."""
    from agent.core.concepts import Demonstration
    from sim.render import render_gif, render_png, safe_id, scene_for

    if block_size <= 0:
        raise UsageError(f"--block-size must be > 0, got {block_size}")
    if fps <= 0:
        raise UsageError(f"--fps must be > 0, got {fps}")
    demo = load_trajectory(spec, index=index, block_size=block_size)
    # A recorded trajectory knows no table: draw one only when told its size.
    png = render_png(out, demo, title=title or Path(spec).name, table_size=table_size)
    print(png, file=stdout)
    if gif:
        from sim.world import World

        ids = tuple(safe_id(o) for o in demo.objects)
        if len(set(ids)) != len(ids):
            raise UsageError(f"{spec}: object names {demo.objects} do not give distinct ids")
        pos = demo.pos
        if table_size is None and pos.size:
            # Centre the recording on the simulated table (the picture is the same, the table smaller).
            flat = pos.reshape(-1, 2)
            pos = pos - (flat.min(axis=0) + flat.max(axis=0)) / 2
        renamed = Demonstration(t=demo.t, pos=pos, objects=ids, yaw=demo.yaw, block_size=demo.block_size)
        scene = scene_for(renamed, table_size=table_size)
        with World() as world:
            world.reset(scene, check=False)
            print(render_gif(gif, world, trajectory=renamed, fps=fps), file=stdout)
    return 0


def run(args) -> int:
    return render(args.trajectory, args.out, gif=args.gif, title=args.title, index=args.index,
                  table_size=tuple(args.table) if args.table else None, block_size=args.block_size, fps=args.fps)
