"""SessionWriter: writes samples into a v1 session file, synchronously, from one thread.

The file is written as `NAME.partial` and renamed to NAME only when it is finished, so a file
under its final name is always complete; a `.partial` left behind by a crash is what
`rnrnav recover` salvages (every complete chunk of it).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from mcap.records import Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from recorders import geometry
from recorders.errors import UserInputError
from recorders.messages import (
    CameraSample,
    ColorSample,
    DepthSample,
    OdometrySample,
    PoseSample,
    Sample,
    StaticTransformSample,
)
from recorders.session import codec, topics
from recorders.session.info import OFFLINE_SOURCE_KINDS, SessionInfo

COLOR_FORMATS = ("jpeg", "png")
DEFAULT_CHUNK_BYTES = 2 * 1024 * 1024  # small chunks: at most ~2 MB of data is lost to a SIGKILL


def partial_path(path: str | Path) -> Path:
    p = Path(path)
    return p.with_name(p.name + ".partial")


def temp_path(path: str | Path) -> Path:
    """Where a file-to-file copy (recover, rewrite) writes before its final rename: never the `.partial`
    name, which may be the very input being salvaged."""
    p = Path(path)
    return p.with_name(p.name + ".writing")


def partial_source_kind(partial: Path) -> str | None:
    """The source_kind in an unfinished session's header (written first, so readable after a crash),
    or None when the file has none."""
    try:
        with open(partial, "rb") as f:
            for k, record in enumerate(StreamReader(f, skip_magic=False, emit_chunks=True, validate_crcs=False).records):
                if isinstance(record, Metadata) and record.name == topics.METADATA_NAME:
                    return dict(record.metadata).get("source_kind")
                if k > 64:
                    return None
    except Exception:  # noqa: BLE001 - any damage means: no readable header
        return None
    return None


def check_session_target(path: str | Path, overwrite: bool = True) -> Path:
    """Refuse an output that would lose data or cannot be written: an existing session (unless
    `overwrite`), a directory, or the `.partial` of a crashed live recording (irreplaceable: never
    overwritten, even with `overwrite`). An unfinished import's `.partial` is simply replaced."""
    p = Path(path)
    if p.is_dir():
        raise UserInputError(p, "is a directory; give a session file name ending in .mcap")
    if p.exists() and not overwrite:
        raise UserInputError(p, "already exists (pass --force to overwrite it)")
    partial = partial_path(p)
    if partial.exists() and partial_source_kind(partial) not in OFFLINE_SOURCE_KINDS:
        raise UserInputError(partial, f"holds an unfinished live recording; salvage it (rnrnav recover {partial} "
                                      f"--out {p}) and move it away before writing here again")
    return p


