"""`rnrnav slice S.mcap --from A --to B --out part.mcap`: a time range of a session as a session of its own.

Times are seconds from the session's first message (what `rnrnav inspect` and Rerun's timeline show).
Every topic is kept: the messages inside the range, plus, for a topic with none inside it, its last
message before the range; the one /tf_static of a recording is stamped again at the slice's start, so
the slice knows its mount and its time range stays FROM-TO.
The header keeps the source kind and says in `rnrnav.slice` (and its description) where the slice
came from.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from recorders.errors import UserInputError
from recorders.session import topics
from recorders.session.reader import SessionReader
from recorders.session.rewrite import copy_with, static_transform_message
from recorders.session.writer import check_session_target

SLICE_METADATA_NAME = "rnrnav.slice"


@dataclass(frozen=True)
class SliceConfig:
    session: Path
    out: Path
    from_s: float = 0.0  # seconds from the session's first message
    to_s: float | None = None  # None: to the end
    overwrite: bool = False


@dataclass
class SliceResult:
    out: Path
    from_s: float
    to_s: float
    counts: dict[str, int]

    def to_dict(self) -> dict[str, Any]:
        return {"out": str(self.out), "from_s": self.from_s, "to_s": self.to_s, "counts": dict(self.counts)}

    def write_metrics(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    def to_text(self) -> str:
        frames = self.counts.get(topics.COLOR, 0)
        return (f"wrote {self.out}: {self.from_s:g}-{self.to_s:g} s, {frames} colour frames, "
                f"{sum(self.counts.values())} messages on {len(self.counts)} topics")


def slice_session(config: SliceConfig) -> SliceResult:
    out = check_session_target(config.out, config.overwrite)
    if out.suffix != ".mcap":
        raise UserInputError(out, "session files must end in .mcap")
    with SessionReader(config.session) as reader:
        stats = reader.summary.statistics
        start, end = int(stats.message_start_time), int(stats.message_end_time)
        info = reader.info
        by_topic = {t: reader.stamps(t) for t in reader.topic_types}
        mount = reader.static_transform()
    duration_s = (end - start) / 1e9
    to_s = duration_s if config.to_s is None else config.to_s
    if config.from_s < 0 or to_s <= config.from_s:
        raise UserInputError(None, f"--from {config.from_s:g} --to {to_s:g}: need 0 <= FROM < TO (seconds from the start)")
    if config.from_s > duration_s:
        raise UserInputError(config.session, f"is {duration_s:.2f} s long; --from {config.from_s:g} s is after its end")
    lo, hi = start + int(round(config.from_s * 1e9)), start + int(round(to_s * 1e9))
    # A topic with nothing inside the range keeps its last message before it (a static transform).
    carried = {t: int(s[s < lo][-1]) for t, s in by_topic.items()
               if len(s) and not ((s >= lo) & (s <= hi)).any() and (s < lo).any()}
    extra = []
    if topics.TF_STATIC in carried and mount is not None:  # restamped at the slice's start: the range stays FROM-TO
        extra.append(static_transform_message(lo, mount))
        del carried[topics.TF_STATIC]

    def keep(topic: str, log_time: int) -> bool:
        return lo <= log_time <= hi or carried.get(topic) == log_time

    sliced = replace(info, description=f"{config.from_s:g}-{to_s:g} s of {Path(config.session).name}"
                     + (f"; was: {info.description}" if info.description else ""))
    meta = {topics.METADATA_NAME: sliced.to_metadata(),
            SLICE_METADATA_NAME: {"session": str(config.session), "from_s": f"{config.from_s:.9f}",
                                  "to_s": f"{to_s:.9f}", "session_start_ns": str(start),
                                  "from_ns": str(lo), "to_ns": str(hi)}}
    copy_with(Path(config.session), out, extra, meta, config.overwrite, keep)
    with SessionReader(out) as reader:
        counts = {t: n for t, n in sorted(reader.topic_counts.items()) if n}
    if not counts.get(topics.COLOR) and topics.COLOR in by_topic:
        out.unlink()
        raise UserInputError(config.session, f"has no colour frames between {config.from_s:g} and {to_s:g} s")
    return SliceResult(out, config.from_s, min(to_s, duration_s), counts)
