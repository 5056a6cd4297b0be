"""`showme sim`: run the pybullet simulator as a zenoh peer (sim/reset, sim/state, sim/execute, scene/poses)."""

from __future__ import annotations

import argparse
import json

HELP = "run the simulator peer (pybullet) on zenoh"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from agent.bus.config import add_zenoh_options

    parser.add_argument("--gui", action="store_true",
                        help="open the pybullet GUI window (needs a display): physics runs in real time and a "
                             "block dragged with the left mouse button is published on scene/poses")
    parser.add_argument("--scene", metavar="FILE", help="scene JSON to start with (docs/scene.md; default: red and green blocks)")
    parser.add_argument("--instance", help="instance id in alive/sim/<instance> (default: <host>-<pid>)")
    add_zenoh_options(parser)


def run(args: argparse.Namespace) -> int:
    from agent.bus.config import ConfigError, config_from_args
    from agent.bus.keys import BadId, Keys, check_id
    from agent.cli import UsageError
    from sim.peer import DEFAULT_SCENE, run_sim
    from sim.scene import SceneError, load_scene

    try:
        keys = Keys(args.key_root)
        if args.instance is not None:
            check_id(args.instance, "--instance")
        config = config_from_args(args)
    except (BadId, ConfigError) as err:
        raise UsageError(str(err)) from None
    scene = DEFAULT_SCENE
    if args.scene:
        try:
            scene = load_scene(args.scene).to_json()
        except SceneError as err:
            raise UsageError(str(err)) from None
    if args.gui:
        import os

        from sim.world import c_stdout_to_stderr

        if not os.environ.get("DISPLAY"):
            # pybullet would print "cannot connect to X server" and end the process with status 1.
            raise UsageError("--gui needs an X display and DISPLAY is not set "
                             "(on a machine without a screen: xvfb-run -s '-screen 0 1280x1024x24' showme sim --gui)")

        c_stdout_to_stderr()  # the GUI's chatter must not mix with the ready line
        # sim.world.World sets this for Mesa too, on the peer's worker thread; set here, before
        # zenoh's threads start, it is not written into the environment under a running thread.
        os.environ.setdefault("LP_NUM_THREADS", "1")

    def ready(peer) -> None:
        line = {"ready": peer.node.source, "keys": keys.prefix}
        if peer.gui_camera is not None:  # where the table is in the window (sim.world.GuiCamera.from_json)
            line["gui_camera"] = peer.gui_camera.to_json()
        print(json.dumps(line), flush=True)

    return run_sim(config, keys, gui=args.gui, scene=scene, instance=args.instance, ready=ready)
