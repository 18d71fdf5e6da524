"""The query map of a few frames: the current one and the last ones kept before it, each placed by the
odometry since. One Kinect frame sees a 57-degree wedge a few metres deep, which many places of a building
match; the same view with what the robot saw a moment ago (around a turn, a step back) matches fewer.
Measured with the shipped localizer, which was trained on single frames (docs/results/localization.md,
"Query maps of three frames"). What is kept is each frame's codes (query.FrameCodes), encoded once when the
frame was seen. The filters of `localize` and `navigate` use it; the goal image, one frame, does not."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.localization.pose2d import between


@dataclass(frozen=True)
class HistoryConfig:
    frames: int = 3  # the current frame and up to frames - 1 kept before it; 1: the paper's single frame
    spacing_m: float = 0.1  # a frame is kept when it lies this far from the last kept one,
    spacing_yaw: float = math.radians(10)  # or has turned this far


class QueryHistory:
    """The kept frames and each one's planar pose in the current frame (x, y, yaw), moved on by every
    odometry increment."""

    def __init__(self, cfg: HistoryConfig = HistoryConfig()) -> None:
        if cfg.frames < 1:
            raise ValueError("a query map needs at least its current frame")
        self.cfg = cfg
        self.kept: list[tuple[Any, np.ndarray]] = []  # (observation, pose in the current frame), newest last

    def reset(self) -> None:
        self.kept = []

    def frames(self, obs: Any, d: np.ndarray | None) -> tuple[list[Any], np.ndarray]:
        """This frame and the kept ones (newest first) with their poses in this frame, after the increment d
        from the previous frame (None: the first frame, nothing kept); this frame is then kept if it lies
        far enough from the last kept one."""
        if d is None:
            self.reset()
        else:
            self.kept = [(o, between(np.asarray(d, float), p)) for o, p in self.kept]
        out = [obs] + [o for o, _ in reversed(self.kept)]
        poses = np.array([np.zeros(3)] + [p for _, p in reversed(self.kept)])
        if self.cfg.frames > 1:
            last = self.kept[-1][1] if self.kept else None
            if last is None or math.hypot(last[0], last[1]) >= self.cfg.spacing_m or abs(last[2]) >= self.cfg.spacing_yaw:
                self.kept = (self.kept + [(obs, np.zeros(3))])[-(self.cfg.frames - 1):]
        return out, poses
