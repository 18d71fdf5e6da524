"""A Kinect v1 as a live source (libfreenect), a fakenect dump replayed through the same binding, or
a fakenect dump imported from its files.

Colour and depth are separate streams on the sensor (not hardware-synchronised), so each frame is
recorded with its own stamp and the session's association pairs them later. Live stamps come from
the device timestamps through `DeviceClock`; a replay takes the host times fakenect-record wrote
(fakenect's own playback runs a few per cent slower than recorded). Frames the driver's
buffer overwrote before they were fetched are counted as `driver_missed`.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from recorders.errors import UserInputError
from recorders.kinect.calibration import HEIGHT, WIDTH, KinectCalibration
from recorders.kinect.device_clock import DeviceClock
from recorders.kinect.fakenect_dump import DumpIndex, load_frame, read_index
from recorders.kinect.fetcher import Fetched, FrameDevice, FrameFetcher
from recorders.kinect.frames import DEFAULT_MOUNT, DEPTH_MODES, RESOLUTIONS, KinectFrames
from recorders.kinect.freenect_sync import FreenectSync
from recorders.kinect.replay_guard import ReplayGuard, ReplayNote
from recorders.kinect.usb import check_kinect
from recorders.messages import Sample
from recorders.native_output import StdoutToStderr, captured_output
from recorders.session.info import SessionInfo

FIRST_FRAME_TIMEOUT_S = 5.0  # libfreenect opened the device but sends nothing
STALL_TIMEOUT_S = 2.0  # no frame for this long mid-recording: the Kinect is gone; finish the file
CLOCK_FIT_TIMEOUT_S = 5.0
# Recorder queue (samples) for the Kinect: the first second is held back for the clock fit and
# handed over at once, and the queue must absorb that burst while new frames keep coming.
RECORDER_QUEUE_SAMPLES = 270  # 90 frames of camera_info + colour + depth, about 140 MB at 640x480


@dataclass(frozen=True)
class KinectConfig:
    index: int = 0
    resolution: tuple[int, int] = (WIDTH, HEIGHT)
    depth_mode: str = "registered"  # libfreenect registers (hardware); "disparity": converted here
    seconds: float = 0.0  # 0: until stopped (or the end of a replay)
    replay: Path | None = None  # a fakenect dump instead of the device
    calibration: KinectCalibration = field(default_factory=KinectCalibration)
    mount: tuple[float, float, float, float] = DEFAULT_MOUNT

    def __post_init__(self) -> None:
        if tuple(self.resolution) not in RESOLUTIONS:
            sizes = ", ".join(f"{w}x{h}" for w, h in RESOLUTIONS)
            raise UserInputError("--resolution", f"{self.resolution[0]}x{self.resolution[1]} is not available: the "
                                                 f"Kinect v1 streams 640x480 colour and depth; recordable sizes are {sizes}")
        if self.depth_mode not in DEPTH_MODES:
            raise UserInputError("--depth-mode", f"must be one of {', '.join(DEPTH_MODES)}")
        if self.replay is not None and self.depth_mode != "disparity":
            raise UserInputError(self.replay, "a fakenect dump holds raw disparity only: replay with --depth-mode disparity")
        if self.index < 0:
            raise UserInputError("--index", f"must be 0 or more, got {self.index}")
        if not math.isfinite(self.seconds) or self.seconds < 0:
            raise UserInputError("--seconds", f"must be a finite number >= 0 (0: until Ctrl-C), got {self.seconds}")
        cal = self.calibration
        if not all(math.isfinite(v) for v in (cal.color_fx, cal.color_fy, cal.color_cx, cal.color_cy)) \
                or cal.color_fx <= 0 or cal.color_fy <= 0:
            raise UserInputError("--intrinsics", "focal lengths must be positive and all values finite")
        if not all(math.isfinite(v) for v in self.mount):
            raise UserInputError("--mount", "values must be finite")

    def frames(self) -> KinectFrames:
        return KinectFrames(self.resolution, self.depth_mode, self.calibration, self.mount)


@dataclass
class ReplayStats:
    """Where every frame of a replayed dump went: recorded (handed to the recorder, which may still drop
    some: its dropped_frames) + missed by the driver + not replayed at the end = in the dump."""

    in_dump: int = 0
    recorded: int = 0
    driver_missed: int = 0
    tail_not_replayed: int = 0


class KinectSource:
    """`open()` checks the device (or dump), starts fetching and, live, fits the device clock, so
    that a missing or broken Kinect is reported before a session file exists; `samples()` streams
    until stopped, the end of a replay, `seconds`, or a Kinect that goes silent."""

    def __init__(self, config: KinectConfig, device_factory: Callable[[], FrameDevice] | None = None) -> None:
        self.config = config
        self.frames = config.frames()
        self.driver_missed = 0
        self.replay_stats: ReplayStats | None = None
        self._device_factory = device_factory
        self._device: FrameDevice | None = None
        self._fetcher: FrameFetcher | None = None
        self._index: DumpIndex | None = None
        self._guard: ReplayGuard | None = None
        self._clock = DeviceClock()
        self._gaps = FrameGapCounter()
        self._pending: list[tuple[Fetched, int]] = []  # (frame, unwrapped device ts) fetched before streaming
        self._yielded: dict[str, int] = {"r": 0, "d": 0}
        self._last_position: dict[str, int] = {"r": -1, "d": -1}
        self._stdout_guard = StdoutToStderr()  # libfreenect's threads print on stdout at any time

    # -- opening and closing -------------------------------------------------------------------
    def _make_device(self) -> FrameDevice:
        if self._device_factory is not None:
            return self._device_factory()
        return FreenectSync(self.config.index, self.config.depth_mode, fakenect=self.config.replay is not None)

    def open(self) -> "KinectSource":
        """Check, start fetching, probe the first frame and (live) fit the clock; on any failure,
        including Ctrl-C, everything started is stopped again."""
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        return self

    def _open(self) -> None:
        c = self.config
        if c.replay is not None:
            self._index = read_index(c.replay)
            os.environ["FAKENECT_PATH"] = str(Path(c.replay).resolve())
            self._guard = ReplayGuard(self._index)
        elif self._device_factory is None:
            check_kinect(c.index)
        self._device = self._make_device()
        self._stdout_guard.start()
        guard = self._guard
        self._fetcher = FrameFetcher(self._device, guard.decide if guard else None, guard.on_fetched if guard else None)
        silent = False
        with captured_output() as chatter:
            self._fetcher.start()
            try:
                first = self._fetcher.next(FIRST_FRAME_TIMEOUT_S)
            except TimeoutError:  # (a subclass of OSError: first)
                first, silent = None, True
            except OSError:
                first = None
        if silent:
            raise UserInputError("kinect", f"libfreenect opened Kinect #{c.index} but no frame came in "
                                           f"{FIRST_FRAME_TIMEOUT_S:g} s; replug it (and check its 12 V supply)")
        if first is None:
            if any("Invalid index" in line for line in chatter):
                raise UserInputError("kinect", f"libfreenect finds no Kinect #{c.index}; is it plugged in and on its "
                                               "12 V supply?")
            said = f" (libfreenect: {chatter[0]})" if chatter else ""
            raise UserInputError("kinect", f"libfreenect could not open Kinect #{c.index}{said}; is another program "
                                           "using it, or is the USB permission missing (docs/recording-on-the-jackal.md)?")
        self._hold(first)
        if self._guard is None:
            self._fit_clock()

    def _hold(self, item: Fetched) -> None:
        ts = self._clock.observe(item.device_ts, item.receipt_ns)
        self._gaps.add(item.kind, ts)
        self.driver_missed = self._gaps.missed
        self._pending.append((item, ts))

    def _fit_clock(self) -> None:
        """Collect frames until the device clock is fitted (about a second); they are kept."""
        assert self._fetcher is not None
        t0 = time.monotonic()
        while not self._clock.ready:
            try:
                item = self._fetcher.next(STALL_TIMEOUT_S)
            except OSError as exc:  # TimeoutError included
                raise UserInputError("kinect", f"the Kinect stopped sending frames while starting ({exc}); replug it") from None
            if item is None:
                break
            self._hold(item)
            if time.monotonic() - t0 > CLOCK_FIT_TIMEOUT_S and not self._clock.usable:
                raise UserInputError("kinect", "the Kinect's frame timestamps do not advance; replug it")

    def close(self) -> None:
        """Stop fetching; close the device unless a fetch is still blocked in libfreenect (then it dies
        with the process: calling into libfreenect_sync beside a blocked call is not safe)."""
        if self._fetcher is not None:
            if self._fetcher.stop() and self._device is not None:
                self._device.close()
            self._fetcher = None
            self._device = None
        self._stdout_guard.stop()
        if self._index is not None:
            self.replay_stats = self._replay_stats()

    def recording_metadata(self) -> dict[str, str]:
        """Figures for the session's recording summary (shown by `rnrnav inspect`)."""
        if self._index is not None:
            stats = self._replay_stats()
            return {"driver_missed_frames": str(stats.driver_missed),
                    "replay_tail_not_replayed": str(stats.tail_not_replayed)}
        return {"driver_missed_frames": str(self.driver_missed)}

    def info(self) -> SessionInfo:
        c = self.config
        return self.frames.info(f"fakenect replay of {c.replay}" if c.replay is not None
                                else f"Kinect v1 #{c.index} (libfreenect)")

    # -- streaming -----------------------------------------------------------------------------
    def _stamp(self, item: Fetched, unwrapped_ts: int) -> int:
        if isinstance(item.note, ReplayNote):
            return item.note.stamp_ns
        return self._clock.stamp_ns(unwrapped_ts)

    def samples(self) -> Iterator[Sample | tuple[Sample, ...]]:
        if self._fetcher is None:
            self.open()
        assert self._fetcher is not None
        first_ns: int | None = None
        try:
            while True:
                for item, ts in self._pending:
                    stamp = self._stamp(item, ts)
                    if first_ns is None:
                        first_ns = stamp
                        yield self.frames.mount(stamp)
                    if self.config.seconds > 0 and stamp - first_ns >= self.config.seconds * 1e9:
                        return
                    sample = self.frames.frame(item.kind, stamp, item.image)
                    self._yielded[item.kind] += 1  # counted before the yield: a stop may never resume us
                    if isinstance(item.note, ReplayNote):
                        self._last_position[item.kind] = item.note.position
                    if len(self._pending) > 1:  # the held-back burst: hand over part by part, never dropped
                        yield from sample
                    else:
                        yield sample
                self._pending.clear()
                try:
                    item = self._fetcher.next(STALL_TIMEOUT_S)
                except (TimeoutError, OSError) as exc:  # unplugged or dead: keep what we have, finish the file
                    sys.stderr.write(f"\nrnrnav: warning: the Kinect stopped delivering frames ({exc}); "
                                     "finishing the session\n")
                    return
                if item is None:
                    return
                self._hold(item)
        finally:
            self.close()

    def _replay_stats(self) -> ReplayStats:
        index = self._index
        assert index is not None
        stats = ReplayStats(in_dump=sum(len(index.stream(k)) for k in "rd"), recorded=sum(self._yielded.values()))
        for kind in "rd":
            reached = index.count_up_to(kind, self._last_position[kind])
            stats.driver_missed += reached - self._yielded[kind]
            stats.tail_not_replayed += len(index.stream(kind)) - reached
        return stats


