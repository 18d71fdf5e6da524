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


def biased_wheels(truth: list[np.ndarray], creep_m: float = 0.0) -> dict[int, np.ndarray]:
    """Wheels with a heading bias of 0.02 deg per frame (8 deg over the loop), a 1 % scale error and, optionally,
    the camera's height creeping up by creep_m per frame."""
    odom, T = {}, truth[0].copy()
    for k in range(len(truth)):
        if k:
            d = rel(truth, k - 1, k)
            d[:3, 3] *= 1.01
            T = T @ d @ geometry.invert(MOUNT) @ planar(0, 0, math.radians(0.02)) @ MOUNT
        odom[k] = T.copy()
        odom[k][2, 3] += creep_m * k
    return odom


def test_vision_corrects_the_wheels_drift_and_the_wheels_pose_what_vision_lost():
    truth = loop_drive()
    n = len(truth)
    odom = biased_wheels(truth, creep_m=0.0005)  # the height 0.2 m too high by the end
    # vision: keyframes every 10 frames, tracked everywhere but frames 150-229, and one loop closure
    vis = VisualConstraints()
    tracked = [k for k in range(n) if not 150 <= k < 230]
    vis.tracked = set(tracked)
    kfs = [k for k in tracked if k % 10 == 0]
    vis.chain = [(a, b, rel(truth, a, b)) for a, b in zip(kfs[:-1], kfs[1:])]
    vis.members = [(k - k % 10, k, rel(truth, k - k % 10, k)) for k in tracked if k % 10 and k - k % 10 in vis.tracked]
    wrong = rel(truth, 0, 200) @ planar(1.0, 0.0, 0.3)  # a look-alike: 1 m and 17 deg off the truth
    vis.loops = [(0, 400, rel(truth, 0, 400)), (0, 200, wrong)]
    result = fuse(odom, vis, MOUNT)
    assert result.rejected == 1  # the wheels contradict the look-alike: left out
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
    # the wheels alone: the floor still holds the height, without it the creep stays
    wheels = fuse(odom, VisualConstraints(), MOUNT).poses
    unfloored = fuse(odom, VisualConstraints(), MOUNT, floor=False).poses
    assert max(abs(wheels[k][2, 3] - 0.5) for k in range(n)) < 0.02
    assert max(abs(unfloored[k][2, 3] - 0.5) for k in range(n)) > 0.15


def test_dense_alignment_poses_what_orb_lost_and_leaves_what_it_cannot_see_to_the_wheels():
    """Frames 150-229 have no ORB; dense depth alignment measures them, but (a corridor) cannot see the motion
    along the optical axis: its information says so, and its wrong forward translation there must not count."""
    truth = loop_drive()
    n = len(truth)
    odom = biased_wheels(truth)
    vis = VisualConstraints(tracked={k for k in range(n) if not 150 <= k < 230})
    full = np.diag([1 / math.radians(0.05) ** 2] * 3 + [1 / 0.002 ** 2] * 3)
    blind = full.copy()
    blind[5, 5] = 1e-6  # translation along the camera's z (right perturbation: the current frame's axes)
    ahead = np.eye(4)
    ahead[2, 3] = 0.02  # 2 cm too far forward per frame, 40 % of the step
    for k in range(1, n):
        gap = 150 <= k < 230
        vis.dense.append((k - 1, k, rel(truth, k - 1, k) @ (ahead if gap else np.eye(4)), blind if gap else full))
    vis.dense_tracked = {k for k in range(150, 230)}
    result = fuse(odom, vis, MOUNT)
    assert result.quality[100] == "tracked" and result.quality[180] == "dense"
    e_odom = np.array([np.linalg.norm(odom[k][:3, 3] - truth[k][:3, 3]) for k in range(n)])
    e_fused = np.array([np.linalg.norm(result.poses[k][:3, 3] - truth[k][:3, 3]) for k in range(n)])
    assert e_fused.max() < e_odom.max() / 5
    # the gap's length is the wheels' (1 % long), not the blind direction's 40 %
    length = lambda P: sum(np.linalg.norm(P[k + 1][:3, 3] - P[k][:3, 3]) for k in range(150, 229))
    assert abs(length(result.poses) / length(truth) - 1) < 0.03


