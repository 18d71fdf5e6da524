"""`rnrnav merge S.mcap --odom BAG [--topic T] [--clock-offset SEC] [--mount ... | --mount-from BAG] --out merged.mcap`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rnrnav.output import print_result


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("merge", help="add the robot's wheel odometry (a ROS 1/2 bag or MCAP) to a session as /odom",
                       description="Copy a session with the robot's wheel odometry as /odom (source_kind: merged). "
                                   "A session without a camera mount (handheld data) needs --mount or --mount-from.",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("session", type=Path, help="the session (.mcap); it is never modified")
    p.add_argument("--odom", type=Path, required=True, help="bag with nav_msgs/Odometry")
    p.add_argument("--topic", help="odometry topic (default: auto-detect)")
    p.add_argument("--clock-offset", type=float, default=0.0, metavar="SEC",
                   help="seconds added to the odometry stamps (the error on a non-overlapping bag names the value)")
    p.add_argument("--mount", type=float, nargs=7, metavar=("X", "Y", "Z", "QX", "QY", "QZ", "QW"),
                   help="camera mount base_link -> camera_color_optical_frame (metres, quaternion); "
                        "replaces the session's /tf_static")
    p.add_argument("--mount-from", type=Path, metavar="BAG",
                   help="read the camera mount from this bag's TF or session's /tf_static")
    p.add_argument("--robot", default="jackal", help="the robot named in the header when the session was handheld")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--force", action="store_true", help="overwrite --out")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from recorders.merge import MergeConfig, merge_odometry

    r = merge_odometry(MergeConfig(args.session, args.odom, args.out, args.topic, args.clock_offset, args.force,
                                   tuple(args.mount) if args.mount else None, args.mount_from, args.robot))
    print_result(args.json, r.to_dict(), lambda: f"wrote {r.out}: {r.odometry_messages} odometry messages, clock "
                 f"offset {r.clock_offset_s:.3f} s, {r.overlap_s:.1f} s overlap with the session, camera mount "
                 f"from {r.mount}")
    if r.replaced_odometry:
        print(f"rnrnav: warning: {args.session}: its own {r.replaced_odometry} /odom messages were replaced by the "
              f"bag's (the input session is unchanged)", file=sys.stderr)
    return 0
