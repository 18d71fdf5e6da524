"""The fakenect dump format (libfreenect's `fakenect-record`): read its index, write one.

A dump is a folder of `r-TIME-TS.ppm` (RGB, one-line header), `d-TIME-TS.pgm` (raw 11-bit
disparity, native-endian uint16, one-line header) and `a-TIME-TS.dump` (accelerometer) files listed
in INDEX.txt; TIME is the recording host's clock in seconds, TS the device timestamp. Replaying it
through fakenect gives the device timestamps only, so the index maps them back to host time.
"""

from __future__ import annotations

import bisect
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from recorders.errors import UserInputError
from recorders.kinect.calibration import HEIGHT, WIDTH
from recorders.sources.text_formats import parse_stamp_ns

_NAME = re.compile(r"^([rda])-(\d+(?:\.\d*)?)-(\d+)")
_PAYLOAD = {"r": WIDTH * HEIGHT * 3, "d": WIDTH * HEIGHT * 2}


@dataclass(frozen=True)
class DumpEntry:
    kind: str  # "r" colour, "d" depth, "a" accelerometer
    time_ns: int  # the recording host's clock, parsed exactly (no float rounding)
    device_ts: int
    name: str


@dataclass
class DumpIndex:
    """INDEX.txt in replay order, with per-stream lookups that move forward from a position (device
    timestamps wrap at 2^32, so a value can recur in a long dump)."""

    folder: Path
    entries: list[DumpEntry]
    _streams: dict[str, list[int]] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        for i, e in enumerate(self.entries):
            self._streams.setdefault(e.kind, []).append(i)

    def stream(self, kind: str) -> list[int]:
        """Positions in `entries` of the `kind` frames."""
        return self._streams.get(kind, [])

    def next_position(self, kind: str, after: int) -> int | None:
        """Position of the first `kind` frame after position `after` (-1: from the start), or None."""
        positions = self.stream(kind)
        k = bisect.bisect_right(positions, after)
        return positions[k] if k < len(positions) else None

    def find(self, kind: str, device_ts: int, after: int) -> int | None:
        """Position of the first `kind` frame after `after` with this device timestamp, or None."""
        positions = self.stream(kind)
        for pos in positions[bisect.bisect_right(positions, after):]:
            if self.entries[pos].device_ts == device_ts:
                return pos
        return None

    def count_up_to(self, kind: str, position: int) -> int:
        """How many `kind` frames lie at or before `position`."""
        return bisect.bisect_right(self.stream(kind), position)


def _header_length(path: Path, magic: bytes) -> int:
    with path.open("rb") as f:
        line = f.readline(64)
    if not line.startswith(magic) or not line.endswith(b"\n"):
        raise UserInputError(path, f"not a fakenect {magic.decode()} frame (expected a one-line {magic.decode()} header)")
    return len(line)


def read_index(folder: str | Path) -> DumpIndex:
    """Parse and check a dump: every listed frame present, complete and 640x480."""
    folder = Path(folder)
    index = folder / "INDEX.txt"
    if not folder.is_dir():
        raise UserInputError(folder, "no such fakenect dump folder")
    if not index.is_file():
        raise UserInputError(folder, "not a fakenect dump (no INDEX.txt; make one with `fakenect-record DIR`)")
    entries = []
    for lineno, line in enumerate(index.read_text(errors="replace").splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        m = _NAME.match(line)
        if not m:
            raise UserInputError(index, f"line {lineno}: {line!r} is not a TYPE-TIME-TIMESTAMP file name")
        entries.append(DumpEntry(m.group(1), parse_stamp_ns(m.group(2)), int(m.group(3)), line))
    if not any(e.kind == "r" for e in entries) or not any(e.kind == "d" for e in entries):
        raise UserInputError(index, "lists no colour (r-) or no depth (d-) frames")
    for e in entries:
        path = folder / e.name
        if not path.is_file():
            raise UserInputError(path, "listed in INDEX.txt but missing")
        if e.kind in _PAYLOAD:
            head = _header_length(path, b"P6" if e.kind == "r" else b"P5")
            if path.stat().st_size != head + _PAYLOAD[e.kind]:
                raise UserInputError(path, f"is {path.stat().st_size - head} bytes after its header, expected "
                                           f"{_PAYLOAD[e.kind]} (a truncated dump, or not {WIDTH}x{HEIGHT})")
    return DumpIndex(folder, entries)


def load_frame(index: DumpIndex, entry: DumpEntry) -> np.ndarray:
    """The image of one r- or d- entry: (480, 640, 3) uint8 RGB or (480, 640) uint16 raw disparity."""
    data = (index.folder / entry.name).read_bytes()
    payload = data[data.index(b"\n") + 1:]
    if entry.kind == "r":
        return np.frombuffer(payload, dtype=np.uint8).reshape(HEIGHT, WIDTH, 3).copy()
    if entry.kind == "d":
        return np.frombuffer(payload, dtype="=u2").reshape(HEIGHT, WIDTH).copy()
    raise ValueError(f"{entry.name} is not an image frame")


def _seconds_text(time_ns: int) -> str:
    return f"{time_ns // 1_000_000_000}.{time_ns % 1_000_000_000 // 1000:06d}"


def write_dump(folder: str | Path, frames: Iterable[tuple[str, int, int, np.ndarray]]) -> Path:
    """Write ("r", time_ns, ts, rgb (480, 640, 3) uint8) / ("d", time_ns, ts, raw (480, 640) uint16)
    frames as fakenect-record does, in the order given."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    names = []
    for kind, time_ns, ts, image in frames:
        if kind == "r":
            name, header, payload = f"r-{_seconds_text(time_ns)}-{ts}.ppm", f"P6 {WIDTH} {HEIGHT} 255\n", image.astype(np.uint8)
        elif kind == "d":
            name, header, payload = f"d-{_seconds_text(time_ns)}-{ts}.pgm", f"P5 {WIDTH} {HEIGHT} 65535\n", image.astype("=u2")
        else:
            raise ValueError(f"unknown frame kind {kind!r}")
        if payload.nbytes != _PAYLOAD[kind]:
            raise ValueError(f"{kind} frame must be {WIDTH}x{HEIGHT}")
        (folder / name).write_bytes(header.encode() + payload.tobytes())
        names.append(name)
    (folder / "INDEX.txt").write_text("".join(n + "\n" for n in names))
    return folder
