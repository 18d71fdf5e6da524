"""`rnrnav import {tum,7scenes,scannet,bag,fakenect} PATH --out S.mcap`."""

from __future__ import annotations

import argparse
from pathlib import Path

from recorders.importing import ImportConfig, import_dataset
from rnrnav.arguments import parse_intrinsics
from rnrnav.output import print_result


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("import", help="convert a data set or ROS bag into a session (MCAP)",
                       description="Convert a data set or ROS bag into a v1 session file.")
    kinds = p.add_subparsers(dest="kind", required=True, metavar="KIND")
    helps = {
        "tum": "TUM RGB-D sequence folder (rgb.txt, depth.txt, groundtruth.txt)",
        "7scenes": "7-Scenes sequence folder (frame-XXXXXX.color.png/.depth.png/.pose.txt)",
        "scannet": "ScanNet SensReader export (color/, depth/, pose/, intrinsic/)",
        "bag": "ROS 1 .bag, ROS 2 bag folder or MCAP (topics auto-detected)",
        "fakenect": "Kinect v1 dump made with libfreenect's fakenect-record (every frame, depth registered here)",
    }
    for kind, text in helps.items():
        k = kinds.add_parser(kind, help=text, description=text)
        k.add_argument("path", type=Path, help="input folder or file")
        k.add_argument("--out", type=Path, help="session file to write (default: NAME.mcap in the current folder)")
        lossless_default = kind == "fakenect"  # a dump's raw RGB: keep it as it is unless told otherwise
        k.add_argument("--color-format", choices=("jpeg", "png"), default="png" if lossless_default else "jpeg",
                       help="jpeg (q95, lossy, several times smaller) or png (lossless)")
        k.add_argument("--jpeg-quality", type=int, default=95, help="JPEG quality with --color-format jpeg")
        k.add_argument("--force", action="store_true", help="overwrite an existing output")
        k.add_argument("--json", action="store_true", help="print the result as JSON")
        if kind == "fakenect":
            from rnrnav.commands.record_cmd import add_kinect_geometry

            add_kinect_geometry(k)
        elif kind != "bag":
            k.add_argument("--intrinsics", metavar="FX,FY,CX,CY", help="override the data set's colour intrinsics")
        if kind in ("7scenes", "scannet"):
            k.add_argument("--rate", type=float, default=30.0, help="frame rate for the synthesised timestamps (Hz)")
        if kind == "bag":
            for name in ("color", "depth", "camera-info", "odom", "ground-truth"):
                k.add_argument(f"--{name}-topic", default=None, help=f"{name.replace('-', ' ')} topic (default: auto-detect)")
            k.add_argument("--odometry-only", action="store_true",
                           help="allow a bag without camera topics (an odometry-only session, e.g. to merge later)")
        k.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    out = args.out or Path(args.path.name.rstrip("/") + ".mcap")
    bag_options = {}
    if args.kind == "bag":
        bag_options = {
            "color_topic": args.color_topic, "depth_topic": args.depth_topic,
            "camera_info_topic": args.camera_info_topic, "odom_topic": args.odom_topic,
            "ground_truth_topic": args.ground_truth_topic, "odometry_only": args.odometry_only,
        }
    kinect = None
    if args.kind == "fakenect":
        from rnrnav.commands.record_cmd import kinect_config

        kinect = kinect_config(args, "disparity")
    config = ImportConfig(
        kind=args.kind, path=args.path, out=out, color_format=args.color_format,
        jpeg_quality=args.jpeg_quality, intrinsics=parse_intrinsics(getattr(args, "intrinsics", None)) if kinect is None else None,
        rate_hz=getattr(args, "rate", 30.0), overwrite=args.force, bag_options=bag_options, kinect=kinect,
    )
    from recorders.live import ProgressLine

    progress = ProgressLine()
    try:
        result = import_dataset(config, progress)
    finally:
        progress.done()
    counts = ", ".join(f"{t} {n}" for t, n in sorted(result.recording.counts.items()))
    print_result(args.json, result.to_dict(), lambda: (
        f"wrote {result.recording.path} ({result.recording.bytes_written / 1e6:.1f} MB): {counts}"))
    return 0
