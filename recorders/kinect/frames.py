"""Kinect v1 frames -> session samples: colour resized, depth registered (when raw) and resized,
the camera's intrinsics and its mounting on the robot."""

from __future__ import annotations

import cv2
import numpy as np

from recorders.kinect.calibration import HEIGHT, WIDTH, KinectCalibration, register_disparity
from recorders.pinhole import scale_intrinsics
from recorders.messages import CameraSample, ColorSample, DepthSample, Sample, StaticTransformSample
from recorders.session.info import SessionInfo

RESOLUTIONS = {(WIDTH, HEIGHT): 1, (320, 240): 2, (160, 120): 4}
DEPTH_MODES = ("registered", "disparity")
# The Jackal's Kinect mast: 0.5 m above base_link, 0.1 m ahead, looking forward (optical z = base x).
DEFAULT_MOUNT = (0.10, 0.0, 0.50, 0.0)  # x, y, z (m), pitch down (rad)


def mount_transform(x: float, y: float, z: float, pitch_down: float = 0.0) -> np.ndarray:
    """base_link -> camera_color_optical_frame for a forward-looking camera pitched down by `pitch_down`."""
    optical = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # columns: optical x, y, z in base
    c, s = np.cos(pitch_down), np.sin(pitch_down)
    pitch = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # about base y: +pitch tilts z down
    T = np.eye(4)
    T[:3, :3] = pitch @ optical
    T[:3, 3] = [x, y, z]
    return T


def downscale_color(rgb: np.ndarray, factor: int) -> np.ndarray:
    if factor == 1:
        return rgb
    return cv2.resize(rgb, (rgb.shape[1] // factor, rgb.shape[0] // factor), interpolation=cv2.INTER_AREA)


def downscale_depth(depth_mm: np.ndarray, factor: int) -> np.ndarray:
    """Median of the valid readings in each factor x factor block (0 when half or more are missing):
    no depth is invented between a foreground edge and the wall behind it."""
    if factor == 1:
        return depth_mm
    h, w = depth_mm.shape[0] // factor, depth_mm.shape[1] // factor
    blocks = depth_mm[: h * factor, : w * factor].reshape(h, factor, w, factor).transpose(0, 2, 1, 3).reshape(h, w, -1)
    blocks = np.sort(blocks, axis=-1)
    n = blocks.shape[-1]
    zeros = (blocks == 0).sum(axis=-1)
    valid = n - zeros
    pick = np.clip(zeros + np.maximum(valid - 1, 0) // 2, 0, n - 1)
    out = np.take_along_axis(blocks, pick[..., None], axis=-1)[..., 0]
    return np.where(valid * 2 > n, out, 0).astype(np.uint16)


class KinectFrames:
    """One conversion for every Kinect path (live, replay, dump import)."""

    def __init__(self, resolution: tuple[int, int] = (WIDTH, HEIGHT), depth_mode: str = "registered",
                 calibration: KinectCalibration = KinectCalibration(),
                 mount: tuple[float, float, float, float] = DEFAULT_MOUNT) -> None:
        self.resolution = tuple(resolution)
        self.factor = RESOLUTIONS[self.resolution]
        self.depth_mode = depth_mode
        self.calibration = calibration
        self.T_base_camera = mount_transform(*mount)

    def camera(self, stamp_ns: int) -> CameraSample:
        w, h = self.resolution
        return CameraSample(stamp_ns, scale_intrinsics(self.calibration.K_color, 1.0 / self.factor), w, h)

    def color(self, stamp_ns: int, rgb: np.ndarray) -> tuple[Sample, ...]:
        return (self.camera(stamp_ns), ColorSample(stamp_ns, rgb=downscale_color(rgb, self.factor)))

    def depth(self, stamp_ns: int, depth: np.ndarray) -> tuple[Sample, ...]:
        if self.depth_mode == "disparity":
            depth = register_disparity(depth, self.calibration)
        return (DepthSample(stamp_ns, downscale_depth(depth, self.factor)),)

    def frame(self, kind: str, stamp_ns: int, image: np.ndarray) -> tuple[Sample, ...]:
        return self.color(stamp_ns, image) if kind == "r" else self.depth(stamp_ns, image)

    def mount(self, stamp_ns: int) -> StaticTransformSample:
        return StaticTransformSample(stamp_ns, self.T_base_camera)

    def info(self, where: str) -> SessionInfo:
        w, h = self.resolution
        return SessionInfo(source_kind="kinect", robot="jackal", camera_model="kinect_v1",
                           source=f"{where} {w}x{h}, depth {self.depth_mode}")
