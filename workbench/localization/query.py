"""The query map (section III-B): one RGB-D frame registered egocentrically, the camera at the centre of a
32 x 32-cell grid heading along +x, then turned into R discrete headings with eq. 7 before F_q."""

from __future__ import annotations

import math

import numpy as np
import torch

from workbench.rnrmap.config import GridConfig
from workbench.rnrmap.model import RNRMapModel
from workbench.rnrmap.registration import MapFrame, normalized, rotate_map
from workbench.localization.pose2d import egocentric

QUERY_CELLS = 32  # 8 x 8 m at 0.25 m cells


def query_frame(cell_m: float, cells: int = QUERY_CELLS) -> MapFrame:
    """The egocentric grid: the camera (x = y = 0) sits at its centre point (cell coordinate cells / 2),
    which is also the point eq. 7 rotates about."""
    half = cells / 2 * cell_m
    return MapFrame(-half, -half, GridConfig(cells, cells, cell_m))


@torch.no_grad()
def query_map(model: RNRMapModel, rgb: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
              T_world_camera: np.ndarray, cells: int = QUERY_CELLS) -> tuple[torch.Tensor, torch.Tensor]:
    """M_q (D, cells, cells), N_q (cells, cells) of one standardised frame (rgb (1, 3, H, W), depth (1, H, W),
    K (1, 3, 3)); T_world_camera is the gravity-aligned pose, of which only height, roll and pitch are used."""
    T = torch.from_numpy(egocentric(T_world_camera)).float()[None]
    S, N = model.local_maps(rgb, depth, K, T, query_frame(model.config.grid.cell_m, cells))
    return normalized(S, N)[0], N[0]


def headings(R: int) -> torch.Tensor:
    """The R discrete headings 2 pi r / R (radians); bin r of the heatmap is heading r * 2 pi / R."""
    return torch.arange(R, dtype=torch.float32) * (2 * math.pi / R)


def rotated_queries(M_q: torch.Tensor, N_q: torch.Tensor, angles: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. 7 for every angle at once: (D, c, c), (c, c), (A,) -> (A, D, c, c), (A, c, c). The map turned by
    heading a is what the camera sees when its optical axis points along a in the world."""
    A = angles.shape[0]
    return rotate_map(M_q[None].expand(A, -1, -1, -1), N_q[None].expand(A, -1, -1), angles)
