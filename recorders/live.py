"""`rnrnav record kinect|synthetic`: record a live source through the recorder core, with a progress line."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from recorders.recorder import Recorder, RecorderConfig, RecordingResult, record
from recorders.session.writer import check_session_target
from recorders.sources.base import Source


@dataclass(frozen=True)
class LiveRecordConfig:
    out: Path
    color_format: str = "jpeg"
    queue_size: int = 90
    overwrite: bool = False
    progress: bool = True

    def check_output(self) -> None:
        """Refuse a bad output before any device is opened."""
        check_session_target(self.out, self.overwrite)


class ProgressLine:
    """Frames, rate, drops, file size: on a terminal one self-overwriting line (at most 4 updates a
    second); into a pipe or log file a whole line every PIPE_PERIOD_S, so a log is never empty until the end."""

    TERMINAL_PERIOD_S = 0.25
    PIPE_PERIOD_S = 5.0

    def __init__(self, stream=None, clock: Callable[[], float] = time.perf_counter) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.interactive = bool(getattr(self.stream, "isatty", lambda: False)())
        self.clock = clock
        self.t0 = clock()
        self.last = self.t0
        self.wrote = False

    def __call__(self, recorder: Recorder) -> None:
        now = self.clock()
        if now - self.last < (self.TERMINAL_PERIOD_S if self.interactive else self.PIPE_PERIOD_S):
            return
        self.last = now
        frames = recorder.accepted.get("ColorSample", 0)
        rate = frames / max(1e-6, now - self.t0)
        text = (f"frames {frames}  {rate:5.1f} Hz  dropped {recorder.dropped_frames}  "
                f"{recorder.bytes_written / 1e6:7.1f} MB  queue {recorder.queue_depth:3d}")
        self.stream.write(f"\r{text}" if self.interactive else f"{now - self.t0:6.0f} s  {text}\n")
        self.stream.flush()
        self.wrote = True

    def done(self) -> None:
        if self.interactive and self.wrote:
            self.stream.write("\n")


def record_live(source: Source, config: LiveRecordConfig) -> RecordingResult:
    """Record until the source ends or SIGINT/SIGTERM; a crash leaves a salvageable `.partial`."""
    out = Path(config.out)
    config.check_output()
    progress = ProgressLine() if config.progress else None
    try:
        return record(source.samples(), out, source.info(),
                      RecorderConfig(color_format=config.color_format, queue_size=config.queue_size, live=True),
                      progress, getattr(source, "recording_metadata", None))
    finally:
        if progress is not None:
            progress.done()
