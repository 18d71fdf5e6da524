"""`rnrnav merge S.mcap --odom BAG [--topic T] [--clock-offset SEC] --out merged.mcap`."""

from __future__ import annotations

import argparse
from pathlib import Path

from rnrnav.output import print_result


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("merge", help="add the robot's wheel odometry (a ROS 1/2 bag or MCAP) to a session as /odom")
    p.add_argument("session", type=Path)
    p.add_argument("--odom", type=Path, required=True, help="bag with nav_msgs/Odometry")
    p.add_argument("--topic", help="odometry topic (default: auto-detect)")
    p.add_argument("--clock-offset", type=float, default=0.0, help="seconds added to the odometry stamps")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--force", action="store_true")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from recorders.merge import MergeConfig, merge_odometry

    r = merge_odometry(MergeConfig(args.session, args.odom, args.out, args.topic, args.clock_offset, args.force))
    print_result(args.json, r.to_dict(), lambda: f"wrote {r.out}: {r.odometry_messages} odometry messages, clock "
                 f"offset {r.clock_offset_s:.3f} s, {r.overlap_s:.1f} s overlap with the session")
    return 0
