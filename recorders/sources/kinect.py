"""A Kinect v1 as a live source (libfreenect), a fakenect dump replayed through the same binding, or
a fakenect dump imported from its files.

Colour and depth are separate streams on the sensor (not hardware-synchronised), so each frame is
recorded with its own stamp and the session's association pairs them later. Live stamps come from
the device timestamps through `DeviceClock`; a replay takes the host times fakenect-record wrote.
Frames the driver's buffer overwrote before we fetched them are counted as `driver_missed`.
"""

from __future__ import annotations

import itertools
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from recorders.errors import UserInputError
from recorders.kinect.calibration import HEIGHT, WIDTH, KinectCalibration, register_disparity, scaled_intrinsics
from recorders.kinect.device_clock import DeviceClock
from recorders.kinect.fakenect_dump import DumpIndex, load_frame, read_index
from recorders.kinect.freenect_sync import FreenectSync, captured_output
from recorders.kinect.usb import check_kinect
from recorders.messages import CameraSample, ColorSample, DepthSample, Sample, StaticTransformSample
from recorders.session.info import SessionInfo

RESOLUTIONS = {(640, 480): 1, (320, 240): 2, (160, 120): 4}
# The Jackal's Kinect mast: 0.5 m above base_link, 0.1 m ahead, looking forward (optical z = base x).
DEFAULT_MOUNT = (0.10, 0.0, 0.50, 0.0)  # x, y, z (m), pitch down (rad)


def mount_transform(x: float, y: float, z: float, pitch_down: float = 0.0) -> np.ndarray:
    """base_link -> camera_color_optical_frame for a forward-looking camera pitched down by `pitch_down`."""
    optical = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # columns: optical x, y, z in base
    c, s = np.cos(pitch_down), np.sin(pitch_down)
    pitch = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # about base y: +pitch tilts z down
    T = np.eye(4)
    T[:3, :3] = pitch @ optical
    T[:3, 3] = [x, y, z]
    return T


@dataclass(frozen=True)
class KinectConfig:
    index: int = 0
    resolution: tuple[int, int] = (WIDTH, HEIGHT)
    depth_mode: str = "registered"  # libfreenect registers (hardware); "disparity": converted here
    seconds: float = 0.0  # <= 0: until stopped (or the end of a replay)
    replay: Path | None = None  # a fakenect dump instead of the device
    calibration: KinectCalibration = field(default_factory=KinectCalibration)
    mount: tuple[float, float, float, float] = DEFAULT_MOUNT

    def __post_init__(self) -> None:
        if tuple(self.resolution) not in RESOLUTIONS:
            sizes = ", ".join(f"{w}x{h}" for w, h in RESOLUTIONS)
            raise UserInputError("--resolution", f"{self.resolution[0]}x{self.resolution[1]} is not available: the "
                                                 f"Kinect v1 streams 640x480 colour and depth; recordable sizes are {sizes}")
        if self.replay is not None and self.depth_mode != "disparity":
            raise UserInputError(self.replay, "a fakenect dump holds raw disparity only: replay with --depth-mode disparity")


