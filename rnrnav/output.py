"""How every command prints its result: the JSON of `to_dict()` with --json, else a short text."""

from __future__ import annotations

import json
import sys
from typing import Any, Callable


def print_json(data: dict[str, Any]) -> None:
    json.dump(data, sys.stdout, indent=2)
    print()


def print_result(as_json: bool, data: dict[str, Any], text: Callable[[], str]) -> None:
    """`data` as JSON, or `text()` (built only when it is shown)."""
    if as_json:
        print_json(data)
    else:
        print(text())
