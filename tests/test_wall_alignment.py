"""`build-map --align-walls`: a map built in an odometry frame turned off the building's walls is turned back
so the walls run along the grid, and a world whose walls already do is left as it is."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from recorders.messages import PoseSample
from recorders.pinhole import kinect_v1_K
from recorders.session.reader import SessionReader
from recorders.session.rewrite import copy_with_poses
from recorders.sim.source import SimConfig, record_simulation
from workbench.rnrmap.mapfile import OCC_OCCUPIED, RNRMap
from workbench.rnrmap.wall_alignment import turn_about_z, wall_direction, wall_normals


def _camera_facing(yaw: float) -> np.ndarray:
    """A level optical frame (x right, y down, z forward) whose axis points along `yaw` in a z-up world."""
    fwd = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    down = np.array([0.0, 0.0, -1.0])
    T = np.eye(4)
    T[:3, :3] = np.stack([np.cross(down, fwd), down, fwd], axis=1)
    return T


def test_a_wall_straight_ahead_gives_normals_at_its_heading():
    K = kinect_v1_K(160, 120)
    depth = np.full((120, 160), 2.0, np.float32)  # a wall 2 m ahead, facing the camera
    n = wall_normals(depth, K, _camera_facing(math.radians(30)))
    assert len(n) > 1000
    angles = np.degrees(np.arctan2(n[:, 1], n[:, 0])) % 180
    assert np.allclose(angles, 30, atol=0.5)


def test_a_floor_alone_gives_no_wall_direction():
    K = kinect_v1_K(160, 120)
    T = _camera_facing(0.0)
    T[2, 3] = 0.5
    # every pixel below the horizon on the floor z = 0, none above: no vertical surface anywhere
    v = np.arange(120)[:, None] - K[1, 2]
    depth = np.where(v > 1, 0.5 * K[1, 1] / np.maximum(v, 1), 0.0).repeat(160, axis=1).astype(np.float32)
    found = wall_direction([(None, depth, K, T)] * 5)
    assert not found.found and found.normals < 500


@pytest.fixture(scope="module")
def lab_survey(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("walls") / "lab.mcap"
    record_simulation(SimConfig("lab", "survey", 4.0, 0, 160, 120), path)
    return path


def _turned(src: Path, dst: Path, yaw_deg: float) -> Path:
    G = turn_about_z(math.radians(yaw_deg))
    G[:2, 3] = (3.0, -2.0)
    with SessionReader(src) as reader:
        traj = reader.trajectory("ground_truth")
    poses = [PoseSample(int(t), "ground_truth", G @ T) for t, T in zip(traj.stamps_ns, traj.poses)]
    return copy_with_poses(src, dst, poses)


def _build(cli, session: Path, out: Path, *extra: str) -> tuple[dict, RNRMap]:
    code, text, err = cli("build-map", session, "--every", "3", "--pose-source", "ground_truth", "--gravity", "keep",
                          "--out", out, "--json", *extra)
    assert code == 0, err
    return json.loads(text), RNRMap.load(out)


def _walls_in_map(rnr: RNRMap) -> float:
    """The direction (deg, modulo 90) of the occupancy grid's obstacle edges, from its image gradients: found
    from the depth points, not from the normals the alignment used."""
    occ = gaussian_filter((rnr.occupancy.numpy() == OCC_OCCUPIED).astype(np.float64), 3.0)  # no staircase
    gy, gx = np.gradient(occ)
    w = np.hypot(gx, gy)
    z = (w * np.exp(4j * np.arctan2(gy, gx))).sum() / w.sum()
    return math.degrees(np.angle(z) / 4)


def test_a_map_in_a_turned_frame_is_turned_back_onto_the_walls(lab_survey, tmp_path, cli):
    plain, plain_map = _build(cli, lab_survey, tmp_path / "plain.rnrmap", "--align-walls")
    assert plain["walls"]["turned"] and abs(plain["walls"]["yaw_deg"]) < 1.0  # the lab's walls run along x and y
    turned = _turned(lab_survey, tmp_path / "turned.mcap", 25.0)
    off, off_map = _build(cli, turned, tmp_path / "off.rnrmap")
    fixed, fixed_map = _build(cli, turned, tmp_path / "fixed.rnrmap", "--align-walls")
    assert off["walls"] is None and off["gravity"]["walls_yaw_deg"] == 0.0
    assert abs(fixed["walls"]["yaw_deg"] - 25.0) < 1.0, fixed["walls"]
    assert abs(fixed["gravity"]["walls_yaw_deg"] + 25.0) < 1.0
    # the turned-back map's walls run along the grid as the original's do, the turned one's do not
    assert abs(_walls_in_map(plain_map)) < 2.0 and abs(_walls_in_map(fixed_map)) < 2.0
    assert abs(_walls_in_map(off_map) - 25.0) < 3.0
    # the alignment stored in the map takes the session's poses to the turned-back world
    T = np.asarray(fixed_map.info["gravity"]["T"])
    with SessionReader(turned) as reader:
        P = reader.trajectory("ground_truth").poses[0]
    with SessionReader(lab_survey) as reader:
        P0 = reader.trajectory("ground_truth").poses[0]
    yaw = lambda M: math.atan2(M[1, 2], M[0, 2])  # noqa: E731 (the optical axis's heading)
    assert abs(math.degrees(yaw(T @ P) - yaw(P0))) < 1.0


def test_a_scene_without_agreeing_walls_is_kept_and_says_so(sample_session, tmp_path, cli):
    """fr3_teddy's 36 frames: a teddy on a sofa, close up; its normals point every way."""
    code, text, err = cli("build-map", sample_session, "--every", "2", "--align-walls", "--out", tmp_path / "t.rnrmap",
                          "--json")
    assert code == 0, err
    result = json.loads(text)
    assert not result["walls"]["turned"] and result["gravity"]["walls_yaw_deg"] == 0.0
    assert "no dominant wall direction" in err and "was not turned" in err
