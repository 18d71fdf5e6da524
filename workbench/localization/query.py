"""The query map (section III-B): one RGB-D frame registered egocentrically, the camera at the centre of a
32 x 32-cell grid heading along +x (with query_history.py, the frames just before it beside it, where the
odometry places them), then turned into R discrete headings with eq. 7 before F_q."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from workbench.rnrmap.config import GridConfig
from workbench.rnrmap.encoder import Encoder
from workbench.rnrmap.model import RNRMapModel
from workbench.rnrmap.registration import MapFrame, fuse, normalized, register, rotate_map
from workbench.localization.pose2d import egocentric

QUERY_CELLS = 32  # 8 x 8 m at 0.25 m cells


def query_frame(cell_m: float, cells: int = QUERY_CELLS) -> MapFrame:
    """The egocentric grid: the camera (x = y = 0) sits at its centre point (cell coordinate cells / 2),
    which is also the point eq. 7 rotates about."""
    half = cells / 2 * cell_m
    return MapFrame(-half, -half, GridConfig(cells, cells, cell_m))


@dataclass(frozen=True)
class FrameCodes:
    """F_enc's output for one frame in its own egocentric frame (the camera above the origin heading along
    +x): per-pixel codes, weights and floor-frame points, before they are binned into a grid. Kept so that
    a frame seen a moment ago is binned again where the odometry has moved it, without encoding it again."""

    latents: torch.Tensor  # (1, D, h, w)
    beta: torch.Tensor  # (1, h, w)
    points: torch.Tensor  # (1, h, w, 3)
    valid: torch.Tensor  # (1, h, w)


@torch.no_grad()
def frame_codes(model: RNRMapModel | Encoder, rgb: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
                T_world_camera: np.ndarray) -> FrameCodes:
    """One standardised frame (rgb (1, 3, H, W), depth (1, H, W), K (1, 3, 3)) through the encoder (a model's,
    or an encoder alone: the localizer's copy); only T's height, roll and pitch are used (the gravity alignment)."""
    T = torch.from_numpy(egocentric(np.asarray(T_world_camera, float)))[None].float()
    encoder = model.encoder if isinstance(model, RNRMapModel) else model
    return FrameCodes(*encoder(rgb, depth, K, T))


@torch.no_grad()
def binned_query(codes: list[FrameCodes], placed: np.ndarray, cell_m: float, cells: int = QUERY_CELLS
                 ) -> tuple[torch.Tensor, torch.Tensor]:
    """M_q (D, cells, cells), N_q (cells, cells): the frames' codes, each moved to its planar pose (x, y, yaw)
    in the first one's egocentric grid (query_history.py), binned and fused. A kept frame's codes carry the
    positional encoding of where it was encoded."""
    points = []
    for c, (x, y, yaw) in zip(codes, np.asarray(placed, float)):
        p = c.points
        if x or y or yaw:
            cos, sin = math.cos(yaw), math.sin(yaw)
            p = torch.stack([cos * p[..., 0] - sin * p[..., 1] + x, sin * p[..., 0] + cos * p[..., 1] + y,
                             p[..., 2]], dim=-1)
        points.append(p)
    S, N = fuse(*register(torch.cat([c.latents for c in codes]), torch.cat([c.beta for c in codes]),
                          torch.cat(points), torch.cat([c.valid for c in codes]), query_frame(cell_m, cells)))
    return normalized(S, N), N


def query_map(model: RNRMapModel | Encoder, rgb: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
              T_world_camera: np.ndarray, cells: int = QUERY_CELLS) -> tuple[torch.Tensor, torch.Tensor]:
    """M_q (D, cells, cells), N_q (cells, cells) of one standardised frame at the grid's centre heading along +x."""
    return binned_query([frame_codes(model, rgb, depth, K, T_world_camera)], np.zeros((1, 3)),
                        model.config.grid.cell_m, cells)


def headings(R: int) -> torch.Tensor:
    """The R discrete headings 2 pi r / R (radians); bin r of the heatmap is heading r * 2 pi / R."""
    return torch.arange(R, dtype=torch.float32) * (2 * math.pi / R)


def rotated_queries(M_q: torch.Tensor, N_q: torch.Tensor, angles: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. 7 for every angle at once: (D, c, c), (c, c), (A,) -> (A, D, c, c), (A, c, c). The map turned by
    heading a is what the camera sees when its optical axis points along a in the world."""
    A = angles.shape[0]
    return rotate_map(M_q[None].expand(A, -1, -1, -1), N_q[None].expand(A, -1, -1), angles)
