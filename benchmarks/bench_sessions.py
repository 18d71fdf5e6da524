"""Session write/read throughput on one CPU core: a measurement, not a test (always exits 0).

    .venv/bin/python benchmarks/bench_sessions.py [--seconds 20] [--json OUT.json] [--frames-from DIR]

Input: real 640x480 Kinect frames (the first 60 colour+depth frames of a TUM folder, by default
../shared/data/tum_fr3_teddy_200), loaded into memory once before any timing; synthetic images from
recorders.sources.synthetic when the folder is absent. They are cycled into `seconds` of 30 Hz
RGB-D (CameraSample + ColorSample(rgb) + DepthSample as one frame tuple) plus 50 Hz odometry and a
ground-truth pose per frame, with stamps advancing as if live.

Write, scenario "capacity": every item is built before timing and fed without sleeping into
`record(..., RecorderConfig(live=False))` (the producer waits for room instead of dropping): the
writer's sustained rate with every frame written; real-time factor = recorded s / wall s.
Write, scenario "3x live": the whole stream paced at three times real time into a live recorder
(live=True drops whole frames when the writer thread's queue is full): zero drops here means the
goal (>= 3x real time, zero drops) holds for a sensor that does not wait.
Write, scenario "1x live": the first min(seconds, 5) s paced at exactly real time, like a camera.

Read on the file written by the capacity run (every frame present): (a) raw messages of every topic
through SessionReader.messages (payload MB/s and file MB/s); (b) SessionReader.frames(), decoded
frames per second and MB/s of decoded arrays (colour + float32 depth).
"""

from __future__ import annotations

import os

# One core: keep BLAS/OpenMP pools, if anything loads them, to one thread as well.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterable, Iterator

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from recorders.messages import (  # noqa: E402
    CameraSample,
    ColorSample,
    DepthSample,
    OdometrySample,
    PoseSample,
    Sample,
    StaticTransformSample,
)
from recorders.recorder import RecorderConfig, RecordingResult, record  # noqa: E402
from recorders.session import topics  # noqa: E402
from recorders.session.info import SessionInfo  # noqa: E402
from recorders.session.reader import SessionReader  # noqa: E402
from recorders.sources.image_files import depth_sample  # noqa: E402
from recorders.sources.synthetic import T0_NS, T_BASE_CAMERA, SyntheticSource  # noqa: E402
from recorders.sources.tum import TumSource  # noqa: E402
from recorders.sources.text_formats import read_tum_list  # noqa: E402

DEFAULT_FRAMES = REPO.parent / "shared" / "data" / "tum_fr3_teddy_200"
N_FRAMES = 60
FRAME_HZ = 30.0
ODOM_HZ = 50.0
LIVE_SECONDS = 5.0

GOAL_RTF = 3.0
GOAL_DROPS = 0
GOAL_READ_MB_S = 300.0
MB = 1e6


# --- environment ----------------------------------------------------------------------------------

def pin_to_one_core() -> str:
    """Pin the process (and so the writer thread) to the first allowed CPU; OpenCV to one thread."""
    allowed = sorted(os.sched_getaffinity(0))
    cpu = allowed[0]
    os.sched_setaffinity(0, {cpu})
    cv2.setNumThreads(1)
    torch = "torch imported (!)" if "torch" in sys.modules else "torch not imported"
    return (f"pinned to cpu {cpu} (of {len(allowed)} allowed), cv2.setNumThreads(1) -> {cv2.getNumThreads()}, "
            f"{torch}; python {platform.python_version()}, opencv {cv2.__version__}, numpy {np.__version__}")


# --- input ----------------------------------------------------------------------------------------

def load_tum_frames(root: Path, n: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """First n colour+depth frames (paired by list position) as RGB uint8 and uint16 millimetres."""
    colors = read_tum_list(root / "rgb.txt")[:n]
    depths = read_tum_list(root / "depth.txt")[:n]
    m = min(len(colors), len(depths))
    rgbs, mms = [], []
    for (_, cname), (t, dname) in zip(colors[:m], depths[:m]):
        bgr = cv2.imread(str(root / cname), cv2.IMREAD_COLOR)
        if bgr is None:
            raise SystemExit(f"{root / cname}: not a readable colour image")
        rgbs.append(np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)))
        mms.append(depth_sample(root / dname, t, 5000.0).depth_mm)  # PNG value / 5 = mm
    if not rgbs:
        raise SystemExit(f"{root}: lists no frames")
    return rgbs, mms


