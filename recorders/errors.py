"""The one exception type for a user's mistake: the CLI prints it as one line and exits 2."""

from __future__ import annotations

from pathlib import Path


class UserInputError(Exception):
    """Bad input from the user (missing file, corrupt MCAP, malformed text): not a bug of ours."""

    def __init__(self, path: str | Path | None, problem: str) -> None:
        self.path = None if path is None else str(path)
        self.problem = problem
        super().__init__(str(self))

    def __str__(self) -> str:
        return self.problem if self.path is None else f"{self.path}: {self.problem}"


def require_file(path: str | Path, what: str = "file") -> Path:
    """Return `path` as a Path if it is a readable file, else raise a UserInputError naming it."""
    p = Path(path)
    if not p.exists():
        raise UserInputError(p, f"no such {what}")
    if p.is_dir():
        raise UserInputError(p, f"is a directory, expected a {what}")
    try:
        with p.open("rb"):
            pass
    except OSError as exc:
        raise UserInputError(p, f"cannot read {what}: {exc.strerror or exc}") from None
    return p


def require_dir(path: str | Path, what: str = "directory") -> Path:
    """Return `path` as a Path if it is an existing directory, else raise a UserInputError."""
    p = Path(path)
    if not p.exists():
        raise UserInputError(p, f"no such {what}")
    if not p.is_dir():
        raise UserInputError(p, f"is not a directory, expected a {what}")
    return p
