"""Navigation: the planning grid, the planner's discrete actions, the closed loop on the Robot protocol, the
episode scoring, and `rnrnav navigate` / `navigate-table` end to end on a short survey."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from analyses.navigation_episodes import episode_pairs, failure_cause, lost_at, viewpoints
from recorders.errors import UserInputError
from recorders.grid_planning import OccupancyGrid
from recorders.sim.jackal import Action, OdometryNoise
from recorders.sim.kinect import KinectConfig
from recorders.sim.robot import SimRobot
from recorders.sim.source import SimConfig, record_simulation
from recorders.sim.worlds import make_world
from recorders.session import topics
from recorders.session.reader import SessionReader
from workbench.localization.methods import OdometryOnly
from workbench.localization.pose2d import planar_pose
from workbench.navigation.goal_confirmation import MIN_INLIERS
from workbench.navigation.goal_retrieval import KeyframeIndex, map_keyframes
from workbench.navigation.navigator import NavigationConfig, base_of, camera_offset, navigate
from workbench.navigation.planner import Planner
from workbench.navigation.planning_grid import ROBOT_RADIUS_M, SAFETY_MARGIN_M, nearest_free, planning_grid
from workbench.rnrmap.mapfile import OCC_FREE, OCC_OCCUPIED, OCC_UNKNOWN

RES = 0.05


def fake_map(occ: np.ndarray) -> SimpleNamespace:
    """What planning_grid reads of an .rnrmap: its occupancy layer."""
    import torch

    return SimpleNamespace(occupancy=torch.from_numpy(occ), occupancy_origin=(0.0, 0.0), occupancy_resolution_m=RES)


def room(n: int = 100) -> np.ndarray:
    """A 5 x 5 m room seen free, walls around, one 1 m box of obstacle in the middle, unknown outside."""
    occ = np.full((n + 20, n + 20), OCC_UNKNOWN, np.uint8)
    occ[10:n + 10, 10:n + 10] = OCC_FREE
    occ[10, 10:n + 10] = occ[n + 9, 10:n + 10] = occ[10:n + 10, 10] = occ[10:n + 10, n + 9] = OCC_OCCUPIED
    c = (n + 20) // 2
    occ[c - 10:c + 10, c - 10:c + 10] = OCC_OCCUPIED
    return occ


def test_the_planning_grid_blocks_unknown_space_and_keeps_the_robot_off_obstacles():
    occ = room()
    rng = np.random.default_rng(0)
    speckle = rng.random(occ.shape) < 0.15  # unseen specks inside seen floor, as sparse depth leaves them
    inside = np.zeros_like(speckle)
    inside[20:50, 20:50] = True
    occ[speckle & inside & (occ == OCC_FREE)] = OCC_UNKNOWN
    grid = planning_grid(fake_map(occ))
    clear = ROBOT_RADIUS_M + SAFETY_MARGIN_M
    centre = 60 * RES
    # the box is grown by the radius plus the margin; just beyond that the robot may stand
    assert not grid.is_free(np.array([[centre + 0.5 + clear - 0.05, centre]]))[0]
    assert grid.is_free(np.array([[centre + 0.5 + clear + 0.15, centre]]))[0]
    # unknown space outside the room is blocked, however far from any obstacle it is
    assert not grid.is_free(np.array([[0.2, 0.2]]))[0]
    # the speckled corner is closed: the floor around the specks was seen
    assert grid.is_free(np.array([[35 * RES, 35 * RES]]))[0] and (~grid.occupied[25:45, 25:45]).all()


def test_nearest_free_moves_a_point_out_of_the_margin():
    grid = planning_grid(fake_map(room()))
    p = nearest_free(grid, np.array([3.0, 3.0]))  # the box's centre
    assert p is not None and grid.is_free(p[None])[0] and 0.5 < np.hypot(*(p - 3.0)) < 1.1
    assert nearest_free(grid, np.array([0.1, 0.1]), max_m=0.2) is None


def test_the_planner_turns_towards_the_path_drives_along_it_and_stops_at_the_goal():
    grid = planning_grid(fake_map(room()))
    goal = np.array([4.5, 3.0])
    planner = Planner(grid, goal)
    # at (1.5, 3) behind the box: facing the goal straight would hit the box, the path goes round it
    action, ok = planner.action(np.array([1.5, 3.0, math.pi]))
    assert ok and action in (Action.TURN_LEFT, Action.TURN_RIGHT)
    assert planner.path is not None and np.abs(planner.path[:, 1] - 3.0).max() > 0.8  # around the box
    lg = planner.local_goal
    heading = math.atan2(lg[1] - 3.0, lg[0] - 1.5)
    assert planner.action(np.array([1.5, 3.0, heading]))[0] is Action.FORWARD
    assert planner.action(np.array([4.3, 3.05, 0.0]))[0] is Action.STOP  # estimated within 0.30 m
    # a goal in unknown space that no free cell is near: no path, stop
    far = Planner(grid, np.array([20.0, 20.0]))
    assert far.action(np.array([1.5, 3.0, 0.0])) == (Action.STOP, False)


def only_the_protocol(sim: SimRobot):
    """A robot exposing the Robot protocol and nothing else (the simulator held in a closure): the loop cannot
    read the simulator's truth."""

    class Proxy:
        def observe(self):
            return sim.observe()

        def act(self, action):
            return sim.act(action)

        def camera_mount(self):
            return sim.camera_mount()

        def __getattr__(self, name):
            raise AssertionError(f"the navigator read {name!r} of the robot")

    return Proxy()