class FrameGapCounter:
    """Frames skipped between consecutive fetches of a stream, judged from the median of the last
    100 frame intervals (the first ten are judged once that median exists)."""

    WARMUP = 10

    def __init__(self) -> None:
        self._last: dict[str, int] = {}
        self._intervals: dict[str, deque[int]] = {"r": deque(maxlen=100), "d": deque(maxlen=100)}
        self._judged: dict[str, bool] = {"r": False, "d": False}
        self.missed = 0

    @staticmethod
    def _skipped(dt: int, period: float) -> int:
        return max(0, int(round(dt / period)) - 1) if period > 0 else 0

    def add(self, kind: str, unwrapped_ts: int) -> None:
        if kind in self._last:
            dt = unwrapped_ts - self._last[kind]
            history = self._intervals[kind]
            if dt > 0:
                history.append(dt)
            if self._judged[kind]:
                self.missed += self._skipped(dt, float(np.median(history)))
            elif len(history) >= self.WARMUP:
                period = float(np.median(history))
                self.missed += sum(self._skipped(d, period) for d in history)
                self._judged[kind] = True
        self._last[kind] = unwrapped_ts


@dataclass(frozen=True)
class FakenectDumpSource:
    """`rnrnav import fakenect DUMP`: every frame of a fakenect-record dump, read from its files (none
    dropped, faster than real time), stamped with the recording host's clock. Colour is lossless only
    when the session stores PNG (the importer's default)."""

    folder: Path
    config: KinectConfig = field(default_factory=lambda: KinectConfig(depth_mode="disparity"))

    def __post_init__(self) -> None:
        read_index(self.folder)  # a bad dump is reported before any session file exists

    def info(self) -> SessionInfo:
        return self.config.frames().info(f"fakenect dump {self.folder}")

    def samples(self) -> Iterator[Sample | tuple[Sample, ...]]:
        index = read_index(self.folder)
        frames = self.config.frames()
        images = [e for e in index.entries if e.kind in "rd"]
        yield frames.mount(images[0].time_ns)
        for e in images:
            yield frames.frame(e.kind, e.time_ns, load_frame(index, e))
