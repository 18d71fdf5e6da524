"""`rnrnav sim record --world lab --route survey --out a.mcap`."""

from __future__ import annotations

import argparse
from pathlib import Path

from recorders.sim.route_names import ROUTES
from rnrnav.arguments import positive_number
from rnrnav.commands.record_cmd import _resolution
from rnrnav.output import print_result


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="the simulated Jackal with a Kinect v1 (record sessions with ground truth)",
                       description="Simulated Jackal + Kinect v1 in indoor worlds.")
    kinds = p.add_subparsers(dest="sim_command", required=True, metavar="COMMAND")
    r = kinds.add_parser("record", help="drive a route and record a session like the real robot")
    r.add_argument("--world", default="lab", help="lab, corridor, apartment:SEED or hallway:SEED (training data)")
    r.add_argument("--route", default="survey", choices=ROUTES)
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--seconds", type=positive_number("a number of simulated seconds"), default=60.0, help="simulated seconds")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--resolution", type=_resolution, default=(640, 480), help="WIDTHxHEIGHT (default 640x480)")
    r.add_argument("--color-format", choices=("jpeg", "png"), default="jpeg")
    r.add_argument("--camera-height", type=float, default=None,
                   help="camera height in metres (default: the Jackal's mast, 0.5 m; training data also uses 1.2-1.6)")
    r.add_argument("--camera-pitch", type=float, default=None, help="camera pitch in degrees, negative looks down (default -3)")
    r.add_argument("--force", action="store_true")
    r.add_argument("--json", action="store_true")
    r.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from recorders.sim.source import SimConfig, record_simulation

    w, h = args.resolution
    config = SimConfig(args.world, args.route, args.seconds, args.seed, w, h, args.camera_height, args.camera_pitch)
    from recorders.live import ProgressLine

    progress = ProgressLine()
    try:
        result = record_simulation(config, args.out, args.force, args.color_format,
                                   None if args.json else progress)
    finally:
        progress.done()
    print_result(args.json, result.to_dict(), lambda: (
        f"wrote {result.path}: {result.counts.get('/camera/color/image_raw/compressed', 0)} frames, "
        f"{result.counts.get('/odom', 0)} odometry, {result.bytes_written / 1e6:.1f} MB in {result.wall_time_s:.1f} s"))
    return 0
