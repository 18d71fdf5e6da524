"""Trajectory: time-stamped rigid poses, with sampling at other timestamps (interpolated)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from recorders import geometry


@dataclass(frozen=True)
class Trajectory:
    """`stamps_ns` (N,) int64 increasing, `poses` (N, 4, 4) float64."""

    stamps_ns: np.ndarray
    poses: np.ndarray

    def __post_init__(self) -> None:
        if self.stamps_ns.shape[0] != self.poses.shape[0]:
            raise ValueError("stamps and poses differ in length")

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])

    @classmethod
    def from_lists(cls, stamps_ns: list[int], poses: list[np.ndarray]) -> "Trajectory":
        if not stamps_ns:
            return cls(np.zeros(0, dtype=np.int64), np.zeros((0, 4, 4)))
        s = np.asarray(stamps_ns, dtype=np.int64)
        p = np.asarray(poses, dtype=np.float64)
        order = np.argsort(s, kind="stable")
        return cls(s[order], p[order])

    @property
    def positions(self) -> np.ndarray:
        return self.poses[:, :3, 3]

    def path_length_m(self) -> float:
        if len(self) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())

    def sample(self, stamps_ns: np.ndarray, tolerance_ns: int) -> tuple[np.ndarray, np.ndarray]:
        """Poses at `stamps_ns` (M,): interpolated between the two neighbouring samples when one of
        them lies within `tolerance_ns`, the nearest sample at either end. Returns (M, 4, 4) and a
        (M,) bool mask of stamps that had a sample within tolerance."""
        stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
        out = np.tile(np.eye(4), (len(stamps_ns), 1, 1))
        if len(self) == 0:
            return out, np.zeros(len(stamps_ns), dtype=bool)
        hi = np.searchsorted(self.stamps_ns, stamps_ns, side="left").clip(0, len(self) - 1)
        lo = (hi - 1).clip(0, len(self) - 1)
        d_lo = np.abs(stamps_ns - self.stamps_ns[lo])
        d_hi = np.abs(self.stamps_ns[hi] - stamps_ns)
        valid = np.minimum(d_lo, d_hi) <= tolerance_ns
        bracketed = (self.stamps_ns[lo] <= stamps_ns) & (stamps_ns <= self.stamps_ns[hi]) & (hi != lo)
        span = (self.stamps_ns[hi] - self.stamps_ns[lo]).astype(np.float64)
        alpha = np.where(bracketed & (span > 0), (stamps_ns - self.stamps_ns[lo]) / np.where(span > 0, span, 1), 0.0)
        nearest = np.where(d_lo <= d_hi, lo, hi)
        near = valid & ~bracketed
        out[near] = self.poses[nearest[near]]
        between = valid & bracketed
        if between.any():
            out[between] = interpolate_many(self.poses[lo[between]], self.poses[hi[between]], alpha[between])
        return out, valid


def interpolate_many(T0: np.ndarray, T1: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """(N, 4, 4) poses part `alpha` (N,) of the way from T0 to T1: linear in translation, slerp in rotation."""
    alpha = np.asarray(alpha, dtype=np.float64)
    out = np.tile(np.eye(4), (len(alpha), 1, 1))
    out[:, :3, :3] = geometry.slerp(T0[:, :3, :3], T1[:, :3, :3], alpha)
    out[:, :3, 3] = T0[:, :3, 3] + alpha[:, None] * (T1[:, :3, 3] - T0[:, :3, 3])
    return out

