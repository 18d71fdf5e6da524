"""`rnrnav navigate --world lab|corridor --method M --out RUN/`: the paper's navigation protocol in simulation.

A survey session builds the map and its planning grid; every ordered pair of the world's landmarks is an
episode: the robot starts at one landmark's viewpoint, the goal image is taken at the other's. The
navigator (workbench/navigation) drives on the `Robot` protocol only; this harness is the referee: it
knows the simulator's truth, records each episode as a session of its own, and scores it.

Success (the paper): stopped by itself within 0.5 m of the true goal, no collision; also within 1.0 m
(Habitat's ImageNav threshold) and SPL = (1/N) sum S_i l_i / max(p_i, l_i), l_i the shortest path.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from analyses.navigation_plot import draw_episode
from recorders.errors import UserInputError, require_file
from recorders.grid_planning import plan_path
from recorders.messages import CameraSample, ColorSample, DepthSample, PoseSample, StaticTransformSample
from recorders.progress import progress
from recorders.recorder import Recorder, RecorderConfig
from recorders.session.info import SessionInfo
from recorders.session.reader import SessionReader
from recorders.sim.jackal import Action, JackalConfig
from recorders.sim.kinect import KinectConfig
from recorders.sim.robot import SimRobot
from recorders.sim.routes import landmark_goals
from recorders.sim.scene import World
from recorders.sim.source import SimConfig, record_simulation
from recorders.sim.worlds import make_world
from workbench.localization.checkpoint import load_localizer, shipped_localizer
from workbench.localization.localizer import CorrelationLocalizer
from workbench.localization.pose2d import planar_pose
from workbench.localization.precision import dtype_name, query_dtype
from workbench.localization.query_history import HistoryConfig
from workbench.mapping import BuildMapConfig, build_map
from workbench.navigation.method_names import NAV_ENCODER_OF, NAV_METHODS
from workbench.navigation.goal_confirmation import (CANDIDATE_SEPARATION_M, GOAL_CANDIDATES, GoalConfirmation,
                                                    ViewMatcher)
from workbench.navigation.goal_retrieval import KeyframeIndex, map_keyframes
from workbench.navigation.methods import DEPTH_CHECK_WEIGHT, GoalLocator, make_tracker
from workbench.navigation.navigator import (MAX_STEPS, Episode, NavigationConfig, base_of, camera_offset, navigate,
                                            to_observation)
from workbench.navigation.planner import path_length
from workbench.navigation.planning_grid import planning_grid
from workbench.truth_frame import ground_truth_to_map
from workbench.provenance import checkpoint_identity, machine
from workbench.rnrmap.checkpoint import load_checkpoint, model_hash, shipped
from workbench.rnrmap.mapfile import RNRMap

SUCCESS_M = 0.5
SUCCESS_HABITAT_M = 1.0
LOST_M = 0.5
LOST_STEPS = 10
MAP_EVERY = 10
# Resolution of the simulated Kinect: the encoder standardises every frame to fx = 128 (about 156 x 117 from
# a Kinect), so rendering more pixels than 160 x 120 would be thrown away.
NAV_RESOLUTION = (160, 120)
# A goal image whose best logit stays below this is not localized. Off by default (0): on the lab and corridor
# goal views the scores (10-18) did not separate right placements from wrong ones.
MIN_GOAL_SCORE = 0.0
GOAL_CHECKS = ("none", "depth", "confirm", "views")
START_SOURCES = ("heatmap", "views")
START_LABELS = {"heatmap": "the first image localized on the map", "views": "the first image found among the map's keyframes"}
GOAL_LABELS = {"none": "localized goal image", "depth": "localized goal image, depth check",
               "confirm": "localized goal image, confirmed on arrival",
               "views": "goal image found among the map's keyframes"}


@dataclass(frozen=True)
class NavigateConfig:
    world: str
    out: Path
    method: str = "rnrnav"
    pairs: str = "all"  # "all" or "I-J,I-J,..." (landmark indices)
    survey: Path | None = None  # None: record RUN/survey.mcap (the survey route's whole tour)
    pose_source: str = "ground_truth"
    seed: int = 0
    max_steps: int = MAX_STEPS
    min_goal_score: float = MIN_GOAL_SCORE
    oracle_goal: bool = False  # an ablation, not the protocol: drive to the goal's true pose (the localizer's
    # estimate of the goal image is still measured), to tell goal localization apart from tracking and planning
    rrd: bool = True
    force: bool = False
    progress: bool = False
    goal_check: str = "none"  # "depth": the heatmap's best placements of the goal re-ranked by its depth image;
    # "confirm": the heatmap's next-best places visited in turn until the view matches the goal image;
    # "views": the goal image looked up among the map's keyframes (goal_retrieval.py), the heatmap's best where none matches
    rrd_path: Path | None = None  # None: RUN/navigate.rrd
    connect: str | None = None  # also stream to the Rerun viewer at this address
    depth_weight: float = 0.0  # rnrnav's filter also weighs the depth scan (FilterConfig.depth_weight; beside the paper)
    start: str = "heatmap"  # "views": the tracker starts where the first image is found among the map's keyframes
    # (the heatmap's global start where none matches; beside the paper)
    query_frames: int = HistoryConfig.frames  # rnrnav's filter: this frame and the ones kept before it (1: the paper's)
    query_precision: str = "auto"  # the query networks' float format (workbench/localization/precision.py)


def viewpoints(world: World) -> list[tuple[str, tuple[float, float, float]]]:
    """(name, base pose) of every landmark's viewpoint; a landmark without a free viewpoint is refused."""
    poses = landmark_goals(world, radius_m=JackalConfig().radius_m)
    if len(poses) != len(world.landmarks):
        raise UserInputError(None, f"world {world.name!r}: {len(world.landmarks) - len(poses)} of its landmarks "
                             "have no free viewpoint to start or end an episode at")
    if len(poses) < 2:
        raise UserInputError(None, f"world {world.name!r} has {len(poses)} landmark(s): an episode needs two")
    return [(lm.name, p) for lm, p in zip(world.landmarks, poses)]


