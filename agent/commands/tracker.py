"""`showme tracker`: publish pose frames on scene/poses from a recording or the simulator."""

from __future__ import annotations

import argparse

HELP = "publish scene/poses from a recording (--replay) or the simulator (--from-sim)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from agent.bus.config import add_zenoh_options

    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--replay", metavar="FILE", help="a recording: CSV frame,object,x,y[,z], the real-demo CSV, or a JSON demo")
    src.add_argument("--from-sim", action="store_true", help="republish the simulator's poses (with --noise)")
    parser.add_argument("--select", metavar="ACTION:SESSION:DEMO", help="one demonstration of the real-demo CSV, e.g. SlideAround:Session1:0")
    parser.add_argument("--ids", metavar="ROLE=ID,...", help="object ids for the real demo's blocks, e.g. theme=red,landmark=green")
    parser.add_argument("--speed", type=float, default=1.0, help="replay speed factor (default 1.0)")
    parser.add_argument("--loop", action="store_true", help="replay the recording over and over")
    parser.add_argument("--noise", type=float, default=0.0, metavar="SIGMA_M", help="Gaussian noise on x, y in metres (default 0)")
    parser.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    parser.add_argument("--sim-root", metavar="ROOT", help="key root of the simulator for --from-sim (default: --key-root)")
    parser.add_argument("--instance", help="instance id in alive/tracker/<instance>")
    add_zenoh_options(parser)


def run(args: argparse.Namespace) -> int:
    from agent.bus.config import ConfigError, config_from_args
    from agent.bus.keys import BadId, Keys, check_id
    from agent.cli import UsageError
    from sim.tracker import TrackerError, load_recording, parse_ids, run_tracker

    try:
        keys = Keys(args.key_root)
        sim_keys = Keys(args.sim_root) if args.sim_root else keys
        if args.instance is not None:
            check_id(args.instance, "--instance")
        if not args.speed > 0:
            raise UsageError(f"--speed must be > 0, got {args.speed}")
        if args.noise < 0:
            raise UsageError(f"--noise must be >= 0, got {args.noise}")
        if args.from_sim and (args.select or args.ids or args.loop):
            raise UsageError("--select, --ids and --loop apply to --replay only")
        ids = parse_ids(args.ids)
        if args.replay:
            load_recording(args.replay, select=args.select, ids=ids)  # check before opening a session
        config = config_from_args(args)
    except (BadId, ConfigError, TrackerError) as err:
        raise UsageError(str(err)) from None
    n = run_tracker(config, keys, replay=args.replay, select=args.select, ids=ids, speed=args.speed,
                    sigma_m=args.noise, seed=args.seed, loop=args.loop, from_sim=args.from_sim,
                    sim_keys=sim_keys, instance=args.instance)
    print(n)
    return 0
