"""Loading colour and depth images from data-set files, with one-line errors naming the file."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from recorders.errors import UserInputError, require_file
from recorders.messages import ColorSample, DepthSample

# OpenCV would print its own "[ERROR] can't read header" below Python; we report bad files in one line.
cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)

_FORMATS = {b"\x89PNG": "png", b"\xff\xd8\xff": "jpeg"}


def color_sample(path: str | Path, stamp_ns: int, size: tuple[int, int] | None = None) -> ColorSample:
    """Read a PNG/JPEG colour file. Keeps the original bytes for pass-through unless resized to
    `size` (width, height)."""
    p = require_file(path, "colour image")
    data = p.read_bytes()
    fmt = next((f for magic, f in _FORMATS.items() if data.startswith(magic)), None)
    bgr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise UserInputError(p, "is not a readable colour image")
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    if size is not None and (rgb.shape[1], rgb.shape[0]) != tuple(size):
        rgb = cv2.resize(rgb, tuple(size), interpolation=cv2.INTER_AREA)
        return ColorSample(stamp_ns, rgb=rgb)
    return ColorSample(stamp_ns, rgb=rgb, encoded=data if fmt else None, encoded_format=fmt)


def depth_sample(path: str | Path, stamp_ns: int, units_per_metre: float,
                 invalid_values: tuple[int, ...] = ()) -> DepthSample:
    """Read a 16-bit depth PNG whose values are `units_per_metre` per metre -> uint16 millimetres."""
    p = require_file(path, "depth image")
    raw = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise UserInputError(p, "is not a readable depth image")
    if raw.ndim != 2 or raw.dtype != np.uint16:
        raise UserInputError(p, f"depth image must be single-channel 16-bit, got {raw.dtype} with shape {raw.shape}")
    invalid = np.isin(raw, invalid_values) if invalid_values else None
    if units_per_metre == 1000.0:
        mm = raw.copy()
    else:
        mm = np.clip(np.rint(raw.astype(np.float64) * (1000.0 / units_per_metre)), 0, 65535).astype(np.uint16)
    if invalid is not None:
        mm[invalid] = 0
    return DepthSample(stamp_ns, mm)
