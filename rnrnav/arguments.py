"""Argument syntaxes shared by several commands, defined once."""

from __future__ import annotations

import argparse
import math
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
    return BatchConfig(args.workers, args.ray, args.threads)
