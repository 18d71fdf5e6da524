"""Kinect v1 geometry: factory intrinsics, the IR camera's disparity, and depth registration to colour.

Hardware can register depth itself (libfreenect's FREENECT_DEPTH_REGISTERED uses each unit's own
tables); fakenect replays only raw 11-bit disparity, and so does a recording made with
`fakenect-record`. For those the depth is converted here: disparity -> metres in the IR camera
(Burrus's inverse-linear fit), then forward-projected into the colour camera with a z-buffer.
The defaults are the published factory values the ROS openni/freenect drivers ship.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from recorders.pinhole import KINECT_V1_COLOR, intrinsics_matrix, ray_grid

WIDTH, HEIGHT = 640, 480  # both Kinect v1 streams at FREENECT_RESOLUTION_MEDIUM
RAW_INVALID = 2047  # 11-bit disparity: no reading
# depth_m = 1 / (raw * A + B) (N. Burrus, Kinect calibration, OpenKinect wiki)
DISPARITY_A = -0.0030711016
DISPARITY_B = 3.3309495161
MIN_DEPTH_M, MAX_DEPTH_M = 0.3, 10.0


@dataclass(frozen=True)
class KinectCalibration:
    """Colour (RGB) and IR (depth) pinhole cameras at 640x480 and the IR -> colour offset.

    `ir_to_color_m` is where the colour camera's centre lies in the IR camera's optical frame:
    the colour camera sits 2.5 cm to the IR camera's right (+x)."""

    color_fx: float = KINECT_V1_COLOR[0]
    color_fy: float = KINECT_V1_COLOR[1]
    color_cx: float = KINECT_V1_COLOR[2]
    color_cy: float = KINECT_V1_COLOR[3]
    ir_fx: float = 575.8
    ir_fy: float = 575.8
    ir_cx: float = 314.5
    ir_cy: float = 235.5
    ir_to_color_m: tuple[float, float, float] = (0.025, 0.0, 0.0)

    @property
    def K_color(self) -> np.ndarray:
        return intrinsics_matrix(self.color_fx, self.color_fy, self.color_cx, self.color_cy)

    @property
    def K_ir(self) -> np.ndarray:
        return intrinsics_matrix(self.ir_fx, self.ir_fy, self.ir_cx, self.ir_cy)

    def with_color_intrinsics(self, fx: float, fy: float, cx: float, cy: float) -> "KinectCalibration":
        return KinectCalibration(fx, fy, cx, cy, self.ir_fx, self.ir_fy, self.ir_cx, self.ir_cy, self.ir_to_color_m)


def disparity_to_m(raw: np.ndarray) -> np.ndarray:
    """(H, W) 11-bit raw disparity -> float32 metres, 0 where there is no (plausible) reading."""
    raw = np.asarray(raw)
    denom = raw.astype(np.float64) * DISPARITY_A + DISPARITY_B
    with np.errstate(divide="ignore"):
        z = np.where(denom > 0, 1.0 / np.where(denom > 0, denom, 1.0), 0.0)
    valid = (raw < RAW_INVALID) & (z >= MIN_DEPTH_M) & (z <= MAX_DEPTH_M)
    return np.where(valid, z, 0.0).astype(np.float32)


def m_to_disparity(depth_m: np.ndarray) -> np.ndarray:
    """Inverse of `disparity_to_m` (rounded to the sensor's integer steps): uint16, 2047 = no reading."""
    z = np.asarray(depth_m, dtype=np.float64)
    valid = (z >= MIN_DEPTH_M) & (z <= MAX_DEPTH_M)
    raw = np.round((1.0 / np.where(valid, z, 1.0) - DISPARITY_B) / DISPARITY_A)
    raw = np.where(valid, np.clip(raw, 0, RAW_INVALID - 1), RAW_INVALID)
    return raw.astype(np.uint16)


@lru_cache(maxsize=8)
def _ray_grid(fx: float, fy: float, cx: float, cy: float, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel x/z and y/z of a pinhole camera, flattened (float32): reused every frame."""
    rays = ray_grid(intrinsics_matrix(fx, fy, cx, cy), h, w).astype(np.float32)
    return rays[..., 0].ravel(), rays[..., 1].ravel()


def reproject_depth(depth_m: np.ndarray, K_src: np.ndarray, K_dst: np.ndarray, dst_centre_in_src: np.ndarray,
                    shape: tuple[int, int], splat: int = 1) -> np.ndarray:
    """Depth seen by camera `src` -> depth seen by camera `dst` (same orientation, centre at
    `dst_centre_in_src`), nearest surface wins. `splat` > 1 writes each point to a splat x splat
    block, which closes the cracks of a magnifying reprojection."""
    flat = depth_m.reshape(-1)
    idx = np.flatnonzero(flat > 0)
    xr, yr = _ray_grid(float(K_src[0, 0]), float(K_src[1, 1]), float(K_src[0, 2]), float(K_src[1, 2]), *depth_m.shape)
    z = flat[idx].astype(np.float32)
    t = np.asarray(dst_centre_in_src, dtype=np.float32)
    x = xr[idx] * z - t[0]
    y = yr[idx] * z - t[1]
    z -= t[2]
    h, w = shape
    out = np.full(h * w, np.inf, dtype=np.float32)
    ok = z > 1e-6
    if not ok.all():
        x, y, z = x[ok], y[ok], z[ok]
    inv_z = 1.0 / z
    ud = x * inv_z * np.float32(K_dst[0, 0]) + np.float32(K_dst[0, 2])
    vd = y * inv_z * np.float32(K_dst[1, 1]) + np.float32(K_dst[1, 2])
    offsets = [(0.0, 0.0)] if splat <= 1 else [(dx - (splat - 1) / 2, dy - (splat - 1) / 2)
                                               for dy in range(splat) for dx in range(splat)]
    for dx, dy in offsets:
        ui = np.rint(ud + np.float32(dx)).astype(np.int32)
        vi = np.rint(vd + np.float32(dy)).astype(np.int32)
        inside = (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
        np.minimum.at(out, vi[inside] * w + ui[inside], z[inside])
    out[~np.isfinite(out)] = 0.0
    return out.reshape(h, w)


def register_disparity(raw: np.ndarray, calibration: KinectCalibration) -> np.ndarray:
    """Raw 11-bit disparity of the IR camera -> (480, 640) uint16 millimetres in the colour camera."""
    depth_ir = disparity_to_m(raw)
    depth = reproject_depth(depth_ir, calibration.K_ir, calibration.K_color,
                            np.asarray(calibration.ir_to_color_m, dtype=np.float64), (HEIGHT, WIDTH))
    return np.round(depth * 1000.0).astype(np.uint16)


def unregister_depth(depth_mm: np.ndarray, calibration: KinectCalibration) -> np.ndarray:
    """Colour-registered millimetres -> the raw disparity the IR camera would have seen (for writing
    fakenect dumps from registered data sets)."""
    depth_ir = reproject_depth(depth_mm.astype(np.float64) / 1000.0, calibration.K_color, calibration.K_ir,
                               -np.asarray(calibration.ir_to_color_m, dtype=np.float64), (HEIGHT, WIDTH), splat=2)
    return m_to_disparity(depth_ir)
