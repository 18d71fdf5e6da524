"""`rnrnav train autoencoder --sessions ... --variant rnrmap++ --out ckpt/` (also under torchrun)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rnrnav.output import print_result
from workbench.rnrmap.config import VARIANTS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train RNR-Map models", description="Train RNR-Map models.")
    kinds = p.add_subparsers(dest="train_kind", required=True, metavar="WHAT")
    a = kinds.add_parser("autoencoder", help="encoder + renderer by photometric and depth loss (resumable)",
                         description="Train the RNR-Map encoder and renderer on sessions (never lab, corridor or "
                         "tum_fr3_teddy: they are refused). An existing run in --out resumes.",
                         formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    a.add_argument("--sessions", type=Path, nargs="+", required=True, help="training sessions (never lab/corridor/teddy)")
    a.add_argument("--variant", default="rnrmap++", choices=VARIANTS)
    a.add_argument("--out", type=Path, required=True, help="checkpoint directory; an existing run there resumes")
    a.add_argument("--steps", type=int, default=1800)
    a.add_argument("--lr", type=float, default=1e-3)
    a.add_argument("--every", type=int, default=3, help="use every n-th frame of the sessions")
    a.add_argument("--seed", type=int, default=0)
    a.add_argument("--device", default="cpu", help="cpu or cuda (under torchrun each rank takes cuda:LOCAL_RANK)")
    a.add_argument("--threads", type=int, default=0, help="torch threads per process (0: default)")
    a.add_argument("--no-rerun", action="store_true", help="do not write train.rrd")
    a.add_argument("--json", action="store_true", help="print the result as JSON")
    a.add_argument("--init", type=Path, help="start from this checkpoint's weights (same variant)")
    a.add_argument("--mlp-width", type=int, default=None, help="decoder MLP width (default: the model's, or --init's)")
    a.add_argument("--render-width", type=int, default=None, help="2-D render network width")
    a.add_argument("--targets", type=int, default=4, help="target crops rendered per example")
    a.add_argument("--gravity", choices=("auto", "keep"), default="auto",
                   help="as build-map: align each session to z up, floor at 0 (auto) or trust its poses (keep)")
    a.add_argument("--depth-weight", type=float, default=0.1, help="weight of the L1 depth loss (/ far)")
    a.add_argument("--free-space-weight", type=float, default=0.0,
                   help="weight of the penalty on rendering weight in front of the observed depth")
    a.set_defaults(run=run)
    loc = kinds.add_parser("localizer", help="the correlation localizer on a frozen encoder (resumable)",
                           description="Train F_k, F_q and F_E of the correlation localizer by cross-entropy "
                           "against the true cell and heading, the encoder frozen. Never on lab, corridor or "
                           "tum_fr3_teddy. An existing run in --out resumes.",
                           formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    loc.add_argument("--encoder", type=Path, required=True, help="RNR-Map checkpoint directory whose codes it reads")
    loc.add_argument("--sessions", type=Path, nargs="+", required=True,
                     help="training sessions; KEYS+QUERIES: the key map from one drive (a survey), the queries "
                     "from another drive of the same world, as a robot meets its map again")
    loc.add_argument("--out", type=Path, required=True, help="checkpoint directory; an existing run there resumes")
    loc.add_argument("--steps", type=int, default=2000)
    loc.add_argument("--lr", type=float, default=1e-3)
    loc.add_argument("--batch", type=int, default=4, help="queries per step")
    loc.add_argument("--angles", type=int, default=36, help="R, discrete headings")
    loc.add_argument("--every", type=int, default=3, help="use every n-th frame of the sessions")
    loc.add_argument("--seed", type=int, default=0)
    loc.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    loc.add_argument("--crop", type=int, default=48, help="key window side in cells (128 or more: whole maps)")
    loc.add_argument("--init", type=Path, help="start from this localizer checkpoint (same encoder)")
    loc.add_argument("--rotations", type=int, default=0,
                     help="also train each session as this many copies turned by random angles about the vertical "
                     "(a map from recovered poses meets the grid at any angle)")
    loc.add_argument("--json", action="store_true", help="print the result as JSON")
    loc.set_defaults(run=run_localizer)


def run_localizer(args: argparse.Namespace) -> int:
    from workbench.localization.training import LocalizerTrainConfig, train_localizer

    result = train_localizer(LocalizerTrainConfig(tuple(args.sessions), args.encoder, args.out, args.steps, args.lr,
                                                  args.batch, args.every, angles=args.angles, seed=args.seed,
                                                  threads=args.threads, progress=not args.json, crop=args.crop,
                                                  init=args.init, rotations=args.rotations))
    print_result(args.json, result, lambda: (
        f"trained the localizer to step {result['steps']} in {result['wall_s']:.0f} s (from step "
        f"{result['resumed_from']}); last 50 steps: loss {result['final']['loss']}, argmax error "
        f"{result['final']['err_m']} m / {result['final']['err_deg']} deg: {result['out']}"))
    return 0


def run(args: argparse.Namespace) -> int:
    from workbench.rnrmap.training import TrainConfig, train_autoencoder

    from recorders.errors import UserInputError
    from workbench.rnrmap.dataset import WindowConfig

    if args.targets < 1:
        raise UserInputError(None, f"--targets must be at least 1, got {args.targets}")

    overrides = {k: v for k, v in (("mlp_width", args.mlp_width), ("render_width", args.render_width)) if v is not None}
    result = train_autoencoder(TrainConfig(tuple(args.sessions), args.out, args.variant, args.steps, args.lr,
                                           every=args.every, seed=args.seed, device=args.device, threads=args.threads,
                                           rerun=not args.no_rerun, init=args.init, model_overrides=overrides,
                                           window=WindowConfig(targets=args.targets), progress=not args.json,
                                           depth_weight=args.depth_weight, free_space_weight=args.free_space_weight,
                                           gravity=args.gravity))
    print_result(args.json, result.to_dict(), lambda: (
        f"trained {args.variant} to step {result.steps} in {result.wall_s:.0f} s (from step {result.resumed_from}), "
        f"final loss {result.final_loss:.4f}: {result.out}"))
    return 0
