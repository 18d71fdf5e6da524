"""Dense RGB-D tracking: every frame aligned to a keyframe by its depth and intensity, and revisited places
closed.

The second front end beside ORB (orb_odometry.py): it needs no corners, so it keeps measuring the motion on a
plain wall or an untextured floor, and its measurements go to the factor graph (fusion.py) with their
information matrices, where the wheels fill what the geometry leaves free. Each frame is aligned to the last
keyframe (frame-to-keyframe drifts less than frame-to-frame); a new keyframe starts after 10 cm, 5 degrees or
when the overlap drops. Each new keyframe is also aligned to the older keyframes its own estimate puts within
0.5 m and 20 degrees (a robot turning on the spot or driving back sees them again): those loop constraints
stop the heading from drifting with the turns.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field, replace

import numpy as np

from recorders import geometry
from recorders.poses.dense_alignment import DenseConfig, DenseFrame, align, prepare


@dataclass(frozen=True)
class DenseTrackingConfig:
    alignment: DenseConfig = field(default_factory=DenseConfig)
    keyframe_translation_m: float = 0.10
    keyframe_rotation_rad: float = math.radians(5.0)
    keyframe_min_inlier_share: float = 0.7  # less overlap with the keyframe -> a new keyframe
    loop_radius_m: float = 0.5
    loop_angle_rad: float = math.radians(20.0)
    loop_candidates: int = 3  # nearest older keyframes tried per new keyframe
    loop_skip_recent: int = 5  # the latest keyframes are the chain's, not loops
    loop_min_inlier_share: float = 0.6
    loop_bin_m: float = 0.25  # one loop target per cell and heading bin (_retire)
    loop_bin_rad: float = math.radians(15.0)
    # a loop starts from the estimate's guess, which may have drifted: a weak prior, more iterations
    loop_iterations: tuple[int, ...] = (10, 6)
    loop_prior_sigma_t_m: float = 1.0
    loop_prior_sigma_r_rad: float = math.radians(30.0)

    def loop_alignment(self) -> DenseConfig:
        """The alignment's settings (levels, gates: the frames were prepared with them) with the loop's prior."""
        return replace(self.alignment, iterations=self.loop_iterations, prior_sigma_t_m=self.loop_prior_sigma_t_m,
                       prior_sigma_r_rad=self.loop_prior_sigma_r_rad)


@dataclass
class _Keyframe:
    index: int
    frame: DenseFrame | None  # None once retired as a loop target
    T_world_camera: np.ndarray  # the dense tracker's own estimate


def _angle(T: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(T[:3, :3]) - 1) / 2, -1, 1)))


class DenseTracker:
    """Feed frames in order with `track(index, depth_m, K, motion)`; `edges` and `loops` are the measurements
    (reference frame, frame, T_ref_frame, information), `span_edges()` the edges as a factor graph takes them,
    `tracked` the frames it aligned."""

    def __init__(self, config: DenseTrackingConfig = DenseTrackingConfig(),
                 T_world_start: np.ndarray | None = None) -> None:
        """T_world_start: the first camera's pose in a z-up world (a robot's: the camera on it at the odometry
        origin), where the loop targets are binned on the floor; the identity (a camera's own frame) works but
        bins them on a vertical plane."""
        self.c = config
        self.T0 = np.eye(4) if T_world_start is None else np.asarray(T_world_start, dtype=np.float64)
        self.keyframes: list[_Keyframe] = []
        self.edges: list[tuple[int, int, np.ndarray, np.ndarray]] = []
        self.loops: list[tuple[int, int, np.ndarray, np.ndarray]] = []
        self.tracked: set[int] = set()
        self.poses: dict[int, np.ndarray] = {}
        self._T_kf_last = np.eye(4)  # the last frame relative to the current keyframe
        self._velocity = np.eye(4)
        self._loop_config = config.loop_alignment()
        self._targets: set[tuple[int, int, int]] = set()  # bins that hold a loop target (_retire)

    def track(self, index: int, depth_m: np.ndarray, K: np.ndarray, motion: np.ndarray | None = None,
              gray: np.ndarray | None = None) -> bool:
        """motion: the camera's motion from the previous frame (wheel odometry through the mount); without it
        the last motion is assumed again. gray: the frame's intensity (uint8, registered to the depth), which
        adds the photometric term. Returns whether the frame was aligned."""
        frame = prepare(depth_m, K, self.c.alignment, gray)
        if not self.keyframes:
            self._new_keyframe(index, frame, self.T0)
            return True
        step = self._velocity if motion is None else motion
        kf = self.keyframes[-1]
        guess = self._T_kf_last @ step
        result = align(kf.frame, frame, guess, self.c.alignment)
        T_kf_cur = result.T_ref_cur if result.ok else guess
        if result.ok:
            self.edges.append((kf.index, index, result.T_ref_cur, result.information))
            self.tracked.add(index)
        self._velocity = geometry.invert(self._T_kf_last) @ T_kf_cur
        pose = kf.T_world_camera @ T_kf_cur
        self.poses[index] = pose
        if (not result.ok or np.linalg.norm(T_kf_cur[:3, 3]) > self.c.keyframe_translation_m
                or _angle(T_kf_cur) > self.c.keyframe_rotation_rad
                or result.inlier_share < self.c.keyframe_min_inlier_share):
            self._close_loops(index, frame, pose)
            self._new_keyframe(index, frame, pose)
        else:
            self._T_kf_last = T_kf_cur
        return result.ok

    def span_edges(self) -> list[tuple[int, int, np.ndarray, np.ndarray]]:
        """The edges for a factor graph: keyframe to next keyframe (the chain) with its full information, the
        frames in between with theirs divided by the number of edges from their keyframe. They all measure against one keyframe's geometry, so their errors are
        largely one error; with the full information each, a keyframe aligned a degree off in heading (a floor
        and one far wall fix it poorly) would count once per frame through the wheels between them. Chosen on
        the held-out apartment survey (docs/poses.md): ATE 0.0091 m with the full information everywhere,
        0.0089 m shared, 0.0114 m with the chain shared too."""
        keyframes = {kf.index for kf in self.keyframes}
        count = Counter(a for a, _, _, _ in self.edges)
        return [(a, b, Z, info if b in keyframes else info / count[a]) for a, b, Z, info in self.edges]

    def _new_keyframe(self, index: int, frame: DenseFrame, pose: np.ndarray) -> None:
        self.keyframes.append(_Keyframe(index, frame, pose))
        self.poses[index] = pose
        self._T_kf_last = np.eye(4)
        self._retire(len(self.keyframes) - 1 - self.c.loop_skip_recent)

    def _retire(self, slot: int) -> None:
        """A keyframe leaving the recent window keeps its images (0.6 MB at 640 x 480) as a loop target only
        if no earlier target holds its place (a cell of loop_bin_m and a heading bin of loop_bin_rad): memory
        grows with the area and the views covered, not with the time driven."""
        if slot < 0:
            return
        kf = self.keyframes[slot]
        x, y = kf.T_world_camera[0, 3], kf.T_world_camera[1, 3]
        axis = kf.T_world_camera[:3, 2]
        key = (int(np.floor(x / self.c.loop_bin_m)), int(np.floor(y / self.c.loop_bin_m)),
               int(np.floor((math.atan2(axis[1], axis[0]) + math.pi) / self.c.loop_bin_rad)))
        if key in self._targets:
            kf.frame = None
        else:
            self._targets.add(key)

    def _close_loops(self, index: int, frame: DenseFrame, pose: np.ndarray) -> None:
        older = self.keyframes[: -self.c.loop_skip_recent] if self.c.loop_skip_recent else self.keyframes
        candidates = []
        for kf in older:
            if kf.frame is None:
                continue
            rel = geometry.invert(kf.T_world_camera) @ pose
            d, a = float(np.linalg.norm(rel[:3, 3])), _angle(rel)
            if d < self.c.loop_radius_m and a < self.c.loop_angle_rad:
                candidates.append((d / self.c.loop_radius_m + a / self.c.loop_angle_rad, kf, rel))
        candidates.sort(key=lambda c: c[0])
        for _, kf, rel in candidates[: self.c.loop_candidates]:
            result = align(kf.frame, frame, rel, self._loop_config)
            if result.ok and result.inlier_share >= self.c.loop_min_inlier_share:
                self.loops.append((kf.index, index, result.T_ref_cur, result.information))