def load_synthetic_frames(n: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    src = SyntheticSource(seconds=n / FRAME_HZ + 0.01, realtime=False)
    rgbs, mms = [], []
    for item in src.samples():
        if isinstance(item, tuple):
            rgbs.append(item[1].rgb)
            mms.append(item[2].depth_mm)
            if len(rgbs) == n:
                break
    return rgbs, mms


def load_frames(frames_from: Path | None) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray, str]:
    root = frames_from if frames_from is not None else DEFAULT_FRAMES
    if (root / "rgb.txt").is_file() and (root / "depth.txt").is_file():
        rgbs, mms = load_tum_frames(root, N_FRAMES)
        h, w = rgbs[0].shape[:2]
        K = TumSource(root).camera()[0]  # the folder's published calibration (fr1/fr2/fr3)
        return rgbs, mms, K, f"real Kinect frames: first {len(rgbs)} colour+depth of {root} ({w}x{h})"
    if frames_from is not None:
        raise SystemExit(f"--frames-from {frames_from}: no rgb.txt/depth.txt there")
    rgbs, mms = load_synthetic_frames(N_FRAMES)
    h, w = rgbs[0].shape[:2]
    return rgbs, mms, SyntheticSource(width=w, height=h).K(), f"synthetic images from recorders.sources.synthetic ({len(rgbs)} frames, {w}x{h}); {root} absent"


def build_items(rgbs: list[np.ndarray], mms: list[np.ndarray], K: np.ndarray, seconds: float) -> list[tuple[float, Sample | tuple]]:
    """(stream time s, item) in time order: 30 Hz frames + ground truth, 50 Hz odometry. Images are
    shared references to the loaded frames, cycled; poses follow SyntheticSource's circle."""
    motion = SyntheticSource()
    h, w = rgbs[0].shape[:2]
    v, omega = np.array([motion.speed_mps, 0.0, 0.0]), np.array([0.0, 0.0, motion.speed_mps / motion.radius_m])
    out: list[tuple[float, Sample | tuple]] = [(0.0, StaticTransformSample(T0_NS, T_BASE_CAMERA))]
    n_frames = int(np.ceil(seconds * FRAME_HZ - 1e-9))
    n_odom = int(np.ceil(seconds * ODOM_HZ - 1e-9))
    events = [(i / FRAME_HZ, 1, i) for i in range(n_frames)] + [(j / ODOM_HZ, 0, j) for j in range(n_odom)]
    events.sort()
    for t, kind, i in events:
        stamp = T0_NS + int(round(t * 1e9))
        if kind == 0:
            out.append((t, OdometrySample(stamp, motion.base_pose(t), v, omega)))
        else:
            k = i % len(rgbs)
            out.append((t, (CameraSample(stamp, K, w, h), ColorSample(stamp, rgb=rgbs[k]), DepthSample(stamp, mms[k]))))
            out.append((t, PoseSample(stamp, "ground_truth", motion.base_pose(t) @ T_BASE_CAMERA)))
    return out


def paced(items: list[tuple[float, Sample | tuple]], speed: float = 1.0) -> Iterator[Sample | tuple]:
    """Yield each item at its stream time divided by `speed` (sleeping), like a live driver."""
    wall0 = time.perf_counter()
    for t, item in items:
        delay = wall0 + t / speed - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        yield item


def info() -> SessionInfo:
    return SessionInfo(source_kind="synthetic", robot="benchmark", camera_model="kinect_v1_tum_fr3",
                       source="benchmarks/bench_sessions.py", description="throughput benchmark")


# --- measurements ---------------------------------------------------------------------------------

def timed_record(items: Iterable[Sample | tuple], out: Path, live: bool) -> tuple[RecordingResult, float]:
    t0 = time.perf_counter()
    result = record(items, out, info(), RecorderConfig(live=live))
    return result, time.perf_counter() - t0


def write_figures(result: RecordingResult, wall: float, seconds: float, offered_frames: int) -> dict:
    written = result.counts.get(topics.COLOR, 0)
    size = result.path.stat().st_size
    return {
        "wall_s": wall,
        "stream_s": seconds,
        "rtf": seconds / wall,
        "frames_offered": offered_frames,
        "frames_written": written,
        "dropped_frames": result.dropped_frames,
        "written_rtf": (written / FRAME_HZ) / wall,  # seconds of frames actually on disk per wall second
        "file_mb": size / MB,
        "write_mb_s": size / MB / wall,
    }


def read_raw(path: Path) -> dict:
    with SessionReader(path) as reader:
        names = list(reader.topic_types)
        t0 = time.perf_counter()
        n = payload = 0
        for _, _, data in reader.messages(names):
            n += 1
            payload += len(data)
        wall = time.perf_counter() - t0
    size = path.stat().st_size
    return {"wall_s": wall, "messages": n, "payload_mb": payload / MB,
            "raw_read_mb_s": payload / MB / wall, "raw_read_file_mb_s": size / MB / wall}


def read_frames(path: Path) -> dict:
    t0 = time.perf_counter()
    n = nbytes = 0
    with SessionReader(path) as reader:
        for frame in reader.frames():
            n += 1
            nbytes += frame.color.nbytes + frame.depth_m.nbytes
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "frames": n, "decoded_mb": nbytes / MB,
            "decode_fps": n / wall, "decode_mb_s": nbytes / MB / wall}


