"""Goal images on held-out worlds: how often the heatmap places one, and how well views are told apart
(not a test; what `--goal-check confirm`'s settings were chosen on).

    .venv/bin/python benchmarks/goal_views.py [--worlds apartment:31,...] [--work DIR] [--json OUT.json]
                                              [--localizer CKPT]

For each held-out apartment (31-36 by default, none of them trained on): a 60 s survey at 160 x 120, mapped
from every 10th frame with ground-truth poses (kept in --work and reused), and goal-like views: every poster's
viewpoint (1.5 m in front, facing it) and 12 random views facing a wall 1-2 m ahead. Reported:
- goal localization with the shipped rnrmap++ localizer: the best place of H within 0.5 m / 1 m of the
  truth, and one of the 5 places `--goal-check confirm` visits within 0.5 m;
- goal localization among the map's keyframes (`--goal-check views`): the share of goal views matched to
  a keyframe, and of all goal views the share placed within 0.5 m / 1 m (the heatmap's best place where
  no keyframe matched), with the median error of the matched ones and their share within 0.5 m;
- the view matcher (ORB + homography inliers): for each goal view, 4 views within about 0.15 m and
  4 degrees of it, and views of other places (more than 1 m away): the share of each accepted at several
  inlier bars, the largest count another place reached.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from recorders.sim.jackal import JackalConfig  # noqa: E402
from recorders.sim.kinect import KinectConfig  # noqa: E402
from recorders.sim.robot import SimRobot  # noqa: E402
from recorders.sim.routes import landmark_goals, wall_view  # noqa: E402
from recorders.sim.source import SimConfig, record_simulation  # noqa: E402
from recorders.sim.worlds import make_world  # noqa: E402
from workbench.localization.checkpoint import load_localizer, shipped_localizer  # noqa: E402
from workbench.localization.localizer import CorrelationLocalizer  # noqa: E402
from workbench.localization.pose2d import planar_pose  # noqa: E402
from workbench.mapping import BuildMapConfig, build_map  # noqa: E402
from workbench.navigation.goal_confirmation import (CANDIDATE_SEPARATION_M, GOAL_CANDIDATES,  # noqa: E402
                                                    ViewMatcher)
from workbench.navigation.goal_retrieval import KeyframeIndex, map_keyframes  # noqa: E402
from workbench.navigation.methods import GoalLocator  # noqa: E402
from workbench.navigation.navigator import to_observation  # noqa: E402
from workbench.rnrmap.checkpoint import load_checkpoint, shipped  # noqa: E402
from workbench.rnrmap.mapfile import RNRMap  # noqa: E402
from workbench.truth_frame import ground_truth_to_map  # noqa: E402

KINECT = KinectConfig(width=160, height=120)
BARS = (25, 30, 40, 50)


def wall_views(world, rng: np.random.Generator, n: int, near_m: float = 1.0, far_m: float = 2.0) -> list:
    """n free poses whose heading meets an obstacle between near_m and far_m ahead."""
    views = [wall_view(world, rng, JackalConfig().radius_m, near_m, far_m) for _ in range(n)]
    return [v for v in views if v is not None]


def survey_map(world_name: str, work: Path) -> Path:
    session, path = work / f"{world_name.replace(':', '_')}_survey.mcap", work / f"{world_name.replace(':', '_')}.rnrmap"
    if not path.exists():
        if not session.exists():
            record_simulation(SimConfig(world=world_name, route="survey", seconds=60.0, seed=int(world_name.split(":")[-1]),
                                        width=KINECT.width, height=KINECT.height), session)
        build_map(BuildMapConfig(session, path, shipped("rnrmap++"), every=10, pose_source="ground_truth",
                                 overwrite=True))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default=",".join(f"apartment:{k}" for k in range(31, 37)))
    ap.add_argument("--work", type=Path, default=Path("runs/goal_views"))
    ap.add_argument("--json", type=Path)
    ap.add_argument("--localizer", type=Path, help="rnrmap++ localizer checkpoint (default: the shipped one)")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    encoder, _ = load_checkpoint(shipped("rnrmap++"))
    net, _ = load_localizer(args.localizer or shipped_localizer("rnrmap++"))
    best, top, near, other, views, matched = [], [], [], [], [], []
    for name in args.worlds.split(","):
        world = make_world(name)
        path = survey_map(name, args.work)
        rnrmap = RNRMap.load(path)
        locator = GoalLocator(CorrelationLocalizer(encoder, net, rnrmap))
        to_map = ground_truth_to_map(rnrmap.info, path)
        index = None
        rng = np.random.default_rng(7)
        goals = landmark_goals(world, radius_m=JackalConfig().radius_m) + wall_views(world, rng, 12)
        elsewhere = [(*world.sample_free(rng, 0.3), float(rng.uniform(-math.pi, math.pi))) for _ in range(10)]
        elsewhere += wall_views(world, rng, 10, 0.8, 2.5)
        for k, pose in enumerate(goals):
            robot = SimRobot(world, pose, 900 + k, KINECT)
            obs = robot.observe()
            places, _ = locator.candidates(to_observation(obs, robot.camera_mount()), GOAL_CANDIDATES,
                                           CANDIDATE_SEPARATION_M)
            truth = planar_pose(to_map @ robot.jackal.T_world_camera())
            err = np.hypot(places[:, 0] - truth[0], places[:, 1] - truth[1])
            best.append(float(err[0]))
            top.append(float(err.min()))
            if index is None:
                index = KeyframeIndex(map_keyframes(rnrmap, path), obs.K)
            found = index.locate(obs.rgb)
            matched.append(found is not None)
            views.append(float(np.hypot(*(found.pose[:2] - truth[:2]))) if found is not None else float(err[0]))
            matcher = ViewMatcher(obs.rgb, obs.K)
            for t in range(4):
                p = (pose[0] + rng.normal(0, 0.15), pose[1] + rng.normal(0, 0.15), pose[2] + rng.normal(0, math.radians(4)))
                if world.is_free(p[0], p[1], 0.25):
                    near.append(matcher.inliers(SimRobot(world, p, 10 + t, KINECT).observe().rgb))
            for p in elsewhere:
                if math.hypot(p[0] - pose[0], p[1] - pose[1]) > 1.0:
                    other.append(matcher.inliers(SimRobot(world, p, 20, KINECT).observe().rgb))
        print(f"{name}: {len(goals)} goal views", flush=True)
    best_a, top_a, near_a, other_a, views_a, matched_a = map(np.array, (best, top, near, other, views, matched))
    result = {
        "worlds": args.worlds.split(","), "goal_views": len(best),
        "best_place_within_0.5m": round(float((best_a < 0.5).mean()), 3),
        "best_place_within_1m": round(float((best_a < 1.0).mean()), 3),
        f"one_of_{GOAL_CANDIDATES}_places_within_0.5m": round(float((top_a < 0.5).mean()), 3),
        "views_matched": round(float(matched_a.mean()), 3),
        "views_within_0.5m": round(float((views_a < 0.5).mean()), 3),
        "views_within_1m": round(float((views_a < 1.0).mean()), 3),
        "views_matched_median_error_m": round(float(np.median(views_a[matched_a])), 3) if matched_a.any() else None,
        "views_matched_within_0.5m": round(float((views_a[matched_a] < 0.5).mean()), 3) if matched_a.any() else None,
        "near_views": len(near_a), "other_places": len(other_a),
        "accepted": {str(b): {"near": round(float((near_a >= b).mean()), 3),
                              "other": round(float((other_a >= b).mean()), 4)} for b in BARS},
        "other_places_max_inliers": int(other_a.max()) if len(other_a) else None,
    }
    print(json.dumps(result, indent=2))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
