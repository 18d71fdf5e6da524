"""Simulator speed on one core: rendered RGB-D frames per second (a measurement, not a test).

    .venv/bin/python benchmarks/bench_sim.py [--frames 60] [--json OUT.json]

For each world (lab, corridor) and resolution (640x480, 160x120): the robot drives its survey
route and every 5th physics step (30 Hz) renders colour and depth and applies the Kinect model,
as `rnrnav sim record` does, without writing the file. Reported: frames per second of the whole
frame (render + sensor model) and of the ray cast alone. Goal: >= 30 Hz (real time) at 640x480.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from recorders.sim.kinect import KinectConfig  # noqa: E402
from recorders.sim.robot import CONTROL_DT_S, SimRobot  # noqa: E402
from recorders.sim.routes import route_commands  # noqa: E402
from recorders.sim.worlds import make_world  # noqa: E402

GOAL_HZ = 30.0


def pin_one_core() -> str:
    cpus = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpus[0]})
    import cv2

    cv2.setNumThreads(1)
    return f"pinned to cpu {cpus[0]} of {len(cpus)}"


def measure(world_name: str, width: int, height: int, frames: int) -> dict:
    world = make_world(world_name)
    rng = np.random.default_rng(0)
    robot = SimRobot(world, (*world.sample_free(rng, 0.6), 0.0), seed=0, kinect=KinectConfig(width=width, height=height))
    commands = route_commands(world, robot.jackal, "survey", rng, CONTROL_DT_S)
    robot.observe()  # warm-up: ray table and caches
    t_frame = t_cast = 0.0
    for _ in range(frames):
        for _ in range(5):
            next(commands, None)
            robot.steps += 1
        t0 = time.perf_counter()
        robot.renderer.render(robot.jackal.T_world_camera(), robot.intrinsics)
        t1 = time.perf_counter()
        robot.observe()
        t2 = time.perf_counter()
        t_cast += t1 - t0
        t_frame += t2 - t1
    return {"world": world_name, "resolution": f"{width}x{height}", "frames": frames,
            "fps": frames / t_frame, "render_only_fps": frames / t_cast, "ms_per_frame": 1000 * t_frame / frames}


def write_figure(path: Path) -> None:
    """Colour | depth (turbo, 0.5-4.5 m, black = no reading) of one frame from each world."""
    import cv2

    rows = []
    for name, pose in (("lab", (5.0, 5.5, 0.75 * np.pi)), ("corridor", (3.0, 1.0, 0.05))):
        world = make_world(name)
        robot = SimRobot(world, pose, seed=0, kinect=KinectConfig())
        obs = robot.observe()
        depth = obs.depth_mm.astype(np.float32) / 1000.0
        scaled = np.clip((depth - 0.5) / 4.0 * 255, 0, 255).astype(np.uint8)
        colored = cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO)
        colored[obs.depth_mm == 0] = 0
        row = np.hstack([cv2.cvtColor(obs.rgb, cv2.COLOR_RGB2BGR), colored])
        cv2.putText(row, name, (12, 36), cv2.FONT_HERSHEY_SIMPLEX, 1.1, (255, 255, 255), 2, cv2.LINE_AA)
        rows.append(row)
    cv2.imwrite(str(path), cv2.resize(np.vstack(rows), None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA))
    print(f"figure: {path}")


def measure_generation(seeds: range = range(8)) -> dict[str, float]:
    """World and texture generation cost (ms): apartments are made on the fly for training data."""
    from recorders.sim.materials import GENERATORS
    from recorders.sim.worlds.apartment import generate_apartment

    t = time.perf_counter()
    for seed in seeds:
        generate_apartment(seed)
    apartment_ms = (time.perf_counter() - t) * 1000 / len(seeds)
    texture_ms = {}
    for name, make in sorted(GENERATORS.items()):
        t = time.perf_counter()
        for seed in range(3):
            make(np.random.default_rng(seed))
        texture_ms[name] = (time.perf_counter() - t) * 1000 / 3
    return {"apartment_ms": apartment_ms, "texture_ms_max": max(texture_ms.values()),
            "slowest_texture": max(texture_ms, key=texture_ms.get)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--figure", type=Path, help="also write a PNG of one colour and depth frame per world")
    args = ap.parse_args(argv)
    if args.figure:
        write_figure(args.figure)
    print(f"cpu: {pin_one_core()}")
    rows = [measure(w, *res, args.frames) for w in ("lab", "corridor") for res in ((640, 480), (160, 120))]
    print(f"{'world':10s} {'resolution':>10s} {'frame Hz':>9s} {'render-only Hz':>15s} {'ms/frame':>9s}  goal")
    for r in rows:
        goal = "" if r["resolution"] != "640x480" else f">= {GOAL_HZ:g} Hz {'PASS' if r['fps'] >= GOAL_HZ else 'BELOW'}"
        print(f"{r['world']:10s} {r['resolution']:>10s} {r['fps']:9.1f} {r['render_only_fps']:15.1f} {r['ms_per_frame']:9.1f}  {goal}")
    generation = measure_generation()
    print(f"generation: {generation['apartment_ms']:.0f} ms per apartment, slowest texture "
          f"{generation['slowest_texture']} {generation['texture_ms_max']:.1f} ms")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "goal_hz": GOAL_HZ, "generation": generation}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
