"""`rnrnav build-map SESSION --out MAP.rnrmap` and `rnrnav render MAP (--pose ... | --frame N) --out img.png`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from recorders.errors import UserInputError, require_file
from rnrnav.arguments import add_rerun_arguments, check_connect, parse_intrinsics, serve_if_asked
from rnrnav.output import print_result

MAX_SIDE_PX = 4096


def parse_size(text: str | None) -> tuple[int, int] | None:
    """--size WIDTHxHEIGHT, each 8..4096 pixels (a UserInputError, one line, otherwise)."""
    if text is None:
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserInputError(None, f"--size {text!r} is not WIDTHxHEIGHT (for example 320x240)") from None
    if not (8 <= w <= MAX_SIDE_PX and 8 <= h <= MAX_SIDE_PX):
        raise UserInputError(None, f"--size {text!r}: each side must be 8 to {MAX_SIDE_PX} pixels")
    return w, h


def register(sub: argparse._SubParsersAction) -> None:
    b = sub.add_parser("build-map", help="build an RNR-Map++ (and occupancy grid) from a session",
                       description="Encode a session's posed RGB-D frames into an RNR-Map++ and an occupancy grid, "
                       "in its gravity-aligned world (z up, floor at z = 0).",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    b.add_argument("session", type=Path)
    b.add_argument("--out", type=Path, required=True, help="map file to write (.rnrmap)")
    b.add_argument("--model", type=Path, help="checkpoint directory (default: the shipped rnrmap++)")
    b.add_argument("--every", type=int, default=10, help="use every n-th frame")
    b.add_argument("--pose-source", default="auto", help="ground_truth, a recovered source, or auto")
    b.add_argument("--gravity", choices=("auto", "keep"), default="auto",
                   help="auto: find up and the floor from the data; keep: the poses are already z-up, floor at 0")
    b.add_argument("--align-walls", action="store_true",
                   help="turn the world about z so the walls the depth images see run along the grid's axes "
                   "(for recovered poses, whose odometry frame is turned however the robot started)")
    b.add_argument("--refine", type=int, default=0, metavar="STEPS",
                   help="then fit the map's codes to its frames by rendering them, STEPS steps (decoder frozen; "
                   "about 0.4 s a step on 2 cores); 0: the encoder's map as built")
    add_rerun_arguments(b, "also log the map (PCA of M, N, occupancy, trajectory) to this .rrd")
    b.add_argument("--force", action="store_true", help="overwrite an existing map")
    b.add_argument("--json", action="store_true", help="print the result as JSON")
    b.set_defaults(run=run_build)
    r = sub.add_parser("render", help="render an image of a map from a camera pose",
                       description="Render the map from a pose in its session's frame (--pose) or at one of "
                       "its session's frames (--frame); the camera defaults to the map session's, scaled to --size.",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    r.add_argument("map", type=Path)
    where = r.add_mutually_exclusive_group(required=True)
    where.add_argument("--pose", type=float, nargs=7, metavar=("TX", "TY", "TZ", "QX", "QY", "QZ", "QW"),
                       help="camera-to-world pose of the optical frame, in the map session's pose frame")
    where.add_argument("--frame", type=int, help="render at the pose of this frame of the map's session (0-based)")
    r.add_argument("--out", type=Path, required=True, help="image to write (.png/.jpg)")
    r.add_argument("--model", type=Path, help="checkpoint directory (default: the shipped one of the map's variant)")
    r.add_argument("--intrinsics", metavar="FX,FY,CX,CY",
                   help="camera at --size (default: the map session's camera scaled to --size)")
    r.add_argument("--size", metavar="WxH", help="WIDTHxHEIGHT (default: the map session's image size)")
    r.add_argument("--force", action="store_true", help="overwrite an existing image")
    r.add_argument("--json", action="store_true", help="print the result as JSON")
    r.set_defaults(run=run_render)


def run_build(args: argparse.Namespace) -> int:
    from workbench.mapping import BuildMapConfig, build_map

    rrd = args.rrd or (args.out.with_suffix(".rrd") if args.serve or args.connect else None)
    result = build_map(BuildMapConfig(args.session, args.out, args.model, args.every, args.pose_source, rrd,
                                      args.force, gravity=args.gravity, progress=not args.json,
                                      connect=check_connect(args.connect), refine_steps=args.refine,
                                      align_walls=args.align_walls))
    for line in result.warnings():
        print(f"rnrnav: warning: {args.session}: {line}", file=sys.stderr)
    g = result.gravity
    print_result(args.json, result.to_dict(), lambda: (
        f"wrote {result.path}: {result.frames} frames, {result.cells_observed} cells observed, "
        f"{result.ms_per_frame:.1f} ms per frame; gravity {g['method']} (tilt {g['tilt_deg']:.1f} deg)"
        + (f"; walls turned {g['walls_yaw_deg']:+.1f} deg onto the grid" if g.get("walls_yaw_deg") else "")
        + (f"; codes refined {r['steps']} steps in {r['wall_s']:.0f} s (crop PSNR {r['first_psnr']:.1f} -> "
           f"{r['last_psnr']:.1f} dB)" if (r := result.refinement) else "")))
    serve_if_asked(args, rrd)
    return 0


def run_render(args: argparse.Namespace) -> int:
    from workbench.rendering import RenderConfig, render_map

    size, K = parse_size(args.size), parse_intrinsics(args.intrinsics)
    require_file(args.map, "map file")  # the input's problem first, then the output's
    if args.out.exists() and not args.force:
        raise UserInputError(args.out, "already exists (pass --force to overwrite it)")
    result = render_map(RenderConfig(args.map, args.out, tuple(args.pose) if args.pose else None, args.model,
                                     K, size, frame=args.frame))
    for line in result.warnings:
        print(f"rnrnav: warning: {args.map}: {line}", file=sys.stderr)
    print_result(args.json, result.to_dict(), lambda: f"wrote {result.path} ({result.size[0]}x{result.size[1]})")
    return 0
