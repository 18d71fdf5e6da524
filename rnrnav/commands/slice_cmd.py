"""`rnrnav slice SESSION --from S --to S --out OUT.mcap`."""

from __future__ import annotations

import argparse
from pathlib import Path

from rnrnav.output import print_result


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("slice", help="a time range of a session as a new session (every topic kept)",
                       description="Copy the messages between --from and --to (seconds from the session's first "
                                   "message) into a new session; the header says where it came from.",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("session", type=Path, help="the session (.mcap); it is never modified")
    p.add_argument("--from", dest="from_s", type=float, default=0.0, metavar="S", help="start, seconds from the start")
    p.add_argument("--to", dest="to_s", type=float, default=None, metavar="S", help="end, seconds from the start "
                                                                                     "(default: the end)")
    p.add_argument("--out", type=Path, required=True, help="the new session (.mcap)")
    p.add_argument("--force", action="store_true", help="overwrite --out")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from recorders.session.slice import SliceConfig, slice_session

    result = slice_session(SliceConfig(args.session, args.out, args.from_s, args.to_s, args.force))
    print_result(args.json, result.to_dict(), result.to_text)
    return 0
