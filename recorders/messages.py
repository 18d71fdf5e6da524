"""The sample types every source produces and every reader yields (one type per kind of data)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ColorSample:
    """One colour image: `rgb` (H, W, 3) uint8 and/or already-encoded bytes with their format.

    Encoded bytes in the session's colour format are written as they are (no second lossy encoding)."""

    stamp_ns: int
    rgb: np.ndarray | None = None
    encoded: bytes | None = None
    encoded_format: str | None = None  # "jpeg" or "png" when `encoded` is set

    def __post_init__(self) -> None:
        if self.rgb is None and self.encoded is None:
            raise ValueError("ColorSample needs rgb or encoded bytes")


@dataclass(frozen=True)
class DepthSample:
    """One depth image registered to colour, (H, W) uint16 millimetres, 0 = no reading."""

    stamp_ns: int
    depth_mm: np.ndarray


@dataclass(frozen=True)
class CameraSample:
    """Pinhole intrinsics of the colour camera (no distortion after import)."""

    stamp_ns: int
    K: np.ndarray  # (3, 3)
    width: int
    height: int
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class OdometrySample:
    """Wheel odometry as the robot reported it: pose of base_link in odom, body-frame twist."""

    stamp_ns: int
    T_odom_base: np.ndarray  # (4, 4)
    linear_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class PoseSample:
    """Camera pose in the world (camera-to-world, optical frame) from a named source."""

    stamp_ns: int
    source: str  # "ground_truth" or a recovered/estimated source name such as "orb"
    T_world_camera: np.ndarray  # (4, 4)


@dataclass(frozen=True)
class StaticTransformSample:
    """Fixed mounting of the camera on the robot: base_link -> camera_color_optical_frame."""

    stamp_ns: int
    T_base_camera: np.ndarray  # (4, 4)


Sample = ColorSample | DepthSample | CameraSample | OdometrySample | PoseSample | StaticTransformSample


@dataclass(frozen=True)
class Frame:
    """A time-associated RGB-D frame as every reader yields it.

    `color` (H, W, 3) uint8 RGB; `depth_m` (H, W) float32 metres, 0 = invalid; `K` (3, 3);
    `T_world_camera` (4, 4) from the chosen pose source or None; `T_odom_base` (4, 4) or None.
    """

    index: int
    stamp_ns: int
    depth_stamp_ns: int
    color: np.ndarray
    depth_m: np.ndarray
    K: np.ndarray
    T_world_camera: np.ndarray | None
    T_odom_base: np.ndarray | None

    @property
    def stamp_s(self) -> float:
        return self.stamp_ns * 1e-9
