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
from tests.conftest import SAMPLE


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
    code, text, _ = cli("poses", session, "--out", tmp_path / "p.mcap", "--json")
    r = json.loads(text)
    assert code == 0 and r["tracked"] + len(r["lost_frames"]) == 6 and r["tracked"] < 6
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
