"""Maps are built in a z-up world with the floor at z = 0, whatever frame a session's poses are in."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from recorders.messages import PoseSample
from recorders.session.reader import SessionReader
from recorders.session.rewrite import copy_with_poses
from workbench.rnrmap.gravity import estimate_alignment, rotation_between
from workbench.rnrmap.mapfile import OCC_FREE, OCC_OCCUPIED, RNRMap


def _transformed(src: Path, dst: Path, fn) -> Path:
    """`src` with every ground-truth pose T replaced by fn(i, T) (the images and depths untouched)."""
    with SessionReader(src) as reader:
        traj = reader.trajectory("ground_truth")
    poses = [PoseSample(int(t), "ground_truth", fn(i, T)) for i, (t, T) in enumerate(zip(traj.stamps_ns, traj.poses))]
    return copy_with_poses(src, dst, poses)


def _build(cli, session: Path, out: Path) -> tuple[dict, RNRMap]:
    code, text, err = cli("build-map", session, "--every", "3", "--out", out, "--json")
    assert code == 0, err
    return json.loads(text), RNRMap.load(out)


def _tilt(angle_deg: float, seed: int) -> np.ndarray:
    """A rotation about a random horizontal axis, with a lift: what a handheld data set's frame looks like."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 2 * math.pi)
    G = np.eye(4)
    G[:3, :3] = Rotation.from_rotvec(np.radians(angle_deg) * np.array([math.cos(a), math.sin(a), 0.0])).as_matrix()
    G[2, 3] = rng.uniform(-2, 2)
    return G


