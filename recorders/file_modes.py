"""Files we write get the permissions the user's umask gives any new file (safetensors writes 0600)."""

from __future__ import annotations

import os
from pathlib import Path


def _read_umask() -> int:
    """The process umask, read without changing it (os.umask would, for a moment, for every thread)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # no /proc: read it once, at import, before any writer thread exists
    os.umask(mask)
    return mask


UMASK = _read_umask()


def current_umask() -> int:
    return UMASK


def honour_umask(path: str | Path) -> None:
    """chmod `path` to 0666 & ~umask, as open() would have created it."""
    os.chmod(path, 0o666 & ~UMASK)
