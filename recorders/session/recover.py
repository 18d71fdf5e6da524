"""`rnrnav recover BROKEN --out FIXED`: salvage every message of every complete chunk.

An MCAP writer only writes its summary when it finishes, so a killed recording has none; the
records before the cut are intact and are read here in stream order. A chunk whose bytes fail
their CRC is skipped (its length is known, so the stream stays aligned); the first record that
cannot be read ends the salvage.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from recorders.errors import UserInputError, require_file
from recorders.session import topics
from recorders.session.reader import MCAP_MAGIC
from recorders.session.writer import DEFAULT_CHUNK_BYTES, temp_path


RECOVERED_METADATA_NAME = topics.RECORDING_METADATA_NAME + ".recovered"


def describe_loss(had_footer: bool, chunks_corrupt: int, bytes_discarded: int) -> str:
    """What a salvage lost, in words that cannot read as a contradiction ("cut: 0 bytes discarded")."""
    if had_footer:
        state = "the file was finished (its summary is rebuilt)"
    elif bytes_discarded == 0:
        state = ("the file was cut between two records, so no partial record was discarded; what the recorder "
                 "still held in memory (at most one chunk) never reached the file")
    else:
        state = f"the file was cut inside a record: its last {bytes_discarded} bytes (an incomplete chunk) were discarded"
    damaged = f"; {chunks_corrupt} damaged chunks skipped" if chunks_corrupt else ""
    return state + damaged


@dataclass(frozen=True)
class RecoverConfig:
    broken: Path
    out: Path
    overwrite: bool = False


@dataclass
class RecoverResult:
    path: Path
    had_footer: bool
    chunks_kept: int = 0
    chunks_corrupt: int = 0
    messages_kept: int = 0
    messages_by_topic: dict[str, int] = field(default_factory=dict)
    bytes_discarded: int = 0
    stopped_because: str | None = None
    is_session: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {"path": str(self.path), "had_footer": self.had_footer, "chunks_kept": self.chunks_kept,
                "chunks_corrupt": self.chunks_corrupt, "messages_kept": self.messages_kept,
                "messages_by_topic": dict(self.messages_by_topic), "bytes_discarded": self.bytes_discarded,
                "stopped_because": self.stopped_because, "is_session": self.is_session}

    def write_metrics(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")


class _CountingFile:
    """Wraps the input to know where the last fully read record ended."""

    def __init__(self, f: Any) -> None:
        self._f = f
        self.pos = 0

    def read(self, n: int = -1) -> bytes:
        b = self._f.read(n)
        self.pos += len(b)
        return b


def recover_session(config: RecoverConfig) -> RecoverResult:
    broken = require_file(config.broken, "MCAP file")
    out = Path(config.out)
    if out.resolve() == broken.resolve():
        raise UserInputError(out, "the output must differ from the broken input (which is never modified)")
    if out.exists() and not config.overwrite:
        raise UserInputError(out, "already exists (pass --force to overwrite it)")
    size = broken.stat().st_size
    with open(broken, "rb") as f:
        if f.read(8) != MCAP_MAGIC:
            raise UserInputError(broken, "not an MCAP file (bad magic bytes): nothing to recover")
        f.seek(0)
        counting = _CountingFile(f)
        result = RecoverResult(out, had_footer=False)
        tmp = temp_path(out)
        try:
            with open(tmp, "wb") as dst:
                _salvage_into(dst, counting, size, result, broken)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
    os.replace(tmp, out)
    if result.messages_kept == 0:
        result.stopped_because = result.stopped_because or "no complete chunk"
    return result


def _salvage_into(dst: Any, counting: _CountingFile, size: int, result: RecoverResult, broken: Path) -> None:
    writer = Writer(dst, chunk_size=DEFAULT_CHUNK_BYTES, compression=CompressionType.ZSTD)
    writer.start(profile="ros2", library="rnrnav recover")
    last_good = _copy(StreamReader(counting, emit_chunks=True, validate_crcs=False, record_size_limit=size),
                      writer, result, counting)
    result.bytes_discarded = 0 if result.had_footer else size - last_good
    writer.add_metadata(RECOVERED_METADATA_NAME, {
        "from": str(broken), "chunks_kept": str(result.chunks_kept),
        "chunks_corrupt": str(result.chunks_corrupt), "bytes_discarded": str(result.bytes_discarded),
        "had_footer": str(result.had_footer).lower(), "messages_kept": str(result.messages_kept),
        "stopped_because": result.stopped_because or ""})
    writer.finish()
    dst.flush()
    os.fsync(dst.fileno())


def _copy(reader: StreamReader, writer: Writer, result: RecoverResult, counting: _CountingFile) -> int:
    """Copy every readable record into `writer`; returns the offset where the good data ends."""
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    channels: dict[int, Channel] = {}
    topic_counts: Counter[str] = Counter()
    last_good = 8

    def on_record(rec: Any) -> None:
        if isinstance(rec, Schema) and rec.id not in schema_ids:
            schema_ids[rec.id] = writer.register_schema(rec.name, rec.encoding, rec.data)
        elif isinstance(rec, Channel) and rec.id not in channel_ids:
            channels[rec.id] = rec
            channel_ids[rec.id] = writer.register_channel(rec.topic, rec.message_encoding,
                                                          schema_ids.get(rec.schema_id, 0), dict(rec.metadata))

    it = iter(reader.records)
    while True:
        try:
            rec = next(it)
        except StopIteration:
            break
        except Exception as exc:  # noqa: BLE001 - any unreadable record means the cut is here
            result.stopped_because = f"unreadable record after byte {last_good}: {type(exc).__name__}"
            break
        if isinstance(rec, Chunk):
            try:
                inner = list(breakup_chunk(rec, validate_crc=True))
            except Exception:  # noqa: BLE001 - a damaged chunk is skipped whole
                result.chunks_corrupt += 1
                last_good = counting.pos
                continue
            pending: list[Message] = []
            for r in inner:
                if isinstance(r, Message):
                    pending.append(r)
                else:
                    on_record(r)
            for m in pending:
                if m.channel_id not in channel_ids:
                    continue  # a message whose channel record was lost cannot be decoded
                writer.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
                topic_counts[channels[m.channel_id].topic] += 1
            result.chunks_kept += 1
        elif isinstance(rec, (Schema, Channel)):
            on_record(rec)
        elif isinstance(rec, Message):
            if rec.channel_id in channel_ids:
                writer.add_message(channel_ids[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence)
                topic_counts[channels[rec.channel_id].topic] += 1
        elif isinstance(rec, Metadata):
            writer.add_metadata(rec.name, dict(rec.metadata))
            if rec.name == topics.METADATA_NAME:
                result.is_session = True
        elif isinstance(rec, (DataEnd, Footer)):
            result.had_footer = True  # the data section ended cleanly; the summary is rebuilt
            last_good = counting.pos
            break
        last_good = counting.pos
    result.messages_by_topic = dict(topic_counts)
    result.messages_kept = sum(topic_counts.values())
    return last_good
