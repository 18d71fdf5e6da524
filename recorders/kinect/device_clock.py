"""Host time of a Kinect frame from its device timestamp.

libfreenect_sync hands out the latest frame when asked, so the time a call returns can be late by
up to a frame (the frame waited in the wrapper's buffer while we fetched the other stream), plus
USB and scheduling delays, all of them positive. The device timestamps are exact but on the
camera's clock; this fits host = offset + rate * ts through the least-delayed frames (delays are
one-sided, so those lie nearest the true clock) and maps every frame through it.
"""

from __future__ import annotations

import numpy as np

WRAP = 1 << 32


class DeviceClock:
    """Feed (device_ts, receipt host ns) of every frame of every stream; `stamp_ns(ts)` maps a timestamp."""

    def __init__(self, min_observations: int = 60, min_span_s: float = 1.0, refit_every: int = 30,
                 max_points: int = 20_000, offset_window: int = 256) -> None:
        self.min_observations = min_observations
        self.min_span_ns = int(min_span_s * 1e9)
        self.refit_every = refit_every
        self.max_points = max_points
        self.offset_window = offset_window
        self._last_raw: int | None = None
        self._last_unwrapped = 0
        self._first_host: int | None = None
        self._x0 = 0
        self._xs: list[float] = []  # device ticks since the first frame
        self._ys: list[float] = []  # host ns since the first frame
        self._stride = 1  # keep every n-th point once max_points is reached
        self._seen = 0
        self._fit: tuple[float, float] | None = None  # rate (ns per tick), offset (ns)
        self._fit_at = 0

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
        unwrapped = self.unwrap(ts)
        if self._first_host is None:
            self._first_host, self._x0 = host_ns, unwrapped
        self._seen += 1
        if self._seen % self._stride == 0:
            self._xs.append(float(unwrapped - self._x0))
            self._ys.append(float(host_ns - self._first_host))
            if len(self._xs) > self.max_points:  # thin out the history, keep the recent window whole
                keep = len(self._xs) - self.offset_window
                self._xs = self._xs[:keep:2] + self._xs[keep:]
                self._ys = self._ys[:keep:2] + self._ys[keep:]
                self._stride *= 2
        return unwrapped

    @staticmethod
    def _line(x: np.ndarray, y: np.ndarray) -> tuple[float, float] | None:
        xm, ym = x.mean(), y.mean()
        var = float(((x - xm) ** 2).sum())
        if var <= 0:
            return None
        rate = float(((x - xm) * (y - ym)).sum()) / var
        return (rate, ym - rate * xm) if rate > 0 else None

    @classmethod
    def _lower_line(cls, x: np.ndarray, y: np.ndarray, bins: int = 8) -> tuple[float, float] | None:
        """A line through the least-delayed frame of each of `bins` stretches of time: delays are
        one-sided, so these lie nearest the true clock, and their spread over the whole recording
        pins the rate down (a fit to all receipts would carry their delays' noise)."""
        first = cls._line(x, y)
        if first is None:
            return None
        resid = y - (first[1] + first[0] * x)
        edges = np.linspace(x.min(), x.max(), bins + 1)
        which = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
        picks = [np.flatnonzero(which == b) for b in range(bins)]
        lows = np.array([p[np.argmin(resid[p])] for p in picks if len(p)])
        return cls._line(x[lows], y[lows]) if len(lows) >= 2 else None

    def _current_fit(self) -> tuple[float, float] | None:
        if self._fit is not None and self._seen - self._fit_at < self.refit_every:
            return self._fit
        if len(self._xs) < 2:
            return None
        x, y = np.array(self._xs), np.array(self._ys)
        line = self._lower_line(x, y) or self._line(x, y)
        if line is None:
            return None
        rate = line[0]
        recent = slice(-self.offset_window, None)
        offset = float(np.min(y[recent] - rate * x[recent]))  # the least-delayed recent frame
        self._fit, self._fit_at = (rate, offset), self._seen
        return self._fit

    @property
    def ready(self) -> bool:
        """Enough frames over enough time for a trustworthy fit (until then, hold the frames back)."""
        return (len(self._xs) >= self.min_observations and bool(self._ys)
                and self._ys[-1] >= self.min_span_ns and self._current_fit() is not None)

    @property
    def usable(self) -> bool:
        """False when the device timestamps carry no time (constant or running backwards)."""
        return self._current_fit() is not None

    def stamp_ns(self, unwrapped_ts: int) -> int:
        """Host time (ns) of a frame, from its unwrapped device timestamp."""
        fit = self._current_fit()
        if fit is None or self._first_host is None:
            raise ValueError("the device clock has no usable fit yet")
        rate, offset = fit
        return self._first_host + int(round(offset + rate * (unwrapped_ts - self._x0)))
