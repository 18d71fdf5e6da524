"""Kinect v1 sensor model: what the real depth and colour streams get wrong, applied to true renders.

Depth: valid 0.5 - 4.5 m (0 outside), axial noise sigma = k z^2 (k about 1.4e-3 per metre, Khoshelham
and Elberink 2012), quantisation of the 1/8-pixel disparity the sensor measures (baseline 7.5 cm),
and dropouts at depth discontinuities (the projector's shadow) plus rare speckle dropouts.
Colour: Gaussian noise and a slowly varying exposure gain (the auto-exposure hunting).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from recorders.pinhole import KINECT_V1_COLOR, KINECT_V1_SIZE, intrinsics_matrix, scale_intrinsics
from recorders.sim.renderer import Intrinsics


@dataclass(frozen=True)
class KinectConfig:
    width: int = 640
    height: int = 480
    fx: float = KINECT_V1_COLOR[0]  # at 640x480; scaled with the resolution
    fy: float = KINECT_V1_COLOR[1]
    cx: float = KINECT_V1_COLOR[2]
    cy: float = KINECT_V1_COLOR[3]
    min_depth_m: float = 0.5
    max_depth_m: float = 4.5
    depth_noise_k: float = 1.4e-3  # sigma_z = k * z^2
    baseline_m: float = 0.075
    disparity_focal_px: float = 580.0  # the IR camera's own focal length: quantisation is the sensor's, not the output size's
    disparity_subpixel: float = 1.0 / 8.0
    edge_jump_rel: float = 0.04  # a neighbour this much (relative) nearer/farther is a discontinuity
    edge_dropout_prob: float = 0.7
    speckle_dropout_prob: float = 0.002
    color_noise_std: float = 2.0  # in 0..255 levels
    exposure_jitter: float = 0.03  # std of the exposure gain's random walk target
    rate_hz: float = 30.0
    noise: bool = True  # False: exact depth (for tests)

    def intrinsics(self) -> Intrinsics:
        K = scale_intrinsics(intrinsics_matrix(self.fx, self.fy, self.cx, self.cy),
                             self.width / KINECT_V1_SIZE[0], self.height / KINECT_V1_SIZE[1])
        return Intrinsics(self.width, self.height, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))


class KinectModel:
    """Stateful (exposure) and seeded: the same seed gives the same bytes."""

    def __init__(self, config: KinectConfig, seed: int = 0) -> None:
        self.config = config
        self.rng = np.random.default_rng(seed)
        self.gain = 1.0

    def depth_mm(self, depth_true_m: np.ndarray) -> np.ndarray:
        """(H, W) true depth in metres (0 = no hit) -> (H, W) uint16 millimetres as the sensor reports."""
        c = self.config
        z = depth_true_m.astype(np.float64)
        hit = z > 0
        if c.noise:
            z = z + self.rng.standard_normal(z.shape) * c.depth_noise_k * z * z
            f = c.disparity_focal_px
            with np.errstate(divide="ignore", invalid="ignore"):
                disparity = f * c.baseline_m / np.where(hit, z, np.inf)
                disparity = np.round(disparity / c.disparity_subpixel) * c.disparity_subpixel
                z = np.where(disparity > 0, f * c.baseline_m / disparity, 0.0)
        valid = hit & (z >= c.min_depth_m) & (z <= c.max_depth_m)
        if c.noise:
            truth = depth_true_m.astype(np.float32)
            near = cv2.erode(np.where(hit, truth, 1e3).astype(np.float32), np.ones((3, 3), np.uint8))
            far = cv2.dilate(truth, np.ones((3, 3), np.uint8))
            edge = ((truth - near) > c.edge_jump_rel * truth) | ((far - truth) > c.edge_jump_rel * truth)
            drop = edge & (self.rng.random(z.shape) < c.edge_dropout_prob)
            drop |= self.rng.random(z.shape) < c.speckle_dropout_prob
            valid &= ~drop
        return np.where(valid, np.round(z * 1000.0), 0).astype(np.uint16)

    def color(self, rgb_true: np.ndarray) -> np.ndarray:
        """(H, W, 3) float in [0, 1] -> (H, W, 3) uint8 with exposure jitter and sensor noise."""
        c = self.config
        out = rgb_true.astype(np.float32) * np.float32(255.0)
        if c.noise:
            target = 1.0 + c.exposure_jitter * self.rng.standard_normal()
            self.gain += 0.2 * (target - self.gain)
            out = out * np.float32(self.gain) + self.rng.standard_normal(out.shape, dtype=np.float32) * np.float32(c.color_noise_std)
        return np.clip(out + np.float32(0.5), 0, 255).astype(np.uint8)
