"""ScanNet scenes as exported by SensReader (color/N.jpg, depth/N.png, pose/N.txt, intrinsic/) as samples.

ScanNet colour (1296x968) and depth (640x480) come from different cameras. As ScanNet users do,
depth is treated as registered to colour by resizing colour to the depth resolution and using
the depth intrinsics (intrinsic_depth.txt) as the session's K; this is an approximation (the two
fields of view differ slightly), not a reprojection. Stamps are synthesised like 7-Scenes' (see
sevenscenes.py): frame N at SYNTHETIC_EPOCH_NS + N / rate_hz, so frames a `--frame_skip` export
left out keep their gap.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Iterator

import numpy as np

from recorders.errors import UserInputError, require_dir
from recorders.messages import CameraSample, PoseSample, Sample, StaticTransformSample
from recorders.session.info import SessionInfo
from recorders.sources.image_files import color_sample, depth_sample
from recorders.sources.sevenscenes import SYNTHETIC_EPOCH_NS, check_rate, numbered_files, pinhole_K, synthetic_stamp_ns
from recorders.sources.text_formats import read_matrix, read_pose_matrix

_COLOR_NAME = re.compile(r"(\d+)\.jpg")


def read_intrinsic(path: Path) -> np.ndarray:
    """The 3x3 pinhole block of a ScanNet 4x4 intrinsic file; anything else names the file."""
    m = read_matrix(path, (4, 4), "intrinsic matrix")
    K = m[:3, :3]
    if not (K[0, 0] > 0 and K[1, 1] > 0 and K[1, 0] == 0 and np.array_equal(K[2], [0.0, 0.0, 1.0])):
        raise UserInputError(path, "is not a pinhole intrinsic matrix (expected rows 'fx 0 cx', '0 fy cy', '0 0 1')")
    return K.copy()


@dataclass(frozen=True)
class ScanNetFrame:
    number: int
    color: Path
    depth: Path
    pose: Path


@dataclass(frozen=True)
class ScanNetSource:
    """Samples of one exported ScanNet scene, in frame order.

    A pose of -inf values is ScanNet's mark for a frame whose tracking was lost: that pose is
    skipped (the frame's colour and depth are kept), counted in `lost_poses` and the session
    description, and never replaced by an invented one. Pose files are read up front (they are
    small) so a malformed one fails the import before any output exists. Keep `rate_hz` below
    50 Hz: the reader's pose tolerance (20 ms) would otherwise span two frames and interpolate a
    pose across a lost one.
    """

    root: Path
    intrinsics: tuple[float, float, float, float] | None = None  # fx fy cx cy at depth size; None: intrinsic_depth.txt
    rate_hz: float = 30.0

    def __post_init__(self) -> None:
        require_dir(self.root, "ScanNet export folder")
        check_rate(self.rate_hz)
        for sub in ("color", "depth", "pose", "intrinsic"):
            if not (self.root / sub).is_dir():
                raise UserInputError(self.root, f"not a ScanNet SensReader export (no {sub}/ folder)")

    @cached_property
    def frames(self) -> list[ScanNetFrame]:
        """Every colour frame with its depth and pose files; a missing one is an error naming it."""
        out = []
        for n, color in numbered_files(self.root / "color", _COLOR_NAME):
            stem = color.name[: -len(".jpg")]
            f = ScanNetFrame(n, color, self.root / "depth" / f"{stem}.png", self.root / "pose" / f"{stem}.txt")
            for p, what in ((f.depth, "depth image"), (f.pose, "pose file")):
                if not p.is_file():
                    raise UserInputError(p, f"no such {what} (colour frame {color.name} needs it)")
            out.append(f)
        if not out:
            raise UserInputError(self.root / "color", "contains no N.jpg colour frames")
        return out

    @cached_property
    def poses(self) -> list[np.ndarray | None]:
        """Camera-to-world pose per frame; None where ScanNet marked it lost (-inf)."""
        return [read_pose_matrix(f.pose, allow_inf=True) for f in self.frames]

    @property
    def lost_poses(self) -> int:
        return sum(p is None for p in self.poses)

    def camera(self) -> np.ndarray:
        if self.intrinsics is not None:
            return pinhole_K(self.intrinsics)
        return read_intrinsic(self.root / "intrinsic" / "intrinsic_depth.txt")

    def info(self) -> SessionInfo:
        self.camera()  # fail on a malformed intrinsic file before the output is created
        color_k = self.root / "intrinsic" / "intrinsic_color.txt"
        color_note = ""
        if color_k.exists():  # not used (colour takes the depth K), validated and kept for provenance
            K = read_intrinsic(color_k)
            color_note = f"; original colour K fx {K[0, 0]:g} fy {K[1, 1]:g} cx {K[0, 2]:g} cy {K[1, 2]:g}"
        return SessionInfo(
            source_kind="scannet", robot="handheld", camera_model="structure_sensor_scannet", source=str(self.root),
            description=f"ScanNet; colour resized to depth size, depth intrinsics{color_note}; "
                        f"{self.lost_poses} lost poses (-inf) skipped of {len(self.frames)}; "
                        f"stamps synthesised at {self.rate_hz:g} Hz from {SYNTHETIC_EPOCH_NS} ns",
        )

    def samples(self) -> Iterator[Sample | tuple[Sample, ...]]:
        frames, poses, K = self.frames, self.poses, self.camera()
        yield StaticTransformSample(synthetic_stamp_ns(frames[0].number, self.rate_hz, frames[0].color), np.eye(4))
        size: tuple[int, int] | None = None
        for f, T in zip(frames, poses):
            t = synthetic_stamp_ns(f.number, self.rate_hz, f.color)
            d = depth_sample(f.depth, t, 1000.0)
            h, w = d.depth_mm.shape
            if size is None:
                size = (w, h)
            elif (w, h) != size:
                raise UserInputError(f.depth, f"is {w}x{h} but the scene's first depth image is {size[0]}x{size[1]}")
            yield (CameraSample(t, K, w, h), color_sample(f.color, t, size))
            yield d
            if T is not None:
                yield PoseSample(t, "ground_truth", T)
