"""`rnrnav navigate --world lab|corridor --method M --out RUN/` and `rnrnav navigate-table RUN... --out T.md`."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from rnrnav.arguments import add_rerun_arguments, check_connect, serve_if_asked
from rnrnav.output import print_result
from workbench.localization.precision import PRECISIONS


def register(sub: argparse._SubParsersAction) -> None:
    from workbench.localization.query_history import HistoryConfig  # numpy only
    from workbench.navigation.method_names import NAV_METHODS  # light: no torch at parse time

    p = sub.add_parser("navigate", help="image-goal navigation episodes in a simulated world (Table III protocol)",
                       description="Record a survey of the world (or take --survey), build the map and its planning "
                       "grid, then run one episode per ordered pair of the world's landmarks: start at one, the goal "
                       "image taken at the other, driven in closed loop with the paper's discrete actions. Writes "
                       "RUN/metrics.json, episodes.csv, episodes/NN.mcap and NN.png, navigate.rrd.")
    p.add_argument("--world", required=True, help="lab or corridor (or any world with landmarks)")
    p.add_argument("--method", default="rnrnav", choices=NAV_METHODS,
                   help="rnrnav: RNR-Map++ localizer + particle filter; rnrmap-optim: RNR-Map's localizer and "
                   "render-and-optimise refinement; odometry: dead reckoning from the true start (the baseline)")
    p.add_argument("--pairs", default="all", help="'all' ordered landmark pairs, or I-J,I-J,... (landmark indices)")
    p.add_argument("--out", type=Path, required=True, help="run directory")
    p.add_argument("--survey", type=Path, help="survey session of this world (default: record RUN/survey.mcap)")
    p.add_argument("--pose-source", default="ground_truth",
                   help="the survey's poses the map is built with (ground_truth, as the paper's ORB-SLAM3 poses)")
    p.add_argument("--max-steps", type=int, default=500, help="give up after this many actions")
    p.add_argument("--min-goal-score", type=float, default=0.0,
                   help="a goal image whose best heatmap logit stays below this is not localized (episode failed)")
    p.add_argument("--oracle-goal", action="store_true",
                   help="ablation, not the protocol: drive to the goal's true pose (the goal image is still localized "
                   "and its error reported), to tell goal localization apart from tracking and planning")
    p.add_argument("--goal-check", choices=("none", "depth", "confirm", "views"), default="none",
                   help="beside the paper's protocol: depth re-ranks the heatmap's best placements of the goal image "
                   "by how its depth fits the map's occupancy; confirm drives to the heatmap's best places in turn "
                   "and stops only where the robot's view matches the goal image; views looks the goal image up "
                   "among the map's keyframes (ORB + homography, PnP on the keyframe's depth), the heatmap's best "
                   "where none matches (none: the best cell and heading of H, as the paper)")
    p.add_argument("--depth-weight", type=float, default=0.0, metavar="W",
                   help="beside the paper: rnrnav's filter also weighs each particle by the depth image's likelihood "
                   "on the map's occupancy (as `localize --depth-weight`; 0: the heatmap alone)")
    h = HistoryConfig()
    p.add_argument("--query-frames", type=int, default=h.frames, metavar="N",
                   help=f"rnrnav's filter reads a query map of this frame and up to N - 1 kept before it (each "
                   f"{h.spacing_m:g} m or {math.degrees(h.spacing_yaw):g} deg from the last), placed by the odometry, as "
                   "`localize` (1: the paper's single frame)")
    p.add_argument("--query-precision", choices=PRECISIONS, default="auto",
                   help="float format of the query's networks (F_q, the encoder on the frame): auto is bfloat16 where the CPU "
                   "multiplies it natively (half the cost of F_q, logits within a few hundredths), float32 elsewhere")
    p.add_argument("--start", choices=("heatmap", "views"), default="heatmap",
                   help="beside the paper: views starts the tracker where the first image is found among the map's "
                   "keyframes (as --goal-check views finds the goal), the heatmap's global start where none matches")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-rrd", action="store_true", help="do not write navigate.rrd")
    add_rerun_arguments(p, "write the episodes' recording here instead of RUN/navigate.rrd")
    p.add_argument("--force", action="store_true", help="overwrite an earlier run in --out")
    p.add_argument("--json", action="store_true", help="print metrics.json")
    p.set_defaults(run=run)

    t = sub.add_parser("navigate-table", help="the Table III analog from navigate runs",
                       description="Read RUN/metrics.json and episodes.csv of navigate runs and write the Markdown "
                       "analog of Table III (the paper's figures beside ours) with the failed episodes' causes.")
    t.add_argument("runs", nargs="+", type=Path)
    t.add_argument("--out", type=Path, required=True, help="Markdown file (a .json beside it)")
    t.add_argument("--json", action="store_true")
    t.set_defaults(run=run_table)


def run(args: argparse.Namespace) -> int:
    from analyses.navigation_episodes import NavigateConfig, navigate_world

    m = navigate_world(NavigateConfig(args.world, args.out, args.method, args.pairs, args.survey, args.pose_source,
                                      args.seed, args.max_steps, args.min_goal_score, args.oracle_goal,
                                      not args.no_rrd, args.force, progress=not args.json, rrd_path=args.rrd,
                                      connect=check_connect(args.connect), goal_check=args.goal_check, start=args.start,
                                      depth_weight=args.depth_weight, query_frames=args.query_frames,
                                      query_precision=args.query_precision))
    print_result(args.json, m, lambda: (
        f"{m['method']} in {m['world']}: {m['episodes']} episodes, success {100 * m['success_rate']:.1f} % "
        f"(1 m: {100 * m['success_rate_1m']:.1f} %), SPL {m['spl']:.3f}, {m['collisions']} collided, "
        f"localization {m['loc_ms_median']} ms/step median: {args.out}/metrics.json"))
    serve_if_asked(args, None if args.no_rrd else (args.rrd or args.out / "navigate.rrd"))
    return 0


def run_table(args: argparse.Namespace) -> int:
    from analyses.navigate_table import navigate_table

    result = navigate_table(list(args.runs), args.out)
    print_result(args.json, result, lambda: f"wrote {result['markdown']}")
    return 0
