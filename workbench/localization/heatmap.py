"""A heatmap H over (heading bin, u, v), whole-map or a window of it, and reading it at continuous poses."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from workbench.rnrmap.registration import MapFrame


@dataclass
class Heatmap:
    """logits (A, su, sv) for heading bins r0 .. r0 + A - 1 (mod R) and corner points u0.., v0..; index (i, j)
    is the camera at world (origin_x + (u0 + i) s, origin_y + (v0 + j) s) (see correlation.py)."""

    logits: torch.Tensor
    u0: int
    v0: int
    r0: int
    R: int
    frame: MapFrame

    @property
    def full_headings(self) -> bool:
        return self.logits.shape[0] == self.R

    def raw_score(self) -> float:
        """The best logit: how well the best placement matches, which the softmax would hide."""
        return float(self.logits.max())

    def log_probs(self) -> np.ndarray:
        flat = self.logits.reshape(-1)
        return (flat - torch.logsumexp(flat, 0)).reshape(self.logits.shape).numpy()

    def best(self) -> np.ndarray:
        """(x, y, yaw) of the argmax."""
        A, su, sv = self.logits.shape
        k = int(self.logits.reshape(-1).argmax())
        a, rest = divmod(k, su * sv)
        i, j = divmod(rest, sv)
        return self.pose_of(np.array([i]), np.array([j]), np.array([a]))[0]

    def pose_of(self, i: np.ndarray, j: np.ndarray, a: np.ndarray) -> np.ndarray:
        s = self.frame.grid.cell_m
        return np.stack([self.frame.origin_x + (self.u0 + i) * s, self.frame.origin_y + (self.v0 + j) * s,
                         ((self.r0 + a) % self.R) * (2 * math.pi / self.R)], axis=-1).astype(np.float64)

    def distinct_best(self, k: int, separation_m: float, pool: int = 5000) -> np.ndarray:
        """Up to k poses (k, 3), best first: the argmax, then each next-best entry at least `separation_m`
        from every pose already taken (a place's other headings and neighbour cells are one hypothesis)."""
        flat = self.logits.reshape(-1).numpy()
        pool = min(pool, flat.size)
        idx = np.argpartition(-flat, pool - 1)[:pool]
        idx = idx[np.argsort(-flat[idx], kind="stable")]
        A, su, sv = self.logits.shape
        a, rest = np.divmod(idx, su * sv)
        i, j = np.divmod(rest, sv)
        poses = self.pose_of(i, j, a)
        kept: list[int] = []
        for n in range(len(poses)):
            if all(math.hypot(*(poses[n, :2] - poses[m, :2])) >= separation_m for m in kept):
                kept.append(n)
                if len(kept) == k:
                    break
        return poses[kept]

    def sample(self, n: int, rng: np.random.Generator, top: int = 2000) -> np.ndarray:
        """n poses drawn from softmax(H) over its `top` best entries, jittered within their cell and bin."""
        lp = self.log_probs().reshape(-1)
        top = min(top, lp.size)
        idx = np.argpartition(-lp, top - 1)[:top]
        p = np.exp(lp[idx] - lp[idx].max())
        pick = idx[rng.choice(top, n, p=p / p.sum())]
        A, su, sv = self.logits.shape
        a, rest = np.divmod(pick, su * sv)
        i, j = np.divmod(rest, sv)
        poses = self.pose_of(i + rng.uniform(-0.5, 0.5, n), j + rng.uniform(-0.5, 0.5, n), a)
        poses[:, 2] += rng.uniform(-0.5, 0.5, n) * (2 * math.pi / self.R)
        return poses

    def log_prob_at(self, poses: np.ndarray, floor: float = -30.0) -> np.ndarray:
        """log softmax(H) at continuous poses (P, 3), trilinear in (u, v, heading); outside the window `floor`
        below the window's lowest value."""
        lp = self.log_probs()
        A, su, sv = lp.shape
        s = self.frame.grid.cell_m
        fu = (poses[:, 0] - self.frame.origin_x) / s - self.u0
        fv = (poses[:, 1] - self.frame.origin_y) / s - self.v0
        fr = (np.mod(poses[:, 2], 2 * math.pi) / (2 * math.pi / self.R) - self.r0) % self.R
        low = float(lp.min()) + floor
        out = np.zeros(len(poses))
        iu, iv, ir = np.floor(fu).astype(int), np.floor(fv).astype(int), np.floor(fr).astype(int)
        tu, tv, tr = fu - iu, fv - iv, fr - ir
        for du in (0, 1):
            for dv in (0, 1):
                for dr in (0, 1):
                    w = (tu if du else 1 - tu) * (tv if dv else 1 - tv) * (tr if dr else 1 - tr)
                    uu, vv = iu + du, iv + dv
                    rr = (ir + dr) % self.R if self.full_headings else ir + dr
                    ok = (uu >= 0) & (uu < su) & (vv >= 0) & (vv < sv) & (rr >= 0) & (rr < A)
                    val = np.full(len(poses), low)
                    val[ok] = lp[rr[ok], uu[ok], vv[ok]]
                    out += w * val
        return out

    def logits_at(self, poses: np.ndarray) -> np.ndarray:
        """The raw logits at continuous poses, interpolated as log_prob_at (so two windows compare)."""
        return self.log_prob_at(poses) + float(torch.logsumexp(self.logits.reshape(-1), 0))

    def image(self) -> np.ndarray:
        """(V, U) float: the best heading's probability per cell (for viewing; rows run along y)."""
        return np.exp(self.log_probs()).max(0).T.astype(np.float32)