def test_the_closed_loop_reaches_a_goal_in_the_lab_through_the_robot_protocol_only():
    """Perfect wheels and dead reckoning from the true start: the loop (mount, odometry increments, planner,
    actions) must bring the robot to the goal. The planning grid is the lab's own free space."""
    world = make_world("lab")
    (_, start), (_, goal) = viewpoints(world)[1], viewpoints(world)[2]
    sim = SimRobot(world, start, 0, KinectConfig(width=160, height=120), odometry_noise=OdometryNoise.none())
    occ = world.occupancy
    grid = OccupancyGrid(occ.origin_xy, occ.resolution_m, occ.occupied).inflated(ROBOT_RADIUS_M + SAFETY_MARGIN_M)
    mount = sim.camera_mount()
    goal_robot = SimRobot(world, goal, 1, KinectConfig(width=160, height=120))
    goal_cam = planar_pose(goal_robot.jackal.T_world_camera())
    ep = navigate(only_the_protocol(sim), OdometryOnly(), grid, goal_cam, 1.0, NavigationConfig(max_steps=200),
                  prior=planar_pose(sim.jackal.T_world_camera()))
    assert ep.outcome == "stopped" and sim.jackal.collisions == 0
    assert np.hypot(sim.jackal.x - goal[0], sim.jackal.y - goal[1]) < 0.5
    assert np.allclose(ep.goal_base[:2], goal[:2], atol=0.05)  # the camera's pose moved back to the base
    assert len(ep.steps) > 10 and ep.steps[-1].action is Action.STOP and ep.paths
    off = camera_offset(mount)
    assert np.allclose(base_of(planar_pose(sim.jackal.T_world_camera()), off)[:2], [sim.jackal.x, sim.jackal.y], atol=0.03)


def test_episode_scoring_names_the_cause_of_a_failure():
    err = np.array([0.1] * 5 + [0.8] * 9 + [0.1] + [0.9] * 10)
    assert lost_at(err) == 15 and lost_at(err[:14]) is None
    base = {"success": False, "goal_error_m": 0.2, "collisions": 0, "lost_at_step": "", "outcome": "stopped"}
    assert failure_cause({**base, "goal_error_m": 0.9, "collisions": 1}) == "goal mislocalized"
    assert failure_cause({**base, "collisions": 1}) == "collision"
    assert failure_cause({**base, "lost_at_step": 3, "outcome": "step_limit"}) == "lost"
    assert failure_cause({**base, "outcome": "step_limit"}) == "step limit"
    assert failure_cause(base) == "stopped off the goal"
    assert failure_cause({**base, "success": True}) == ""
    assert episode_pairs("all", 5)[:2] == [(0, 1), (0, 2)] and len(episode_pairs("all", 5)) == 20
    assert len(episode_pairs("all", 4)) == 12 and episode_pairs("1-2,2-0", 4) == [(1, 2), (2, 0)]
    with pytest.raises(UserInputError):
        episode_pairs("1-1", 4)


