"""`rnrnav view FILE --out FILE.rrd [--serve]`."""

from __future__ import annotations

import argparse
from pathlib import Path

from rnrnav.arguments import add_rerun_arguments, check_connect, serve_if_asked
from rnrnav.output import print_result


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="write a Rerun recording of a session (or serve the web viewer on 127.0.0.1)",
                       description="Convert a session into a Rerun .rrd with a blueprint; optionally serve it.")
    p.add_argument("file", type=Path, help="session file (.mcap)")
    p.add_argument("--out", "--rrd", type=Path, dest="out", help="the .rrd to write (default: FILE with .rrd)")
    p.add_argument("--every", type=int, default=1, help="log every n-th frame")
    p.add_argument("--pose-source", default="auto", help="pose source for the camera (default: ground truth, else the first)")
    add_rerun_arguments(p, "", with_rrd=False)
    p.add_argument("--force", action="store_true", help="overwrite an existing .rrd")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from recorders.view import ViewConfig, view_session

    result = view_session(ViewConfig(args.file, args.out or args.file.with_suffix(".rrd"), args.every,
                                     args.pose_source, args.force, check_connect(args.connect)))
    print_result(args.json, {"out": str(result.path), "frames": result.frames, "root": result.root},
                 lambda: f"wrote {result.path} ({result.frames} frames, entities under {result.root})")
    serve_if_asked(args, result.path)
    return 0
