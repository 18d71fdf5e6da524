"""`rnrnav inspect FILE [--json]`."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from recorders.session.inspect import InspectConfig, inspect_session
from rnrnav.output import print_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("inspect", help="topics, rates, gaps, sync quality and pose sources of a session",
                       description="Summarise a session: topics, message counts, rates, gaps, sync, pose sources.")
    p.add_argument("file", type=Path, help="session file (.mcap)")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.add_argument("--tolerance", type=float, default=0.02, help="association tolerance in seconds (TUM default 0.02)")
    p.set_defaults(run=run)


def _nan_to_none(x):
    if isinstance(x, float) and math.isnan(x):
        return None
    if isinstance(x, dict):
        return {k: _nan_to_none(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_nan_to_none(v) for v in x]
    return x


def run(args: argparse.Namespace) -> int:
    report = inspect_session(InspectConfig(args.file, args.tolerance))
    if args.json:
        print_json(_nan_to_none(report.to_dict()))
    else:
        print(report.to_text())
    return 0
