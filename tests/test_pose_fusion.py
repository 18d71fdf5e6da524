"""Wheel odometry, vision and the floor in one factor graph: every frame posed, drift corrected where vision
sees, the wheels carrying the gaps; and the odometry input refused when it cannot be used."""

from __future__ import annotations

import math

import numpy as np

from recorders import geometry
from recorders.poses.fusion import VisualConstraints, floor_prior, fuse

MOUNT = np.array([[0.0, 0.0, 1.0, 0.12], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.5], [0, 0, 0, 1.0]])


def planar(x: float, y: float, yaw: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    T[0, 3], T[1, 3] = x, y
    return T


def loop_drive(n: int = 400) -> list[np.ndarray]:
    """The base around a 3 m circle and back to its start: camera poses (4, 4)."""
    out = []
    for k in range(n + 1):
        a = 2 * math.pi * k / n
        out.append(planar(3 * math.sin(a), 3 - 3 * math.cos(a), a) @ MOUNT)
    return out


def rel(T: list[np.ndarray], a: int, b: int) -> np.ndarray:
    return geometry.invert(T[a]) @ T[b]


def test_vision_corrects_the_wheels_drift_and_the_wheels_pose_what_vision_lost():
    truth = loop_drive()
    n = len(truth)
    # wheels: a heading bias of 0.02 deg per frame (8 deg over the loop) and 1 % scale error
    odom, T = {}, truth[0].copy()
    for k in range(n):
        if k:
            d = rel(truth, k - 1, k)
            d[:3, 3] *= 1.01
            T = T @ d @ geometry.invert(MOUNT) @ planar(0, 0, math.radians(0.02)) @ MOUNT
        odom[k] = T.copy()
    # vision: keyframes every 10 frames, tracked everywhere but frames 150-229, and one loop closure
    vis = VisualConstraints()
    tracked = [k for k in range(n) if not 150 <= k < 230]
    vis.tracked = set(tracked)
    kfs = [k for k in tracked if k % 10 == 0]
    vis.chain = [(a, b, rel(truth, a, b)) for a, b in zip(kfs[:-1], kfs[1:])]
    vis.members = [(k - k % 10, k, rel(truth, k - k % 10, k)) for k in tracked if k % 10 and k - k % 10 in vis.tracked]
    vis.loops = [(0, 400, rel(truth, 0, 400))]
    result = fuse(odom, vis, MOUNT)
    assert sorted(result.poses) == list(range(n))  # every frame posed
    assert result.quality[100] == "tracked" and result.quality[180] == "odometry"

    def err(poses) -> np.ndarray:
        return np.array([np.linalg.norm(poses[k][:3, 3] - truth[k][:3, 3]) for k in range(n)])

    e_odom, e_fused = err(odom), err(result.poses)
    assert e_odom.max() > 0.3  # the wheels alone drift
    assert e_fused.max() < e_odom.max() / 5 and e_fused.mean() < 0.05
    assert e_fused[150:230].max() < 0.15  # the gap, bridged by the wheels between what vision fixed
    heights = np.array([result.poses[k][2, 3] for k in range(n)])
    assert np.abs(heights - 0.5).max() < 0.02  # the floor prior keeps the camera at its mount's height


def test_the_floor_prior_keeps_the_mounts_tilt_and_height_under_any_heading():
    T = planar(2.0, -1.0, 2.5) @ MOUNT
    T[2, 3] = 0.8  # a wrong height
    P = floor_prior(T, MOUNT)
    assert np.allclose(P[:2, 3], [T[0, 3], T[1, 3]]) and abs(P[2, 3] - 0.5) < 1e-9
    assert np.allclose(P[:3, 2], T[:3, 2], atol=1e-9)  # same heading of the optical axis
    assert abs(P[2, 1] - MOUNT[2, 1]) < 1e-9  # camera y stays as level as mounted


def test_poses_refuses_odometry_it_cannot_use_in_one_line(sample_session, tmp_path, cli):
    from recorders.messages import OdometrySample
    from recorders.session import topics
    from recorders.session.reader import SessionReader
    from recorders.session.rewrite import copy_with, odometry_messages, static_transform_message

    with SessionReader(sample_session) as reader:
        c = reader.stamps(topics.COLOR)
    drive = [OdometrySample(int(t), planar(0.1 * k, 0.0, 0.0)) for k, t in enumerate(range(int(c[0]), int(c[-1]), 20_000_000))]
    no_mount = tmp_path / "no_mount.mcap"
    copy_with(sample_session, no_mount, odometry_messages(drive), None, False,
              keep=lambda topic, _t: topic != topics.TF_STATIC)
    code, _, err = cli("poses", no_mount, "--out", tmp_path / "a.mcap")
    assert code == 2 and "no camera mount" in err and "--no-odometry" in err and len(err.strip().splitlines()) == 1
    assert cli("poses", no_mount, "--no-odometry", "--out", tmp_path / "a.mcap")[0] == 0  # or go on without it
    late = [OdometrySample(o.stamp_ns + 3_600 * 10**9, o.T_odom_base) for o in drive]
    shifted = tmp_path / "shifted.mcap"
    copy_with(sample_session, shifted, odometry_messages(late) + [static_transform_message(int(c[0]), MOUNT)], None, False)
    code, _, err = cli("poses", shifted, "--out", tmp_path / "b.mcap")
    assert code == 2 and "does not overlap" in err and len(err.strip().splitlines()) == 1
