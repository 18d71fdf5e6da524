"""Microsoft 7-Scenes sequence folders (seq-XX/frame-NNNNNN.{color.png,depth.png,pose.txt}) as samples.
Derived distributions re-encode colour as frame-NNNNNN.color.jpg; both are read.

7-Scenes has no timestamps, so they are synthesised: frame number N is stamped
SYNTHETIC_EPOCH_NS + N / rate_hz. The epoch is fixed (1 s after the Unix epoch) so that importing
the same folder twice gives identical sessions, it is plainly not a wall-clock time, and it is not
0 (which ROS tools read as "unset / latest"). Stamping by frame number rather than by position
keeps the gap of any frame an export left out. ScanNet (scannet.py) shares these helpers.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from recorders.errors import UserInputError, require_dir
from recorders.messages import CameraSample, PoseSample, Sample, StaticTransformSample
from recorders.session.info import SessionInfo
from recorders.sources.image_files import color_sample, depth_sample
from recorders.sources.text_formats import read_pose_matrix

SYNTHETIC_EPOCH_NS = 1_000_000_000
MAX_RATE_HZ = 1e6  # beyond this, synthesised stamps of neighbouring frames would be < 1 us apart
# The data set's documented approximation of its Kinect v1 colour camera (640x480).
SEVENSCENES_INTRINSICS = (585.0, 585.0, 320.0, 240.0)
SEVENSCENES_INVALID_DEPTH = 65535  # the data set's "no reading"; stored as 0 like every session
_COLOR_NAME = re.compile(r"frame-(\d+)\.color\.(?:png|jpg|jpeg)")


def check_rate(rate_hz: float) -> float:
    """The frame rate used to synthesise stamps, or a UserInputError (it comes from `--rate`)."""
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and 0 < rate_hz <= MAX_RATE_HZ):
        raise UserInputError(None, f"--rate must be a frame rate in (0, {MAX_RATE_HZ:g}] Hz, got {rate_hz!r}")
    return float(rate_hz)


def synthetic_stamp_ns(number: int, rate_hz: float, path: Path) -> int:
    """Stamp of frame `number` (see the module docstring); `path` is named if it overflows int64."""
    stamp = SYNTHETIC_EPOCH_NS + round(number * 1e9 / rate_hz)
    if stamp >= 2**63:
        raise UserInputError(path, f"frame number {number} is too large for a {rate_hz:g} Hz timestamp")
    return stamp


def numbered_files(folder: Path, pattern: re.Pattern[str]) -> list[tuple[int, Path]]:
    """Files of `folder` whose whole name matches `pattern` (group 1: the frame number), sorted by
    number (not by name: unpadded numbers sort wrongly as text). Two names for one number is an error."""
    found: dict[int, Path] = {}
    for p in folder.iterdir():
        m = pattern.fullmatch(p.name)
        if m is None or not p.is_file():
            continue
        n = int(m.group(1))
        if n in found:
            raise UserInputError(p, f"frame number {n} also belongs to {found[n].name}")
        found[n] = p
    return sorted(found.items())


def pinhole_K(intrinsics: tuple[float, float, float, float]) -> np.ndarray:
    fx, fy, cx, cy = intrinsics
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class SevenScenesSource:
    """Samples of one 7-Scenes sequence (a seq-XX folder), in frame order, loaded lazily.

    7-Scenes depth is NOT registered to colour (the data set's known limitation: the Kinect's depth
    and colour cameras are uncalibrated against each other); it is stored as given, so pixel
    (u, v) of depth and colour can be a few pixels apart. Poses are camera-to-world ground truth.
    """

    root: Path
    intrinsics: tuple[float, float, float, float] | None = None  # fx fy cx cy; None: SEVENSCENES_INTRINSICS
    rate_hz: float = 30.0

    def __post_init__(self) -> None:
        require_dir(self.root, "7-Scenes sequence folder")
        check_rate(self.rate_hz)
        if not any(_COLOR_NAME.fullmatch(p.name) for p in self.root.iterdir()):
            seqs = sorted(p.name for p in self.root.glob("seq-*") if p.is_dir())
            hint = f" (pass one of its sequences: {', '.join(seqs)})" if seqs else ""
            raise UserInputError(self.root, f"not a 7-Scenes sequence folder (no frame-NNNNNN.color.png or .jpg){hint}")

    def frames(self) -> list[tuple[int, Path, Path, Path]]:
        """(number, colour, depth, pose) per frame; a colour frame without its depth or pose is an
        error, found before anything is decoded."""
        out = []
        for n, color in numbered_files(self.root, _COLOR_NAME):
            prefix = color.name[: color.name.index(".color.")]
            depth, pose = self.root / f"{prefix}.depth.png", self.root / f"{prefix}.pose.txt"
            for p, what in ((depth, "depth image"), (pose, "pose file")):
                if not p.is_file():
                    raise UserInputError(p, f"no such {what} (colour frame {color.name} needs it)")
            out.append((n, color, depth, pose))
        if not out:
            raise UserInputError(self.root, "contains no frame-NNNNNN.color.png or .jpg files")
        return out

    def camera(self) -> np.ndarray:
        return pinhole_K(self.intrinsics if self.intrinsics is not None else SEVENSCENES_INTRINSICS)

    def info(self) -> SessionInfo:
        return SessionInfo(source_kind="7scenes", robot="handheld", camera_model="kinect_v1_7scenes",
                           source=str(self.root),
                           description=f"7-Scenes; depth not registered to colour (stored as given); "
                                       f"stamps synthesised at {self.rate_hz:g} Hz from {SYNTHETIC_EPOCH_NS} ns")

    def samples(self) -> Iterator[Sample | tuple[Sample, ...]]:
        frames = self.frames()
        K = self.camera()
        yield StaticTransformSample(synthetic_stamp_ns(frames[0][0], self.rate_hz, frames[0][1]), np.eye(4))  # handheld
        size: tuple[int, int] | None = None
        for n, color, depth, pose in frames:
            t = synthetic_stamp_ns(n, self.rate_hz, color)
            c = color_sample(color, t)
            h, w = c.rgb.shape[:2]
            if size is None:
                size = (w, h)
            elif (w, h) != size:
                raise UserInputError(color, f"is {w}x{h} but the sequence's first frame is {size[0]}x{size[1]}")
            d = depth_sample(depth, t, 1000.0, (SEVENSCENES_INVALID_DEPTH,))
            if d.depth_mm.shape != (h, w):
                raise UserInputError(depth, f"is {d.depth_mm.shape[1]}x{d.depth_mm.shape[0]} but its colour frame is {w}x{h}")
            T = read_pose_matrix(pose)
            yield (CameraSample(t, K, w, h), c)
            yield d
            yield PoseSample(t, "ground_truth", T)