def test_the_floor_prior_keeps_the_mounts_tilt_and_height_under_any_heading():
    c, s = math.cos(math.radians(-20)), math.sin(math.radians(-20))
    pitched = MOUNT.copy()
    pitched[:3, :3] = MOUNT[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])  # looking 20 deg down
    T = planar(2.0, -1.0, 2.5) @ pitched
    T[2, 3] = 0.8  # a wrong height
    P = floor_prior(T, pitched)
    assert np.allclose(P[:2, 3], [T[0, 3], T[1, 3]]) and abs(P[2, 3] - 0.5) < 1e-9
    yaw = lambda M: math.atan2(M[1, 2], M[0, 2])
    assert abs(yaw(P) - yaw(T)) < 1e-9  # same heading of the optical axis
    assert np.allclose(P[2, :3], pitched[2, :3], atol=1e-9)  # tilted as mounted, whatever the heading


def test_the_floor_constrains_the_base_not_the_pitched_camera_s_own_axes():
    """Driving 0.3 m forward with a camera pitched 20 deg down is no change of height: the floor factor's
    information must not see it, while a 5 cm rise must cost (25 / 4 in units of sigma^2)."""
    from recorders.poses.fusion import FLOOR_SIGMA_HEIGHT_M, floor_noise_model

    c, s = math.cos(math.radians(-20)), math.sin(math.radians(-20))
    pitched = MOUNT.copy()
    pitched[:3, :3] = MOUNT[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    info = np.linalg.inv(floor_noise_model(pitched).covariance())
    forward_cam = geometry.invert(pitched)[:3, :3] @ np.array([0.3, 0.0, 0.0])  # base forward in camera axes
    up_cam = geometry.invert(pitched)[:3, :3] @ np.array([0.0, 0.0, 0.05])
    cost = lambda t: float(np.concatenate([np.zeros(3), t]) @ info @ np.concatenate([np.zeros(3), t]))
    assert cost(forward_cam) < 1e-3
    assert abs(cost(up_cam) - (0.05 / FLOOR_SIGMA_HEIGHT_M) ** 2) < 0.05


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


def test_a_simulated_robot_survey_is_posed_everywhere_by_orb_dense_alignment_and_the_wheels(cli, tmp_path):
    """End to end on a recorded robot session: every frame posed, dense alignment running beside ORB, the
    per-frame quality in the session and in `rnrnav inspect`, and a trajectory whose error is under 0.3 of the
    wheels'. (Frames only dense alignment measures: the synthetic test above.)"""
    import json

    from recorders.session.reader import FrameConfig, SessionReader
    from tests.test_pose_recovery import ate_rmse

    survey = tmp_path / "survey.mcap"
    code, _, err = cli("sim", "record", "--world", "lab", "--route", "survey", "--seconds", "8", "--seed", "1",
                       "--resolution", "320x240", "--out", survey)
    assert code == 0, err
    out = tmp_path / "posed.mcap"
    code, text, err = cli("poses", survey, "--out", out, "--json")
    assert code == 0, err
    r = json.loads(text)
    assert r["posed"] == r["frames"] == 241 and r["odometry_prior"] == "used"
    assert r["dense"]["alignments"] > 0.9 * r["frames"]  # every frame to its keyframe (and some loops)
    assert r["tracked"] > 0.95 * r["frames"]
    with SessionReader(out) as reader:
        quality = reader.metadata()["rnrnav.poses.orb"]["quality"]
        truth = {f.stamp_ns: f.T_world_camera for f in reader.frames(FrameConfig(pose_source="ground_truth"))}
        mount = reader.static_transform()
        wheels = {f.stamp_ns: f.T_odom_base @ mount for f in reader.frames(FrameConfig(pose_source="none"))}
    assert len(quality) == 241 and set(quality) <= set("tdo") and quality.count("d") == r["tracked_dense"]
    code, text, _ = cli("inspect", out, "--json")
    q = json.loads(text)["pose_sources"]["orb"]["quality"]
    assert q == {"tracked": r["tracked"], "tracked_dense": r["tracked_dense"], "odometry_only": r["posed"] - r["tracked"]}
    # the fused trajectory against the truth, beside the wheels alone
    from recorders.sources.text_formats import write_tum_trajectory
    from recorders.trajectory import Trajectory

    for name, poses in (("truth", truth), ("wheels", wheels)):
        stamps = sorted(poses)
        write_tum_trajectory(tmp_path / f"{name}.tum", Trajectory.from_lists(stamps, [poses[s] for s in stamps]), name)
    fused_ate, n = ate_rmse(tmp_path / "truth.tum", out.with_suffix(".tum"))
    wheels_ate, _ = ate_rmse(tmp_path / "truth.tum", tmp_path / "wheels.tum")
    # measured 3.3 mm against 17 mm; by depth alone 5.8 mm, which this bound would refuse
    assert n == 241 and fused_ate < 0.3 * wheels_ate, (fused_ate, wheels_ate)
