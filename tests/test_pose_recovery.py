"""Pose recovery: ORB odometry and pycolmap refinement on real Kinect data, never inventing poses."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from recorders import geometry
from recorders.poses import pose_graph
from recorders.session import topics
from recorders.session.reader import SessionReader
from recorders.sources.text_formats import read_tum_trajectory
from tests.conftest import SAMPLE, shared


def ate_rmse(gt_path: Path, est_path: Path) -> tuple[float, int]:
    gt, est = read_tum_trajectory(gt_path), read_tum_trajectory(est_path)
    j = np.abs(gt.stamps_ns[None, :] - est.stamps_ns[:, None]).argmin(axis=1)
    A, B = est.positions, gt.positions[j]
    ma, mb = A.mean(0), B.mean(0)
    U, _, Vt = np.linalg.svd((B - mb).T @ (A - ma))
    D = np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    err = np.linalg.norm(A @ R.T + (mb - R @ ma) - B, axis=1)
    return float(np.sqrt((err**2).mean())), len(err)


def test_orb_tracks_the_sample_and_writes_a_new_session(sample_session, tmp_path, cli):
    before = sample_session.read_bytes()
    out = tmp_path / "posed.mcap"
    code, text, err = cli("poses", sample_session, "--method", "orb", "--out", out, "--json")
    assert code == 0, err
    r = json.loads(text)
    assert r["frames"] == 36 and r["tracked"] >= 34
    assert sample_session.read_bytes() == before  # the input is never modified
    with SessionReader(out) as reader:
        assert "orb" in reader.pose_sources() and "ground_truth" in reader.pose_sources()
        assert reader.topic_counts[topics.pose_topic("orb")] == r["tracked"]
        assert reader.topic_counts[topics.COLOR] == 36  # everything else is copied
    rmse, n = ate_rmse(SAMPLE / "groundtruth.txt", out.with_suffix(".tum"))
    assert n == r["tracked"] and rmse < 0.05  # every 5th frame of fr3_teddy: wide baselines, still centimetres


def test_untracked_frames_get_no_pose(tmp_path, cli):
    """A session whose frames share no features: nothing is made up."""
    from tests.helpers.tiny_tum import write_synthetic_tum

    folder = write_synthetic_tum(tmp_path / "flat", n=6)
    session = tmp_path / "flat.mcap"
    assert cli("import", "tum", folder, "--out", session)[0] == 0
    code, text, err = cli("poses", session, "--out", tmp_path / "p.mcap", "--json")
    r = json.loads(text)
    assert code == 0 and r["tracked"] + len(r["lost_frames"]) == 6 and r["tracked"] < 6
    assert r["tracked"] < 3  # a poor result is said so, not passed off as complete
    assert any("frames were tracked" in w for w in r["warnings"]) and "frames were tracked" in err
    with SessionReader(tmp_path / "p.mcap") as reader:
        assert reader.topic_counts.get(topics.pose_topic("orb"), 0) == r["tracked"]


def test_pose_graph_closes_a_loop():
    """Odometry drifts around a square; one loop edge pulls the end back onto the start."""
    true = [geometry.pose_matrix(np.array(p), np.array([0, 0, np.sin(a / 2), np.cos(a / 2)]))
            for p, a in [((0, 0, 0), 0), ((1, 0, 0), np.pi / 2), ((1, 1, 0), np.pi), ((0, 1, 0), -np.pi / 2), ((0, 0, 0), 0)]]
    drift = geometry.pose_matrix(np.array([0.05, 0.02, 0]), np.array([0, 0, np.sin(0.03), np.cos(0.03)]))
    edges = [(i, i + 1, drift @ geometry.invert(true[i]) @ true[i + 1], 1.0) for i in range(4)]
    odo = [true[0]]
    for _, _, Z, _ in edges:
        odo.append(odo[-1] @ Z)
    edges.append((0, 4, np.eye(4), 10.0))  # the robot is back where it started
    opt = pose_graph.optimize(odo, edges)
    assert np.linalg.norm(odo[4][:3, 3]) > 0.1
    assert np.linalg.norm(opt[4][:3, 3]) < 0.03


@pytest.mark.slow
def test_teddy_orb_and_colmap_accuracy(teddy_dir, tmp_path, cli):
    session = tmp_path / "teddy.mcap"
    assert cli("import", "tum", teddy_dir, "--out", session)[0] == 0
    code, text, _ = cli("poses", session, "--method", "orb", "--out", tmp_path / "orb.mcap", "--json")
    orb = json.loads(text)
    assert code == 0 and orb["tracked_fraction"] >= 0.95
    orb_rmse, _ = ate_rmse(teddy_dir / "groundtruth.txt", tmp_path / "orb.tum")
    assert orb_rmse < 0.05
    code, text, _ = cli("poses", session, "--method", "colmap", "--out", tmp_path / "colmap.mcap", "--json")
    assert code == 0
    colmap = json.loads(text)
    colmap_rmse, _ = ate_rmse(teddy_dir / "groundtruth.txt", tmp_path / "colmap.tum")
    assert colmap["colmap_images"] >= 20 and 0.9 < colmap["depth_scale"] < 1.2
    assert colmap_rmse < orb_rmse * 1.5  # refinement does not make things worse


def _circle(n: int, radius_m: float = 2.0, rate_hz: float = 10.0):
    """A base driving a circle at ~0.6 m/s: stamps (N,) and T_odom_base (N, 4, 4)."""
    stamps = (np.arange(n) * 1e9 / rate_hz).astype(np.int64)
    yaw = np.arange(n) * 0.03
    T = np.array([geometry.pose_matrix(np.array([radius_m * np.sin(a), radius_m * (1 - np.cos(a)), 0.0]),
                                       np.array([0, 0, np.sin(a / 2), np.cos(a / 2)])) for a in yaw])
    return stamps, T


def test_prior_check_keeps_consistent_odometry_and_rejects_another_robots():
    from recorders.poses.prior_check import check_prior
    from recorders.trajectory import Trajectory

    mount = geometry.pose_matrix(np.array([0.1, 0, 0.5]), np.array([-0.5, 0.5, -0.5, 0.5]))
    stamps, T_odom_base = _circle(80)
    rng = np.random.default_rng(0)
    camera = T_odom_base @ mount
    camera[:, :3, 3] += rng.normal(0, 0.005, (len(camera), 3))  # visual noise
    drifting = T_odom_base.copy()
    drifting[:, :3, 3] *= 1.05  # 5 % scale error of the wheels: still the same motion
    good = check_prior(stamps, camera, Trajectory(stamps, drifting), mount)
    assert good.judged and good.agrees and good.disagreeing <= 1
    handheld = np.array([geometry.pose_matrix(np.array([0.02 * np.sin(k / 5), 0.0, 0.01 * k / 10]),
                                              np.array([0, np.sin(0.01 * k), 0, np.cos(0.01 * k)])) for k in range(80)])
    bad = check_prior(stamps, handheld, Trajectory(stamps, T_odom_base), np.eye(4))
    assert bad.judged and not bad.agrees
    short = check_prior(stamps[:3], handheld[:3], Trajectory(stamps, T_odom_base), np.eye(4))
    assert not short.judged and short.agrees  # too little to judge: kept


def test_poses_drops_odometry_that_disagrees_with_the_camera(sample_session, tmp_path, cli):
    """The complaint: the Jackal's odometry merged into handheld teddy became the prior (ATE 0.015 -> 0.34 m)."""
    from tests.test_merge import MOUNT

    bag = shared("bags/jackal_odom.bag")
    merged = tmp_path / "merged.mcap"
    assert cli("merge", sample_session, "--odom", bag, "--clock-offset", "1341841826", "--mount", *MOUNT,
               "--out", merged)[0] == 0
    code, text, err = cli("poses", merged, "--out", tmp_path / "with.mcap", "--json")
    assert code == 0, err
    r = json.loads(text)
    assert r["odometry_prior"] == "dropped" and not r["prior_check"]["agrees"]
    assert "dropped" in r["warnings"][0] and "warning: the wheel odometry was dropped" in err
    code, text, _ = cli("poses", merged, "--no-odometry", "--out", tmp_path / "without.mcap", "--json")
    assert code == 0 and json.loads(text)["odometry_prior"] == "disabled"
    with_rmse, _ = ate_rmse(SAMPLE / "groundtruth.txt", tmp_path / "with.tum")
    without_rmse, _ = ate_rmse(SAMPLE / "groundtruth.txt", tmp_path / "without.tum")
    assert with_rmse < 0.05 and abs(with_rmse - without_rmse) < 1e-6
    code, text, err = cli("poses", merged, "--out", tmp_path / "t.mcap")
    assert code == 0 and "odometry prior dropped" in text