def episode_pairs(spec: str, n: int) -> list[tuple[int, int]]:
    if spec == "all":
        return [(i, j) for i, j in itertools.permutations(range(n), 2)]
    out = []
    for part in spec.split(","):
        try:
            i, j = (int(v) for v in part.split("-"))
        except ValueError:
            raise UserInputError(None, f"--pairs {spec!r}: expected 'all' or I-J,I-J (landmark indices)") from None
        if not (0 <= i < n and 0 <= j < n) or i == j:
            raise UserInputError(None, f"--pairs {part!r}: landmarks are 0..{n - 1}, start and goal differ")
        out.append((i, j))
    return out


def survey_world(path: Path) -> str | None:
    """The world a simulated session was recorded in, from its header (None: not a simulated session)."""
    with SessionReader(path) as reader:
        source = reader.info.source
    for token in source.split():
        if token.startswith("world="):
            return token.split("=", 1)[1]
    return None


def ensure_survey(config: NavigateConfig, out: Path) -> Path:
    if config.survey is not None:
        survey = require_file(config.survey, "survey session")
        world = survey_world(survey)
        if world != config.world:
            raise UserInputError(survey, f"was recorded in world {world!r}, not {config.world!r}: its map would be "
                                 "of another world")
        return survey
    survey = out / "survey.mcap"
    if survey.exists():  # an earlier run's: only if it is this world's, recorded with this seed
        with SessionReader(survey) as reader:
            source = reader.info.source.split()
        if f"world={config.world}" not in source or f"seed={config.seed}" not in source:
            raise UserInputError(survey, f"is the survey of another run ({' '.join(source[1:4])}), not world "
                                 f"{config.world!r} seed {config.seed}: use another --out")
        return survey
    w, h = NAV_RESOLUTION
    out.mkdir(parents=True, exist_ok=True)
    record_simulation(SimConfig(config.world, "survey", None, config.seed, w, h), survey)
    return survey


def map_path(out: Path, variant: str) -> Path:
    return out / "maps" / f"{variant.replace('+', 'p')}.rnrmap"


def ensure_map(config: NavigateConfig, survey: Path, out: Path, variant: str) -> RNRMap:
    path = map_path(out, variant)
    if path.exists():
        rnrmap = RNRMap.load(path)
        if (rnrmap.info.get("session_path") == str(survey.resolve()) and rnrmap.info.get("pose_source") ==
                config.pose_source):
            return rnrmap
    path.parent.mkdir(parents=True, exist_ok=True)
    build_map(BuildMapConfig(survey, path, shipped(variant), every=MAP_EVERY, pose_source=config.pose_source,
                             overwrite=True))
    return RNRMap.load(path)


