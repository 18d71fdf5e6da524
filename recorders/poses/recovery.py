"""`rnrnav poses SESSION --method orb|colmap --out POSED.mcap`: recover camera poses of a session.

The world frame: with a robot (a /tf_static mount and wheel odometry) the start pose is the camera's
pose on the robot at the odometry origin, so z is up and the floor is at z = 0; handheld data starts
at the identity (the first camera frame). Wheel odometry, when present, is the motion prior of the
tracker: the predicted pose for PnP is the last pose moved by the odometry increment (camera frame);
it never replaces a visual estimate. The prior is then tested against the visual motion
(prior_check.py); when they disagree (odometry of another robot, a wrong mount or clock offset) the
session is tracked again without it, and the result says so. Frames that cannot be tracked get no
pose and are listed.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from recorders import geometry
from recorders.alignment import display_alignment
from recorders.errors import UserInputError
from recorders.messages import PoseSample
from recorders.poses.dense_tracking import DenseTracker
from recorders.poses.orb_odometry import OrbConfig, OrbOdometry
from recorders.poses.prior_check import PriorCheck, check_prior
from recorders.progress import progress
from recorders.session import topics
from recorders.session.reader import FrameConfig, SessionReader
from recorders.session.rewrite import copy_with_poses
from recorders.sources.text_formats import write_tum_trajectory
from recorders.trajectory import Trajectory

METHODS = ("orb", "colmap")


@dataclass(frozen=True)
class PoseRecoveryConfig:
    session: Path
    out: Path
    method: str = "orb"
    tum_out: Path | None = None  # default: OUT with .tum
    use_odometry: bool = True
    fuse: bool = True  # wheel odometry and vision in one factor graph (every frame posed) when odometry is used
    dense: bool = True  # dense RGB-D alignment beside ORB, into that graph (needs the fusion)
    orb: OrbConfig = field(default_factory=OrbConfig)
    overwrite: bool = False
    rrd: Path | None = None  # log the recovered trajectory, its keyframes and the ground truth
    progress: bool = False
    connect: str | None = None  # also stream that log to the Rerun viewer at this address


@dataclass
class PoseRecoveryResult:
    out: Path
    tum: Path
    method: str
    frames: int
    tracked: int
    lost: list[int]
    keyframes: int
    loops: int
    relocalised: int
    fps: float
    extra: dict[str, Any] = field(default_factory=dict)
    odometry_prior: str = "none"  # none (no odometry), disabled (--no-odometry), used, dropped
    prior_check: PriorCheck | None = None
    warnings: list[str] = field(default_factory=list)
    posed: int | None = None  # frames with a pose (tracked + odometry only); None: = tracked
    tracked_dense: int = 0  # of `tracked`, frames only dense RGB-D alignment measured (ORB failed)

    def to_dict(self) -> dict[str, Any]:
        return {"out": str(self.out), "tum": str(self.tum), "method": self.method, "frames": self.frames,
                "tracked": self.tracked, "tracked_fraction": self.tracked / max(1, self.frames),
                "tracked_dense": self.tracked_dense,
                "posed": self.posed if self.posed is not None else self.tracked,
                "posed_fraction": (self.posed if self.posed is not None else self.tracked) / max(1, self.frames),
                "lost_frames": self.lost, "keyframes": self.keyframes, "loop_closures": self.loops,
                "relocalisations": self.relocalised, "fps": round(self.fps, 2), "odometry_prior": self.odometry_prior,
                "prior_check": self.prior_check.to_dict() if self.prior_check else None,
                "warnings": list(self.warnings), **self.extra}

    def write_metrics(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")


QUALITY_LETTERS = {"tracked": "t", "dense": "d", "odometry": "o"}
TRACKED_WARN_SHARE = 0.5  # below this share of frames tracked, the result is said to be poor


def write_tum(path: Path, stamps_ns: list[int], poses: list[np.ndarray]) -> Path:
    return write_tum_trajectory(path, Trajectory.from_lists(stamps_ns, poses), "camera-to-world, written by rnrnav poses")


def run_orb(reader: SessionReader, config: PoseRecoveryConfig,
            use_odometry: bool, odom_camera: dict[int, np.ndarray] | None = None
            ) -> tuple[list[int], dict[int, np.ndarray], Any, float, int]:
    """Track every RGB-D frame; returns (frame stamps, poses by frame index, track result, seconds, frames).
    `odom_camera`, when given, is filled with each frame's camera pose by the wheels alone (odom frame)."""
    T_base_camera = reader.static_transform()
    odom_ok = use_odometry and reader.odometry() is not None
    assoc_cfg = FrameConfig(pose_source="none")
    stamps: list[int] = []
    tracker: OrbOdometry | None = None
    dense: DenseTracker | None = None
    run_dense = bool(config.dense and config.fuse and odom_ok and T_base_camera is not None)
    last_odom: np.ndarray | None = None
    spent = dense_s = 0.0
    n = 0
    total = reader.topic_counts.get(topics.COLOR, 0)
    for f in progress(reader.frames(assoc_cfg), total, "track", config.progress):
        if tracker is None:
            T0 = np.eye(4)
            if T_base_camera is not None and not np.allclose(T_base_camera, np.eye(4)):
                T0 = (f.T_odom_base if (odom_ok and f.T_odom_base is not None) else np.eye(4)) @ T_base_camera
            tracker = OrbOdometry(config.orb, T0)
            tracker.trust_prior = bool(odom_ok and T_base_camera is not None)
            dense = DenseTracker(T_world_start=T0) if run_dense else None
        t0 = time.perf_counter()
        step = None
        if odom_ok and f.T_odom_base is not None and last_odom is not None and T_base_camera is not None:
            step = geometry.invert(T_base_camera) @ geometry.invert(last_odom) @ f.T_odom_base @ T_base_camera
            tracker.set_motion_prior(step)  # the odometry increment, in the camera frame
        if odom_camera is not None and f.T_odom_base is not None and T_base_camera is not None:
            odom_camera[f.index] = f.T_odom_base @ T_base_camera
        gray = cv2.cvtColor(f.color, cv2.COLOR_RGB2GRAY)
        tracker.track(f.index, gray, f.depth_m, f.K)
        if dense is not None:
            t1 = time.perf_counter()
            dense.track(f.index, f.depth_m, f.K, step, gray)
            dense_s += time.perf_counter() - t1
        spent += time.perf_counter() - t0
        last_odom = f.T_odom_base
        stamps.append(f.stamp_ns)
        n += 1
    if tracker is None:
        raise UserInputError(config.session, "has no RGB-D frames to track")
    t0 = time.perf_counter()
    result = tracker.finish()
    spent += time.perf_counter() - t0
    if dense is not None and result.visual is not None:
        result.visual.dense = dense.span_edges()
        result.visual.dense_loops = dense.loops
        result.visual.dense_tracked = dense.tracked - result.visual.tracked
        result.dense_s = dense_s
    return stamps, result.poses, result, spent, n


