"""Host time of a Kinect frame from its device timestamp.

libfreenect_sync hands out the latest frame when asked, so the time a call returns can be up to a
frame late (the frame waited in the wrapper's buffer while we fetched the other stream). The
device timestamps are exact but on the camera's clock; this fits host = offset + rate * ts
(least squares for the rate, lower envelope of the residuals for the offset: the least-delayed
frames) and maps every frame through it.
"""

from __future__ import annotations

from collections import deque

import numpy as np

WRAP = 1 << 32


class DeviceClock:
    """Feed (device_ts, receipt host ns) of every frame of every stream; `stamp_ns(ts)` maps a timestamp."""

    def __init__(self, min_observations: int = 30, min_span_s: float = 0.5, window: int = 256) -> None:
        self.min_observations = min_observations
        self.min_span_ns = int(min_span_s * 1e9)
        self._last_raw: int | None = None
        self._last_unwrapped = 0
        self._n = 0
        self._sx = self._sy = self._sxx = self._sxy = 0.0
        self._recent: deque[tuple[float, float]] = deque(maxlen=window)
        self._first_host: int | None = None
        self._x0 = 0.0
        self._last_host = 0

    def unwrap(self, ts: int) -> int:
        """The 32-bit timestamp on a monotone 64-bit axis (wraps forward or back by less than half a cycle)."""
        if self._last_raw is None:
            self._last_raw, self._last_unwrapped = ts, ts
            return ts
        diff = (ts - self._last_raw) % WRAP
        if diff >= WRAP // 2:
            diff -= WRAP
        self._last_raw = ts
        self._last_unwrapped += diff
        return self._last_unwrapped

    def observe(self, ts: int, host_ns: int) -> int:
        """Record one frame's device timestamp and the host time its call returned; returns the unwrapped ts."""
        x = float(self.unwrap(ts))
        if self._first_host is None:
            self._first_host, self._x0 = host_ns, x
        y = float(host_ns - self._first_host)
        x -= self._x0
        self._n += 1
        self._sx += x
        self._sy += y
        self._sxx += x * x
        self._sxy += x * y
        self._recent.append((x, y))
        self._last_host = host_ns
        return int(x + self._x0)

    def _rate(self) -> float | None:
        var = self._sxx - self._sx * self._sx / self._n if self._n else 0.0
        if self._n < 2 or var <= 0:
            return None
        rate = (self._sxy - self._sx * self._sy / self._n) / var
        return rate if rate > 0 else None

    @property
    def ready(self) -> bool:
        """Enough frames over enough time for a trustworthy fit (until then, hold the frames back)."""
        return (self._n >= self.min_observations and self._first_host is not None
                and self._last_host - self._first_host >= self.min_span_ns and self._rate() is not None)

    @property
    def usable(self) -> bool:
        """False when the device timestamps carry no time (constant or running backwards)."""
        return self._rate() is not None

    def stamp_ns(self, unwrapped_ts: int) -> int:
        """Host time (ns) of a frame, from its unwrapped device timestamp."""
        rate = self._rate()
        if rate is None or self._first_host is None:
            raise ValueError("the device clock has no usable fit yet")
        recent = np.array(self._recent)
        offset = float(np.min(recent[:, 1] - rate * recent[:, 0]))
        return self._first_host + int(round(offset + rate * (unwrapped_ts - self._x0)))
