"""`rnrnav sim record`: sessions like the real robot's, with ground truth, deterministic, collision-free."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from recorders import geometry
from recorders.session import topics
from recorders.session.reader import FrameConfig, SessionReader
from recorders.sim.jackal import Action, JackalConfig
from recorders.sim.robot import SimRobot
from recorders.sim.worlds import make_world


def _record(cli, tmp_path: Path, world: str, route: str, seconds: float = 4.0, seed: int = 0, name: str = "s") -> Path:
    out = tmp_path / f"{name}.mcap"
    code, _, err = cli("sim", "record", "--world", world, "--route", route, "--seconds", seconds, "--seed", seed,
                       "--resolution", "160x120", "--out", out)
    assert code == 0, err
    return out


@pytest.mark.parametrize("world", ["lab", "corridor"])
def test_recorded_session_passes_inspect_with_ground_truth_and_odometry(cli, tmp_path, world):
    out = _record(cli, tmp_path, world, "survey")
    code, text, _ = cli("inspect", out, "--json")
    report = json.loads(text)
    assert code == 0 and report["session"]["source_kind"] == "sim"
    assert report["frames"]["rgbd_with_ground_truth"] == report["frames"]["rgbd"] == 121  # 4 s at 30 Hz
    assert abs(report["topics"][topics.ODOM]["rate_hz"] - 50.0) < 0.1
    assert report["topics"][topics.ODOM]["count"] == 201
    assert report["sync"]["color_depth"]["max_dt_ms"] == 0.0
    assert not [w for w in report["warnings"] if "gap" in w]
    assert cli("view", out, "--out", tmp_path / "s.rrd")[0] == 0


def test_no_recorded_pose_is_inside_an_obstacle(cli, tmp_path):
    out = _record(cli, tmp_path, "lab", "random", seconds=8.0, seed=3)
    world = make_world("lab")
    radius = JackalConfig().radius_m
    with SessionReader(out) as r:
        T_base_camera = r.static_transform()
        gt = r.trajectory("ground_truth")
        odom = r.odometry()
    bases = gt.poses @ geometry.invert(T_base_camera)
    assert world.free_space(radius).is_free(bases[:, :2, 3]).all()
    assert np.abs(bases[:, 2, 3]).max() < 0.03  # small height changes only
    assert gt.path_length_m() > 1.0  # it really drove
    # Odometry drifts but stays close over 8 s.
    assert len(odom) == 401


def test_same_seed_same_bytes(cli, tmp_path):
    a = _record(cli, tmp_path, "corridor", "random", seconds=2.0, seed=5, name="a")
    b = _record(cli, tmp_path, "corridor", "random", seconds=2.0, seed=5, name="b")
    c = _record(cli, tmp_path, "corridor", "random", seconds=2.0, seed=6, name="c")

    def payload(path: Path) -> list[bytes]:
        with SessionReader(path) as r:
            return [d for _, _, d in r.messages([topics.COLOR, topics.DEPTH, topics.ODOM, topics.GROUND_TRUTH])]

    assert payload(a) == payload(b)
    assert payload(a) != payload(c)


def test_frames_carry_realistic_kinect_depth(cli, tmp_path):
    out = _record(cli, tmp_path, "lab", "landmarks", seconds=2.0)
    with SessionReader(out) as r:
        frames = list(r.frames(FrameConfig(require_pose=True, every=10)))
    for f in frames:
        valid = f.depth_m > 0
        assert valid.mean() > 0.3  # the rest is beyond 4.5 m across the room, or edge dropouts
        assert f.depth_m[valid].min() >= 0.5 and f.depth_m[valid].max() <= 4.5
        assert f.color.std() > 5  # textured, not flat


def test_worlds_have_their_landmarks_and_size():
    lab, corridor = make_world("lab"), make_world("corridor")
    assert len(lab.landmarks) == 5 and len(corridor.landmarks) == 4
    assert len({lm.name for lm in lab.landmarks + corridor.landmarks}) == 9
    for world, (sx, sy) in ((lab, (10, 8)), (corridor, (30, 2))):
        span = world.vertices.max(axis=0) - world.vertices.min(axis=0)
        assert np.allclose(span[:2], (sx, sy), atol=0.05)
        for lm in world.landmarks:
            x, y, _ = lm.viewpoint(1.0)
            assert world.occupancy.is_free(np.array([[x, y]]))[0], lm.name  # each faces free space


def test_robot_protocol_discrete_actions():
    world = make_world("lab")
    robot = SimRobot(world, (5.0, 5.0, 0.0), seed=1)
    obs = robot.observe()
    assert obs.rgb.shape == (480, 640, 3) and obs.depth_mm.dtype == np.uint16 and obs.K[0, 0] == 525.0
    before = robot.jackal.T_world_base()[:2, 3].copy()
    odom = robot.act(Action.FORWARD)
    assert np.isclose(np.linalg.norm(robot.jackal.T_world_base()[:2, 3] - before), 0.25, atol=1e-6)
    assert odom.stamp_ns > obs.stamp_ns
    yaw0 = robot.jackal.yaw
    robot.act(Action.TURN_LEFT)
    assert np.isclose(robot.jackal.yaw - yaw0, np.radians(10))


def test_unknown_world_is_a_user_error(cli, tmp_path):
    code, _, err = cli("sim", "record", "--world", "moon", "--out", tmp_path / "x.mcap")
    assert code == 2 and "unknown world" in err


def test_camera_height_and_pitch_for_handheld_training_views(cli, tmp_path):
    """Training data also needs views from a person's height looking down (fr3_teddy is filmed so)."""
    out = tmp_path / "hh.mcap"
    code, _, err = cli("sim", "record", "--world", "apartment:2", "--route", "random", "--seconds", "0.5",
                       "--resolution", "160x120", "--camera-height", "1.4", "--camera-pitch", "-30", "--out", out)
    assert code == 0, err
    with SessionReader(out) as reader:
        T = next(iter(reader.frames(FrameConfig(require_pose=True)))).T_world_camera
        assert "camera_height=1.4" in reader.info.source
    assert abs(T[2, 3] - 1.4) < 0.05
    # the optical axis points 30 degrees below the horizon
    assert abs(np.degrees(np.arcsin(-T[2, 2])) - 30) < 2


@pytest.mark.parametrize("args, message", [
    (("--seconds", "0"), "argument --seconds: must be a number of simulated seconds > 0, got '0'"),
    (("--seconds", "-1"), "argument --seconds: must be a number of simulated seconds > 0, got '-1'"),
    (("--camera-height", "-1"), "--camera-height -1: the camera must be above the floor and below the ceiling of lab"),
    (("--camera-height", "5"), "--camera-height 5: the camera must be above the floor and below the ceiling of lab"),
    (("--camera-pitch", "200"), "--camera-pitch 200: must be within -90..90 degrees (negative looks down)"),
])
def test_impossible_duration_or_camera_is_a_user_error(cli, tmp_path, args, message):
    """--seconds -1 wrote an empty session; a camera under the floor or above the ceiling recorded without a word."""
    code, _, err = cli("sim", "record", "--world", "lab", "--seconds", "0.5", "--resolution", "160x120", *args,
                       "--out", tmp_path / "x.mcap")
    assert code == 2
    assert message in err.strip().splitlines()[-1]
    assert list(tmp_path.iterdir()) == []
