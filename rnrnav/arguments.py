"""Argument syntaxes shared by several commands, defined once."""

from __future__ import annotations

import math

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
