"""`rnrnav poses SESSION --method orb|colmap --out POSED.mcap`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rnrnav.arguments import add_rerun_arguments, check_connect, serve_if_asked
from rnrnav.output import print_result


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("poses", help="recover camera poses of a session (ORB RGB-D odometry, pycolmap refinement)",
                       description="Recover camera poses of a session into a new session with /poses/<method> and a "
                                   "TUM file. Wheel odometry is the motion prior unless it disagrees with the visual "
                                   "motion (then it is dropped, with a warning); when it is used, wheels, vision and "
                                   "the floor are fused in a factor graph (GTSAM) so that every frame is posed.",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("session", type=Path, help="the session (.mcap); it is never modified")
    p.add_argument("--method", choices=("orb", "colmap"), default="orb", help="orb, or orb refined with pycolmap")
    p.add_argument("--out", type=Path, required=True, help="the new session with /poses/<method> (input untouched)")
    p.add_argument("--tum", type=Path, help="TUM trajectory to write (default: OUT with .tum)")
    p.add_argument("--no-odometry", action="store_true", help="do not use wheel odometry (neither as the motion prior "
                   "nor in the factor graph)")
    p.add_argument("--no-fusion", action="store_true", help="odometry as the motion prior only: no factor graph, "
                   "frames vision cannot track get no pose")
    p.add_argument("--no-dense", action="store_true", help="ORB alone as the visual front end: no dense RGB-D "
                   "alignment beside it (faster; plain walls and floors then rest on the wheels)")
    add_rerun_arguments(p, "log the recovered trajectory (aligned to the ground truth), keyframes and ground truth "
                        "to this .rrd")
    p.add_argument("--force", action="store_true", help="overwrite --out")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from recorders.poses.recovery import PoseRecoveryConfig, recover_poses

    rrd = args.rrd or (args.out.with_suffix(".rrd") if args.serve or args.connect else None)
    r = recover_poses(PoseRecoveryConfig(args.session, args.out, args.method, args.tum, not args.no_odometry,
                                         fuse=not args.no_fusion, dense=not args.no_dense, overwrite=args.force, rrd=rrd,
                                         progress=not args.json, connect=check_connect(args.connect)))
    posed = r.posed if r.posed is not None else r.tracked
    print_result(args.json, r.to_dict(), lambda: f"{r.method}: posed {posed} of {r.frames} frames ({r.tracked} tracked "
                 f"by vision, {posed - r.tracked} by the wheels alone, {len(r.lost)} without a pose), {r.keyframes} keyframes, {r.loops} loop closures, {r.fps:.1f} frames/s, odometry prior "
                 f"{r.odometry_prior}; wrote {r.out} and {r.tum}")
    for warning in r.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    serve_if_asked(args, rrd)
    return 0
