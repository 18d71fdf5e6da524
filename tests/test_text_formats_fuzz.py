"""Fuzzing the data-set text parsers: any file either parses to a valid result or is a UserInputError
(one line for the user, never a traceback), and valid TUM trajectories survive a round trip exactly.

Files are written in a TemporaryDirectory per example: hypothesis reruns a test body many times,
which a function-scoped tmp_path fixture would not follow.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from recorders.errors import UserInputError
from recorders.sources.text_formats import (
    parse_stamp_ns,
    read_matrix,
    read_pose_matrix,
    read_tum_list,
    read_tum_trajectory,
)
from recorders.trajectory import Trajectory

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
INT64_MAX = 2**63 - 1

# Tokens that real (and broken) data-set files contain, so that fuzzing reaches past the first check.
TOKENS = st.sampled_from([
    "0", "1", "-1", "0.5", "1341841873.273798", "1e3", "1e999999", "1E+1000000", "9" * 25, "1e-400",
    "nan", "NaN", "-inf", "inf", "Infinity", "sNaN", "0x1p3", "1_000", "-0", "0.0000000001", "١٢٣",
    "rgb/1.png", "#", "x", ",", "", "\t", "\u00a0", "\u2028",
])
TOKEN_TEXT = st.lists(st.lists(TOKENS, max_size=18).map(" ".join), max_size=6).map("\n".join)
ANY_TEXT = st.one_of(st.text(), TOKEN_TEXT)


def _parse(content: str | bytes, parser: Callable[[Path], Any]) -> Any:
    """Write `content` to a file and parse it; a UserInputError is returned, not raised."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "input.txt"
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8", newline="")
        try:
            return parser(path)
        except UserInputError as exc:
            assert str(path) in str(exc) and "\n" not in str(exc).strip()
            return exc


def _assert_rigid(T: np.ndarray) -> None:
    assert T.shape == (4, 4) and np.all(np.isfinite(T))
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])


@FUZZ
@given(ANY_TEXT)
@example("1e999999 rgb/1.png\n")
@example("99999999999999999999 a.png\n99999999999999999999 b.png\n")
def test_tum_list_fuzz(text: str) -> None:
    out = _parse(text, read_tum_list)
    if isinstance(out, UserInputError):
        return
    stamps = [t for t, _ in out]
    assert all(isinstance(t, int) and 0 <= t <= INT64_MAX for t in stamps)
    assert stamps == sorted(set(stamps))
    assert all(isinstance(name, str) and name for _, name in out)


@FUZZ
@given(ANY_TEXT)
@example("1e999999 0 0 0 0 0 0 1\n")
@example("99999999999999999999 0 0 0 0 0 0 1\n")
def test_tum_trajectory_fuzz(text: str) -> None:
    out = _parse(text, read_tum_trajectory)
    if isinstance(out, UserInputError):
        return
    assert isinstance(out, Trajectory) and len(out) >= 1
    assert out.stamps_ns.dtype == np.int64 and np.all(np.diff(out.stamps_ns) > 0) and out.stamps_ns[0] >= 0
    for T in out.poses:
        _assert_rigid(T)


@FUZZ
@given(ANY_TEXT, st.booleans())
@example("1 2 3\n4 5\n", False)
@example("", False)
def test_matrix_fuzz(text: str, allow_inf: bool) -> None:
    out = _parse(text, lambda p: read_matrix(p, (4, 4), "pose", allow_inf=allow_inf))
    if isinstance(out, UserInputError):
        return
    if out is None:
        assert allow_inf
        return
    assert out.shape == (4, 4) and out.dtype == np.float64 and np.all(np.isfinite(out))


@FUZZ
@given(st.one_of(ANY_TEXT, st.binary()))
def test_pose_matrix_fuzz(content: str | bytes) -> None:
    out = _parse(content, lambda p: read_pose_matrix(p, allow_inf=True))
    if out is not None and not isinstance(out, UserInputError):
        _assert_rigid(out)


