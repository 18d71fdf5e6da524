"""`rnrnav eval-render SESSION --out DIR [--variants ...]`: the rendering-quality table (paper Table I)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rnrnav.arguments import add_batch_arguments, batch_config
from rnrnav.output import print_json, print_result
from workbench.rnrmap.config import VARIANTS


def register(sub: argparse._SubParsersAction) -> None:
    e = sub.add_parser("eval-render", help="PSNR/SSIM/LPIPS of each variant on a session (paper's Table I)",
                       description="The paper's rendering protocol on a session: a map from a uniform 10 % of the "
                       "frames, every variant and the mean-colour and nearest-seen baselines rendered at Seen and "
                       "Full frames.", formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    e.add_argument("sessions", nargs="+", type=Path, metavar="session",
                   help="one session (OUT is its run), or several (each in OUT/<name>/, the table over them in OUT)")
    e.add_argument("--out", type=Path, required=True, help="folder for metrics.json, table.md, renders.png")
    e.add_argument("--variants", nargs="+", default=list(VARIANTS), help="default: all four")
    e.add_argument("--checkpoint", action="append", default=[], metavar="VARIANT=DIR",
                   help="use this checkpoint for a variant instead of the shipped one")
    e.add_argument("--max-frames", type=int, default=100, help="frames rendered per split (uniformly chosen)")
    e.add_argument("--pose-source", default="auto", help="ground_truth, a recovered source, or auto")
    e.add_argument("--gravity", choices=("auto", "keep"), default="auto",
                   help="auto: find up and the floor from the data; keep: the poses are already z-up, floor at 0")
    e.add_argument("--refine", type=int, default=0, metavar="STEPS",
                   help="also refine each variant's map on its Seen frames for STEPS steps (decoder frozen) and "
                   "score it as its own row; 0: off")
    add_batch_arguments(e)
    e.add_argument("--json", action="store_true", help="print metrics.json instead of the table")
    e.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from analyses.eval_render import EvalRenderConfig, eval_render
    from recorders.errors import UserInputError

    checkpoints = {}
    for item in args.checkpoint:
        if "=" not in item:
            raise UserInputError(None, f"--checkpoint needs VARIANT=DIR, got {item!r}")
        k, v = item.split("=", 1)
        checkpoints[k] = Path(v)
    config = EvalRenderConfig(args.sessions[0], args.out, tuple(args.variants), checkpoints, max_frames=args.max_frames,
                              pose_source=args.pose_source, gravity=args.gravity, progress=not args.json,
                              refine_steps=args.refine)
    if len(args.sessions) > 1:
        from analyses.eval_render import eval_render_sessions

        summary = eval_render_sessions(config, list(args.sessions), batch_config(args))
        print_result(args.json, summary, lambda: (args.out / "table.md").read_text())
        for failure in summary["failed"]:
            print(f"rnrnav eval-render: failed: {failure}", file=sys.stderr)
        return 2 if summary["failed"] else 0
    result = eval_render(config)
    if args.json:
        print_json(result.metrics)
        return 0
    print((args.out / "table.md").read_text())
    print(f"wrote {args.out / 'metrics.json'}, {args.out / 'table.md'}, {args.out / 'renders.png'} in {result.wall_s:.0f} s")
    return 0