def downscale_color(rgb: np.ndarray, factor: int) -> np.ndarray:
    if factor == 1:
        return rgb
    return cv2.resize(rgb, (rgb.shape[1] // factor, rgb.shape[0] // factor), interpolation=cv2.INTER_AREA)


def downscale_depth(depth_mm: np.ndarray, factor: int) -> np.ndarray:
    """Median of the valid readings in each factor x factor block (0 when half or more are missing):
    no depth is invented between a foreground edge and the wall behind it."""
    if factor == 1:
        return depth_mm
    h, w = depth_mm.shape[0] // factor, depth_mm.shape[1] // factor
    blocks = depth_mm[: h * factor, : w * factor].reshape(h, factor, w, factor).transpose(0, 2, 1, 3).reshape(h, w, -1)
    blocks = np.sort(blocks, axis=-1)
    n = blocks.shape[-1]
    zeros = (blocks == 0).sum(axis=-1)
    valid = n - zeros
    pick = np.clip(zeros + np.maximum(valid - 1, 0) // 2, 0, n - 1)
    out = np.take_along_axis(blocks, pick[..., None], axis=-1)[..., 0]
    return np.where(valid * 2 > n, out, 0).astype(np.uint16)


class KinectFrames:
    """Device frames -> session samples: colour resized, depth registered (if raw) and resized."""

    def __init__(self, config: KinectConfig) -> None:
        self.config = config
        self.factor = RESOLUTIONS[tuple(config.resolution)]

    def camera(self, stamp_ns: int) -> CameraSample:
        w, h = self.config.resolution
        return CameraSample(stamp_ns, scaled_intrinsics(self.config.calibration.K_color, 1.0 / self.factor), w, h)

    def color(self, stamp_ns: int, rgb: np.ndarray) -> tuple[Sample, ...]:
        return (self.camera(stamp_ns), ColorSample(stamp_ns, rgb=downscale_color(rgb, self.factor)))

    def depth(self, stamp_ns: int, depth: np.ndarray) -> tuple[Sample, ...]:
        if self.config.depth_mode == "disparity":
            depth = register_disparity(depth, self.config.calibration)
        return (DepthSample(stamp_ns, downscale_depth(depth, self.factor)),)

    def mount(self, stamp_ns: int) -> StaticTransformSample:
        return StaticTransformSample(stamp_ns, mount_transform(*self.config.mount))

    def info(self, where: str) -> SessionInfo:
        w, h = self.config.resolution
        return SessionInfo(source_kind="kinect", robot="jackal", camera_model="kinect_v1",
                           source=f"{where} {w}x{h}, depth {self.config.depth_mode}")


class KinectSource:
    """The Kinect through libfreenect, or a fakenect dump replayed in real time as if it were the
    device (a rehearsal of the live path). `open()` checks the device and fetches the first frame,
    so that a missing Kinect is reported before a session file exists."""

    # fakenect's wrapper thread frees its buffers when the dump ends: stop fetching this long before.
    REPLAY_END_MARGIN_S = 0.15

    def __init__(self, config: KinectConfig) -> None:
        self.config = config
        self.frames = KinectFrames(config)
        self.driver_missed = 0
        self.replay_tail_skipped = 0
        self._device: FreenectSync | None = None
        self._index: DumpIndex | None = None
        self._first: tuple[np.ndarray, int, int] | None = None  # the probe frame: rgb, ts, receipt ns

    def open(self) -> "KinectSource":
        c = self.config
        if c.replay is not None:
            self._index = read_index(c.replay)
            os.environ["FAKENECT_PATH"] = str(Path(c.replay).resolve())
        else:
            check_kinect(c.index)
        self._device = FreenectSync(c.index, c.depth_mode, fakenect=c.replay is not None)
        with captured_output() as chatter:
            try:
                rgb, ts = self._device.get_video()
            except OSError:
                rgb = None
        if rgb is None:
            if any("Invalid index" in line for line in chatter):
                raise UserInputError("kinect", f"libfreenect finds no Kinect #{c.index}; is it plugged in and on its "
                                               "12 V supply?")
            said = f" (libfreenect: {chatter[0]})" if chatter else ""
            raise UserInputError("kinect", f"libfreenect could not open Kinect #{c.index}{said}; is another program "
                                           "using it, or is the USB permission missing (docs/recording-on-the-jackal.md)?")
        self._first = (rgb, ts, time.time_ns())
        return self

    def close(self) -> None:
        if self._device is not None:
            self._device.close()
            self._device = None

    def info(self) -> SessionInfo:
        c = self.config
        return self.frames.info(f"fakenect replay of {c.replay}" if c.replay is not None
                                else f"Kinect v1 #{c.index} (libfreenect)")

    def samples(self) -> Iterator[Sample | tuple[Sample, ...]]:
        if self._device is None:
            self.open()
        try:
            yield from (self._replay() if self._index is not None else self._live())
        except OSError as exc:  # unplugged or died mid-recording: keep what we have, finish the file
            sys.stderr.write(f"\nrnrnav: warning: the Kinect stopped delivering frames ({exc}); finishing the session\n")
        finally:
            self.close()

    def _out_of_time(self, first_ns: int, stamp_ns: int) -> bool:
        return self.config.seconds > 0 and stamp_ns - first_ns >= self.config.seconds * 1e9

    def _replay(self) -> Iterator[Sample | tuple[Sample, ...]]:
        """Alternate colour and depth while fakenect still runs: never ask for a frame the index does
        not still hold, and stop before fakenect reaches its end (it replays in real time)."""
        index, device = self._index, self._device
        assert index is not None and device is not None and self._first is not None
        rgb, ts_v, probe_ns = self._first
        first_ns = self._stamp_from_index("r", ts_v)
        deadline = probe_ns + (index.entries[-1].time_ns - first_ns) - self.REPLAY_END_MARGIN_S * 1e9
        last: dict[str, int | None] = {"r": ts_v, "d": None}
        received = {"r": 1, "d": 0}
        yield self.frames.mount(first_ns)
        yield self.frames.color(first_ns, rgb)
        for kind in itertools.cycle("dr"):
            if kind == "d" and not index.has_after("d", last["d"]):
                continue
            if not index.has_after("r", last["r"]) or time.time_ns() >= deadline:
                break
            image, ts = device.get_depth() if kind == "d" else device.get_video()
            last[kind] = ts
            received[kind] += 1
            stamp = self._stamp_from_index(kind, ts)
            if self._out_of_time(first_ns, stamp):
                break
            yield self.frames.depth(stamp, image) if kind == "d" else self.frames.color(stamp, image)
        self.driver_missed, self.replay_tail_skipped = self._replay_losses(index, last, received)

    def _stamp_from_index(self, kind: str, ts: int) -> int:
        assert self._index is not None
        t = self._index.time_of(kind, ts)
        if t is None:
            raise UserInputError(self._index.folder, f"fakenect replayed a {kind}-frame with timestamp {ts} that "
                                                     "INDEX.txt does not list")
        return t

    @staticmethod
    def _replay_losses(index: DumpIndex, last: dict[str, int | None], received: dict[str, int]) -> tuple[int, int]:
        """(frames up to the last one received that never reached us, frames after it not replayed)."""
        missed = tail = 0
        for kind in ("r", "d"):
            stream = index.stream(kind)
            stop = next((i for i, e in enumerate(stream) if e.device_ts == last[kind]), -1)
            missed += max(0, stop + 1 - received[kind])
            tail += len(stream) - (stop + 1)
        return missed, tail

    def _live(self) -> Iterator[Sample | tuple[Sample, ...]]:
        """Hold frames back until the device clock is fitted (about a second), then stream."""
        device = self._device
        assert device is not None and self._first is not None
        clock = DeviceClock()
        gaps = FrameGapCounter()
        rgb, ts_v, host = self._first
        pending: list[tuple[str, int, np.ndarray]] = [("r", clock.observe(ts_v, host), rgb)]
        gaps.add("r", pending[0][1])
        first_ns: int | None = None
        while True:
            for kind in "dr":
                image, ts = device.get_depth() if kind == "d" else device.get_video()
                pending.append((kind, clock.observe(ts, time.time_ns()), image))
                gaps.add(kind, pending[-1][1])
            self.driver_missed = gaps.missed
            if not clock.ready:
                if len(pending) > 600 and not clock.usable:
                    raise UserInputError("kinect", "the Kinect's frame timestamps do not advance; replug it")
                continue
            for kind, ts, image in pending:
                stamp = clock.stamp_ns(ts)
                if first_ns is None:
                    first_ns = stamp
                    yield self.frames.mount(stamp)
                if self._out_of_time(first_ns, stamp):
                    return
                yield self.frames.depth(stamp, image) if kind == "d" else self.frames.color(stamp, image)
            pending.clear()


@dataclass(frozen=True)
class FakenectDumpSource:
    """`rnrnav import fakenect DUMP`: every frame of a fakenect-record dump, read from its files (lossless,
    faster than real time), stamped with the recording host's clock."""

    folder: Path
    config: KinectConfig = field(default_factory=lambda: KinectConfig(depth_mode="disparity"))

    def __post_init__(self) -> None:
        read_index(self.folder)  # a bad dump is reported before any session file exists

    def info(self) -> SessionInfo:
        return KinectFrames(self.config).info(f"fakenect dump {self.folder}")

    def samples(self) -> Iterator[Sample | tuple[Sample, ...]]:
        index = read_index(self.folder)
        frames = KinectFrames(self.config)
        images = [e for e in index.entries if e.kind in "rd"]
        yield frames.mount(images[0].time_ns)
        for e in images:
            stamp = e.time_ns
            image = load_frame(index, e)
            yield frames.color(stamp, image) if e.kind == "r" else frames.depth(stamp, image)


class FrameGapCounter:
    """Frames skipped between consecutive fetches of a stream, judged from the median frame interval."""

    def __init__(self) -> None:
        self._last: dict[str, int] = {}
        self._intervals: dict[str, list[int]] = {"r": [], "d": []}
        self.missed = 0

    def add(self, kind: str, unwrapped_ts: int) -> None:
        if kind in self._last:
            dt = unwrapped_ts - self._last[kind]
            history = self._intervals[kind]
            if len(history) >= 10:
                period = float(np.median(history[-100:]))
                if period > 0:
                    self.missed += max(0, int(round(dt / period)) - 1)
            if dt > 0:
                history.append(dt)
        self._last[kind] = unwrapped_ts
