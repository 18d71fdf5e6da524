"""`rnrnav record kinect|synthetic`: record a live source through the recorder core, with a progress line."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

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
    """One self-overwriting status line: frames, rate, drops, file size (at most 4 updates a second)."""

    def __init__(self, stream=sys.stderr) -> None:
        self.stream = stream
        self.t0 = time.perf_counter()
        self.last = 0.0

    def __call__(self, recorder: Recorder) -> None:
        now = time.perf_counter()
        if now - self.last < 0.25:
            return
        self.last = now
        frames = recorder.accepted.get("ColorSample", 0)
        rate = frames / max(1e-6, now - self.t0)
        self.stream.write(f"\rframes {frames}  {rate:5.1f} Hz  dropped {recorder.dropped_frames}  "
                          f"{recorder.bytes_written / 1e6:7.1f} MB  queue {recorder.queue_depth:3d}")
        self.stream.flush()

    def done(self) -> None:
        self.stream.write("\n")


def record_live(source: Source, config: LiveRecordConfig) -> RecordingResult:
    """Record until the source ends or SIGINT/SIGTERM; a crash leaves a salvageable `.partial`."""
    out = Path(config.out)
    config.check_output()
    progress = ProgressLine() if config.progress and sys.stderr.isatty() else None
    try:
        return record(source.samples(), out, source.info(),
                      RecorderConfig(color_format=config.color_format, queue_size=config.queue_size, live=True),
                      progress, getattr(source, "recording_metadata", None))
    finally:
        if progress is not None:
            progress.done()