class SessionWriter:
    """Create -> write(sample)... -> close(). Not thread-safe: the Recorder owns one per thread."""

    def __init__(
        self,
        path: str | Path,
        info: SessionInfo,
        color_format: str = "jpeg",
        jpeg_quality: int = 95,
        chunk_bytes: int = DEFAULT_CHUNK_BYTES,
    ) -> None:
        if color_format not in COLOR_FORMATS:
            raise ValueError(f"colour format must be one of {COLOR_FORMATS}, got {color_format!r}")
        self.path = check_session_target(path)
        self.partial = partial_path(self.path)
        self.color_format = color_format
        self.jpeg_quality = jpeg_quality
        self.counts: dict[str, int] = {}
        self.bytes_in = 0
        self._image_size: tuple[int, int] | None = None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.partial, "wb")
        self._mcap = Writer(self._file, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
        self._mcap.start(profile="ros2", library=f"rnrnav {info.tool_version}")
        self._mcap.add_metadata(topics.METADATA_NAME, info.to_metadata())
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._closed = False

    # --- channels ---------------------------------------------------------------------------

    def _channel(self, topic: str, typename: str) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(typename)
            if sid is None:
                sid = self._mcap.register_schema(typename, "ros2msg", codec.schema_text(typename).encode())
                self._schemas[typename] = sid
            cid = self._mcap.register_channel(topic, "cdr", sid)
            self._channels[topic] = cid
        return cid

    def _put(self, topic: str, typename: str, stamp_ns: int, data: bytes) -> None:
        cid = self._channel(topic, typename)
        seq = self.counts.get(topic, 0)
        self._mcap.add_message(cid, log_time=int(stamp_ns), data=data, publish_time=int(stamp_ns), sequence=seq)
        self.counts[topic] = seq + 1
        self.bytes_in += len(data)

    # --- samples ----------------------------------------------------------------------------

    def write(self, sample: Sample) -> None:
        if self._closed:
            raise RuntimeError("session writer is closed")
        if isinstance(sample, ColorSample):
            self._write_color(sample)
        elif isinstance(sample, DepthSample):
            self._check_size(sample.depth_mm.shape[:2], "depth")
            if sample.depth_mm.dtype != np.uint16:
                raise ValueError(f"depth must be uint16 millimetres, got {sample.depth_mm.dtype}")
            self._put(topics.DEPTH, topics.TYPES[topics.DEPTH], sample.stamp_ns,
                      codec.encode_depth_image(sample.stamp_ns, sample.depth_mm))
        elif isinstance(sample, CameraSample):
            self._check_size((sample.height, sample.width), "camera_info")
            self._put(topics.CAMERA_INFO, topics.TYPES[topics.CAMERA_INFO], sample.stamp_ns,
                      codec.encode_camera_info(sample.stamp_ns, sample.K, sample.width, sample.height, sample.distortion))
        elif isinstance(sample, OdometrySample):
            _require_pose(sample.T_odom_base, "odometry")
            self._put(topics.ODOM, topics.TYPES[topics.ODOM], sample.stamp_ns,
                      codec.encode_odometry(sample.stamp_ns, sample.T_odom_base, sample.linear_velocity, sample.angular_velocity))
        elif isinstance(sample, PoseSample):
            _require_pose(sample.T_world_camera, f"pose source {sample.source!r}")
            self._put(topics.pose_topic(sample.source), topics.POSE_TYPE, sample.stamp_ns,
                      codec.encode_pose_stamped(sample.stamp_ns, sample.T_world_camera))
        elif isinstance(sample, StaticTransformSample):
            _require_pose(sample.T_base_camera, "static transform")
            self._put(topics.TF_STATIC, topics.TYPES[topics.TF_STATIC], sample.stamp_ns,
                      codec.encode_static_tf(sample.stamp_ns, sample.T_base_camera))
        else:
            raise TypeError(f"not a session sample: {type(sample).__name__}")

    def _write_color(self, sample: ColorSample) -> None:
        if sample.encoded is not None and sample.encoded_format == self.color_format:
            data = sample.encoded  # pass through: no second lossy encoding
            if sample.rgb is not None:
                self._check_size(sample.rgb.shape[:2], "colour")
        else:
            rgb = sample.rgb if sample.rgb is not None else codec.decode_color(sample.encoded)
            if rgb is None:
                raise ValueError("colour sample holds bytes that are not an image")
            self._check_size(rgb.shape[:2], "colour")
            data = codec.encode_color(rgb, self.color_format, self.jpeg_quality)
        self._put(topics.COLOR, topics.TYPES[topics.COLOR], sample.stamp_ns,
                  codec.encode_compressed_image(sample.stamp_ns, data, self.color_format))

    def _check_size(self, hw: tuple[int, int], what: str) -> None:
        hw = (int(hw[0]), int(hw[1]))
        if self._image_size is None:
            self._image_size = hw
        elif hw != self._image_size:
            raise ValueError(f"{what} image is {hw[1]}x{hw[0]} but the session's images are "
                             f"{self._image_size[1]}x{self._image_size[0]}")

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._mcap.add_metadata(name, data)

    def flush(self) -> None:
        """Close the chunk in progress and push it to disk (used before risky work and on demand)."""
        self._mcap.flush()
        os.fsync(self._file.fileno())

    def close(self) -> Path:
        """Write the summary and give the file its final name. Returns the final path."""
        if self._closed:
            return self.path
        self._mcap.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self._closed = True
        os.replace(self.partial, self.path)
        return self.path

    def abort(self, keep_partial: bool) -> Path | None:
        """Stop without finishing. Keep the `.partial` (live data, salvageable) or delete it."""
        if self._closed:
            return None
        self._closed = True
        try:
            self._mcap.flush()
        except Exception:  # noqa: BLE001 - the file is being abandoned; what reached disk stays
            pass
        self._file.close()
        if keep_partial:
            return self.partial
        self.partial.unlink(missing_ok=True)
        return None

    def __enter__(self) -> "SessionWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort(keep_partial=False)


def _require_pose(T: np.ndarray, what: str) -> None:
    if not geometry.is_finite_pose(T):
        raise ValueError(f"{what}: not a finite rigid transform")
