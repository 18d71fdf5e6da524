"""`rnrnav poses SESSION --method orb|colmap --out POSED.mcap`."""

from __future__ import annotations

import argparse
from pathlib import Path

from rnrnav.output import print_result


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("poses", help="recover camera poses of a session (ORB RGB-D odometry, pycolmap refinement)")
    p.add_argument("session", type=Path)
    p.add_argument("--method", choices=("orb", "colmap"), default="orb")
    p.add_argument("--out", type=Path, required=True, help="the new session with /poses/<method> (input untouched)")
    p.add_argument("--tum", type=Path, help="TUM trajectory to write (default: OUT with .tum)")
    p.add_argument("--no-odometry", action="store_true", help="do not use wheel odometry as the motion prior")
    p.add_argument("--rrd", type=Path, help="log the recovered trajectory, keyframes and ground truth to this .rrd")
    p.add_argument("--force", action="store_true")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from recorders.poses.recovery import PoseRecoveryConfig, recover_poses

    r = recover_poses(PoseRecoveryConfig(args.session, args.out, args.method, args.tum, not args.no_odometry,
                                         overwrite=args.force, rrd=args.rrd))
    print_result(args.json, r.to_dict(), lambda: f"{r.method}: tracked {r.tracked} of {r.frames} frames ({len(r.lost)} "
                 f"lost), {r.keyframes} keyframes, {r.loops} loop closures, {r.fps:.1f} frames/s; wrote {r.out} and {r.tum}")
    return 0
