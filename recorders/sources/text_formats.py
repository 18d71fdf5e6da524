"""Parsers for the plain-text files of RGB-D data sets (TUM lists and trajectories, 4x4 matrices).

Every problem is a UserInputError naming the file and the line, never a traceback.
"""

from __future__ import annotations

from decimal import ROUND_DOWN, Decimal, InvalidOperation
from pathlib import Path

import numpy as np

from recorders import geometry
from recorders.errors import UserInputError, require_file
from recorders.trajectory import Trajectory


MAX_STAMP_NS = 2**63 - 1  # sessions and Trajectory store int64 nanoseconds (up to the year 2262)
_MAX_STAMP_S = Decimal(MAX_STAMP_NS).scaleb(-9)
_NS = Decimal("1e-9")


def parse_stamp_ns(text: str) -> int:
    """Seconds as written in a data set ("1341841873.273798") -> integer nanoseconds, exactly
    (digits below 1 ns are dropped). Out-of-range stamps are a ValueError here: multiplying "1e999999"
    would raise decimal.Overflow, and a stamp past int64 would crash later in numpy or MCAP."""
    try:
        value = Decimal(text)
    except InvalidOperation:
        raise ValueError(f"not a timestamp: {text!r}") from None
    if not value.is_finite() or value < 0:
        raise ValueError(f"not a valid timestamp: {text!r}")
    if value > _MAX_STAMP_S:
        raise ValueError(f"timestamp {text!r} is out of range (after the year 2262)")
    return int(value.quantize(_NS, rounding=ROUND_DOWN).scaleb(9))  # <= 19 digits: exact in Decimal


def _lines(path: Path) -> list[tuple[int, list[str]]]:
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise UserInputError(path, "is not a UTF-8 text file") from None
    out = []
    for n, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if line and not line.startswith("#"):
            out.append((n, line.replace(",", " ").split()))
    return out


def read_tum_list(path: str | Path) -> list[tuple[int, str]]:
    """TUM rgb.txt / depth.txt: `timestamp filename` per line -> [(stamp_ns, filename)], sorted."""
    p = require_file(path, "TUM file list")
    out = []
    for n, fields in _lines(p):
        if len(fields) != 2:
            raise UserInputError(p, f"line {n}: expected 'timestamp filename', got {len(fields)} fields")
        try:
            out.append((parse_stamp_ns(fields[0]), fields[1]))
        except ValueError as exc:
            raise UserInputError(p, f"line {n}: {exc}") from None
    out.sort()
    for (a, _), (b, _) in zip(out, out[1:]):
        if a == b:
            raise UserInputError(p, f"duplicate timestamp {a * 1e-9:.6f}")
    return out


def read_tum_trajectory(path: str | Path) -> Trajectory:
    """TUM trajectory: `timestamp tx ty tz qx qy qz qw` per line (camera-to-world)."""
    p = require_file(path, "TUM trajectory")
    stamps, poses = [], []
    for n, fields in _lines(p):
        if len(fields) != 8:
            raise UserInputError(p, f"line {n}: expected 8 values 'timestamp tx ty tz qx qy qz qw', got {len(fields)}")
        try:
            stamp = parse_stamp_ns(fields[0])
            values = np.array([float(v) for v in fields[1:]])
        except ValueError as exc:
            raise UserInputError(p, f"line {n}: {exc}") from None
        if not np.all(np.isfinite(values)):
            raise UserInputError(p, f"line {n}: pose is not finite (NaN or inf)")
        norm = np.linalg.norm(values[3:])
        if not 0.5 < norm < 1.5:
            raise UserInputError(p, f"line {n}: quaternion norm {norm:.3g} is not close to 1")
        stamps.append(stamp)
        poses.append(geometry.pose_matrix(values[:3], values[3:]))
    if not stamps:
        raise UserInputError(p, "contains no poses")
    # A repeated stamp (fr2_desk's ground truth has one) is kept as it is, as evo and the TUM tools do.
    traj = Trajectory.from_lists(stamps, poses)
    return traj


def format_stamp(stamp_ns: int) -> str:
    """Integer nanoseconds -> seconds text that `parse_stamp_ns` reads back exactly: TUM's six decimals,
    nine when the stamp has sub-microsecond digits."""
    seconds, frac = divmod(int(stamp_ns), 1_000_000_000)
    return f"{seconds}.{frac // 1000:06d}" if frac % 1000 == 0 else f"{seconds}.{frac:09d}"


def write_tum_trajectory(path: str | Path, trajectory: Trajectory, comment: str) -> Path:
    """`timestamp tx ty tz qx qy qz qw` per line, after a `# comment` line; read_tum_trajectory reads it back."""
    t, q = geometry.split_pose(trajectory.poses) if len(trajectory) else (np.zeros((0, 3)), np.zeros((0, 4)))
    lines = [f"# {comment}", "# timestamp tx ty tz qx qy qz qw"]
    lines += [format_stamp(s) + " " + " ".join(f"{v:.9f}" for v in (*t[i], *q[i]))
              for i, s in enumerate(trajectory.stamps_ns.tolist())]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def read_matrix(path: str | Path, shape: tuple[int, int], what: str, allow_inf: bool = False) -> np.ndarray | None:
    """A whitespace-separated matrix file (7-Scenes/ScanNet poses and intrinsics).

    With `allow_inf`, a matrix of -inf/inf entries (ScanNet's mark for a lost pose) returns None."""
    p = require_file(path, what)
    rows = [fields for _, fields in _lines(p)]
    if not rows:
        raise UserInputError(p, f"{what} file is empty (expected a {shape[0]}x{shape[1]} matrix)")
    if len({len(r) for r in rows}) != 1:  # checked first: numpy reports ragged rows as a ValueError too
        lengths = ", ".join(str(len(r)) for r in rows[:8]) + (", ..." if len(rows) > 8 else "")
        raise UserInputError(p, f"{what} must be a {shape[0]}x{shape[1]} matrix, got rows of {lengths} values")
    try:
        m = np.array([[float(v) for v in r] for r in rows], dtype=np.float64)
    except ValueError:
        raise UserInputError(p, f"{what} contains a value that is not a number") from None
    if m.shape != shape:
        raise UserInputError(p, f"{what} must be a {shape[0]}x{shape[1]} matrix, got {m.shape[0]}x{m.shape[1]}")
    if allow_inf and np.all(np.isinf(m[:3])):
        return None
    if not np.all(np.isfinite(m)):
        raise UserInputError(p, f"{what} is not finite (NaN or inf)")
    return m


def read_pose_matrix(path: str | Path, allow_inf: bool = False) -> np.ndarray | None:
    """A 4x4 camera-to-world matrix; rejects non-rigid matrices."""
    m = read_matrix(path, (4, 4), "pose", allow_inf=allow_inf)
    if m is None:
        return None
    if not np.allclose(m[3], [0, 0, 0, 1], atol=1e-6):
        raise UserInputError(path, "pose's last row is not 0 0 0 1")
    r = m[:3, :3]
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-3):
        raise UserInputError(path, "pose's rotation block is not orthonormal")
    u, _, vt = np.linalg.svd(r)  # re-orthonormalise the 1e-3 slack away
    m[:3, :3] = u @ vt
    return m