def verdict(value: float, goal: float, higher_is_better: bool = True) -> str:
    ok = value >= goal if higher_is_better else value <= goal
    return "PASS" if ok else "BELOW"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="seconds of 30 Hz RGB-D to record (default 20)")
    ap.add_argument("--json", type=Path, default=None, help="write every figure to this JSON file")
    ap.add_argument("--frames-from", type=Path, default=None, help="TUM folder (rgb.txt, depth.txt) to take frames from")
    args = ap.parse_args(argv)
    if args.seconds <= 0:
        ap.error("--seconds must be positive")

    cpu = pin_to_one_core()
    print(f"cpu:   {cpu}")
    rgbs, mms, K, input_desc = load_frames(args.frames_from)
    print(f"input: {input_desc}")
    seconds = float(args.seconds)
    items = build_items(rgbs, mms, K, seconds)
    offered = sum(1 for _, it in items if isinstance(it, tuple))
    live_s = min(seconds, LIVE_SECONDS)
    live_items = [(t, it) for t, it in items if t < live_s]
    live_offered = sum(1 for _, it in live_items if isinstance(it, tuple))
    print(f"feed:  {seconds:g} s = {offered} RGB-D frames @ {FRAME_HZ:g} Hz + odometry @ {ODOM_HZ:g} Hz "
          f"+ ground truth, {len(items)} items; live-paced run {live_s:g} s = {live_offered} frames")

    with tempfile.TemporaryDirectory(prefix="rnrnav-bench-") as tmp:
        tmp = Path(tmp)
        res, wall = timed_record(paced(items, GOAL_RTF), tmp / "fast.mcap", live=True)
        fast = write_figures(res, wall, seconds, offered)
        res, wall = timed_record(paced(live_items), tmp / "live.mcap", live=True)
        live = write_figures(res, wall, live_s, live_offered)
        res, wall = timed_record((it for _, it in items), tmp / "capacity.mcap", live=False)
        cap = write_figures(res, wall, seconds, offered)
        path = res.path
        raw = read_raw(path)
        dec = read_frames(path)

    rows = [
        ("write, capacity, live=False", "real-time factor", f"{cap['rtf']:.2f}x (all frames)", f">= {GOAL_RTF:g}x",
         verdict(cap["rtf"], GOAL_RTF)),
        ("", "wall / file / rate", f"{cap['wall_s']:.2f} s, {cap['file_mb']:.1f} MB, {cap['write_mb_s']:.1f} MB/s", "", ""),
        (f"write, paced {GOAL_RTF:g}x live", "dropped frames", f"{fast['dropped_frames']} of {offered}", f"{GOAL_DROPS}",
         verdict(fast["dropped_frames"], GOAL_DROPS, higher_is_better=False)),
        ("", "wall / file", f"{fast['wall_s']:.2f} s, {fast['file_mb']:.1f} MB", "", ""),
        (f"write, paced live {live_s:g} s", "dropped frames", f"{live['dropped_frames']} of {live_offered}",
         f"{GOAL_DROPS}", verdict(live["dropped_frames"], GOAL_DROPS, higher_is_better=False)),
        ("read raw messages", "payload MB/s", f"{raw['raw_read_mb_s']:.1f}", f">= {GOAL_READ_MB_S:g}",
         verdict(raw["raw_read_mb_s"], GOAL_READ_MB_S)),
        ("", "file MB/s", f"{raw['raw_read_file_mb_s']:.1f}", f">= {GOAL_READ_MB_S:g}",
         verdict(raw["raw_read_file_mb_s"], GOAL_READ_MB_S)),
        ("read + decode frames()", "decoded MB/s", f"{dec['decode_mb_s']:.1f}", f">= {GOAL_READ_MB_S:g}",
         verdict(dec["decode_mb_s"], GOAL_READ_MB_S)),
        ("", "frames/s", f"{dec['decode_fps']:.1f} ({dec['frames']} frames in {dec['wall_s']:.2f} s)", "", ""),
    ]
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    head = ("scenario", "figure", "measured", "goal", "")
    print()
    print("  ".join(h.ljust(w) for h, w in zip(head, widths)).rstrip())
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
    print(f"\nnotes: capacity = the writer's sustained rate (the producer waits, nothing is dropped); the paced\n"
          f"       {GOAL_RTF:g}x run feeds a live recorder three times faster than the sensor would and counts drops.")
    print(f"read file: capacity run ({cap['frames_written']} frames, {raw['messages']} messages, "
          f"{raw['payload_mb']:.1f} MB payload in {cap['file_mb']:.1f} MB file)")

    figures = {
        "write_rtf": cap["rtf"],
        "write_dropped_frames": fast["dropped_frames"],
        "live_dropped_frames": live["dropped_frames"],
        "file_mb": cap["file_mb"],
        "raw_read_mb_s": raw["raw_read_mb_s"],
        "raw_read_file_mb_s": raw["raw_read_file_mb_s"],
        "decode_fps": dec["decode_fps"],
        "decode_mb_s": dec["decode_mb_s"],
        "frames": offered,
        "seconds": seconds,
        "input": input_desc,
        "cpu": cpu,
        "goals": {"write_rtf": GOAL_RTF, "dropped_frames": GOAL_DROPS, "read_mb_s": GOAL_READ_MB_S},
        "write_paced_3x": fast,
        "write_live": live,
        "write_capacity": cap,
        "read_raw": raw,
        "read_frames": dec,
    }
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
        print(f"figures written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
