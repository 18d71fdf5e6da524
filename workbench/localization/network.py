"""The localizer's networks: F_k on the key map, F_q on each rotated query, F_E from correlation to the
heatmap H over U x V x R (position and heading jointly, as the particle filter reads it).

Widths are chosen for two CPU cores (docs/localization.md): the U-Nets go 24 -> 32 -> 48 channels down
and back up with bilinear upsampling, 16 output channels, where the original RNR-Map uses
32 -> 64 -> 128 -> 256 -> 256 -> 256; F_q runs once per heading, so it sets the tracking cost.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from workbench.rnrmap.registration import observed


@dataclass(frozen=True)
class LocalizerConfig:
    latent_dim: int = 32  # D of the encoder the localizer reads
    widths: tuple[int, int, int] = (24, 32, 48)
    feature_dim: int = 16
    angles: int = 36  # R
    query_cells: int = 32

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "LocalizerConfig":
        d = dict(d)
        d["widths"] = tuple(d["widths"])
        return cls(**d)


def _block(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, padding=1), nn.ReLU(inplace=True),
                         nn.Conv2d(c_out, c_out, 3, padding=1), nn.ReLU(inplace=True))


class UNet(nn.Module):
    """Two poolings down, bilinear upsampling with skip connections back up; any even-by-4 input size."""

    def __init__(self, c_in: int, widths: tuple[int, int, int], c_out: int) -> None:
        super().__init__()
        a, b, c = widths
        self.d0, self.d1, self.d2 = _block(c_in, a), _block(a, b), _block(b, c)
        self.u1, self.u0 = _block(c + b, b), _block(b + a, a)
        self.out = nn.Conv2d(a, c_out, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x0 = self.d0(x)
        x1 = self.d1(F.max_pool2d(x0, 2))
        x2 = self.d2(F.max_pool2d(x1, 2))
        y1 = self.u1(torch.cat([F.interpolate(x2, size=x1.shape[-2:], mode="bilinear", align_corners=False), x1], 1))
        y0 = self.u0(torch.cat([F.interpolate(y1, size=x0.shape[-2:], mode="bilinear", align_corners=False), x0], 1))
        return self.out(y0)


def map_input(M: torch.Tensor, N: torch.Tensor) -> torch.Tensor:
    """(B, D, U, V), (B, U, V) -> (B, D + 1, U, V): codes and whether each cell was observed."""
    return torch.cat([M, observed(N).to(M.dtype)[:, None]], dim=1)


F_E_CELLS = 65536  # F_E runs on about this many heatmap cells at a time


def turn_averaged(f: Any, x: torch.Tensor, turns: int) -> torch.Tensor:
    """f (a grid-to-grid network) averaged over `turns` quarter turns of its input (1 or 4), each output turned
    back: with 4, f's output turns with its input, so a map drawn in a frame turned by 90 degrees scores as the
    same map (the trained CNNs are not: docs/localization.md, "Quarter turns")."""
    if turns == 1:
        return f(x)
    turned = [torch.rot90(x, k, dims=(-2, -1)) for k in range(turns)]
    outs = f(torch.cat(turned)).chunk(turns) if x.shape[-1] == x.shape[-2] else [f(t) for t in turned]
    return sum(torch.rot90(y, -k, dims=(-2, -1)) for k, y in enumerate(outs)) / turns


class LocalizerNet(nn.Module):
    def __init__(self, config: LocalizerConfig) -> None:
        super().__init__()
        self.config = config
        c_in = config.latent_dim + 1
        self.f_k = UNet(c_in, config.widths, config.feature_dim)
        self.f_q = UNet(c_in, config.widths, config.feature_dim)
        # F_E: the same small net on every heading's correlation surface (heading-equivariant)
        self.f_e = nn.Sequential(nn.Conv2d(1, 8, 3, padding=1), nn.ReLU(inplace=True), nn.Conv2d(8, 1, 3, padding=1))
        self.scale = nn.Parameter(torch.tensor(1.0 / (config.feature_dim * config.query_cells)))

    def key_features(self, M: torch.Tensor, N: torch.Tensor, turns: int = 1) -> torch.Tensor:
        """F_k: key map (D, U, V), (U, V) -> (C, U, V) (turns: turn_averaged)."""
        return turn_averaged(self.f_k, map_input(M[None], N[None]), turns)[0]

    def query_features(self, M_r: torch.Tensor, N_r: torch.Tensor, turns: int = 1) -> torch.Tensor:
        """F_q on rotated queries (A, D, q, q), (A, q, q) -> (A, C, q, q), zero where the query saw nothing."""
        x = map_input(M_r, N_r).to(self.f_q.out.weight.dtype)  # a bfloat16 copy's (localizer.py) runs in bfloat16,
        # its outputs cast back before they are averaged
        return turn_averaged(lambda t: self.f_q(t).to(M_r.dtype), x, turns) * observed(N_r).to(M_r.dtype)[:, None]

    def query_features_of(self, x: torch.Tensor, seen: torch.Tensor) -> torch.Tensor:
        """F_q on inputs already assembled (map_input, in F_q's dtype) -> float32 features, zero where `seen`
        (A, q, q) is False: what query_features does with turns=1, for the localizer's own layout."""
        return self.f_q(x).float() * seen.float()[:, None]

    def logits(self, scores: torch.Tensor, turns: int = 1) -> torch.Tensor:
        """F_E: correlation scores (A, u, v) -> heatmap logits (A, u, v), a few headings at a time: the same
        numbers, 3x faster on a whole 128-cell map (its 8-channel activations then stay in cache)."""
        def f_e(s: torch.Tensor) -> torch.Tensor:
            return turn_averaged(lambda x: self.f_e(x[:, None] * self.scale)[:, 0], s, turns)

        k = max(1, F_E_CELLS // (turns * scores.shape[-2] * scores.shape[-1]))
        if k >= scores.shape[0]:  # a tracking window: one pass, no copy
            return f_e(scores)
        return torch.cat([f_e(s) for s in scores.split(k)])
