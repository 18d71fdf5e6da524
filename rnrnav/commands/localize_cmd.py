"""`rnrnav localize SESSION --map MAP [--method M] --out RUN/` and `rnrnav localize-table SESSION... --out DIR`."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from rnrnav.arguments import (add_batch_arguments, add_rerun_arguments, batch_config, check_connect,
                              serve_if_asked)
from rnrnav.output import print_result
from workbench.localization.precision import PRECISIONS


def register(sub: argparse._SubParsersAction) -> None:
    from workbench.localization.method_names import DEFAULT_ODOM_NOISE, METHODS, RECOVERIES  # light: no torch at parse time
    from workbench.localization.query_history import HistoryConfig  # numpy only

    p = sub.add_parser("localize", help="replay a session against a map and score a localization method",
                       description="Replay a recorded session against a map: per frame a pose estimate (x, y, heading "
                       "in the map's gravity-aligned world), scored against the session's pose source. Writes "
                       "RUN/metrics.json, trajectory.tum, errors.csv and localize.rrd.")
    p.add_argument("session", type=Path)
    p.add_argument("--map", type=Path, required=True, help="map (.rnrmap) from `rnrnav build-map`")
    p.add_argument("--method", default="rnrmap++-pf", choices=METHODS,
                   help="rnrmap++-pf is RNR-Nav; odometry is dead reckoning from the start (the baseline)")
    p.add_argument("--out", type=Path, required=True, help="run directory")
    p.add_argument("--every", type=int, default=1, help="localize every n-th frame")
    p.add_argument("--max-frames", type=int, help="stop after this many frames")
    p.add_argument("--localizer", type=Path, help="localizer checkpoint (default: the shipped one of the map's encoder)")
    p.add_argument("--encoder", type=Path, help="encoder checkpoint the map was built with (default: the shipped one)")
    p.add_argument("--odom-noise", type=float, default=DEFAULT_ODOM_NOISE,
                   help="without /odom: ground-truth increments with this relative noise (std per increment: "
                   "share of the translation in x, y; of the rotation + 0.1 rad per metre in yaw)")
    p.add_argument("--start", type=float, nargs=3, metavar=("X", "Y", "YAW"),
                   help="start pose in the map's world (m, m, rad); default: global search for the filters, "
                   "the true first pose for odometry and optim")
    p.add_argument("--start-from-truth", action="store_true",
                   help="start the filters at the true first pose, where odometry alone starts (tracking, not a "
                   "global search)")
    p.add_argument("--kidnap-at", type=float, metavar="T", help="teleport the robot once, T seconds into the run")
    p.add_argument("--recovery", choices=RECOVERIES, default="inject",
                   help="the filters, when another place matches much better: inject particles there after 3 "
                   "frames, or test a rival cloud there over frames (better in the corridor, worse on held-out apartments and hallways)")
    p.add_argument("--depth-weight", type=float, default=0.0, metavar="W",
                   help="the filters also weigh each particle by the depth image's likelihood on the map's "
                   "occupancy, to the power W x points (beside the paper; 0: the heatmap alone)")
    h = HistoryConfig()
    p.add_argument("--query-frames", type=int, default=h.frames, metavar="N",
                   help=f"the filters' query map holds this frame and up to N - 1 kept before it (each {h.spacing_m:g} m "
                   f"or {math.degrees(h.spacing_yaw):g} deg from the last), placed by the odometry (1: the paper's single frame)")
    p.add_argument("--query-precision", choices=PRECISIONS, default="auto",
                   help="float format of the query's networks (F_q, the encoder on the frame): auto is bfloat16 where the CPU "
                   "multiplies it natively (half the cost of F_q, logits within a few hundredths), float32 elsewhere")
    p.add_argument("--angles", type=int, help="R, discrete headings (default: the localizer's, 36)")
    p.add_argument("--pose-source", default="auto", help="what the estimate is scored against")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-rrd", action="store_true", help="do not write localize.rrd")
    add_rerun_arguments(p, "write the replay's recording here instead of RUN/localize.rrd")
    p.add_argument("--force", action="store_true", help="overwrite an earlier run in --out")
    p.add_argument("--json", action="store_true", help="print metrics.json")
    p.set_defaults(run=run)

    t = sub.add_parser("localize-table", help="every method on every session: the Table II analog",
                       description="Run every localization method on every session and write the Markdown analog of "
                       "Table II (paper's figures beside ours) and localize_table.json. Protocol 'paper': the map "
                       "from a uniform 10 % of each session's frames, every --every-th frame localized; protocol "
                       "'robot': SESSION=SURVEY:ROUTE pairs, the map from the survey, the route localized with its /odom.")
    t.add_argument("sessions", nargs="+", help="sessions (protocol paper) or SURVEY:ROUTE pairs (protocol robot)")
    t.add_argument("--protocol", choices=("paper", "robot"), default="paper")
    t.add_argument("--out", type=Path, required=True)
    t.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    t.add_argument("--every", type=int, default=1, help="localize every n-th frame")
    t.add_argument("--render-every", type=int, default=5,
                   help="locnerf and optim (renderer in the loop) localize every n-th of those frames")
    t.add_argument("--max-frames", type=int, help="at most this many frames per session")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--kidnap-at", type=float, metavar="T", help="also run rnrmap++-pf kidnapped T seconds in")
    t.add_argument("--tracking", action="store_true",
                   help="also run the filters from the true first pose (where odometry alone starts) as rows of their own")
    t.add_argument("--query-precision", choices=PRECISIONS, default="auto",
                   help="the query's float format in every run, as `localize --query-precision`")
    t.add_argument("--force", action="store_true", help="redo runs that already have metrics.json")
    add_batch_arguments(t)
    t.add_argument("--json", action="store_true")
    t.set_defaults(run=run_table)


def run(args: argparse.Namespace) -> int:
    from workbench.localization.replay import LocalizeConfig, localize

    m = localize(LocalizeConfig(args.session, args.map, args.out, args.method, args.every, args.localizer, args.encoder,
                                args.odom_noise, args.seed, tuple(args.start) if args.start else None, args.kidnap_at,
                                args.angles, args.max_frames, args.pose_source, not args.no_rrd, args.force,
                                progress=not args.json, rrd_path=args.rrd, connect=check_connect(args.connect),
                                start_from_truth=args.start_from_truth, recovery=args.recovery,
                                depth_weight=args.depth_weight, query_frames=args.query_frames,
                                query_precision=args.query_precision))

    for warning in m.get("warnings", []):
        print(f"rnrnav: warning: {warning}", file=sys.stderr)

    def text() -> str:
        line = (f"{m['method']} on {Path(m['session']).name}: {m['frames']} frames, position error {m['e_dist_m']:.3f} m, "
                f"heading error {m['e_ori_deg']:.1f} deg, robustness rate {100 * m['rr']:.1f} %, step "
                f"{m['step_ms_median']:.1f} ms median: {args.out}/metrics.json")
        if "kidnap" in m:
            k = m["kidnap"]
            line += (f"\nkidnapped at frame {k['at_frame']} ({k['distance_m']} m): "
                     + (f"recovered after {k['frames_to_recover']} frames" if k["frames_to_recover"] is not None
                        else "not recovered"))
        return line

    print_result(args.json, m, text)
    serve_if_asked(args, None if args.no_rrd else (args.rrd or args.out / "localize.rrd"))
    return 0


def run_table(args: argparse.Namespace) -> int:
    from analyses.localize_table import TableConfig, localize_table

    result = localize_table(TableConfig(tuple(args.sessions), args.out, args.protocol, tuple(args.methods), args.every,
                                        args.render_every, args.max_frames, args.seed, args.force, args.kidnap_at,
                                        progress=not args.json, batch=batch_config(args), tracking=args.tracking,
                                        query_precision=args.query_precision))
    print_result(args.json, result, lambda: f"wrote {result['markdown']} ({len(result['runs'])} runs)")
    for failure in result["failed"]:  # the table lists them too; the other sessions finished
        print(f"rnrnav localize-table: failed: {failure}", file=sys.stderr)
    return 2 if result["failed"] else 0
