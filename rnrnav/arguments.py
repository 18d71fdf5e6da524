"""Argument syntaxes shared by several commands, defined once."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Callable

from recorders.errors import UserInputError


def parse_intrinsics(text: str | None) -> tuple[float, float, float, float] | None:
    """--intrinsics FX,FY,CX,CY: the one syntax of every command that takes intrinsics (one line if wrong)."""
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 4 or not all(math.isfinite(v) for v in values) or values[0] <= 0 or values[1] <= 0:
        raise UserInputError(None, f"--intrinsics {text!r} is not FX,FY,CX,CY with positive, finite focal lengths")
    return values  # type: ignore[return-value]


def positive_number(what: str) -> Callable[[str], float]:
    """An argparse type for a finite number > 0; the error says `must be WHAT > 0, got 'TEXT'`."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not 0 < value < float("inf"):
            raise argparse.ArgumentTypeError(f"must be {what} > 0, got {text!r}")
        return value
    return parse


def add_batch_arguments(p: argparse.ArgumentParser) -> None:
    """--workers / --ray / --threads: how a command that takes many sessions spreads its tasks."""
    p.add_argument("--workers", type=int, default=1,
                   help="local processes the per-session tasks are split across (1: one after another here)")
    p.add_argument("--ray", metavar="ADDRESS",
                   help="run the tasks on a Ray cluster at ADDRESS ('auto': a local Ray of this machine's CPUs)")
    p.add_argument("--threads", type=int, help="torch threads per task (default: the CPUs shared among the workers)")


def batch_config(args: argparse.Namespace):
    from analyses.batch import BatchConfig

    if args.workers < 1:
        raise UserInputError(None, f"--workers must be at least 1, got {args.workers}")
    return BatchConfig(args.workers, args.ray, args.threads, progress=not getattr(args, "json", False))


def add_rerun_arguments(p: argparse.ArgumentParser, rrd_help: str, with_rrd: bool = True) -> None:
    """--rrd PATH / --serve / --connect ADDR: the same three on every command that logs to Rerun."""
    if with_rrd:
        p.add_argument("--rrd", type=Path, help=rrd_help)
    p.add_argument("--serve", action="store_true",
                   help="when done, serve the recording to a browser (Rerun's web viewer on 127.0.0.1) until Ctrl-C")
    p.add_argument("--web-port", type=int, default=9090, help="the web viewer's port with --serve")
    p.add_argument("--grpc-port", type=int, default=9876, help="the recording's gRPC port with --serve")
    p.add_argument("--connect", metavar="ADDR",
                   help="also stream to a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy")


def check_connect(address: str | None) -> str | None:
    """--connect takes a Rerun gRPC URL; anything else is one line, not a traceback from the SDK."""
    if address is not None and not address.startswith(("rerun+http://", "rerun+https://", "rerun://")):
        raise UserInputError(None, f"--connect {address!r}: expected a Rerun URL such as rerun+http://127.0.0.1:9876/proxy")
    return address


def serve_if_asked(args: argparse.Namespace, rrd: Path | None) -> None:
    """--serve: the written recording to the local web viewer (blocks until Ctrl-C)."""
    if getattr(args, "serve", False):
        if rrd is None or not Path(rrd).exists():
            raise UserInputError(rrd, "--serve has no recording to serve (was it turned off?)")
        from recorders.view import serve_rrd

        serve_rrd(Path(rrd), args.web_port, args.grpc_port)
