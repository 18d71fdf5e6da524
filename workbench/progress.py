"""Progress bars for commands that run longer than a few seconds (tqdm, on stderr).

Shown only when asked for (the command line asks unless --json) and when stderr is a terminal, so
logs and machine-read output stay clean.
"""

from __future__ import annotations

import sys
from typing import Iterable, Iterator, TypeVar

from tqdm import tqdm

T = TypeVar("T")


def progress(items: Iterable[T], total: int | None, desc: str, enabled: bool) -> Iterator[T]:
    show = enabled and sys.stderr.isatty()
    return iter(tqdm(items, total=total, desc=desc, disable=not show, file=sys.stderr, leave=False, dynamic_ncols=True))
