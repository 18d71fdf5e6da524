"""Recorder core: samples in at sensor rate, written from a background thread via a bounded queue.

A live source must never block on the disk, so when the queue is full a live recorder drops whole
frames (colour + depth together) and counts them; an importer reads from files and waits instead,
so an import never loses data. SIGINT/SIGTERM finish the file cleanly; after SIGKILL the
`.partial` file keeps every complete chunk for `rnrnav recover`.
"""

from __future__ import annotations

import json
import queue
import signal
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from recorders.errors import UserInputError
from recorders.messages import Sample
from recorders.session import topics
from recorders.session.info import SessionInfo
from recorders.session.writer import DEFAULT_CHUNK_BYTES, SessionWriter

_STOP = object()


@dataclass(frozen=True)
class RecorderConfig:
    """How a session is written."""

    color_format: str = "jpeg"  # "jpeg" (default, lossy) or "png" (lossless)
    jpeg_quality: int = 95
    queue_size: int = 90  # samples waiting for the writer thread (about 1 s of 30 Hz RGB-D)
    live: bool = False  # live: drop frames when the writer falls behind; offline: wait
    chunk_bytes: int = DEFAULT_CHUNK_BYTES


@dataclass
class RecordingResult:
    """What a recording produced. `complete` is False when the file was abandoned."""

    path: Path | None
    complete: bool
    counts: dict[str, int] = field(default_factory=dict)
    dropped_frames: int = 0
    wall_time_s: float = 0.0
    stopped_by: str | None = None
    partial: Path | None = None
    bytes_written: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "path": None if self.path is None else str(self.path),
            "complete": self.complete,
            "counts": dict(self.counts),
            "dropped_frames": self.dropped_frames,
            "wall_time_s": round(self.wall_time_s, 4),
            "stopped_by": self.stopped_by,
            "partial": None if self.partial is None else str(self.partial),
            "bytes_written": self.bytes_written,
        }

    def write_metrics(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")


class Recorder:
    """create -> add(sample) / add_frame(...) -> finish(). One producer thread, one writer thread."""

    def __init__(self, path: str | Path, info: SessionInfo, config: RecorderConfig = RecorderConfig()) -> None:
        self.config = config
        self._writer = SessionWriter(path, info, config.color_format, config.jpeg_quality, config.chunk_bytes)
        self._source = info.source or str(path)
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=config.queue_size)
        self._error: BaseException | None = None
        self.dropped_frames = 0
        self.accepted: Counter[str] = Counter()
        self._t0 = time.perf_counter()
        self._thread = threading.Thread(target=self._run, name="rnrnav-session-writer", daemon=True)
        self._thread.start()

    @property
    def path(self) -> Path:
        return self._writer.path

    @property
    def partial(self) -> Path:
        return self._writer.partial

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            if self._error is not None:
                continue  # drain so that the producer never blocks on a dead writer
            try:
                self._writer.write(item)
            except ValueError as exc:  # a sample the format cannot hold: the input's fault
                self._error = UserInputError(self._source, f"cannot record this input: {exc}")
            except BaseException as exc:  # noqa: BLE001 - handed to the producer thread
                self._error = exc

    def _raise_if_failed(self) -> None:
        if self._error is not None:
            raise self._error

    def add(self, sample: Sample) -> None:
        """Queue one sample, waiting for room (never dropped)."""
        self._raise_if_failed()
        self._queue.put(sample)
        self.accepted[type(sample).__name__] += 1

    def add_frame(self, *samples: Sample) -> bool:
        """Queue the parts of one frame together. A live recorder drops all of them when there is
        no room for all (returns False); an offline one waits."""
        self._raise_if_failed()
        if self.config.live and self._queue.maxsize - self._queue.qsize() < len(samples):
            self.dropped_frames += 1
            return False
        for s in samples:
            self.add(s)
        return True

    @property
    def queue_depth(self) -> int:
        return self._queue.qsize()

    @property
    def bytes_written(self) -> int:
        return self._writer.partial.stat().st_size if self._writer.partial.exists() else 0

    def _join(self) -> None:
        self._queue.put(_STOP)
        self._thread.join()

    def finish(self, stopped_by: str | None = None, extra: dict[str, str] | None = None) -> RecordingResult:
        """Drain the queue, write the summary (plus the source's `extra` figures), rename to the final name."""
        self._join()
        self._raise_if_failed()
        self._writer.add_metadata(topics.RECORDING_METADATA_NAME, {
            **(extra or {}),
            "dropped_frames": str(self.dropped_frames),
            "stopped_by": stopped_by or "",
            "counts": json.dumps(self._writer.counts, sort_keys=True),
        })
        path = self._writer.close()
        return RecordingResult(path, True, dict(self._writer.counts), self.dropped_frames,
                               time.perf_counter() - self._t0, stopped_by, None, path.stat().st_size)

    def abort(self, keep_partial: bool) -> RecordingResult:
        """Stop without finishing: keep the salvageable `.partial` (live data) or delete it."""
        self._join()
        partial = self._writer.abort(keep_partial)
        return RecordingResult(None, False, dict(self._writer.counts), self.dropped_frames,
                               time.perf_counter() - self._t0, None, partial)


class StopOnSignal:
    """Context manager turning SIGINT/SIGTERM into a flag the recording loop polls."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signal_name: str | None = None
        self._old: dict[int, Any] = {}

    def _handle(self, signum: int, _frame: Any) -> None:
        self.signal_name = signal.Signals(signum).name
        self.event.set()

    def __enter__(self) -> "StopOnSignal":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


def record(
    items: Iterable[Sample | tuple[Sample, ...]],
    out: str | Path,
    info: SessionInfo,
    config: RecorderConfig = RecorderConfig(),
    on_progress: Callable[[Recorder], None] | None = None,
    finish_metadata: Callable[[], dict[str, str]] | None = None,
) -> RecordingResult:
    """Record every item into `out`: a tuple is one frame (queued, or dropped, as a whole), anything
    else a single sample. Stops cleanly on SIGINT/SIGTERM. `finish_metadata()` adds the source's own
    figures (e.g. frames its driver missed) to the recording summary.

    On an error in the source an offline recording is deleted (its inputs still exist) while a
    live one keeps its `.partial` for `rnrnav recover`; the error is re-raised either way."""
    recorder = Recorder(out, info, config)
    try:
        with StopOnSignal() as stop:
            for item in items:
                if isinstance(item, tuple):
                    recorder.add_frame(*item)
                else:
                    recorder.add(item)
                if on_progress is not None:
                    on_progress(recorder)
                if stop.event.is_set():
                    break
            return recorder.finish(stop.signal_name, finish_metadata() if finish_metadata else None)
    except BaseException:
        recorder.abort(keep_partial=config.live)
        raise
