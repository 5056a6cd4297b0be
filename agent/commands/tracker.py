"""`showme tracker`: publish pose frames on scene/poses from a camera with ArUco markers on the
blocks, a video or folder of images of them, a recording, or the simulator; and the camera
tracker's helpers: `blocks` (write a blocks file), `markers` (a printable sheet), `calibrate`
(the table), `intrinsics` (a chessboard calibration of the camera). See docs/tracker.md.
"""

from __future__ import annotations

import argparse
import json
import sys

from agent import cli

HELP = ("publish scene/poses from a camera with marked blocks (--camera, --video, --images), a recording "
        "(--replay) or the simulator (--from-sim); `showme tracker blocks|markers|calibrate|intrinsics` set the camera up")


def _add_images(parser: argparse.ArgumentParser, group: argparse._MutuallyExclusiveGroup) -> None:
    """--camera, --video, --images (in `group`) and what goes with them."""
    group.add_argument("--camera", metavar="INDEX|DEVICE", help="a V4L2 camera: 0 for /dev/video0, or a device path")
    group.add_argument("--video", metavar="FILE", help="a video file (anything FFmpeg reads), paced at its frame "
                                                      "rate (--speed)")
    group.add_argument("--images", metavar="DIR", help="a folder of images, in name order, at --fps")
    parser.add_argument("--fps", type=float, help="frames a second of --images (default 30), or asked of the camera")
    parser.add_argument("--width", type=int, help="image width to ask of the camera")
    parser.add_argument("--height", type=int, help="image height to ask of the camera")


