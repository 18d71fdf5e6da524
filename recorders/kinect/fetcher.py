"""Frames fetched from libfreenect_sync in a thread of their own.

The sync getters block without a timeout, so a stalled or unplugged Kinect would otherwise freeze
the recorder and Ctrl-C with it. The fetcher alternates depth and colour (the streams run at the
same rate) and hands frames over a small queue; the consumer waits with a timeout and treats
silence as the end of the device.
"""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

FETCH, SKIP, END = "fetch", "skip", "end"


class FrameDevice(Protocol):
    def get_video(self) -> tuple[np.ndarray, int]: ...

    def get_depth(self) -> tuple[np.ndarray, int]: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class Fetched:
    kind: str  # "r" colour or "d" depth
    image: np.ndarray
    device_ts: int
    receipt_ns: int  # host time the call returned
    note: object = None  # what `on_fetched` returned for it (a replay's position and stamp)


class FrameFetcher:
    """`decide(kind)` says whether to ask for the next `kind` frame (FETCH), not now (SKIP) or never
    again (END); `on_fetched(kind, ts)` runs in the fetcher thread right after each frame."""

    def __init__(self, device: FrameDevice, decide: Callable[[str], str] | None = None,
                 on_fetched: Callable[[str, int], object] | None = None, queue_size: int = 32) -> None:
        self.device = device
        self._decide = decide or (lambda kind: FETCH)
        self._on_fetched = on_fetched or (lambda kind, ts: None)
        self._queue: queue.Queue[Fetched | BaseException | None] = queue.Queue(maxsize=queue_size)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="rnrnav-kinect-fetcher", daemon=True)

    def start(self) -> "FrameFetcher":
        self._thread.start()
        return self

    def _put(self, item: Fetched | BaseException | None) -> None:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                decisions = {}
                for kind in "dr":
                    decisions[kind] = self._decide(kind)
                    if decisions[kind] != FETCH or self._stop.is_set():
                        continue
                    image, ts = self.device.get_depth() if kind == "d" else self.device.get_video()
                    received = time.time_ns()
                    self._put(Fetched(kind, image, ts, received, self._on_fetched(kind, ts)))
                if all(d == END for d in decisions.values()):
                    break
                if not any(d == FETCH for d in decisions.values()):
                    time.sleep(0.005)
        except BaseException as exc:  # noqa: BLE001 - handed to the consumer
            self._put(exc)
            return
        self._put(None)

    def next(self, timeout_s: float) -> Fetched | None:
        """The next frame; None at the end of the stream. Raises TimeoutError after `timeout_s` of
        silence and re-raises what the fetcher thread raised."""
        try:
            item = self._queue.get(timeout=timeout_s)
        except queue.Empty:
            raise TimeoutError(f"no frame for {timeout_s:g} s") from None
        if isinstance(item, BaseException):
            raise item
        return item

    def stop(self, join_timeout_s: float = 1.0) -> bool:
        """Ask the thread to stop; True when it has (then the device may be closed safely). A thread
        still blocked in libfreenect is left behind: it is a daemon and dies with the process."""
        self._stop.set()
        self._thread.join(join_timeout_s)
        return not self._thread.is_alive()