def shortest_length(world: World, start_xy, goal_xy) -> float:
    path = plan_path(world.free_space(JackalConfig().radius_m), start_xy, goal_xy)
    return path_length(path) if path is not None else math.nan


def lost_at(err_m: np.ndarray) -> int | None:
    """First step of a run of LOST_STEPS consecutive estimates more than LOST_M off."""
    run = 0
    for k, e in enumerate(err_m):
        run = run + 1 if e > LOST_M else 0
        if run == LOST_STEPS:
            return k - LOST_STEPS + 1
    return None


def failure_cause(row: dict[str, Any]) -> str:
    if row["success"]:
        return ""
    if row["goal_error_m"] > SUCCESS_M:
        return "goal mislocalized"
    if row["collisions"]:
        return "collision"
    if row["lost_at_step"] != "":
        return "lost"
    if row["outcome"] == "step_limit":
        return "step limit"
    if row["outcome"] == "no_path":
        return "no path"
    return "stopped off the goal"


class RecordingRobot:
    """A Robot that writes what passes through it as a session (RUN/episodes/NN.mcap): every frame the
    navigator saw, the odometry after every action, the mount, and the simulator's true camera pose."""

    def __init__(self, robot: SimRobot, path: Path, info: SessionInfo) -> None:
        self.robot = robot
        self.rec = Recorder(path, info, RecorderConfig(live=False))
        self.rec.add(StaticTransformSample(robot.stamp_ns, robot.camera_mount()))

    def observe(self):
        obs = self.robot.observe()
        self.rec.add_frame(CameraSample(obs.stamp_ns, obs.K, obs.rgb.shape[1], obs.rgb.shape[0]),
                           ColorSample(obs.stamp_ns, rgb=obs.rgb), DepthSample(obs.stamp_ns, obs.depth_mm))
        self.rec.add(PoseSample(obs.stamp_ns, "ground_truth", self.robot.jackal.T_world_camera()))
        return obs

    def act(self, action):
        odom = self.robot.act(action)
        self.rec.add(odom)
        return odom

    def camera_mount(self) -> np.ndarray:
        return self.robot.camera_mount()

    def finish(self) -> None:
        self.rec.finish()


class FirstFrameTaken:
    """A robot whose first frame was taken before the loop began (to look it up among the keyframes): the
    loop's first observe() gets that same frame, so the recording holds it once and the camera's noise is
    drawn as without the look-up."""

    def __init__(self, robot: Any, first: Any) -> None:
        self.robot, self.first = robot, first

    def observe(self):
        if self.first is None:
            return self.robot.observe()
        first, self.first = self.first, None
        return first

    def act(self, action):
        return self.robot.act(action)

    def camera_mount(self) -> np.ndarray:
        return self.robot.camera_mount()


def navigate_world(config: NavigateConfig) -> dict[str, Any]:
    """Run every episode; returns metrics.json's content (written last, into config.out)."""
    with torch.set_grad_enabled(config.method == "rnrmap-optim"):
        return _navigate_world(config)


