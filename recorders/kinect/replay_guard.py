"""What a fakenect replay can still deliver, and the recording-time stamp of what it did deliver.

fakenect replays a dump in real time, and when its index ends libfreenect_sync's thread frees its
buffers: asking for a frame then crashes the process, even while waiting for one that would have
come. So a frame is asked for only when the dump's timing says it arrives well before the end.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from recorders.errors import UserInputError
from recorders.kinect.fakenect_dump import DumpIndex
from recorders.kinect.fetcher import END, FETCH, SKIP

END_MARGIN_S = 0.15  # stop asking this long before fakenect reaches the end of its index


@dataclass(frozen=True)
class ReplayNote:
    position: int  # in DumpIndex.entries
    stamp_ns: int  # the recording host's time of the frame


class ReplayGuard:
    """`decide` and `on_fetched` for a FrameFetcher over fakenect (both run in the fetcher's thread);
    positions only move forward. The first colour frame ties the replay's wall clock to the dump's
    recording clock."""

    def __init__(self, index: DumpIndex, end_margin_s: float = END_MARGIN_S) -> None:
        self.index = index
        self.end_margin_ns = int(end_margin_s * 1e9)
        self._cursor = {"r": -1, "d": -1}
        self._wall_minus_record: int | None = None  # replay wall clock = recording clock + this

    def decide(self, kind: str, now_ns: int | None = None) -> str:
        now = time.time_ns() if now_ns is None else now_ns
        if self._wall_minus_record is None:  # nothing fetched yet: the first colour frame
            return FETCH if kind == "r" else SKIP
        deadline = self.index.entries[-1].time_ns + self._wall_minus_record - self.end_margin_ns
        ends = {}
        for k in "rd":
            nxt = self.index.next_position(k, self._cursor[k])
            ends[k] = (nxt is None or now > deadline
                       or self.index.entries[nxt].time_ns + self._wall_minus_record > deadline)
        if all(ends.values()):
            return END
        return SKIP if ends[kind] else FETCH

    def on_fetched(self, kind: str, device_ts: int) -> ReplayNote:
        now = time.time_ns()
        pos = self.index.find(kind, device_ts, self._cursor[kind])
        if pos is None:
            raise UserInputError(self.index.folder, f"fakenect replayed a {kind}-frame with timestamp {device_ts} "
                                                    "that INDEX.txt does not list after the previous one")
        self._cursor[kind] = pos
        if self._wall_minus_record is None:
            self._wall_minus_record = now - self.index.entries[pos].time_ns
        return ReplayNote(pos, self.index.entries[pos].time_ns)
