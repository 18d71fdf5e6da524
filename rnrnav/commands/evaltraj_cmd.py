"""`rnrnav eval-traj --ref REF --est EST [...]`: ATE and RPE of a trajectory, evo's way."""

from __future__ import annotations

import argparse
from pathlib import Path

from rnrnav.output import print_result


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("eval-traj", help="ATE and RPE of an estimated trajectory against a reference (evo's metrics)",
                       description="Associate, align and compare two trajectories; each is a TUM trajectory "
                                   "file or a session (.mcap) with a pose source.")
    p.add_argument("--ref", type=Path, required=True, help="reference: TUM trajectory file or session .mcap")
    p.add_argument("--est", type=Path, required=True, help="estimate: TUM trajectory file or session .mcap")
    p.add_argument("--ref-source", default="ground_truth",
                   help="pose source of a session reference (default ground_truth; 'auto': the first)")
    p.add_argument("--est-source", default="auto",
                   help="pose source of a session estimate (default auto: the first that is not ground_truth)")
    p.add_argument("--max-diff", type=float, default=0.01, help="largest time difference of a pose pair, s (0.01)")
    p.add_argument("--align", choices=("se3", "sim3", "none"), default="se3",
                   help="align the estimate: se3, sim3 (with scale) or none (default se3)")
    p.add_argument("--ground-plane", action="store_true",
                   help="project both onto z = 0 and align by yaw only (planar robots, z-up frames)")
    p.add_argument("--rpe-delta", type=float, default=1, help="RPE pair spacing (default 1)")
    p.add_argument("--rpe-unit", choices=("frames", "m"), default="frames", help="unit of --rpe-delta (default frames)")
    p.add_argument("--plot", type=Path, default=None, metavar="P.png", help="write a top-down plot here")
    p.add_argument("--metrics", type=Path, default=None, metavar="FILE.json", help="also write metrics.json here")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from analyses.eval_traj import EvalTrajConfig, eval_traj

    result = eval_traj(EvalTrajConfig(args.ref, args.est, ref_source=args.ref_source, est_source=args.est_source,
                                      max_diff_s=args.max_diff, align=args.align, ground_plane=args.ground_plane,
                                      rpe_delta=args.rpe_delta, rpe_delta_unit=args.rpe_unit, plot=args.plot))
    if args.metrics is not None:
        result.write_metrics(args.metrics)
    print_result(args.json, result.to_dict(), result.to_text)
    return 0
