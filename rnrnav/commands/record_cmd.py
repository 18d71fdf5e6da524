"""`rnrnav record synthetic --out S.mcap [--seconds N]` (live sources; `kinect` comes with the Kinect driver)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _resolution(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"resolution must be WIDTHxHEIGHT, got {text!r}") from None
    return w, h


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="record a live source to a session (Ctrl-C stops cleanly)",
                       description="Record a live source through the recorder core (background writer, drops counted).")
    kinds = p.add_subparsers(dest="kind", required=True, metavar="SOURCE")
    s = kinds.add_parser("synthetic", help="a synthetic RGB-D camera on a robot driving a circle (no hardware)")
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--seconds", type=float, default=10.0, help="duration; 0 records until Ctrl-C")
    s.add_argument("--resolution", type=_resolution, default=(640, 480), help="WIDTHxHEIGHT (default 640x480)")
    s.add_argument("--rate", type=float, default=30.0, help="frame rate (Hz)")
    s.add_argument("--color-format", choices=("jpeg", "png"), default="jpeg")
    s.add_argument("--force", action="store_true")
    s.add_argument("--json", action="store_true")
    s.add_argument("--quiet", action="store_true", help="no progress line")
    s.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from recorders.live import LiveRecordConfig, record_live
    from recorders.sources.synthetic import SyntheticSource

    w, h = args.resolution
    source = SyntheticSource(width=w, height=h, rate_hz=args.rate, seconds=args.seconds)
    result = record_live(source, LiveRecordConfig(args.out, args.color_format, overwrite=args.force,
                                                  progress=not args.quiet))
    if args.json:
        json.dump(result.to_dict(), sys.stdout, indent=2)
        print()
    else:
        how = f" (stopped by {result.stopped_by})" if result.stopped_by else ""
        print(f"wrote {result.path}{how}: {result.counts.get('/camera/color/image_raw/compressed', 0)} frames, "
              f"{result.dropped_frames} dropped, {result.bytes_written / 1e6:.1f} MB")
    return 0
