"""A fakenect dump made from real TUM frames, as if fakenect-record had captured them on a Kinect.

Colour goes in as it is; the registered depth is taken back to what the IR camera would have
seen (inverse registration, metres -> raw 11-bit disparity), so a replay through the recorder
must undo both steps to give the original depth back.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from recorders.kinect.calibration import KinectCalibration, unregister_depth
from recorders.kinect.fakenect_dump import write_dump
from recorders.sources.text_formats import read_tum_list

TUM_DEPTH_PER_MM = 5.0  # TUM depth PNGs hold 5000 per metre


def tum_frames(tum_dir: Path, n: int) -> tuple[list[tuple[int, np.ndarray]], list[tuple[int, np.ndarray]]]:
    """The first `n` colour (RGB) and depth (mm) frames of a TUM sequence with their stamps (ns)."""
    colors = [(t, cv2.cvtColor(cv2.imread(str(tum_dir / f)), cv2.COLOR_BGR2RGB))
              for t, f in read_tum_list(tum_dir / "rgb.txt")[:n]]
    depths = [(t, np.round(cv2.imread(str(tum_dir / f), cv2.IMREAD_UNCHANGED) / TUM_DEPTH_PER_MM).astype(np.uint16))
              for t, f in read_tum_list(tum_dir / "depth.txt")[:n]]
    return colors, depths


def write_teddy_dump(tum_dir: Path, out: Path, n: int = 30,
                     calibration: KinectCalibration = KinectCalibration()) -> tuple[Path, list, list]:
    """Dump of the first `n` frame pairs; returns (folder, colours, depths) as `tum_frames` gives them.
    Device timestamps count in 1/60e6 s from an arbitrary start near the 32-bit wrap."""
    colors, depths = tum_frames(tum_dir, n)
    t0 = colors[0][0]
    start = (1 << 32) - 30_000_000

    def device_ts(t: int) -> int:
        return (start + (t - t0) * 60 // 1000) % (1 << 32)

    frames = [("r", t, rgb) for t, rgb in colors] + [("d", t, unregister_depth(d, calibration)) for t, d in depths]
    frames.sort(key=lambda f: f[1])
    write_dump(out, [(k, t, device_ts(t), image) for k, t, image in frames])
    return out, colors, depths
