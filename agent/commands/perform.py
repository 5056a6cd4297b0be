"""`showme perform`: perform a learned concept in a scene, offline in pybullet DIRECT."""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from agent import cli
from agent.cli import UsageError
from agent.commands.recognize import load_concept
from agent.core.concepts import DYNAMIC_ROLES
from agent.core.sequence import is_dynamic
from sim.scene import SceneError, load_scene

HELP = "perform a learned concept in a scene (pybullet DIRECT): write the executed trajectory, print the result"


def add_arguments(p) -> None:
    p.add_argument("--concept", required=True, metavar="CONCEPT.json", help="a concept file written by showme learn --out")
    p.add_argument("--scene", required=True, metavar="SCENE.json", help="a scene document (docs/scene.md)")
    p.add_argument("--bind", default="", metavar="ROLE=ID,...",
                   help="object ids for the concept's roles, e.g. theme=red,landmark=green (optional for "
                        "multi-object concepts learned with --dynamic)")
    p.add_argument("--out", required=True, metavar="TRAJ.csv",
                   help="the executed trajectory (frame,object,x,y,z at 30 fps): setup moves first, then the action "
                        "from the frame the result's trajectory.action_start_frame names")
    p.add_argument("--png", metavar="PIC.png", help="also draw the executed trajectory")
    p.add_argument("--gif", metavar="ANIM.gif", help="also write an animation replayed in pybullet")
    p.add_argument("--seed", type=cli.seed, default=0, help="seed of the planner's random tie-breaking (default 0)")


def parse_bind(text: str) -> dict[str, str]:
    """'theme=red,landmark=green' -> {'theme': 'red', 'landmark': 'green'}."""
    out: dict[str, str] = {}
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        role, sep, obj = part.partition("=")
        role, obj = role.strip(), obj.strip()
        if not sep or not role or not obj:
            raise UsageError(f"--bind: {part!r} is not ROLE=ID (e.g. theme=red,landmark=green)")
        if role in out:
            raise UsageError(f"--bind: role {role!r} is bound twice")
        out[role] = obj
    return out


def _failed(result) -> list[str]:
    """Keys of the confirmed patterns that did not hold: on the execution, or on the best plan
    found when none passed the concept's check (then nothing was executed)."""
    if result.recognition is not None:
        return [p.key for p in result.recognition.failed]
    return [p.key for p in getattr(result, "failed", ())]


def _whole(setup, action):
    """The setup moves' trajectory followed by the action's: (pos, z, yaw, frame where the action starts)."""
    if setup is None:
        return action.pos, action.z, action.yaw, 0
    z = None if setup.z is None or action.z is None else np.concatenate([setup.z, action.z])
    yaw = None if setup.yaw is None or action.yaw is None else np.concatenate([setup.yaw, action.yaw])
    return np.concatenate([setup.pos, action.pos]), z, yaw, setup.n_frames


def perform_files(concept_path: str, scene_path: str, bind: Mapping[str, str], out_csv: str,
                  png: str | None = None, gif: str | None = None, seed: int = 0,
                  stdout: IO[str] = sys.stdout) -> int:
    """Plan, execute and check; write the trajectory (and pictures); print the result JSON.

    Returns 0 when the concept was performed and the execution is an instance of it,
    1 when it was executed but the execution does not match; bad input, and a scene in
    which no plan could be found (the result JSON is printed first), raise UsageError
    (exit 2)."""
    concept = load_concept(concept_path)
    try:
        scene = load_scene(scene_path)
    except SceneError as err:
        raise UsageError(str(err)) from None
    bind = dict(bind)
    dynamic = is_dynamic(concept)
    static = [r for r in concept.roles if r not in DYNAMIC_ROLES]
    known = set(static)
    for role, obj in bind.items():
        if role not in known:
            raise UsageError(f"--bind: the concept {concept.name!r} has no role {role!r}; "
                             f"its roles are {', '.join(static) or '(none: it binds the moved blocks dynamically)'}")
        if obj not in scene.ids:
            raise UsageError(f"--bind: {role}={obj}: {scene_path} has no object {obj!r}; it has {', '.join(scene.ids)}")
    missing = [r for r in static if r not in bind]
    if missing and not dynamic:
        raise UsageError(f"--bind: say which object plays the role {missing[0]!r} (e.g. --bind {missing[0]}=ID)")
    for path in (out_csv, png, gif):
        if path and not Path(path).resolve().parent.is_dir():
            raise UsageError(f"{path}: the directory does not exist")

    from agent.perform import perform
    from agent.trajectory_io import write_trajectory_csv
    from sim.world import World

    with World() as world:
        result = perform(concept, scene, bind, world, np.random.default_rng(seed))
        doc: dict[str, Any] = {
            "ok": result.ok,
            "message": result.message,
            "concept": concept.name,
            "planning_s": round(result.planning_s, 4),
            "n_steps": len(result.plan.steps) if result.plan else 0,
            "steps": list(result.plan.steps) if result.plan else [],
            "plan_reason": result.plan.reason if result.plan else None,
            "failed": _failed(result),
            "score": round(result.recognition.score, 4) if result.recognition else None,
            "trajectory": None,
        }
        order = getattr(result.plan, "order", None)
        if order:
            doc["order"] = list(order)
        doc["setup_steps"] = list(getattr(result, "setup_steps", ()) or ())
        ex = result.execution
        if ex is not None:
            setup = getattr(result, "setup", None)
            pos, z, yaw, start = _whole(setup, ex)
            # with each block's yaw: a rotated scene read back (showme render, learn, recognize) stays rotated
            write_trajectory_csv(out_csv, np.arange(pos.shape[0]), ex.objects, pos, z, yaw)
            duration = float(ex.t[-1] - ex.t[0]) if ex.n_frames else 0.0
            if setup is not None and setup.n_frames:
                duration += float(setup.t[-1] - setup.t[0])
            # the frames before action_start_frame are the setup moves ("First I put the red block
            # where it could begin"); the concept's check is on the frames from there on
            doc["trajectory"] = {"path": str(out_csv), "n_frames": int(pos.shape[0]),
                                 "action_start_frame": int(start), "duration_s": round(duration, 3)}
            if png:
                from sim.render import render_png

                # the action as the concept's check judged it, and the setup moves before it, dashed
                render_png(png, ex, setup=result.setup, title=f"{concept.name} ({'done' if result.ok else 'not done'})")
                doc["png"] = str(png)
            if gif:
                from sim.render import render_gif

                render_gif(gif, world, trajectory=ex)
                doc["gif"] = str(gif)
    stdout.write(json.dumps(doc) + "\n")
    if result.execution is None:
        # nothing was executed: the concept cannot be performed in this scene
        raise UsageError(f"{scene_path}: {result.message}")
    return 0 if result.ok else 1


def run(args) -> int:
    return perform_files(args.concept, args.scene, parse_bind(args.bind), args.out, args.png, args.gif, args.seed)