@FUZZ
@given(st.binary())
def test_binary_files_fuzz(data: bytes) -> None:
    for parser in (read_tum_list, read_tum_trajectory, lambda p: read_matrix(p, (3, 3), "intrinsic matrix")):
        _parse(data, parser)


def _rotation(q: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) -> rotation matrix, written out independently of geometry.py."""
    x, y, z, w = q
    return np.array([
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ])


FINITE = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_infinity=False)
QUATERNION = (st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4)
              .map(np.array).filter(lambda q: np.linalg.norm(q) > 0.1).map(lambda q: q / np.linalg.norm(q)))


@st.composite
def tum_trajectories(draw: st.DrawFn) -> tuple[str, list[int], list[np.ndarray]]:
    """A valid TUM trajectory file (lines in any order, optional comments and commas) and what it
    must parse to: stamps in exact ns (4-6 decimals, increasing, unique) and the poses."""
    decimals = draw(st.integers(4, 6))
    ticks = sorted(draw(st.sets(st.integers(0, 2 * 10**9 * 10**decimals), min_size=1, max_size=20)))
    stamps, poses, lines = [], [], []
    for k in ticks:
        t, q = np.array(draw(st.tuples(FINITE, FINITE, FINITE))), draw(QUATERNION)
        text = f"{k // 10**decimals}.{k % 10**decimals:0{decimals}d}"
        sep = draw(st.sampled_from([" ", "\t", ", "]))
        lines.append(sep.join([text, *map(repr, t.tolist()), *map(repr, q.tolist())]))
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = _rotation(q), t
        stamps.append(k * 10 ** (9 - decimals))
        poses.append(T)
    order = draw(st.permutations(range(len(lines))))
    body = [lines[i] for i in order]
    if draw(st.booleans()):
        body.insert(0, "# timestamp tx ty tz qx qy qz qw")
    return "\n".join(body) + draw(st.sampled_from(["", "\n", "\r\n"])), stamps, poses


@FUZZ
@given(tum_trajectories())
def test_tum_trajectory_round_trip(case: tuple[str, list[int], list[np.ndarray]]) -> None:
    text, stamps, poses = case
    traj = _parse(text, read_tum_trajectory)
    assert isinstance(traj, Trajectory), traj
    assert traj.stamps_ns.tolist() == stamps
    np.testing.assert_allclose(traj.poses, np.array(poses), rtol=0, atol=1e-9)


@FUZZ
@given(st.integers(0, 9_223_372_035), st.text("0123456789", max_size=9), st.integers(0, 3))
def test_parse_stamp_ns_exact(seconds: int, fraction: str, zeros: int) -> None:
    text = "0" * zeros + str(seconds) + ("." + fraction if fraction else "")
    expected = seconds * 10**9 + (int(fraction) * 10 ** (9 - len(fraction)) if fraction else 0)
    assert parse_stamp_ns(text) == expected


@FUZZ
@given(st.one_of(st.text(), TOKENS))
def test_parse_stamp_ns_valid_or_value_error(text: str) -> None:
    try:
        ns = parse_stamp_ns(text)
    except ValueError:
        return
    assert isinstance(ns, int) and 0 <= ns <= INT64_MAX


def test_messages_say_what_is_wrong() -> None:
    """What fuzzing turned up besides crashes: ragged and empty matrices were reported as 'not a
    number' / 'ragged rows', and a stamp past int64 crashed (decimal.Overflow, numpy OverflowError)."""
    cases = [
        (lambda p: read_matrix(p, (4, 4), "pose"), "1 0 0 0\n0 1 0\n", "rows of 4, 3 values"),
        (lambda p: read_matrix(p, (4, 4), "pose"), "# nothing\n", "empty"),
        (read_tum_list, "1e999999 rgb/1.png\n", "out of range"),
        (read_tum_trajectory, "99999999999 0 0 0 0 0 0 1\n", "out of range"),
    ]
    for parser, text, words in cases:
        out = _parse(text, parser)
        assert isinstance(out, UserInputError) and words in str(out), out
    assert parse_stamp_ns("9223372036.854775807") == INT64_MAX
    assert parse_stamp_ns("0.9999999999") == 999_999_999  # below 1 ns: dropped, not rounded up
