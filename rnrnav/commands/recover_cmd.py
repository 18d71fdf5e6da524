"""`rnrnav recover BROKEN --out FIXED`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from recorders.session.recover import RecoverConfig, describe_loss, recover_session
from rnrnav.output import print_result


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("recover", help="salvage a truncated or crashed recording",
                       description="Copy every message of every complete chunk of a broken MCAP into a new, finished file.")
    p.add_argument("broken", type=Path, help="the broken file (e.g. S.mcap.partial); it is never modified")
    p.add_argument("--out", type=Path, required=True, help="the repaired session file to write")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    result = recover_session(RecoverConfig(args.broken, args.out, args.force))
    def text() -> str:
        state = describe_loss(result.had_footer, result.chunks_corrupt, result.bytes_discarded)
        lines = [f"recovered {result.messages_kept} messages from {result.chunks_kept} chunks into {result.path} "
                 f"({state})"]
        return "\n".join(lines + [f"  {topic}: {n}" for topic, n in sorted(result.messages_by_topic.items())])

    print_result(args.json, result.to_dict(), text)
    if not result.is_session:
        print("note: no rnrnav.session header survived; the output is a plain MCAP", file=sys.stderr)
    return 0