def _navigate_world(config: NavigateConfig) -> dict[str, Any]:
    if config.method not in NAV_METHODS:
        raise UserInputError(None, f"unknown method {config.method!r}; expected one of {', '.join(NAV_METHODS)}")
    if config.max_steps < 1:
        raise UserInputError(None, "--max-steps must be at least 1")
    try:
        world = make_world(config.world)
    except ValueError as exc:
        raise UserInputError(None, str(exc)) from None
    points = viewpoints(world)
    if config.goal_check not in GOAL_CHECKS:
        raise UserInputError(None, f"unknown --goal-check {config.goal_check!r}; expected one of {', '.join(GOAL_CHECKS)}")
    if config.goal_check in ("confirm", "views") and config.oracle_goal:
        raise UserInputError(None, f"--goal-check {config.goal_check} and --oracle-goal exclude each other: an oracle "
                             "goal is not localized, so there is nothing to check")
    if config.start not in START_SOURCES:
        raise UserInputError(None, f"unknown --start {config.start!r}; expected one of {', '.join(START_SOURCES)}")
    if config.start == "views" and config.method == "odometry":
        raise UserInputError(None, "--start views is for the localizing methods: odometry alone starts from the true "
                             "start (it is the baseline)")
    if not config.depth_weight >= 0:  # also refuses NaN
        raise UserInputError(None, "--depth-weight must be 0 or more")
    if config.query_frames < 1:
        raise UserInputError(None, "--query-frames must be at least 1")
    pairs = episode_pairs(config.pairs, len(points))
    out = Path(config.out)
    if out.exists() and not out.is_dir():
        raise UserInputError(out, "is a file, not a run directory")
    if (out / "metrics.json").exists() and not config.force:
        raise UserInputError(out, "already holds a run (pass --force to overwrite it)")
    survey = ensure_survey(config, out)  # another world's survey is refused before anything is written
    (out / "episodes").mkdir(parents=True, exist_ok=True)
    variant = NAV_ENCODER_OF[config.method]
    rnrmap = ensure_map(config, survey, out, variant)
    encoder, manifest = load_checkpoint(shipped(variant))
    net, loc_manifest = load_localizer(shipped_localizer(variant))
    if loc_manifest.get("encoder", {}).get("model_sha256") != model_hash(manifest):
        raise UserInputError(shipped_localizer(variant), "reads the codes of another encoder than the shipped one")
    loc = CorrelationLocalizer(encoder, net, rnrmap, query_precision=config.query_precision)
    locator = GoalLocator(loc, DEPTH_CHECK_WEIGHT if config.goal_check == "depth" else 0.0)
    grid = planning_grid(rnrmap)
    views = config.goal_check == "views" or config.start == "views"
    keyframes = map_keyframes(rnrmap, map_path(out, variant)) if views else None
    index = None  # the keyframes' features, once the goal camera's intrinsics are known
    to_map = ground_truth_to_map(rnrmap.info, out / 'maps')  # the simulator's world -> the map's (referee only)
    kinect = KinectConfig(width=NAV_RESOLUTION[0], height=NAV_RESOLUTION[1])
    nav = NavigationConfig(max_steps=config.max_steps)
    rec = None
    rrd = Path(config.rrd_path) if config.rrd_path else out / "navigate.rrd"
    if config.rrd:
        from recorders import rerun_bridge
        from workbench import rerun_views

        rec = rerun_bridge.open_recording(rrd.with_name(rrd.name + ".partial"), f"navigate {config.method} {config.world}",
                                          rerun_views.navigation_blueprint(), config.connect)
        rerun_views.log_navigation_grid(rec, grid.occupied, grid.origin_xy, grid.resolution_m)
    rows, loc_ms, global_index = [], [], 0
    t_run = time.perf_counter()
    for k, (i, j) in enumerate(progress(pairs, len(pairs), f"navigate {config.method}", config.progress)):
        ep_seed = config.seed * 1000 + k
        (start_name, start), (goal_name, goal) = points[i], points[j]
        goal_robot = SimRobot(world, goal, ep_seed + 500, kinect)
        mount = goal_robot.camera_mount()
        offset = camera_offset(mount)
        goal_obs = goal_robot.observe()
        cv2.imwrite(str(out / "episodes" / f"{k:02d}_goal.png"), cv2.cvtColor(goal_obs.rgb, cv2.COLOR_RGB2BGR))
        confirm = None
        if config.goal_check == "confirm":
            places, score = locator.candidates(to_observation(goal_obs, mount), GOAL_CANDIDATES, CANDIDATE_SEPARATION_M)
            goal_cam_est = places[0]
            confirm = GoalConfirmation(list(places[1:]), ViewMatcher(goal_obs.rgb, goal_obs.K))
        else:
            goal_cam_est, score = locator.locate(to_observation(goal_obs, mount))
        goal_source = "heatmap"
        if keyframes is not None and index is None:
            index = KeyframeIndex(keyframes, goal_obs.K)
        if config.goal_check == "views":
            found = index.locate(goal_obs.rgb)
            if found is not None:
                goal_cam_est, goal_source = found.pose, found.source
        goal_true_cam = planar_pose((to_map @ goal_robot.jackal.T_world_camera()))
        goal_true = base_of(goal_true_cam, offset)
        localized_goal_error = float(np.hypot(*(base_of(goal_cam_est, offset)[:2] - goal_true[:2])))
        if config.oracle_goal:
            goal_cam_est = goal_true_cam
        sim = SimRobot(world, start, ep_seed, kinect)
        start_true_cam = planar_pose((to_map @ sim.jackal.T_world_camera()))
        info = SessionInfo(source_kind="sim", robot="jackal_sim", camera_model="kinect_v1_sim",
                           source=f"sim world={config.world} navigate method={config.method} episode={k} "
                                  f"start={start_name} goal={goal_name} seed={ep_seed} {kinect.width}x{kinect.height}",
                           description=f"navigation episode {k}: {start_name} -> {goal_name} ({config.method})")
        robot = RecordingRobot(sim, out / "episodes" / f"{k:02d}.mcap", info)
        prior = start_true_cam if config.method == "odometry" else None  # the baseline: dead reckoning
        start_source = "true start" if config.method == "odometry" else "heatmap"
        loop_robot: Any = robot
        if config.start == "views":  # the first image looked up before the loop, which then gets that same frame
            first = robot.observe()
            loop_robot = FirstFrameTaken(robot, first)
            found = index.locate(first.rgb)
            if found is not None:
                prior, start_source = found.pose, found.source
        truth_base: list[np.ndarray] = []  # the true base pose after each step

        def on_step(step, sim=sim, truth_base=truth_base, k=k, goal_true=goal_true,
                    goal_est=base_of(goal_cam_est, offset)) -> bool:  # (the first place, when confirming)
            nonlocal global_index
            tb = base_of(planar_pose((to_map @ sim.jackal.T_world_camera())), offset)  # after the action
            truth_base.append(tb)
            if rec is not None:
                rerun_views.log_navigation_step(rec, k, sim.stamp_ns, global_index, step.base, tb, goal_true, goal_est,
                                                 step.path, step.action.value)
            global_index += 1
            return sim.jackal.collisions == 0  # a collision ends the episode

        if score < config.min_goal_score:  # nothing to drive to
            robot.act(Action.STOP)
            robot.observe()
            episode = Episode(goal_cam_est, base_of(goal_cam_est, offset), score, [], "goal_not_localized", [])
        else:
            tracker = make_tracker(config.method, loc, encoder, rnrmap, np.random.default_rng(ep_seed), config.depth_weight,
                                   config.query_frames)
            episode = navigate(loop_robot, tracker, grid, goal_cam_est, score, nav, prior, on_step, confirm)
        robot.finish()
        loc_ms += [s.loc_ms for s in episode.steps]
        start_true = base_of(start_true_cam, offset)
        est_base = [s.base for s in episode.steps]  # the estimate each action was chosen from
        row = score_episode(k, start_name, goal_name, sim, world, start, goal, episode, goal_true, start_true,
                            truth_base, est_base)
        row["localized_goal_error_m"] = round(localized_goal_error, 3)
        row["goal_source"], row["start_source"] = goal_source, start_source
        rows.append(row)
        truth_xy = np.array([start_true[:2]] + [t[:2] for t in truth_base])
        est_xy = np.array([e[:2] for e in est_base]) if est_base else np.zeros((0, 2))
        draw_episode(out / "episodes" / f"{k:02d}.png", grid, episode.paths, truth_xy, est_xy, goal_true[:2],
                     episode.goal_base[:2], f"{k:02d} {start_name} -> {goal_name}: "
                     + ("success" if row["success"] else row["cause"]) + f", {row['final_error_m']:.2f} m")
    wall_s = time.perf_counter() - t_run
    if rec is not None:
        rerun_bridge.close(rec)
        rrd.with_name(rrd.name + ".partial").replace(rrd)
    write_episodes_csv(out / "episodes.csv", rows)
    metrics = summarize(config, rows, loc_ms, wall_s)
    tmp = out / "metrics.json.partial"
    tmp.write_text(json.dumps(metrics, indent=2) + "\n")
    tmp.replace(out / "metrics.json")  # last: a run without metrics.json did not finish
    return metrics


