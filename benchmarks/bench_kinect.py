"""Cost of the Kinect recorder's per-frame work on one core (a measurement, not a test): raw
disparity -> registered millimetres, the downscales, and the whole frame conversion, against the
33 ms a 30 Hz stream allows. Input: real TUM fr3_teddy depth taken back to disparity.

    .venv/bin/python benchmarks/bench_kinect.py [--frames 30]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import cv2

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from recorders.kinect.calibration import KinectCalibration, register_disparity, unregister_depth  # noqa: E402
from recorders.kinect.frames import KinectFrames  # noqa: E402
from tests.helpers.fakenect_teddy import tum_frames  # noqa: E402

FRAME_BUDGET_MS = 1000.0 / 30.0


def per_frame_ms(fn, inputs) -> float:
    t = time.perf_counter()
    for x in inputs:
        fn(x)
    return (time.perf_counter() - t) * 1000.0 / len(inputs)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--tum", type=Path, default=REPO.parent / "shared" / "data" / "tum_fr3_teddy_200")
    args = ap.parse_args(argv)
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    cv2.setNumThreads(1)
    cal = KinectCalibration()
    colors, depths = tum_frames(args.tum, args.frames)
    raws = [unregister_depth(d, cal) for _, d in depths]
    rgbs = [c for _, c in colors]
    print(f"{len(raws)} real frames, one core; budget {FRAME_BUDGET_MS:.1f} ms per frame at 30 Hz")
    print(f"  register_disparity (raw -> mm in colour): {per_frame_ms(lambda r: register_disparity(r, cal), raws):6.2f} ms")
    for size in ((640, 480), (320, 240), (160, 120)):
        for mode, depth_inputs in (("disparity", raws), ("registered", [d for _, d in depths])):
            frames = KinectFrames(size, mode)
            ms = per_frame_ms(lambda i: (frames.color(0, rgbs[i]), frames.depth(0, depth_inputs[i])), range(len(raws)))
            print(f"  whole frame {size[0]}x{size[1]} depth {mode:10s}: {ms:6.2f} ms ({ms / FRAME_BUDGET_MS:.0%} of budget)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
