"""The correlation localizer at run time: F_k and the key spectrum computed once per map, then per frame a
query map, its rotations, F_q, and the heatmap, globally (FFT) or in a window around the particle cloud."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from workbench.localization.correlation import KeySpectrum, correlate_window
from workbench.localization.heatmap import Heatmap
from workbench.localization.network import LocalizerNet, map_input
from workbench.localization.precision import dtype_name, query_dtype
from workbench.localization.query import FrameCodes, binned_query, frame_codes, headings, query_map, rotated_queries
from workbench.rnrmap.mapfile import RNRMap
from workbench.rnrmap.model import RNRMapModel
from workbench.rnrmap.registration import observed

TURNS = 4  # the networks averaged over quarter turns of their inputs (network.turn_averaged; 1: as trained)
F_E_MARGIN = 2  # F_E's two 3 x 3 layers see two cells beyond a window: computed, then cut off
UNSEEN_DILATION_CELLS = 4  # a camera stands within 1 m of something the map has seen (its floor, at least)
UNSEEN_PENALTY = 20.0  # logits of placements farther than that from any mapped cell are lowered by this


class CorrelationLocalizer:
    def __init__(self, encoder: RNRMapModel | None, net: LocalizerNet, rnrmap: RNRMap, angles: int | None = None,
                 turns: int = TURNS, channels_last: bool = True, query_precision: str = "auto") -> None:
        # copies with their weights channels-last: the CPU's convolutions run faster on them (the tracking step
        # 1.2-1.4x, benchmarks/bench_localize.py), the query's networks (F_enc on the frame, F_q) in bfloat16
        # where that is faster (precision.py); the caller's networks (training's, the map's) stay as they were
        self.net = net
        self.query_encoder = encoder.encoder if encoder is not None else None  # None: heatmaps of given queries only
        self.query_dtype = query_dtype(query_precision)
        self.query_precision = dtype_name(self.query_dtype)  # as metrics.json names it
        if channels_last or self.query_dtype != torch.float32:
            self.net = copy.deepcopy(net).requires_grad_(False)
            if channels_last:
                self.net.to(memory_format=torch.channels_last)
            self.net.f_q.to(self.query_dtype)
            if encoder is not None:
                self.query_encoder = copy.deepcopy(encoder.encoder).requires_grad_(False).to(self.query_dtype)
                if channels_last:
                    self.query_encoder.to(memory_format=torch.channels_last)
        self._query_layout = torch.channels_last if channels_last else torch.contiguous_format
        self.map = rnrmap
        self.frame = rnrmap.frame
        self.R = angles or net.config.angles
        self.angles = headings(self.R)
        self.q = net.config.query_cells
        if turns not in (1, 4):
            raise ValueError(f"the networks are averaged over 1 or 4 quarter turns, not {turns}")
        self.turns = turns
        with torch.no_grad():
            self.key = self.net.key_features(rnrmap.M, rnrmap.N, turns)
            self.spectrum = KeySpectrum(self.key, self.q)
            seen = observed(rnrmap.N).float()[None, None]
            k = 2 * UNSEEN_DILATION_CELLS + 1
            near = F.max_pool2d(seen, k, stride=1, padding=UNSEEN_DILATION_CELLS)[0, 0] > 0
            self.penalty = torch.where(near, 0.0, -UNSEEN_PENALTY)  # (U, V), as the original masks unmapped cells

    @torch.no_grad()
    def encode(self, rgb: torch.Tensor, depth: torch.Tensor, K: torch.Tensor, T_world_camera: np.ndarray
               ) -> tuple[torch.Tensor, torch.Tensor]:
        """The query map of one standardised frame (only its height, roll and pitch are taken from T)."""
        return query_map(self.query_encoder, rgb, depth, K, T_world_camera, self.q)

    def codes(self, rgb: torch.Tensor, depth: torch.Tensor, K: torch.Tensor, T_world_camera: np.ndarray) -> FrameCodes:
        """One frame's codes before binning, kept by the filter's query history (query_history.py)."""
        return frame_codes(self.query_encoder, rgb, depth, K, T_world_camera)

    def combine(self, codes: list[FrameCodes], placed: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """The query map of several frames' codes, each at its planar pose in the first one's egocentric
        grid (QueryHistory.frames)."""
        return binned_query(codes, placed, self.query_encoder.config.grid.cell_m, self.q)

    @torch.no_grad()
    def global_heatmap(self, query: tuple[torch.Tensor, torch.Tensor]) -> Heatmap:
        """All R headings over the whole map, correlated through the cached key spectrum."""
        logits = self.net.logits(self.spectrum.correlate(self._query_features(query, np.arange(self.R))), self.turns)
        logits = logits + self.penalty
        return Heatmap(logits, 0, 0, 0, self.R, self.frame)

    @torch.no_grad()
    def window_heatmap(self, query: tuple[torch.Tensor, torch.Tensor], lo_xy: np.ndarray, hi_xy: np.ndarray,
                       centre_yaw: float, half_width_yaw: float) -> Heatmap:
        """Heatmap over the cells covering [lo_xy, hi_xy] and the headings within half_width_yaw of centre_yaw."""
        s = self.frame.grid.cell_m
        U, V = self.frame.grid.size_u, self.frame.grid.size_v
        u0 = int(math.floor((lo_xy[0] - self.frame.origin_x) / s)) - 1
        v0 = int(math.floor((lo_xy[1] - self.frame.origin_y) / s)) - 1
        u1 = int(math.ceil((hi_xy[0] - self.frame.origin_x) / s)) + 2
        v1 = int(math.ceil((hi_xy[1] - self.frame.origin_y) / s)) + 2
        u0, v0 = min(max(u0, 0), U - 1), min(max(v0, 0), V - 1)  # a cloud that drifted off the map: its edge
        u1, v1 = min(max(u1, u0 + 1), U), min(max(v1, v0 + 1), V)
        step = 2 * math.pi / self.R
        n_bins = min(self.R, 2 * int(math.ceil(half_width_yaw / step)) + 3)
        r0 = int(math.floor(centre_yaw / step)) - n_bins // 2
        if n_bins == self.R:
            r0 = 0
        bins = (r0 + np.arange(n_bins)) % self.R
        qf = self._query_features(query, bins)
        m = F_E_MARGIN
        scores = correlate_window(self.key, qf, u0 - m, v0 - m, u1 - u0 + 2 * m, v1 - v0 + 2 * m)
        logits = self.net.logits(scores, self.turns)[:, m:-m, m:-m] + self.penalty[u0:u1, v0:v1]
        return Heatmap(logits, u0, v0, r0 % self.R, self.R, self.frame)

    def _query_features(self, query: tuple[torch.Tensor, torch.Tensor], bins: np.ndarray) -> torch.Tensor:
        """F_q of the query turned to the heading bins (A,) -> (A, C, q, q). Averaged over quarter turns: heading
        r + k R / 4 is heading r's query turned k quarter turns, so each bin's features are the mean of those
        headings' features turned back, and bin b + j R / 4's are bin b's turned j quarter turns: F_q runs on
        the quarter turns of the bins' residues mod R / 4 only (at most R queries, however wide the window)."""
        if self.turns == 1 or self.R % 4:
            return self.net.query_features(*rotated_queries(*query, self.angles[torch.from_numpy(bins)]), self.turns)
        quarter = self.R // 4
        bases, where = np.unique(bins % quarter, return_inverse=True)
        # eq. 7 on the residues only: a grid turned k quarter turns more is the same grid's rot90 (about the
        # query's centre point, as rotate_map turns it), a quarter of grid_sample's cost
        M_b, N_b = rotated_queries(*query, self.angles[torch.from_numpy(bases)])
        x_b, seen_b = map_input(M_b, N_b).to(self.query_dtype), observed(N_b)
        n = len(bases)  # F_q's input, the four turns written straight into the layout of its weights (no concatenation)
        x = torch.empty((4 * n,) + x_b.shape[1:], dtype=x_b.dtype, device=x_b.device, memory_format=self._query_layout)
        seen = seen_b.new_empty((4 * n,) + seen_b.shape[1:])
        for k in range(4):
            x[k * n:(k + 1) * n] = torch.rot90(x_b, k, dims=(-2, -1))
            seen[k * n:(k + 1) * n] = torch.rot90(seen_b, k, dims=(-2, -1))
        qf = self.net.query_features_of(x, seen)
        averaged = sum(torch.rot90(q, -k, dims=(-2, -1)) for k, q in enumerate(qf.chunk(4))) / 4
        if len(bins) == len(bases) and np.array_equal(bins, bases):  # bins within one quarter, in order
            return averaged
        turn = bins // quarter
        out = averaged.new_empty((len(bins),) + averaged.shape[1:])
        for j in np.unique(turn):
            out[turn == j] = torch.rot90(averaged[where[turn == j]], int(j), dims=(-2, -1))
        return out

    def window_cells(self, lo_xy: np.ndarray, hi_xy: np.ndarray) -> int:
        s = self.frame.grid.cell_m
        return int((math.ceil((hi_xy[0] - lo_xy[0]) / s) + 3) * (math.ceil((hi_xy[1] - lo_xy[1]) / s) + 3))
