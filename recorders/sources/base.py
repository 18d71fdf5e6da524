"""What every source provides: its session header and a stream of samples in time order."""

from __future__ import annotations

from typing import Iterator, Protocol

from recorders.messages import Sample
from recorders.session.info import SessionInfo


class Source(Protocol):
    """A data set, bag or device. `samples()` yields single samples, or tuples forming one frame
    (camera_info + colour [+ depth]) that a live recorder keeps or drops together."""

    def info(self) -> SessionInfo: ...

    def samples(self) -> Iterator[Sample | tuple[Sample, ...]]: ...
