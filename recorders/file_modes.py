"""Files we write get the permissions the user's umask gives any new file (safetensors writes 0600)."""

from __future__ import annotations

import os
from pathlib import Path


def current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def honour_umask(path: str | Path) -> None:
    """chmod `path` to 0666 & ~umask, as open() would have created it."""
    os.chmod(path, 0o666 & ~current_umask())
