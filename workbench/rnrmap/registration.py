"""F_reg: latent codes binned into the U x V grid with weighted sums (eq. 1, 2, 4); fusion; rotation (eq. 7).

A map is kept as the weighted sum S = sum(beta c) and the mask N = sum(beta) per cell, so fusing frames
is an addition and M = S / N is the mask-weighted average of every frame's codes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from workbench.rnrmap.config import GridConfig


@dataclass(frozen=True)
class MapFrame:
    """Where the grid lies in the world: cell (u, v) spans x in origin_x + s*[u, u+1), y likewise."""

    origin_x: float
    origin_y: float
    grid: GridConfig

    @classmethod
    def centred_on(cls, x: float, y: float, grid: GridConfig) -> "MapFrame":
        s = grid.cell_m
        return cls(math.floor(x / s - grid.size_u / 2) * s, math.floor(y / s - grid.size_v / 2) * s, grid)

    def cell_coords(self, xy: torch.Tensor) -> torch.Tensor:
        """Continuous cell coordinates (..., 2) = ((x - ox) / s, (y - oy) / s); cell u spans [u, u+1)."""
        origin = torch.tensor([self.origin_x, self.origin_y], dtype=xy.dtype, device=xy.device)
        return (xy - origin) / self.grid.cell_m


def register(latents: torch.Tensor, beta: torch.Tensor, points: torch.Tensor, valid: torch.Tensor,
             frame: MapFrame) -> tuple[torch.Tensor, torch.Tensor]:
    """Local maps of a batch of frames: latents (B, D, h, w), beta/valid (B, h, w), points (B, h, w, 3)
    -> weighted sums S (B, D, U, V) and masks N (B, U, V). Vectorised with index_add (no loops)."""
    B, D = latents.shape[:2]
    U, V = frame.grid.size_u, frame.grid.size_v
    uv = torch.floor(frame.cell_coords(points[..., :2])).long()  # (B, h, w, 2), eq. 1
    inside = valid & (uv[..., 0] >= 0) & (uv[..., 0] < U) & (uv[..., 1] >= 0) & (uv[..., 1] < V)
    flat = (torch.arange(B, device=uv.device)[:, None, None] * (U * V) + uv[..., 0] * V + uv[..., 1])[inside]
    w = beta[inside]
    codes = latents.permute(0, 2, 3, 1)[inside]  # (P, D)
    S = torch.zeros(B * U * V, D, dtype=latents.dtype, device=latents.device).index_add_(0, flat, codes * w[:, None])
    N = torch.zeros(B * U * V, dtype=latents.dtype, device=latents.device).index_add_(0, flat, w)
    return S.view(B, U, V, D).permute(0, 3, 1, 2), N.view(B, U, V)


def fuse(S: torch.Tensor, N: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Global map of local maps (B, D, U, V), (B, U, V) -> (D, U, V), (U, V): the sums add up."""
    return S.sum(dim=0), N.sum(dim=0)


OBSERVED_MIN = 1e-30  # a cell holds codes when its weight is above this: no fixed eps against softmax weights


def observed(N: torch.Tensor) -> torch.Tensor:
    """Cells (..., U, V) that hold codes. Softmax weights (eq. 4) sum to 1 over a frame's pixels, so a cell's
    weight can be 1e-10 and still be a real observation: any positive weight counts (the floor only keeps
    denormals out of the division); bilinear rotation gives exact zeros where nothing was (rotate_map)."""
    return N > OBSERVED_MIN


def normalized(S: torch.Tensor, N: torch.Tensor) -> torch.Tensor:
    """M = S / N where the cell is observed, 0 elsewhere; S (..., D, U, V), N (..., U, V)."""
    keep = observed(N)
    return S / torch.where(keep, N, torch.ones_like(N)).unsqueeze(-3) * keep.unsqueeze(-3)


TRIG_SNAP = 1e-6  # |cos|, |sin| below this are a quarter turn's zero (an angle within a microradian of one)


def rotate_map(M: torch.Tensor, N: torch.Tensor, angle_rad: float | torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. 7: rotate (M * N) and N about the map centre by bilinear interpolation, then divide, so each
    cell's codes keep their importance. M (B, D, U, V), N (B, U, V) -> rotated M, N (same shapes).
    The angle turns the map counter-clockwise in the (x = u, y = v) plane. Only square grids rotate
    rigidly (grid_sample's normalised coordinates would stretch a U != V grid), so others are refused."""
    if M.shape[-2] != M.shape[-1]:
        raise ValueError(f"rotate_map needs a square grid, got {M.shape[-2]} x {M.shape[-1]} cells")
    B = M.shape[0]
    a = torch.as_tensor(angle_rad, dtype=M.dtype, device=M.device).reshape(-1).expand(B)
    c, s = torch.cos(a), torch.sin(a)
    # a quarter turn's cosine or sine comes out of float rounding as about 4e-8, not 0, which would leak weights
    # of that order into the cells beside observed ones, and any positive weight counts as observed: snapped,
    # a quarter turn samples exactly the cells torch.rot90 moves
    c, s = torch.where(c.abs() < TRIG_SNAP, 0.0, c), torch.where(s.abs() < TRIG_SNAP, 0.0, s)
    # grid_sample's grid holds (x along V, y along U) in [-1, 1]: output cell p samples input R^-1 p.
    theta = torch.zeros(B, 2, 3, dtype=M.dtype, device=M.device)
    theta[:, 0, 0], theta[:, 0, 1] = c, -s
    theta[:, 1, 0], theta[:, 1, 1] = s, c
    grid = F.affine_grid(theta, list(M.shape), align_corners=False)
    both = torch.cat([M * N[:, None], N[:, None]], dim=1)
    out = F.grid_sample(both, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    N_r = out[:, -1]
    return normalized(out[:, :-1], N_r), N_r
