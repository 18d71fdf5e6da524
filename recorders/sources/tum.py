"""TUM RGB-D data set folders (rgb.txt, depth.txt, groundtruth.txt) as session samples."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from recorders.errors import UserInputError, require_dir
from recorders.pinhole import KINECT_V1_COLOR
from recorders.messages import CameraSample, PoseSample, Sample, StaticTransformSample
from recorders.session.info import SessionInfo
from recorders.sources.image_files import color_sample, depth_sample
from recorders.sources.text_formats import read_tum_list, read_tum_trajectory

# Calibrations published with the benchmark (colour camera; depth is registered to it).
TUM_CAMERAS = {
    "fr1": ((517.3, 516.5, 318.6, 255.3), (0.2624, -0.9531, -0.0054, 0.0026, 1.1633)),
    "fr2": ((520.9, 521.0, 325.1, 249.7), (0.2312, -0.7849, -0.0033, -0.0001, 0.9172)),
    "fr3": ((535.4, 539.2, 320.1, 247.6), (0.0, 0.0, 0.0, 0.0, 0.0)),
}
TUM_DEFAULT_CAMERA = (KINECT_V1_COLOR, (0.0,) * 5)  # the benchmark's "ROS default"
TUM_DEPTH_UNITS_PER_M = 5000.0


@dataclass(frozen=True)
class TumSource:
    """Samples of one TUM sequence folder, in time order, loaded lazily."""

    root: Path
    intrinsics: tuple[float, float, float, float] | None = None  # fx fy cx cy; None: from the folder

    def __post_init__(self) -> None:
        require_dir(self.root, "TUM sequence folder")
        for name in ("rgb.txt", "depth.txt"):
            if not (self.root / name).is_file():
                raise UserInputError(self.root, f"not a TUM sequence folder (no {name})")

    def camera_name(self) -> str:
        """fr1/fr2/fr3 from the list header or the folder name, else 'default'."""
        header = (self.root / "rgb.txt").read_text(encoding="utf-8", errors="replace")[:500]
        for text in (header, self.root.name):
            m = re.search(r"(?:freiburg|fr)([123])", text)
            if m:
                return f"fr{m.group(1)}"
        return "default"

    def camera(self) -> tuple[np.ndarray, tuple[float, ...]]:
        name = self.camera_name()
        (fx, fy, cx, cy), dist = TUM_CAMERAS.get(name, TUM_DEFAULT_CAMERA)
        if self.intrinsics is not None:
            (fx, fy, cx, cy), dist = self.intrinsics, (0.0,) * 5
        return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), dist

    def info(self) -> SessionInfo:
        return SessionInfo(source_kind="tum", robot="handheld", camera_model=f"kinect_v1_tum_{self.camera_name()}",
                           source=str(self.root))

    def samples(self) -> Iterator[Sample | tuple[Sample, ...]]:
        colors = read_tum_list(self.root / "rgb.txt")
        depths = read_tum_list(self.root / "depth.txt")
        if not colors:
            raise UserInputError(self.root / "rgb.txt", "lists no images")
        if not depths:
            raise UserInputError(self.root / "depth.txt", "lists no images")
        gt_path = self.root / "groundtruth.txt"
        gt = read_tum_trajectory(gt_path) if gt_path.exists() else None
        K, dist = self.camera()
        events: list[tuple[int, int, int]] = [(t, 0, i) for i, (t, _) in enumerate(colors)]
        events += [(t, 1, i) for i, (t, _) in enumerate(depths)]
        if gt is not None:
            events += [(int(t), 2, i) for i, t in enumerate(gt.stamps_ns)]
        events.sort()
        yield StaticTransformSample(events[0][0], np.eye(4))  # handheld: the "base" is the camera
        size = None
        for t, kind, i in events:
            if kind == 0:
                c = color_sample(self.root / colors[i][1], t)
                h, w = c.rgb.shape[:2]
                if size is None:
                    size = (w, h)
                yield (CameraSample(t, K, w, h, dist), c)
            elif kind == 1:
                yield depth_sample(self.root / depths[i][1], t, TUM_DEPTH_UNITS_PER_M)
            else:
                yield PoseSample(t, "ground_truth", gt.poses[i])