def _random_rigid(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    G = np.eye(4)
    G[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    G[:3, 3] = rng.uniform(-5, 5, 3)
    return G


def test_the_same_session_in_any_rigid_frame_builds_the_same_map(sample_session, tmp_path, cli):
    maps = []
    for seed in (3, 11):
        G = _random_rigid(seed)
        session = _transformed(sample_session, tmp_path / f"moved{seed}.mcap", lambda i, T: G @ T)
        result, rnr = _build(cli, session, tmp_path / f"moved{seed}.rnrmap")
        assert result["gravity"]["method"] == "estimated"
        maps.append(rnr)
    m0, m1 = maps
    a, b = (m0.N > 0).numpy(), (m1.N > 0).numpy()
    both = a & b
    iou = both.sum() / (a | b).sum()
    cos = (m0.M[:, both] * m1.M[:, both]).sum(0) / (m0.M[:, both].norm(dim=0) * m1.M[:, both].norm(dim=0) + 1e-9)
    assert iou > 0.95, iou  # up to the grid's quantisation
    assert float(cos.median()) > 0.99, float(cos.median())
    occ0, occ1 = m0.occupancy.numpy() == OCC_OCCUPIED, m1.occupancy.numpy() == OCC_OCCUPIED
    assert (occ0 & occ1).sum() / max(1, (occ0 | occ1).sum()) > 0.9


def test_a_level_session_keeps_its_frame(sample_session, tmp_path, cli):
    result, rnr = _build(cli, sample_session, tmp_path / "level.rnrmap")
    g = rnr.info["gravity"]
    assert result["gravity"]["method"] == "level" and result["gravity"]["tilt_deg"] < 3
    T = np.asarray(g["T"])
    assert np.allclose(T[:3, :3], np.eye(3)) and np.allclose(T[:2, 3], 0) and abs(T[2, 3]) < 0.2  # floor shift only


def test_a_session_in_its_first_cameras_frame_builds_a_level_map(sample_session, tmp_path, cli):
    """7-Scenes, ScanNet and ORB-recovered trajectories start at the first camera's optical frame (y down)."""
    with SessionReader(sample_session) as reader:
        T0_inv = np.linalg.inv(reader.trajectory("ground_truth").poses[0])
    session = _transformed(sample_session, tmp_path / "camera_frame.mcap", lambda i, T: T0_inv @ T)
    result, rnr = _build(cli, session, tmp_path / "cam.rnrmap")
    assert result["gravity"]["method"] == "estimated" and result["gravity"]["tilt_deg"] > 45
    occ = rnr.occupancy.numpy()
    assert (occ == OCC_FREE).sum() > 100 and (occ == OCC_OCCUPIED).sum() > 20  # floor and obstacles, in plan
    # the aligned cameras are held about 1.5 m above the floor (fr3_teddy is filmed standing)
    T = np.asarray(rnr.info["gravity"]["T"])
    with SessionReader(session) as reader:
        heights = [(T @ P)[2, 3] for P in reader.trajectory("ground_truth").poses]
    assert 1.2 < float(np.median(heights)) < 1.9, np.median(heights)


def test_cameras_pointing_everywhere_are_refused_in_one_line(sample_session, tmp_path, cli):
    rng = np.random.default_rng(0)
    spins = [Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix() for _ in range(200)]

    def spin(i: int, T: np.ndarray) -> np.ndarray:
        out = T.copy()
        out[:3, :3] = spins[i % len(spins)]
        return out

    session = _transformed(sample_session, tmp_path / "spun.mcap", spin)
    code, _, err = cli("build-map", session, "--every", "1", "--out", tmp_path / "x.rnrmap")
    assert code == 2 and "which way is up" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x.rnrmap").exists()
    code, _, err = cli("build-map", session, "--every", "1", "--gravity", "keep", "--out", tmp_path / "x.rnrmap")
    assert code == 0, err  # the user may say the frame is z-up already


def test_estimated_alignment_recovers_a_known_tilt_and_floor():
    rng = np.random.default_rng(1)
    floor = np.c_[rng.uniform(-3, 3, (3000, 2)), rng.normal(0, 0.005, 3000)]
    wall = np.c_[rng.uniform(-3, 3, 1500), np.full(1500, 3.0), rng.uniform(0, 2.5, 1500)]
    cams = np.tile(np.eye(4), (10, 1, 1))
    cams[:, :3, :3] = Rotation.from_euler("x", -90, degrees=True).as_matrix()  # optical z along +y, y down
    cams[:, 2, 3] = 1.4
    G = _tilt(30.0, seed=5)
    pts = np.r_[floor, wall] @ G[:3, :3].T + G[:3, 3]
    a = estimate_alignment(G @ cams, pts)
    composite = a.T @ G
    assert np.allclose(composite[:3, :3] @ [0, 0, 1], [0, 0, 1], atol=0.01)
    assert abs(composite[2, 3]) < 0.02 and a.method == "estimated"


def test_rotation_between_takes_a_to_b():
    for a, b in (([0, 0, 1], [0, 0, 1]), ([0, 0, -1], [0, 0, 1]), ([1, 2, 3], [0, -1, 0.5])):
        a, b = np.array(a, float), np.array(b, float)
        R = rotation_between(a, b)
        assert np.allclose(R @ (a / np.linalg.norm(a)), b / np.linalg.norm(b), atol=1e-9)
        assert np.isclose(np.linalg.det(R), 1.0)


def test_a_level_survey_whose_floor_is_a_quarter_of_its_points_stays_level(tmp_path, cli):
    """A 4 s lab survey, every 3rd frame: the floor holds 23 % of the depth points. 300 fixed RANSAC draws
    missed it and took a plane tilted 5 degrees (9 % of the points) for the floor, turning the whole map."""
    from recorders.sim.source import SimConfig, record_simulation

    session = tmp_path / "lab.mcap"
    record_simulation(SimConfig("lab", "survey", 4.0, 0, 160, 120), session)
    code, text, err = cli("build-map", session, "--every", "3", "--pose-source", "ground_truth",
                          "--out", tmp_path / "lab.rnrmap", "--json")
    assert code == 0, err
    g = json.loads(text)["gravity"]
    assert g["method"] == "level" and g["tilt_deg"] < 1.0, g
    assert g["floor_points_share"] > 0.15
