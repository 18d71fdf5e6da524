"""`rnrnav export SESSION [--tum SOURCE FILE] [--frames DIR] [--fakenect DIR]`."""

from __future__ import annotations

import argparse
from pathlib import Path

from rnrnav.output import print_result


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="write a session out as a TUM trajectory, a TUM RGB-D folder or a fakenect dump",
                       description="Export a session: --tum a pose source (or /odom) as a TUM trajectory; --frames "
                                   "the images as a TUM RGB-D folder (rgb.txt, depth.txt, associations.txt, "
                                   "groundtruth.txt) that `rnrnav import tum` reads back; --fakenect a dump for "
                                   "`import fakenect` and `record kinect --replay`.",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("session", type=Path, help="the session (.mcap)")
    p.add_argument("--tum", nargs=2, metavar=("SOURCE", "FILE"),
                   help="a pose source (ground_truth, orb, ...) or /odom, and the TUM file to write")
    p.add_argument("--frames", type=Path, metavar="DIR", help="write a TUM RGB-D folder here")
    p.add_argument("--fakenect", type=Path, metavar="DIR", help="write a fakenect-record dump here (640x480 only)")
    p.add_argument("--force", action="store_true", help="overwrite the TUM file, write into non-empty folders")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from recorders.session.export import ExportConfig, export_session

    tum = (args.tum[0], Path(args.tum[1])) if args.tum else None
    result = export_session(ExportConfig(args.session, tum, args.frames, args.fakenect, args.force))
    print_result(args.json, result.to_dict(), result.to_text)
    return 0
