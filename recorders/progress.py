"""Progress for commands that run longer than a few seconds: a tqdm bar on a terminal; into a pipe or a
log, a plain line every few seconds (so a log is never empty until the end); nothing when not asked
for (the command line asks unless --json). Always on stderr, so stdout stays machine-readable.
"""

from __future__ import annotations

import sys
import time
from typing import Iterable, Iterator, TypeVar

from tqdm import tqdm

T = TypeVar("T")
PIPE_PERIOD_S = 5.0


def progress(items: Iterable[T], total: int | None, desc: str, enabled: bool) -> Iterator[T]:
    if not enabled:
        return iter(items)
    if sys.stderr.isatty():
        return iter(tqdm(items, total=total, desc=desc, file=sys.stderr, leave=False, dynamic_ncols=True))
    return _lines(items, total, desc)


def _lines(items: Iterable[T], total: int | None, desc: str) -> Iterator[T]:
    t0 = last = time.perf_counter()
    for i, item in enumerate(items):
        now = time.perf_counter()
        if now - last >= PIPE_PERIOD_S:
            last = now
            of = f"/{total}" if total else ""
            print(f"{now - t0:6.0f} s  {desc}: {i}{of}", file=sys.stderr, flush=True)
        yield item
