"""Navigation speed on this machine's cores (not a test).

    .venv/bin/python benchmarks/bench_navigate.py [--steps 40] [--survey S.mcap] [--json OUT.json]

Input: a lab survey (recorded at run time, 40 s at 160 x 120, unless --survey names one) mapped with the
shipped rnrmap++ and rnrmap encoders. Timed in this process, on the same episode (bookshelf -> poster_teddy)
and the same number of actions:
- the localization of one step of `rnrnav` (encode the frame, correlation in the window around the cloud,
  filter update): goal at most 40 ms median on 2 cores (the paper: 39.4 ms on the real Jackal's laptop);
- the same with the query's networks (F_q, the encoder) in float32 (`--query-precision float32`; `auto` picks
  bfloat16 where the CPU has it, since 2026-12-21), with the localizer's weights in the default layout instead of channels-last, in float32
  (the code before commit 3c3223c), and with its networks as trained (not averaged over quarter turns);
- the same for `rnrmap-optim` (the paper: 248 ms), reported as a ratio to rnrnav;
- the rest of a step: rendering the simulated Kinect and planning (A* when it replans, the action otherwise);
- placing a goal image once per episode, on the five landmark views: the heatmap's best place (the protocol),
  the look-up among the map's keyframes of `--goal-check views` (its shortlist of 40), and the same look-up
  checking every keyframe, as ratios to the heatmap's time; and building the keyframes' features once per run.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from analyses.navigation_episodes import NAV_RESOLUTION, viewpoints  # noqa: E402
from recorders.sim.kinect import KinectConfig  # noqa: E402
from recorders.sim.robot import SimRobot  # noqa: E402
from recorders.sim.source import SimConfig, record_simulation  # noqa: E402
from recorders.sim.worlds import make_world  # noqa: E402
from workbench.localization.checkpoint import load_localizer, shipped_localizer  # noqa: E402
from workbench.localization.localizer import CorrelationLocalizer  # noqa: E402
from workbench.localization.methods import CorrelationFilter, free_area_m2  # noqa: E402
from workbench.localization.particle_filter import particle_count  # noqa: E402
from workbench.localization.precision import dtype_name, query_dtype  # noqa: E402
from workbench.localization.pose2d import planar_pose  # noqa: E402
from workbench.mapping import BuildMapConfig, build_map  # noqa: E402
from workbench.navigation.goal_retrieval import KeyframeIndex, map_keyframes  # noqa: E402
from workbench.navigation.methods import GoalLocator, make_tracker  # noqa: E402
from workbench.navigation.navigator import NavigationConfig, navigate, to_observation  # noqa: E402
from workbench.navigation.planning_grid import planning_grid  # noqa: E402
from workbench.rnrmap.checkpoint import load_checkpoint, shipped  # noqa: E402
from workbench.rnrmap.mapfile import RNRMap  # noqa: E402

GOAL_MS = 40.0


class TimedRobot:
    """SimRobot with the time spent rendering and driving counted apart."""

    def __init__(self, sim: SimRobot) -> None:
        self.sim, self.observe_ms = sim, []

    def observe(self):
        t0 = time.perf_counter()
        obs = self.sim.observe()
        self.observe_ms.append(1000 * (time.perf_counter() - t0))
        return obs

    def act(self, action):
        return self.sim.act(action)

    def camera_mount(self):
        return self.sim.camera_mount()


def run(method: str, variant: str, survey: Path, tmp: Path, steps: int) -> dict[str, float]:
    world = make_world("lab")
    path = tmp / f"{variant.replace('+', 'p')}.rnrmap"
    if not path.exists():
        build_map(BuildMapConfig(survey, path, shipped(variant), every=10, overwrite=True))
    rnrmap = RNRMap.load(path)
    encoder, _ = load_checkpoint(shipped(variant))
    net, _ = load_localizer(shipped_localizer(variant))
    loc = CorrelationLocalizer(encoder, net, rnrmap, turns=1 if method == "rnrnav-as-trained" else 4,
                               channels_last=method != "rnrnav-contiguous",
                               query_precision="float32" if method in ("rnrnav-float32", "rnrnav-contiguous") else "auto")
    grid = planning_grid(rnrmap)
    points = viewpoints(world)
    kinect = KinectConfig(width=NAV_RESOLUTION[0], height=NAV_RESOLUTION[1])
    goal_robot = SimRobot(world, points[2][1], 1, kinect)
    goal = planar_pose(goal_robot.jackal.T_world_camera())  # the true goal: the bench times steps, not success
    robot = TimedRobot(SimRobot(world, points[1][1], 0, kinect))
    if method == "rnrnav-as-trained":  # rnrnav's filter with the networks as trained (not averaged over quarter turns)
        tracker = CorrelationFilter(loc, particle_count(free_area_m2(rnrmap)), np.random.default_rng(0))
    else:
        tracker = make_tracker(method.removesuffix("-contiguous").removesuffix("-float32"), loc, encoder, rnrmap,
                               np.random.default_rng(0))
    t0 = time.perf_counter()
    with torch.set_grad_enabled(method == "rnrmap-optim"):
        ep = navigate(robot, tracker, grid, goal, 1.0, NavigationConfig(max_steps=steps))
    wall = time.perf_counter() - t0
    loc_ms = [s.loc_ms for s in ep.steps[1:]]
    return {"steps": len(ep.steps), "loc_ms_median": float(np.median(loc_ms)), "loc_ms_p95": float(np.percentile(loc_ms, 95)),
            "observe_ms_median": float(np.median(robot.observe_ms)),
            "other_ms_per_step": (1000 * wall - sum(s.loc_ms for s in ep.steps) - sum(robot.observe_ms)) / len(ep.steps)}


def goal_lookups(survey: Path, tmp: Path) -> dict[str, float]:
    """Milliseconds to place each landmark's goal image: heatmap, keyframe shortlist, every keyframe."""
    world = make_world("lab")
    path = tmp / "rnrmappp.rnrmap"
    if not path.exists():
        build_map(BuildMapConfig(survey, path, shipped("rnrmap++"), every=10, overwrite=True))
    rnrmap = RNRMap.load(path)
    encoder, _ = load_checkpoint(shipped("rnrmap++"))
    net, _ = load_localizer(shipped_localizer("rnrmap++"))
    locator = GoalLocator(CorrelationLocalizer(encoder, net, rnrmap))
    kinect = KinectConfig(width=NAV_RESOLUTION[0], height=NAV_RESOLUTION[1])
    views = [SimRobot(world, pose, 500 + k, kinect) for k, (_, pose) in enumerate(viewpoints(world))]
    frames = map_keyframes(rnrmap, path)
    t0 = time.perf_counter()
    index = KeyframeIndex(frames, views[0].intrinsics.K)
    build_ms = 1000 * (time.perf_counter() - t0)
    every = KeyframeIndex(frames, views[0].intrinsics.K, shortlist=None)
    times: dict[str, list[float]] = {"heatmap": [], "shortlist": [], "every": []}
    for robot in views:
        obs = robot.observe()
        for name, place in (("heatmap", lambda: locator.locate(to_observation(obs, robot.camera_mount()))),
                            ("shortlist", lambda: index.locate(obs.rgb)), ("every", lambda: every.locate(obs.rgb))):
            t0 = time.perf_counter()
            with torch.no_grad():
                place()
            times[name].append(1000 * (time.perf_counter() - t0))
    med = {k: float(np.median(v)) for k, v in times.items()}
    return {"keyframes": len(frames), "features_build_ms": build_ms, "heatmap_ms_median": med["heatmap"],
            "views_ms_median": med["shortlist"], "views_every_keyframe_ms_median": med["every"],
            "views_over_heatmap": med["shortlist"] / med["heatmap"], "every_over_views": med["every"] / med["shortlist"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--survey", type=Path)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        survey = args.survey
        if survey is None:
            survey = tmp / "lab_survey.mcap"
            record_simulation(SimConfig("lab", "survey", 40.0, 0, *NAV_RESOLUTION), survey)
        results = {"threads": torch.get_num_threads(),
                   "rnrnav": run("rnrnav", "rnrmap++", survey, tmp, args.steps),
                   "rnrnav-float32": run("rnrnav-float32", "rnrmap++", survey, tmp, args.steps),
                   "rnrnav-contiguous": run("rnrnav-contiguous", "rnrmap++", survey, tmp, args.steps),
                   "rnrnav-as-trained": run("rnrnav-as-trained", "rnrmap++", survey, tmp, args.steps),
                   "rnrmap-optim": run("rnrmap-optim", "rnrmap", survey, tmp, args.steps),
                   "goal": goal_lookups(survey, tmp)}
    r, o = results["rnrnav"], results["rnrmap-optim"]
    results["optim_over_rnrnav"] = o["loc_ms_median"] / r["loc_ms_median"]
    results["goal_ms"] = GOAL_MS
    print(f"threads {results['threads']}")
    for name in ("rnrnav", "rnrnav-float32", "rnrnav-contiguous", "rnrnav-as-trained", "rnrmap-optim"):
        x = results[name]
        print(f"{name:19s} localization {x['loc_ms_median']:7.1f} ms median ({x['loc_ms_p95']:.1f} p95), "
              f"render {x['observe_ms_median']:.1f} ms, planning and the rest {x['other_ms_per_step']:.1f} ms per step "
              f"({x['steps']} steps)")
    results["float32_over_rnrnav"] = results["rnrnav-float32"]["loc_ms_median"] / r["loc_ms_median"]
    results["contiguous_over_rnrnav"] = results["rnrnav-contiguous"]["loc_ms_median"] / r["loc_ms_median"]
    results["query_precision"] = dtype_name(query_dtype("auto"))
    print(f"query networks float32 / {results['query_precision']}: {results['float32_over_rnrnav']:.2f}x; default layout in "
          f"float32 / ours: {results['contiguous_over_rnrnav']:.2f}x")
    print(f"rnrmap-optim / rnrnav: {results['optim_over_rnrnav']:.1f}x; goal for rnrnav: {GOAL_MS} ms "
          f"({'met' if r['loc_ms_median'] <= GOAL_MS else 'not met'})")
    g = results["goal"]
    print(f"goal image: heatmap {g['heatmap_ms_median']:.0f} ms, keyframe look-up {g['views_ms_median']:.0f} ms "
          f"({g['views_over_heatmap']:.1f}x), every keyframe {g['views_every_keyframe_ms_median']:.0f} ms "
          f"({g['every_over_views']:.1f}x the look-up); {g['keyframes']} keyframes' features built in "
          f"{g['features_build_ms']:.0f} ms")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
