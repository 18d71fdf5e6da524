"""A synthetic live RGB-D camera on a robot driving a circle: exercises the recorder without hardware.

It behaves like a live driver: frames arrive at `rate_hz` (paced in real time unless `realtime`
is off), odometry at `odom_rate_hz`, ground truth from the known motion. Used by tests of the
recorder core (drops, signals, SIGKILL recovery) and by benchmarks/bench_sessions.py.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from recorders import geometry
from recorders.messages import (
    CameraSample,
    ColorSample,
    DepthSample,
    OdometrySample,
    PoseSample,
    Sample,
    StaticTransformSample,
)
from recorders.pinhole import KINECT_V1_COLOR, KINECT_V1_SIZE
from recorders.session.info import SessionInfo

T0_NS = 1_700_000_000 * 1_000_000_000
# Camera 0.5 m above base_link, looking forward (base x) with optical z forward, x right, y down.
T_BASE_CAMERA = np.array([[0.0, 0.0, 1.0, 0.1], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.5], [0, 0, 0, 1.0]])


@dataclass(frozen=True)
class SyntheticSource:
    width: int = 640
    height: int = 480
    rate_hz: float = 30.0
    odom_rate_hz: float = 50.0
    seconds: float = 5.0  # <= 0: until stopped
    realtime: bool = True
    radius_m: float = 2.0
    speed_mps: float = 0.5
    seed: int = 0

    def info(self) -> SessionInfo:
        return SessionInfo(source_kind="synthetic", robot="synthetic", camera_model="pinhole_synthetic",
                           source=f"synthetic {self.width}x{self.height}@{self.rate_hz:g}Hz")

    def K(self) -> np.ndarray:
        f = KINECT_V1_COLOR[0] * self.width / KINECT_V1_SIZE[0]
        return np.array([[f, 0, (self.width - 1) / 2], [0, f, (self.height - 1) / 2], [0, 0, 1.0]])

    def base_pose(self, t_s: float) -> np.ndarray:
        """Driving counter-clockwise on a circle about the origin, heading along the tangent."""
        a = self.speed_mps * t_s / self.radius_m
        T = np.eye(4)
        T[:3, :3] = geometry.quat_to_matrix(np.array([0, 0, np.sin((a + np.pi / 2) / 2), np.cos((a + np.pi / 2) / 2)]))
        T[:3, 3] = [self.radius_m * np.cos(a), self.radius_m * np.sin(a), 0.0]
        return T

    def _images(self, i: int, rng: np.random.Generator, base_rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        shift = (i * 7) % self.width
        rgb = np.roll(base_rgb, shift, axis=1)
        rgb = np.clip(rgb.astype(np.int16) + rng.integers(-6, 7, size=(1, 1, 3)), 0, 255).astype(np.uint8)
        cols = np.arange(self.width)
        depth_row = (1500 + 800 * np.sin((cols + shift) / 60.0)).astype(np.uint16)
        depth = np.repeat(depth_row[None, :], self.height, axis=0)
        depth[: self.height // 8] = 0  # no reading above the horizon band
        return rgb, depth

    def samples(self) -> Iterator[Sample | tuple[Sample, ...]]:
        rng = np.random.default_rng(self.seed)
        y, x = np.mgrid[0 : self.height, 0 : self.width]
        base_rgb = np.stack([(x * 255 // max(1, self.width - 1)), (y * 255 // max(1, self.height - 1)),
                             ((x // 32 + y // 32) % 2) * 200 + 30], axis=-1).astype(np.uint8)
        base_rgb = np.clip(base_rgb.astype(np.int16) + rng.integers(0, 40, base_rgb.shape), 0, 255).astype(np.uint8)
        K = self.K()
        yield StaticTransformSample(T0_NS, T_BASE_CAMERA)
        i = j = 0  # frame and odometry counters: stamps are i / rate exactly, no drift from summing
        wall0 = time.perf_counter()
        while True:
            t_frame, t_odom = i / self.rate_hz, j / self.odom_rate_hz
            if 0 < self.seconds <= min(t_frame, t_odom):
                return
            if t_odom <= t_frame:
                yield OdometrySample(T0_NS + int(round(t_odom * 1e9)), self.base_pose(t_odom),
                                     np.array([self.speed_mps, 0, 0]), np.array([0, 0, self.speed_mps / self.radius_m]))
                j += 1
                continue
            if self.realtime:
                delay = wall0 + t_frame - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
            stamp = T0_NS + int(round(t_frame * 1e9))
            rgb, depth = self._images(i, rng, base_rgb)
            yield (CameraSample(stamp, K, self.width, self.height), ColorSample(stamp, rgb=rgb), DepthSample(stamp, depth))
            yield PoseSample(stamp, "ground_truth", self.base_pose(t_frame) @ T_BASE_CAMERA)
            i += 1