def score_episode(k: int, start_name: str, goal_name: str, sim: SimRobot, world: World, start, goal,
                  episode: Episode, goal_true: np.ndarray, start_true: np.ndarray, truth_base: list[np.ndarray],
                  est_base: list[np.ndarray]) -> dict[str, Any]:
    """One row of episodes.csv. Estimates are compared with the truth at the same instant (before each action)."""
    final = truth_base[-1] if truth_base else start_true
    final_error = float(np.hypot(*(final[:2] - goal_true[:2])))
    stopped = episode.outcome == "stopped"
    collisions = int(sim.jackal.collisions)
    truth_before = np.array([start_true] + truth_base[:-1]) if est_base else np.zeros((0, 3))
    err = np.hypot(*(np.array(est_base)[:, :2] - truth_before[:, :2]).T) if est_base else np.zeros(0)
    lost = lost_at(err)
    p = float(sim.jackal.distance_m)
    l_opt = shortest_length(world, start[:2], goal[:2])
    success = stopped and final_error < SUCCESS_M and collisions == 0
    row = {
        "episode": k, "start": start_name, "goal": goal_name, "success": success,
        "success_1m": stopped and final_error < SUCCESS_HABITAT_M and collisions == 0,
        "final_error_m": round(final_error, 3), "goal_error_m": round(float(np.hypot(*(episode.goal_base[:2] - goal_true[:2]))), 3),
        "goal_score": round(episode.goal_score, 3), "path_length_m": round(p, 3), "shortest_m": round(l_opt, 3),
        "spl": round(float(success) * l_opt / max(p, l_opt), 4) if np.isfinite(l_opt) else 0.0,
        "steps": sum(1 for s in episode.steps if s.action is not Action.STOP), "collisions": collisions,
        "outcome": episode.outcome, "lost_at_step": "" if lost is None else lost,
        "mean_loc_error_m": round(float(err.mean()), 3) if len(err) else "",
        "replans": sum(1 for s in episode.steps if s.replanned),
        "goal_visits": episode.goal_visits,
        "goal_confirmed": "" if episode.goal_confirmed is None else episode.goal_confirmed,
    }
    row["cause"] = failure_cause(row) if episode.outcome != "goal_not_localized" else "goal not localized"
    return row


