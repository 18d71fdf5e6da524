"""`rnrnav build-map SESSION --out MAP.rnrmap` and `rnrnav render MAP --pose ... --out img.png`."""

from __future__ import annotations

import argparse
from pathlib import Path

from rnrnav.output import print_json


def _size(text: str) -> tuple[int, int]:
    w, h = (int(v) for v in text.lower().split("x"))
    return w, h


def register(sub: argparse._SubParsersAction) -> None:
    b = sub.add_parser("build-map", help="build an RNR-Map++ (and occupancy grid) from a session")
    b.add_argument("session", type=Path)
    b.add_argument("--out", type=Path, required=True, help="map file to write (.rnrmap)")
    b.add_argument("--model", type=Path, help="checkpoint directory (default: the shipped rnrmap++)")
    b.add_argument("--every", type=int, default=10, help="use every n-th frame")
    b.add_argument("--pose-source", default="auto", help="ground_truth, a recovered source, or auto")
    b.add_argument("--rrd", type=Path, help="also log the map (PCA of M, N, occupancy, trajectory) to this .rrd")
    b.add_argument("--force", action="store_true")
    b.set_defaults(run=run_build)
    r = sub.add_parser("render", help="render an image of a map from a camera pose")
    r.add_argument("map", type=Path)
    r.add_argument("--pose", type=float, nargs=7, required=True, metavar=("TX", "TY", "TZ", "QX", "QY", "QZ", "QW"),
                   help="camera-to-world pose of the optical frame")
    r.add_argument("--out", type=Path, required=True, help="image to write (.png/.jpg)")
    r.add_argument("--model", type=Path, help="checkpoint directory (default: the shipped one of the map's variant)")
    r.add_argument("--intrinsics", type=float, nargs=4, default=(525.0, 525.0, 319.5, 239.5), metavar=("FX", "FY", "CX", "CY"))
    r.add_argument("--size", type=_size, default=(640, 480), help="WIDTHxHEIGHT")
    r.set_defaults(run=run_render)


def run_build(args: argparse.Namespace) -> int:
    from workbench.mapping import BuildMapConfig, build_map

    result = build_map(BuildMapConfig(args.session, args.out, args.model, args.every, args.pose_source, args.rrd, args.force))
    print_json(result.to_dict())
    return 0


def run_render(args: argparse.Namespace) -> int:
    from workbench.rendering import RenderConfig, render_map

    out = render_map(RenderConfig(args.map, args.out, tuple(args.pose), args.model, tuple(args.intrinsics), args.size))
    print(f"wrote {out}")
    return 0
