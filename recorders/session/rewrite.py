"""Writing a new session from an old one plus new pose sources (the input is never modified in place).

The copy's metadata is the input's, with any record of the same name as a new one replaced (so a
merge can rewrite the `rnrnav.session` header, which keeps its place first) and the per-topic counts
of `rnrnav.recording` set to what the copy holds (added, replaced or sliced topics).
"""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path
from typing import Callable

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from recorders.errors import UserInputError
from recorders.messages import OdometrySample, PoseSample
from recorders.session import codec, topics
from recorders.session.reader import SessionReader
from recorders.session.writer import DEFAULT_CHUNK_BYTES, temp_path


def copy_with_poses(src: Path, dst: Path, poses: list[PoseSample], metadata: dict[str, dict[str, str]] | None = None,
                    overwrite: bool = False) -> Path:
    """Every message and metadata record of `src`, plus `poses` (replacing any earlier topic of their source)."""
    extra = [(topics.pose_topic(p.source), topics.POSE_TYPE, p.stamp_ns, codec.encode_pose_stamped(p.stamp_ns, p.T_world_camera))
             for p in poses]
    return copy_with(src, dst, extra, metadata, overwrite)


def odometry_messages(odometry: list[OdometrySample]) -> list[tuple[str, str, int, bytes]]:
    """/odom messages for `copy_with`'s `extra`."""
    return [(topics.ODOM, topics.TYPES[topics.ODOM], o.stamp_ns,
             codec.encode_odometry(o.stamp_ns, o.T_odom_base, o.linear_velocity, o.angular_velocity)) for o in odometry]


def static_transform_message(stamp_ns: int, T_base_camera: np.ndarray) -> tuple[str, str, int, bytes]:
    """A /tf_static message for `copy_with`'s `extra` (it replaces the session's camera mount)."""
    return (topics.TF_STATIC, topics.TYPES[topics.TF_STATIC], stamp_ns, codec.encode_static_tf(stamp_ns, T_base_camera))


def copy_with(src: Path, dst: Path, extra: list[tuple[str, str, int, bytes]], metadata: dict[str, dict[str, str]] | None,
              overwrite: bool, keep: Callable[[str, int], bool] | None = None) -> Path:
    """Copy `src` to `dst` adding (topic, type, stamp_ns, CDR) messages; the topics in `extra` replace the old ones.
    `keep(topic, log_time_ns)`, when given, decides which of the old messages are copied (a slice)."""
    src, dst = Path(src), Path(dst)
    if dst.exists() and not overwrite:
        raise UserInputError(dst, "already exists (pass --force to overwrite it)")
    if dst.resolve() == src.resolve():
        raise UserInputError(dst, "the output must be a new file: the input session is never modified")
    SessionReader(src).close()  # validates the input (version, summary) with a clear error
    tmp = temp_path(dst)
    try:
        _copy_into(src, tmp, extra, metadata, keep)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, dst)
    return dst


def _copy_into(src: Path, tmp: Path, extra: list[tuple[str, str, int, bytes]],
               metadata: dict[str, dict[str, str]] | None, keep: Callable[[str, int], bool] | None) -> None:
    replaced = {topic for topic, _, _, _ in extra}
    written: Counter[str] = Counter()
    with open(src, "rb") as f_in, open(tmp, "wb") as f_out:
        reader = make_reader(f_in)
        w = Writer(f_out, chunk_size=DEFAULT_CHUNK_BYTES, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="rnrnav")
        pending = dict(metadata or {})
        recording = None
        for rec in reader.iter_metadata():  # a replaced record keeps its place (the header stays first)
            data = pending.pop(rec.name, None) or dict(rec.metadata)
            if rec.name == topics.RECORDING_METADATA_NAME:
                recording = data  # written last, with the counts of what the copy holds
            else:
                w.add_metadata(rec.name, data)
        for name, data in pending.items():
            w.add_metadata(name, data)
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if channel.topic in replaced or (keep is not None and not keep(channel.topic, message.log_time)):
                continue
            if channel.id not in channel_ids:
                if schema.id not in schema_ids:
                    schema_ids[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
                channel_ids[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                             schema_ids[schema.id], dict(channel.metadata))
            w.add_message(channel_ids[channel.id], message.log_time, message.data, message.publish_time, message.sequence)
            written[channel.topic] += 1
        new_schemas: dict[str, int] = {}
        new_channels: dict[str, int] = {}
        for k, (topic, typename, stamp, data) in enumerate(sorted(extra, key=lambda e: e[2])):
            if topic not in new_channels:
                if typename not in new_schemas:
                    new_schemas[typename] = w.register_schema(typename, "ros2msg", codec.schema_text(typename).encode())
                new_channels[topic] = w.register_channel(topic, "cdr", new_schemas[typename])
            w.add_message(new_channels[topic], stamp, data, stamp, k)
            written[topic] += 1
        if recording is not None:
            w.add_metadata(topics.RECORDING_METADATA_NAME, {**recording, "counts": json.dumps(dict(written), sort_keys=True)})
        w.finish()
        f_out.flush()
        os.fsync(f_out.fileno())
