"""`rnrnav import KIND PATH`: any supported input becomes a v1 session through the recorder core."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from recorders.errors import UserInputError
from recorders.recorder import RecorderConfig, RecordingResult, record
from recorders.session.writer import check_session_target
from recorders.sources.base import Source

IMPORT_KINDS = ("tum", "7scenes", "scannet", "bag", "fakenect")


@dataclass(frozen=True)
class ImportConfig:
    """One import: what to read, where to write, how to encode colour."""

    kind: str  # one of IMPORT_KINDS
    path: Path  # the data set folder, bag file/folder or MCAP
    out: Path  # the session file to write
    color_format: str = "jpeg"  # "jpeg" or "png" (lossless)
    jpeg_quality: int = 95
    intrinsics: tuple[float, float, float, float] | None = None  # fx fy cx cy, overrides the data set's
    rate_hz: float = 30.0  # frame rate for data sets without timestamps (7-Scenes, ScanNet)
    overwrite: bool = False
    bag_options: dict[str, Any] = field(default_factory=dict)  # topic overrides for `bag`, see BagSource
    kinect: Any = None  # KinectConfig (intrinsics, mount, resolution) for `fakenect`; None: defaults


@dataclass
class ImportResult:
    kind: str
    source: str
    recording: RecordingResult

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "source": self.source, **self.recording.to_dict()}

    def write_metrics(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")


def _make_source(config: ImportConfig) -> Source:
    if config.kind == "tum":
        from recorders.sources.tum import TumSource

        return TumSource(Path(config.path), config.intrinsics)
    if config.kind == "7scenes":
        from recorders.sources.sevenscenes import SevenScenesSource

        return SevenScenesSource(Path(config.path), config.intrinsics, config.rate_hz)
    if config.kind == "scannet":
        from recorders.sources.scannet import ScanNetSource

        return ScanNetSource(Path(config.path), config.intrinsics, config.rate_hz)
    if config.kind == "bag":
        from recorders.sources.rosbag import BagSource

        return BagSource(Path(config.path), **config.bag_options)
    if config.kind == "fakenect":
        from recorders.sources.kinect import FakenectDumpSource, KinectConfig

        return FakenectDumpSource(Path(config.path), config.kinect or KinectConfig(depth_mode="disparity"))
    raise ValueError(f"unknown import kind {config.kind!r}; expected one of {IMPORT_KINDS}")


def import_dataset(config: ImportConfig, on_progress: Callable[[Any], None] | None = None) -> ImportResult:
    """Convert `config.path` into the session `config.out`; never leaves a half-written file."""
    out = check_session_target(config.out, config.overwrite)
    if out.suffix != ".mcap":
        raise UserInputError(out, "session files must end in .mcap")
    source = _make_source(config)
    rec_config = RecorderConfig(color_format=config.color_format, jpeg_quality=config.jpeg_quality, live=False)
    result = record(source.samples(), out, source.info(), rec_config, on_progress)
    return ImportResult(config.kind, str(config.path), result)
