"""A stand-in for FreenectSync with the wrapper's behaviour: each getter blocks until the next frame
of its stream and returns the latest one (frames that came meanwhile are lost), with 32-bit device
timestamps at 60 MHz. It can skip frames, stall, or send timestamps that never advance."""

from __future__ import annotations

import threading
import time

import numpy as np

TICK_HZ = 60e6
PERIOD_S = 1 / 30.0


class FakeKinect:
    def __init__(self, skip_every: int = 0, stall_after: int | None = None, constant_ts: bool = False,
                 ts_start: int = (1 << 32) - 40_000_000, jitter_s: float = 0.0, seed: int = 0) -> None:
        self.t0 = time.time()
        self.jitter_s = jitter_s
        self.rng = np.random.default_rng(seed)
        self.skip_every = skip_every
        self.stall_after = stall_after
        self.constant_ts = constant_ts
        self.ts_start = ts_start
        self.next_index = {"r": 0, "d": 0}
        # (device ts, true capture time, time the call returned)
        self.captured: dict[str, list[tuple[int, float, float]]] = {"r": [], "d": []}
        self.skipped = 0
        self.closed = False
        self._never = threading.Event()

    def _frame(self, kind: str) -> int:
        offset = 0.0 if kind == "r" else 0.011  # depth 11 ms after colour
        # the wrapper hands out the latest frame: ones that arrived since the last call are gone
        i = max(self.next_index[kind], int((time.time() - self.t0 - offset - 0.002) // PERIOD_S))
        if self.skip_every and i and i % self.skip_every == 0:
            i += 1  # the frame in between was overwritten in the buffer
        self.skipped += i - self.next_index[kind]
        if self.stall_after is not None and i >= self.stall_after:
            self._never.wait()  # unplugged: the call never returns
        t_capture = self.t0 + i * PERIOD_S + offset
        delay = t_capture + 0.002 - time.time()  # 2 ms of transfer
        if delay > 0:
            time.sleep(delay)
        if self.jitter_s:
            time.sleep(self.rng.uniform(0, self.jitter_s))  # USB and scheduling delays
        self.next_index[kind] = i + 1
        ts = self.ts_start if self.constant_ts else (self.ts_start + int(round((t_capture - self.t0) * TICK_HZ))) % (1 << 32)
        self.captured[kind].append((ts, t_capture, time.time()))
        return ts

    def get_video(self) -> tuple[np.ndarray, int]:
        ts = self._frame("r")
        return np.full((480, 640, 3), self.next_index["r"] % 256, np.uint8), ts

    def get_depth(self) -> tuple[np.ndarray, int]:
        ts = self._frame("d")
        return np.full((480, 640), 1000 + self.next_index["d"], np.uint16), ts

    def close(self) -> None:
        self.closed = True
