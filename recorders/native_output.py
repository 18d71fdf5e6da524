"""What C libraries print on the process's own stdout/stderr, collected instead of shown.

libfreenect, libusb and COLMAP write progress and chatter straight to file descriptors 1 and 2,
past Python's sys.stdout: a command that promises one clear line must catch them at the fd level.
"""

from __future__ import annotations

import os
import sys
import tempfile
from contextlib import contextmanager
from typing import Iterator


@contextmanager
def captured_output() -> Iterator[list[str]]:
    """Collect what C code prints on fds 1 and 2 instead of showing it; the lines are in the list afterwards."""
    lines: list[str] = []
    sys.stdout.flush()
    sys.stderr.flush()
    with tempfile.TemporaryFile() as tmp:
        saved = [os.dup(1), os.dup(2)]
        os.dup2(tmp.fileno(), 1)
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            text = tmp.read().decode(errors="replace").replace(".Failed", ".\nFailed")  # libfreenect omits newlines
            lines.extend(ln.strip() for ln in text.splitlines() if ln.strip())


class StdoutToStderr:
    """While a C library runs in a background thread, send what it prints on fd 1 to fd 2, so that
    the command's own stdout (its --json result) stays clean."""

    def __init__(self) -> None:
        self._saved: int | None = None

    def start(self) -> "StdoutToStderr":
        if self._saved is None:
            sys.stdout.flush()
            self._saved = os.dup(1)
            os.dup2(2, 1)
        return self

    def stop(self) -> None:
        if self._saved is not None:
            sys.stdout.flush()
            os.dup2(self._saved, 1)
            os.close(self._saved)
            self._saved = None