@pytest.fixture(scope="module")
def lab_survey(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("nav") / "lab_survey.mcap"
    record_simulation(SimConfig("lab", "survey", 25.0, 0, 160, 120), p)
    return p


NAV_KEYS = {"method", "world", "episodes", "success_rate", "success_rate_1m", "spl", "collisions", "loc_ms_median",
            "steps_median"}


@pytest.mark.slow
def test_navigate_runs_an_episode_records_it_and_the_table_reads_it(lab_survey, cli, tmp_path):
    run = tmp_path / "run"
    code, out, err = cli("navigate", "--world", "lab", "--method", "odometry", "--pairs", "1-2", "--survey", lab_survey,
                         "--max-steps", "12", "--out", run, "--json")
    assert code == 0, err
    m = json.loads(out)
    assert NAV_KEYS <= set(m) and m["episodes"] == 1 and m["method"] == "odometry" and m["world"] == "lab"
    assert json.loads((run / "metrics.json").read_text()) == m
    rows = list(csv.DictReader(open(run / "episodes.csv")))
    assert len(rows) == 1 and rows[0]["start"] == "bookshelf" and rows[0]["goal"] == "poster_teddy"
    assert (rows[0]["success"] == "True") == (rows[0]["cause"] == "")
    assert 0 < int(rows[0]["steps"]) <= 12 and m["loc_ms_median"] > 0
    assert (run / "episodes" / "00.png").stat().st_size > 0
    from recorders import rerun_layout as L
    from tests.test_rerun_views import entities, views

    logged = entities(run / "navigate.rrd")
    ep = f"/{L.NAVIGATION}/{L.episode(0)}"
    assert logged[f"/{L.NAVIGATION}/blocked"] == 1 and logged[f"{ep}/estimate"] == logged[f"{ep}/ground_truth"] > 0
    assert logged[f"/{L.NAVIGATION_LOG}/{L.episode(0)}/action"] == int(rows[0]["steps"])
    assert {("3D", L.NAVIGATION), ("TextLog", L.NAVIGATION_LOG)} <= views(run / "navigate.rrd")
    # the episode is a session of its own: `rnrnav localize` replays it against the run's map, with its /odom
    code, out, err = cli("localize", run / "episodes" / "00.mcap", "--map", run / "maps" / "rnrmappp.rnrmap",
                         "--method", "odometry", "--out", tmp_path / "replay", "--json")
    assert code == 0, err
    r = json.loads(out)
    assert r["odometry"] == "/odom" and r["frames"] == int(rows[0]["steps"]) + 1
    code, out, err = cli("navigate-table", run, "--out", tmp_path / "t3.md")
    assert code == 0, err
    text = (tmp_path / "t3.md").read_text()
    assert "| Odometry alone (baseline) |" in text and "## Failed episodes" in text
    code, _, err = cli("navigate", "--world", "lab", "--pairs", "1-2", "--survey", lab_survey, "--out", run)
    assert code == 2 and "--force" in err  # a finished run is not overwritten silently


def test_navigate_refuses_bad_input_in_one_line(lab_survey, cli, tmp_path):
    cases = [
        (["--world", "atlantis"], "unknown world"),
        (["--world", "lab", "--pairs", "0-9"], "landmarks are 0..4"),
        (["--world", "corridor", "--survey", str(lab_survey)], "not 'corridor'"),
        (["--world", "lab", "--survey", str(tmp_path / "missing.mcap")], "missing.mcap"),
    ]
    for args, needle in cases:
        code, _, err = cli("navigate", *args, "--out", tmp_path / "r")
        assert code == 2, (args, err)
        assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    code, _, err = cli("navigate-table", tmp_path, "--out", tmp_path / "t.md")
    assert code == 2 and "metrics.json" in err
    (tmp_path / "a_file").write_text("x")
    code, _, err = cli("navigate", "--world", "lab", "--out", tmp_path / "a_file")
    assert code == 2 and "not a run directory" in err
    import shutil

    other = tmp_path / "other_run"
    other.mkdir()
    shutil.copy(lab_survey, other / "survey.mcap")  # an earlier lab run's survey
    code, _, err = cli("navigate", "--world", "corridor", "--out", other)
    assert code == 2 and "another run" in err and len(err.strip().splitlines()) == 1


def test_the_table_weights_the_total_by_episodes_and_lists_each_failure(tmp_path, cli):
    for world, n, sr in (("lab", 20, 0.5), ("corridor", 12, 0.25)):
        run = tmp_path / world
        (run).mkdir()
        (run / "metrics.json").write_text(json.dumps({
            "method": "rnrnav", "world": world, "episodes": n, "success_rate": sr, "success_rate_1m": sr,
            "spl": 0.1, "collisions": 1, "loc_ms_median": 50.0, "steps_median": 40.0}))
        with open(run / "episodes.csv", "w") as f:
            f.write("episode,start,goal,success,final_error_m,goal_error_m,steps,cause\n"
                    "0,a,b,True,0.2,0.1,30,\n1,b,a,False,2.0,1.5,500,goal mislocalized\n")
    code, _, err = cli("navigate-table", tmp_path / "lab", tmp_path / "corridor", "--out", tmp_path / "t.md")
    assert code == 0, err
    text = (tmp_path / "t.md").read_text()
    assert "| RNR-Nav | 50.0 | 25.0 | 40.6 |" in text  # (10 + 3) / 32
    assert text.count("| 1 | b -> a | goal mislocalized |") == 2
    code, _, err = cli("navigate-table", tmp_path / "lab", tmp_path / "lab", "--out", tmp_path / "t2.md")
    assert code == 2 and "a second rnrnav run in lab" in err  # one row per method and world, never overwritten


def test_episodes_on_a_map_from_recovered_poses_are_scored_in_that_map_s_world(lab_survey, tmp_path):
    """A map built from a pose source whose world is the true one moved (as recovered poses are): build-map
    fits the move from the survey, so true poses land where the map has them; a map without the fit is refused."""
    from recorders.errors import UserInputError
    from recorders.messages import PoseSample
    from recorders.session.reader import SessionReader
    from recorders.session.rewrite import copy_with_poses
    from workbench.mapping import BuildMapConfig, build_map
    from workbench.rnrmap.mapfile import RNRMap
    from workbench.truth_frame import ground_truth_to_map

    c, s = math.cos(0.7), math.sin(0.7)
    move = np.array([[c, -s, 0, 1.5], [s, c, 0, -2.0], [0, 0, 1, 0.0], [0, 0, 0, 1]])
    with SessionReader(lab_survey) as reader:
        truth = reader.trajectory("ground_truth")
    moved = tmp_path / "moved.mcap"
    copy_with_poses(lab_survey, moved, [PoseSample(int(t), "orb", move @ T) for t, T in zip(truth.stamps_ns, truth.poses)])
    build_map(BuildMapConfig(moved, tmp_path / "m.rnrmap", every=20, pose_source="orb"))
    rnrmap = RNRMap.load(tmp_path / "m.rnrmap")
    assert rnrmap.info["ground_truth_fit"]["rmse_m"] < 0.01
    T = ground_truth_to_map(rnrmap.info, tmp_path / "m.rnrmap")
    for k in (0, len(truth) // 2):
        expect = np.asarray(rnrmap.info["gravity"]["T"]) @ move @ truth.poses[k]
        assert np.allclose((T @ truth.poses[k])[:3, 3], expect[:3, 3], atol=0.02)
    with pytest.raises(UserInputError, match="could not be fitted"):
        ground_truth_to_map({**rnrmap.info, "ground_truth_fit": None}, tmp_path / "m.rnrmap")


@pytest.mark.parametrize("check, goal, row", [
    ("depth", "localized goal image, depth check", "goal re-ranked by its depth (beside the protocol)"),
    ("confirm", "localized goal image, confirmed on arrival", "goal confirmed on arrival (beside the protocol)"),
    ("views", "goal image found among the map's keyframes", "goal found among the map's keyframes (beside the protocol)"),
])
def test_a_goal_check_beside_the_protocol_is_its_own_row_of_the_table(lab_survey, cli, tmp_path, check, goal, row):
    run = tmp_path / check
    code, out, err = cli("navigate", "--world", "lab", "--method", "odometry", "--pairs", "2-1", "--survey", lab_survey,
                         "--max-steps", "3", "--goal-check", check, "--no-rrd", "--out", run, "--json")
    assert code == 0, err
    assert json.loads(out)["goal"] == goal
    with open(run / "episodes.csv") as f:
        episode = next(csv.DictReader(f))
    assert int(episode["goal_visits"]) >= 1
    if check == "views":  # the short survey faces the bookshelf: the goal is found in a keyframe, near its true place
        assert episode["goal_source"].startswith("keyframe") and float(episode["localized_goal_error_m"]) < 0.3, episode
    assert cli("navigate-table", run, "--out", tmp_path / "t.md")[0] == 0
    assert row in (tmp_path / "t.md").read_text()


def test_confirming_an_oracle_goal_is_refused_in_one_line(lab_survey, cli, tmp_path):
    code, _, err = cli("navigate", "--world", "lab", "--method", "odometry", "--pairs", "1-2", "--survey", lab_survey,
                       "--goal-check", "confirm", "--oracle-goal", "--no-rrd", "--out", tmp_path / "both")
    assert code == 2 and "exclude each other" in err and "Traceback" not in err


def test_the_filter_weighing_the_depth_scan_is_its_own_row_and_a_negative_weight_is_refused(lab_survey, cli, tmp_path):
    run = tmp_path / "depth"
    code, out, err = cli("navigate", "--world", "lab", "--method", "rnrnav", "--pairs", "1-2", "--survey", lab_survey,
                         "--max-steps", "3", "--depth-weight", "20", "--no-rrd", "--out", run, "--json")
    assert code == 0, err
    assert json.loads(out)["depth_weight"] == 20.0
    assert cli("navigate-table", run, "--out", tmp_path / "t.md")[0] == 0
    assert "RNR-Nav, filter weighing the depth scan (beside the protocol) |" in (tmp_path / "t.md").read_text()
    code, _, err = cli("navigate", "--world", "lab", "--survey", lab_survey, "--depth-weight", "-1", "--out", tmp_path / "neg")
    assert code == 2 and "--depth-weight" in err and len(err.strip().splitlines()) == 1


def test_single_frame_query_maps_are_their_own_row_and_zero_frames_are_refused(lab_survey, cli, tmp_path):
    run = tmp_path / "single"
    code, out, err = cli("navigate", "--world", "lab", "--method", "rnrnav", "--pairs", "1-2", "--survey", lab_survey,
                         "--max-steps", "3", "--query-frames", "1", "--query-precision", "float32", "--no-rrd", "--out", run,
                         "--json")
    assert code == 0, err
    assert json.loads(out)["query_frames"] == 1 and json.loads(out)["query_precision"] == "float32"
    assert cli("navigate-table", run, "--out", tmp_path / "t.md")[0] == 0
    assert "| RNR-Nav, single-frame query maps (the paper's) | " in (tmp_path / "t.md").read_text()
    code, _, err = cli("navigate", "--world", "lab", "--survey", lab_survey, "--query-frames", "0", "--out", tmp_path / "z")
    assert code == 2 and "--query-frames" in err and len(err.strip().splitlines()) == 1


def _view(world, pose, seed):
    robot = SimRobot(world, pose, seed, KinectConfig(width=160, height=120))
    obs = robot.observe()
    return obs, planar_pose(robot.jackal.T_world_camera())


def test_a_goal_image_is_found_among_keyframes_and_placed_by_pnp_and_a_view_of_elsewhere_is_not():
    """Keyframes around one of the lab's landmark views; a goal view 0.3 m behind and 8 degrees off one of
    them is placed at its own pose (not the keyframe's), one of another part of the lab is not matched."""
    world = make_world("lab")
    (_, a), (_, b) = viewpoints(world)[2], viewpoints(world)[4]
    frames = []
    for k, (dx, dyaw) in enumerate([(0.0, 0.0), (0.4, 0.3), (-0.4, -0.3), (0.0, 0.6)]):
        obs, pose = _view(world, (a[0] + dx * math.cos(a[2]), a[1] + dx * math.sin(a[2]), a[2] + dyaw), 10 + k)
        frames.append((obs.rgb, obs.depth_mm, pose))
    index = KeyframeIndex(frames, obs.K)
    back = (a[0] - 0.3 * math.cos(a[2]), a[1] - 0.3 * math.sin(a[2]), a[2] + math.radians(8))
    goal, truth = _view(world, back, 99)
    found = index.locate(goal.rgb)
    assert found is not None and found.keyframe == 0 and found.inliers >= MIN_INLIERS
    assert np.hypot(*(found.pose[:2] - truth[:2])) < 0.12
    assert abs(math.remainder(found.pose[2] - truth[2], 2 * math.pi)) < math.radians(4)
    assert np.hypot(*(frames[0][2][:2] - truth[:2])) > 0.25  # so the keyframe's own pose would not have done
    # the features' votes rank that keyframe first: a shortlist of one still finds it
    assert KeyframeIndex(frames, obs.K, shortlist=1).locate(goal.rgb).keyframe == 0
    elsewhere, _ = _view(world, b, 98)
    assert index.locate(elsewhere.rgb) is None


def test_the_map_s_keyframes_are_its_session_s_frames_at_the_map_s_poses(lab_survey, tmp_path):
    from workbench.mapping import BuildMapConfig, build_map
    from workbench.rnrmap.mapfile import RNRMap

    build_map(BuildMapConfig(lab_survey, tmp_path / "m.rnrmap", every=25, pose_source="ground_truth"))
    rnrmap = RNRMap.load(tmp_path / "m.rnrmap")
    frames = map_keyframes(rnrmap, tmp_path / "m.rnrmap")
    assert len(frames) == rnrmap.info["frames"]
    with SessionReader(lab_survey) as reader:
        truth = reader.trajectory("ground_truth")
    T = np.asarray(rnrmap.info["gravity"]["T"])
    first = planar_pose(T @ truth.poses[0])
    assert frames[0][1].dtype == np.uint16 and frames[0][0].shape[:2] == frames[0][1].shape
    assert np.allclose(frames[0][2][:2], first[:2], atol=0.02)
    gone = tmp_path / "gone.rnrmap"
    rnrmap.info["session_path"] = str(tmp_path / "missing.mcap")
    with pytest.raises(UserInputError, match="missing.mcap"):
        map_keyframes(rnrmap, gone)


def test_the_start_found_among_keyframes_is_its_own_row_and_not_for_the_baseline(lab_survey, cli, tmp_path):
    run = tmp_path / "start"
    code, out, err = cli("navigate", "--world", "lab", "--method", "rnrnav", "--pairs", "1-4", "--survey", lab_survey,
                         "--max-steps", "2", "--start", "views", "--goal-check", "views", "--no-rrd", "--out", run, "--json")
    assert code == 0, err
    assert json.loads(out)["start"] == "the first image found among the map's keyframes"
    with open(run / "episodes.csv") as f:
        episode = next(csv.DictReader(f))
    assert episode["start_source"].startswith("keyframe") and episode["goal_source"].startswith("keyframe"), episode
    assert float(episode["mean_loc_error_m"]) < 0.3  # started where the keyframe put it, not at a look-alike place
    with SessionReader(run / "episodes" / "00.mcap") as reader:  # the looked-up frame is recorded once
        assert reader.topic_counts[topics.COLOR] == int(episode["steps"]) + 1
    assert cli("navigate-table", run, "--out", tmp_path / "t.md")[0] == 0
    assert ("RNR-Nav, started from the map's keyframes, goal found among the map's keyframes (beside the protocol) |"
            in (tmp_path / "t.md").read_text())
    code, _, err = cli("navigate", "--world", "lab", "--method", "odometry", "--survey", lab_survey, "--start", "views",
                       "--out", tmp_path / "odo")
    assert code == 2 and "true start" in err and len(err.strip().splitlines()) == 1
