"""Tracking speed at 640x480 on one core (a measurement, not a test): frames per second of ORB odometry
(feature extraction + matching + PnP + keyframing), of dense RGB-D alignment (dense_tracking.py: point-to-plane
ICP with an intensity term to the keyframe, loop alignments), and of both as `rnrnav poses` runs them on a robot's session;
decoding excluded. Goal: >= 15 frames/s for tracking.

    .venv/bin/python benchmarks/bench_poses.py [--session S.mcap] [--frames 150]

Default input: the shipped TUM sample (36 real Kinect frames, every 5th of fr3_teddy) imported
into a temporary session; pass --session for a longer, denser recording.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import cv2

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from recorders import geometry  # noqa: E402
from recorders.importing import ImportConfig, import_dataset  # noqa: E402
from recorders.poses.dense_tracking import DenseTracker  # noqa: E402
from recorders.poses.orb_odometry import OrbOdometry  # noqa: E402
from recorders.session.reader import FrameConfig, SessionReader  # noqa: E402

GOAL_FPS = 15.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--session", type=Path)
    ap.add_argument("--frames", type=int, default=150)
    args = ap.parse_args(argv)
    cpus = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpus[0]})
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        session = args.session
        if session is None:
            session = Path(tmp) / "sample.mcap"
            import_dataset(ImportConfig("tum", REPO / "samples" / "tum_fr3_teddy_36", session))
        with SessionReader(session) as reader:
            frames = [f for _, f in zip(range(args.frames), reader.frames(FrameConfig(pose_source="none")))]
            mount = reader.static_transform()
    tracker = OrbOdometry()
    grays = [cv2.cvtColor(f.color, cv2.COLOR_RGB2GRAY) for f in frames]
    t0 = time.perf_counter()
    for f, g in zip(frames, grays):
        tracker.track(f.index, g, f.depth_m, f.K)
    result = tracker.finish()
    wall = time.perf_counter() - t0
    fps = len(frames) / wall
    # the wheels' motion through the mount, as `rnrnav poses` hands it over (none: constant velocity)
    motions = [None] + [geometry.invert(mount) @ geometry.invert(a.T_odom_base) @ b.T_odom_base @ mount
                        if mount is not None and a.T_odom_base is not None and b.T_odom_base is not None else None
                        for a, b in zip(frames[:-1], frames[1:])]
    # started, as `rnrnav poses` does, at the camera on the robot at the odometry origin (z up: its loop targets
    # are binned on the floor)
    start = frames[0].T_odom_base @ mount if mount is not None and frames[0].T_odom_base is not None else None
    dense = DenseTracker(T_world_start=start)
    t0 = time.perf_counter()
    for f, motion, g in zip(frames, motions, grays):
        dense.track(f.index, f.depth_m, f.K, motion, g)  # depth and intensity, as `rnrnav poses` aligns them
    dense_wall = time.perf_counter() - t0
    both = len(frames) / (wall + dense_wall)
    w, h = frames[0].color.shape[1], frames[0].color.shape[0]
    print(f"pinned to cpu {cpus[0]}; {len(frames)} frames {w}x{h} from {session.name if args.session else 'the shipped sample'}")
    print(f"ORB odometry: {fps:.1f} frames/s ({1000 / fps:.1f} ms/frame), tracked {len(result.poses)}, "
          f"{len(result.keyframes)} keyframes, {len(result.loops)} loops")
    print(f"dense alignment: {len(frames) / dense_wall:.1f} frames/s ({1000 * dense_wall / len(frames):.1f} ms/frame), "
          f"aligned {len(dense.tracked)}, {len(dense.keyframes)} keyframes, {len(dense.loops)} loops")
    print(f"ORB + dense (a robot's session): {both:.1f} frames/s; ORB alone (handheld, or --no-dense) {fps:.1f}; "
          f"goal >= {GOAL_FPS:g}: {'PASS' if both >= GOAL_FPS else 'BELOW'} with dense, "
          f"{'PASS' if fps >= GOAL_FPS else 'BELOW'} without")
    return 0


if __name__ == "__main__":
    sys.exit(main())