CSV_COLUMNS = ("episode", "start", "goal", "success", "success_1m", "final_error_m", "goal_error_m", "goal_score",
               "path_length_m", "shortest_m", "spl", "steps", "collisions", "outcome", "lost_at_step",
               "mean_loc_error_m", "replans", "localized_goal_error_m", "goal_visits", "goal_confirmed", "goal_source",
               "start_source", "cause")


def write_episodes_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, CSV_COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({c: r[c] for c in CSV_COLUMNS})


def used_checkpoints(method: str) -> list[Path]:
    """The shipped encoder and localizer an episode of `method` runs on."""
    variant = NAV_ENCODER_OF[method]
    return [shipped(variant), shipped_localizer(variant)]


def summarize(config: NavigateConfig, rows: list[dict[str, Any]], loc_ms: list[float], wall_s: float) -> dict[str, Any]:
    n = len(rows)
    causes: dict[str, int] = {}
    for r in rows:
        if r["cause"]:
            causes[r["cause"]] = causes.get(r["cause"], 0) + 1
    return {
        "method": config.method, "world": config.world, "episodes": n,
        "success_rate": round(sum(r["success"] for r in rows) / max(n, 1), 4),
        "success_rate_1m": round(sum(r["success_1m"] for r in rows) / max(n, 1), 4),
        "spl": round(sum(r["spl"] for r in rows) / max(n, 1), 4),
        "collisions": sum(1 for r in rows if r["collisions"]),
        "loc_ms_median": round(float(np.median(loc_ms)), 2) if loc_ms else None,
        "steps_median": float(np.median([r["steps"] for r in rows])) if rows else None,
        "failure_causes": causes, "goal_error_m_median": round(float(np.median([r["goal_error_m"] for r in rows])), 3),
        "wall_s": round(wall_s, 1), "seed": config.seed, "pairs": config.pairs, "pose_source": config.pose_source,
        "max_steps": config.max_steps, "resolution": list(NAV_RESOLUTION),
        "goal": "oracle (ablation: the goal's true pose)" if config.oracle_goal else GOAL_LABELS[config.goal_check],
        "depth_weight": config.depth_weight if config.method == "rnrnav" else None,
        "query_frames": config.query_frames if config.method == "rnrnav" else None,
        "query_precision": dtype_name(query_dtype(config.query_precision)),
        "start": "true start (the baseline)" if config.method == "odometry" else START_LABELS[config.start],
        "localized_goal_error_m_median": round(float(np.median([r["localized_goal_error_m"] for r in rows])), 3),
        "checkpoints": [checkpoint_identity(d) for d in used_checkpoints(config.method)], "machine": machine(),
    }