def _add_layout(parser: argparse.ArgumentParser) -> None:
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--rectangle", metavar="WxD", help="four table markers centred on the corners of a W x D metre "
                                                          "rectangle around the table origin, e.g. 0.8x0.5")
    group.add_argument("--layout", metavar="FILE", help="a table layout: where each table marker lies (docs/tracker.md)")
    parser.add_argument("--marker-size", type=float, default=None, metavar="M",
                        help="edge of the table markers' black squares as printed, metres (default 0.08)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from agent.bus.config import add_zenoh_options

    src = parser.add_mutually_exclusive_group()
    src.add_argument("--replay", metavar="FILE", help="a recording: CSV frame,object,x,y[,z][,yaw], the real-demo CSV, or a JSON demo")
    src.add_argument("--from-sim", action="store_true", help="republish the simulator's poses (with --noise)")
    _add_images(parser, src)
    parser.add_argument("--calibration", metavar="FILE", help="the table calibration (`showme tracker calibrate`)")
    parser.add_argument("--blocks", metavar="FILE", help="marker id -> block (`showme tracker blocks`)")
    parser.add_argument("--picture", metavar="FILE.png", help="rewrite this picture about once a second with the last "
                                                              "frame and what was found in it")
    parser.add_argument("--select", metavar="ACTION:SESSION:DEMO", help="one demonstration of the real-demo CSV, e.g. SlideAround:Session1:0")
    parser.add_argument("--ids", metavar="ROLE=ID,...", help="object ids for the real demo's blocks, e.g. theme=red,landmark=green")
    parser.add_argument("--speed", type=float, default=1.0, help="replay speed factor of a recording or video (default 1.0)")
    parser.add_argument("--loop", action="store_true", help="replay the recording over and over")
    parser.add_argument("--noise", type=float, default=0.0, metavar="SIGMA_M", help="Gaussian noise on x, y in metres (default 0)")
    parser.add_argument("--seed", type=cli.seed, default=0, help="noise seed (default 0)")
    parser.add_argument("--sim-root", metavar="ROOT", help="key root of the simulator for --from-sim (default: --key-root)")
    parser.add_argument("--instance", help="instance id in alive/tracker/<instance>")
    add_zenoh_options(parser)

    sub = parser.add_subparsers(dest="tool", metavar="[TOOL]")
    p = sub.add_parser("blocks", help="write a blocks file: marker 0 on the first block named, 1 on the next...",
                       description="Write a blocks file (docs/tracker.md): marker 0 on the first block, 1 on the next...")
    p.add_argument("names", nargs="+", metavar="BLOCK", help="a colour name (red), or id:colour (cup:blue)")
    p.add_argument("--size", type=float, default=0.05, help="block edge, metres (default 0.05)")
    p.add_argument("--marker-size", type=float, default=None, help="marker edge, metres (default 0.8 of the block)")
    p.add_argument("--dictionary", default="4x4_50", help="ArUco dictionary (default 4x4_50)")
    p.add_argument("--out", required=True, metavar="blocks.json")

    p = sub.add_parser("markers", help="write a printable sheet (PDF or PNG) of the block and table markers",
                       description="Write the markers to print, at their true size: each block's top face and "
                                   "the table markers (with --rectangle or --layout).")
    p.add_argument("--blocks", metavar="FILE", help="the blocks file")
    _add_layout(p)
    p.add_argument("--dpi", type=int, default=300, help="resolution of the sheet (default 300)")
    p.add_argument("--out", required=True, metavar="sheet.pdf|sheet.png")

    p = sub.add_parser("calibrate", help="find the table in the camera's picture from the table markers; print "
                                         "how good it is in mm and save it",
                       description="Calibrate the camera to the table: the table markers must lie at the spots "
                                   "--rectangle or --layout says, all in the picture.")
    _add_images(p, p.add_mutually_exclusive_group(required=True))
    _add_layout(p)
    p.add_argument("--intrinsics", metavar="FILE", help="the camera's intrinsics (`showme tracker intrinsics`); "
                                                        "default: estimated from the table markers")
    p.add_argument("--frames", type=int, default=10, help="frames to use, each corner the median over them (default 10)")
    p.add_argument("--picture", metavar="FILE.png", help="also write the first frame with the markers found and the "
                                                         "table's grid, to check by eye")
    p.add_argument("--out", required=True, metavar="table.json")

    p = sub.add_parser("intrinsics", help="calibrate the camera's lens from pictures of a printed chessboard",
                       description="Camera intrinsics (focal length, lens distortion) from a folder of pictures of a "
                                   "chessboard held at different angles (OpenCV's calibrateCamera).")
    p.add_argument("--images", required=True, metavar="DIR", help="the pictures")
    p.add_argument("--chessboard", default="9x6", metavar="CxR", help="inner corners, columns x rows (default 9x6)")
    p.add_argument("--square", type=float, default=0.025, metavar="M", help="square edge, metres (default 0.025)")
    p.add_argument("--out", required=True, metavar="camera.json")


def _pair(text: str, what: str, cast=float):
    from agent.cli import UsageError

    a, sep, b = str(text).lower().partition("x")
    try:
        if not sep:
            raise ValueError
        out = (cast(a), cast(b))
    except ValueError:
        raise UsageError(f"{what} takes AxB, e.g. {'0.8x0.5' if cast is float else '9x6'}, got {text!r}") from None
    if not all(v > 0 for v in out):
        raise UsageError(f"{what} must be positive, got {text!r}")
    return out


def _layout(args: argparse.Namespace, *, required: bool):
    from agent.cli import UsageError
    from sim.markers import TABLE_MARKER_SIZE, TableMarkers

    if args.layout:
        if args.marker_size is not None:
            raise UsageError("--marker-size goes with --rectangle; a layout file gives each marker's size")
        return TableMarkers.load(args.layout)
    if args.rectangle:
        w, d = _pair(args.rectangle, "--rectangle")
        return TableMarkers.rectangle(w, d, size=args.marker_size or TABLE_MARKER_SIZE)
    if required:
        raise UsageError("say where the table markers lie: --rectangle WxD or --layout FILE")
    return None


def run(args: argparse.Namespace) -> int:
    from agent.cli import UsageError
    from sim.calibration import CalibrationError
    from sim.markers import MarkerError
    from sim.tracker import TrackerError

    try:
        if args.tool == "blocks":
            return _blocks(args)
        if args.tool == "markers":
            return _markers(args)
        if args.tool == "calibrate":
            return _calibrate(args)
        if args.tool == "intrinsics":
            return _intrinsics(args)
        return _publish(args)
    except (CalibrationError, MarkerError, TrackerError) as err:
        raise UsageError(str(err)) from None


def _publish(args: argparse.Namespace) -> int:
    from agent.bus.config import ConfigError, config_from_args
    from agent.bus.keys import BadId, Keys, check_id
    from agent.cli import UsageError
    from sim.tracker import load_recording, parse_ids, run_tracker

    camera_like = args.camera is not None or args.video is not None or args.images is not None
    if not (camera_like or args.replay or args.from_sim):
        raise UsageError("say what to track: --camera, --video or --images (with --calibration and --blocks), "
                         "--replay FILE or --from-sim; or a tool: blocks, markers, calibrate, intrinsics")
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
        camera_only = [name for name, v in (("--calibration", args.calibration), ("--blocks", args.blocks),
                                            ("--picture", args.picture), ("--fps", args.fps), ("--width", args.width),
                                            ("--height", args.height)) if v is not None]
        if camera_only and not camera_like:
            raise UsageError(f"{', '.join(camera_only)} go with --camera, --video or --images")
        if camera_like and (args.select or args.ids or args.loop or args.noise or args.sim_root):
            raise UsageError("--select, --ids, --loop, --noise and --sim-root apply to --replay and --from-sim")
        ids = parse_ids(args.ids)
        if args.replay:
            load_recording(args.replay, select=args.select, ids=ids)  # check before opening a session
        config = config_from_args(args)
    except (BadId, ConfigError) as err:
        raise UsageError(str(err)) from None
    source = _camera_source(args) if camera_like else None
    n = run_tracker(config, keys, replay=args.replay, select=args.select, ids=ids, speed=args.speed,
                    sigma_m=args.noise, seed=args.seed, loop=args.loop, from_sim=args.from_sim,
                    sim_keys=sim_keys, instance=args.instance, source=source)
    if source is not None:
        stats = source.tracker.stats()
        print(f"showme tracker: {stats['frames']} frames, {stats['hidden']} block-frames not observed (held), "
              f"{stats['unconfirmed']} detections not believed, {source.reader.n_dropped} camera frames dropped",
              file=sys.stderr, flush=True)
    print(n)
    return 0


def _camera_source(args: argparse.Namespace):
    from agent.cli import UsageError
    from sim.calibration import TableCalibration
    from sim.camera import ArucoSource, open_reader
    from sim.markers import BlockMarkers

    missing = [name for name, v in (("--calibration", args.calibration), ("--blocks", args.blocks)) if v is None]
    if missing:
        raise UsageError(f"a camera needs {' and '.join(missing)}: `showme tracker calibrate` and "
                         f"`showme tracker blocks` make them (docs/tracker.md)")
    blocks = BlockMarkers.load(args.blocks)
    calibration = TableCalibration.load(args.calibration)
    if calibration.layout.dictionary != blocks.dictionary:
        raise UsageError(f"the blocks use the {blocks.dictionary} dictionary and the table markers "
                         f"{calibration.layout.dictionary}: use one dictionary for both")
    clash = sorted(set(blocks.by_marker) & set(calibration.layout.by_marker))
    if clash:
        raise UsageError(f"marker(s) {', '.join(map(str, clash))} are both on a block and on the table")
    reader = open_reader(camera=args.camera, video=args.video, images=args.images, fps=args.fps, width=args.width,
                         height=args.height)
    return ArucoSource(reader, blocks, calibration, picture=args.picture)


def _blocks(args: argparse.Namespace) -> int:
    from sim.markers import BlockMarkers

    blocks = BlockMarkers.of(args.names, size=args.size, marker_size=args.marker_size, dictionary=args.dictionary)
    blocks.save(args.out)
    for b in blocks.blocks:
        print(f"marker {b.marker}: {b.id} ({b.colour}), {b.size * 1000:.0f} mm block, {b.marker_size * 1000:.0f} mm marker")
    return 0


def _markers(args: argparse.Namespace) -> int:
    from agent.cli import UsageError
    from sim.markers import BlockMarkers, marker_sheet, save_sheet, sheet_items

    blocks = BlockMarkers.load(args.blocks) if args.blocks else None
    table = _layout(args, required=False)
    if blocks is None and table is None:
        raise UsageError("give --blocks FILE, the table markers (--rectangle or --layout), or both")
    if blocks is not None and table is not None:
        clash = sorted(set(blocks.by_marker) & set(table.by_marker))
        if clash:
            raise UsageError(f"marker(s) {', '.join(map(str, clash))} are both on a block and on the table")
    if not 72 <= args.dpi <= 1200:
        raise UsageError(f"--dpi must be between 72 and 1200, got {args.dpi}")
    pages = marker_sheet(sheet_items(blocks, table), dpi=args.dpi)
    for path in save_sheet(pages, args.out, dpi=args.dpi):
        print(path)
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from sim.calibration import Intrinsics
    from sim.camera import annotate, calibrate_from, open_reader, write_picture

    layout = _layout(args, required=True)
    intrinsics = Intrinsics.load(args.intrinsics) if args.intrinsics else None
    with open_reader(camera=args.camera, video=args.video, images=args.images, fps=args.fps, width=args.width,
                     height=args.height) as reader:
        calibration, frame, detections = calibrate_from(reader, layout, n_frames=args.frames, intrinsics=intrinsics)
    calibration.save(args.out)
    if args.picture:
        write_picture(args.picture, annotate(frame.image, detections, None, calibration))
    q = calibration.quality
    c = calibration.camera_position
    print(f"{q.summary()}\n"
          f"camera at x {c[0]:+.3f} m, y {c[1]:+.3f} m, {c[2]:.3f} m above the table, {calibration.tilt_deg:.0f} degrees "
          f"from straight down; field of view {calibration.intrinsics.fov_deg:.0f} degrees "
          f"({calibration.intrinsics.source})\n"
          f"saved {args.out}")
    print(json.dumps({"calibration": str(args.out), **q.to_json()}))
    return 0


def _intrinsics(args: argparse.Namespace) -> int:
    import cv2

    from agent.cli import UsageError
    from sim.calibration import chessboard_intrinsics
    from sim.camera import ImageFolderReader

    pattern = _pair(args.chessboard, "--chessboard", int)
    if not args.square > 0:
        raise UsageError(f"--square must be > 0, got {args.square}")
    reader = ImageFolderReader(args.images)
    images = [cv2.cvtColor(f.image, cv2.COLOR_BGR2GRAY) for f in reader]
    found = chessboard_intrinsics(images, pattern, args.square)
    found.save(args.out)
    print(f"{len(images)} pictures; reprojection error {found.rms_px:.2f} px; horizontal field of view "
          f"{found.fov_deg:.1f} degrees; saved {args.out}")
    return 0