def _log(rrd: Path, method: str, stamps: list[int], poses: dict[int, np.ndarray], keyframes: list[int],
         reference: dict, connect: str | None = None) -> None:
    from recorders import rerun_bridge

    rec = rerun_bridge.open_recording(rrd, f"poses {method}", connect=connect)
    ordered = sorted(poses)
    if ordered:
        T = np.eye(4)
        name = method
        gt = reference.get(topics.GROUND_TRUTH_SOURCE)
        if gt is not None:
            fit = display_alignment(Trajectory(np.array([stamps[i] for i in ordered], dtype=np.int64),
                                               np.array([poses[i] for i in ordered])), gt)
            if fit is not None:  # drawn where the ground truth is, and named so (it starts at the identity)
                T, name = fit, rerun_bridge.aligned_name(method, topics.GROUND_TRUTH_SOURCE)
        rerun_bridge.log_trajectory(rec, name, np.array([(T @ poses[i])[:3, 3] for i in ordered]))
        rerun_bridge.log_keyframes(rec, name, np.array([(T @ poses[k])[:3, 3] for k in keyframes if k in poses]))
    for name, traj in reference.items():
        rerun_bridge.log_trajectory(rec, name, traj.positions)
    rerun_bridge.close(rec)


def recover_poses(config: PoseRecoveryConfig) -> PoseRecoveryResult:
    if config.method not in METHODS:
        raise UserInputError(None, f"unknown method {config.method!r}; expected one of {', '.join(METHODS)}")
    out = Path(config.out)
    if out.exists() and not config.overwrite:
        raise UserInputError(out, "already exists (pass --force to overwrite it)")
    tum = Path(config.tum_out) if config.tum_out else out.with_suffix(".tum")
    with SessionReader(config.session) as reader:
        odometry = reader.odometry() if config.use_odometry else None
        if odometry is not None:
            check_odometry_input(reader, odometry, config.session)
        prior = "used" if odometry is not None else ("disabled" if not config.use_odometry else "none")
        odom_camera: dict[int, np.ndarray] = {}
        stamps, poses, track, spent, n = run_orb(reader, config, prior == "used", odom_camera)
        check, warnings = None, []
        if prior == "used" and poses:
            order = sorted(poses)
            T_base_camera = reader.static_transform()
            check = check_prior(np.array([stamps[i] for i in order]), np.array([poses[i] for i in order]), odometry,
                                np.eye(4) if T_base_camera is None else T_base_camera)
            if not check.agrees:
                prior = "dropped"
                warnings.append(f"the wheel odometry was dropped as motion prior: {check.describe()}; tracked again "
                                "without it (is it this session's robot, mount and clock offset?)")
                stamps, poses, track, spent2, n = run_orb(reader, config, False)
                spent += spent2
        extra: dict[str, Any] = {}
        quality: dict[int, str] = {i: "tracked" for i in poses}
        if prior == "used" and config.fuse and len(odom_camera) >= 2:
            from recorders.poses.fusion import fuse

            T_base_camera = reader.static_transform()
            fused = fuse(odom_camera, track.visual, T_base_camera)  # the camera on the robot at the origin
            # frames vision tracked where the wheels are silent (a gap in /odom) keep their visual pose
            poses = dict(sorted({**poses, **fused.poses}.items()))
            quality = {**quality, **fused.quality}
            extra["fusion"] = {"solver": "gtsam levenberg-marquardt", "solve_s": round(fused.solve_s, 3),
                               "factors": fused.factors, "error_before": round(fused.error_before, 1),
                               "error_after": round(fused.error_after, 1), "rejected": fused.rejected}
            if track.visual.dense or track.visual.dense_loops:
                extra["dense"] = {"alignments": len(track.visual.dense), "loops": len(track.visual.dense_loops),
                                  "seconds": round(track.dense_s, 2)}
        if config.method == "colmap":
            from recorders.poses.colmap_refine import refine_with_colmap

            poses, extra = refine_with_colmap(reader, stamps, poses)
        reference = {s: reader.trajectory(s) for s in reader.pose_sources() if s == "ground_truth"}
    if config.rrd is not None:
        _log(config.rrd, config.method, stamps, poses, track.keyframes, reference, config.connect)
    samples = [PoseSample(stamps[i], config.method, T) for i, T in poses.items()]
    tracked_orb = sum(1 for q in quality.values() if q == "tracked")
    tracked_dense = sum(1 for q in quality.values() if q == "dense")
    tracked = tracked_orb + tracked_dense
    stats = {"method": config.method, "tracked": str(tracked), "tracked_dense": str(tracked_dense),
             "posed": str(len(poses)), "frames": str(n),
             "odometry_only": str(len(poses) - tracked), "lost": str(len(track.lost)),
             "loops": str(len(track.loops)), "odometry_prior": prior,
             # one letter per posed frame in time order: t tracked by ORB (and the wheels), d by dense RGB-D
             # alignment where ORB failed, o the wheels alone
             "quality": "".join(QUALITY_LETTERS.get(quality.get(i, ""), "o") for i in sorted(poses))}
    copy_with_poses(config.session, out, samples, {f"rnrnav.poses.{config.method}": stats}, config.overwrite)
    write_tum(tum, [s.stamp_ns for s in samples], [s.T_world_camera for s in samples])
    lost = sorted(set(range(n)) - set(poses))
    if n and tracked < TRACKED_WARN_SHARE * n:
        warnings.append(f"only {tracked} of {n} frames were tracked by vision"
                        + (f" (the wheels pose {len(poses) - tracked} more)" if len(poses) > tracked else "")
                        + ": too few ORB corners or too little depth (small images and plain walls have few corners; "
                        "640x480 tracks best)")
    return PoseRecoveryResult(out, tum, config.method, n, tracked, lost, len(track.keyframes), len(track.loops),
                              len(track.relocalised), n / spent if spent > 0 else 0.0, extra, prior, check, warnings,
                              posed=len(poses), tracked_dense=tracked_dense)


def check_odometry_input(reader: SessionReader, odometry: Trajectory, session: Path) -> None:
    """/odom is only usable with the camera mount and over the frames' time span (else --no-odometry)."""
    if reader.static_transform() is None:
        raise UserInputError(session, "has /odom but no camera mount in /tf_static: add it (`rnrnav merge --mount`) "
                             "or pass --no-odometry")
    frames = reader.stamps(topics.COLOR)
    if len(frames) and (odometry.stamps_ns[-1] < frames[0] or odometry.stamps_ns[0] > frames[-1]):
        raise UserInputError(session, f"its /odom ({odometry.stamps_ns[0] * 1e-9:.1f}-{odometry.stamps_ns[-1] * 1e-9:.1f} s) "
                             f"does not overlap its frames ({frames[0] * 1e-9:.1f}-{frames[-1] * 1e-9:.1f} s): a clock "
                             "offset? (`rnrnav merge --clock-offset`) or pass --no-odometry")
