"""`rnrnav train autoencoder --sessions ... --variant rnrmap++ --out ckpt/` (also under torchrun)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rnrnav.output import print_json
from workbench.rnrmap.config import VARIANTS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train RNR-Map models", description="Train RNR-Map models.")
    kinds = p.add_subparsers(dest="train_kind", required=True, metavar="WHAT")
    a = kinds.add_parser("autoencoder", help="encoder + renderer by photometric and depth loss (resumable)")
    a.add_argument("--sessions", type=Path, nargs="+", required=True, help="training sessions (never lab/corridor/teddy)")
    a.add_argument("--variant", default="rnrmap++", choices=VARIANTS)
    a.add_argument("--out", type=Path, required=True, help="checkpoint directory; an existing run there resumes")
    a.add_argument("--steps", type=int, default=1800)
    a.add_argument("--lr", type=float, default=1e-3)
    a.add_argument("--every", type=int, default=3, help="use every n-th frame of the sessions")
    a.add_argument("--seed", type=int, default=0)
    a.add_argument("--device", default="cpu", help="cpu or cuda")
    a.add_argument("--threads", type=int, default=0, help="torch threads per process (0: default)")
    a.add_argument("--no-rerun", action="store_true", help="do not write train.rrd")
    a.add_argument("--init", type=Path, help="start from this checkpoint's weights (same variant)")
    a.add_argument("--mlp-width", type=int, default=None, help="decoder MLP width (default %(default)s: the model's)")
    a.add_argument("--render-width", type=int, default=None, help="2-D render network width")
    a.add_argument("--targets", type=int, default=4, help="target crops rendered per example (default %(default)s)")
    a.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from workbench.rnrmap.training import TrainConfig, train_autoencoder

    from workbench.rnrmap.dataset import WindowConfig

    overrides = {k: v for k, v in (("mlp_width", args.mlp_width), ("render_width", args.render_width)) if v is not None}
    result = train_autoencoder(TrainConfig(tuple(args.sessions), args.out, args.variant, args.steps, args.lr,
                                           every=args.every, seed=args.seed, device=args.device, threads=args.threads,
                                           rerun=not args.no_rerun, init=args.init, model_overrides=overrides,
                                           window=WindowConfig(targets=args.targets)))
    print_json(result.to_dict())
    return 0
