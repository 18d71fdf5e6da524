"""Cross-correlation of the key map's features with every rotated query's features.

`correlate_direct` is the reference (a grouped conv2d over the whole map); `KeySpectrum` caches the key's
FFT (tile by tile) once per map for global search; `correlate_window` is the direct correlation restricted
to a window of candidate cells (tracking). All three give the same scores: score[r, i, j] = sum over channels and
query cells (a, b) of K[c, i + a - h, j + b - h] * Q[r, c, a, b], h = query cells / 2, so index (i, j)
is the camera standing on the corner point (i, j) of the key grid (continuous cell coordinates).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def correlate_direct(key: torch.Tensor, query: torch.Tensor) -> torch.Tensor:
    """key (C, U, V), query (R, C, q, q) -> scores (R, U, V) by conv2d (cross-correlation) with zero padding."""
    h = query.shape[-1] // 2
    out = F.conv2d(key[None], query, padding=h)[0]  # (R, U + 1, V + 1) for even q
    return out[:, : key.shape[1], : key.shape[2]]


TILE = 64  # output cells per FFT tile side (overlap-save): the query's FFT is then (TILE + q)^2, not the map's


class KeySpectrum:
    """The key features' spectra, cached once per map, for correlating every rotated query over the whole map.

    Overlap-save: the map is cut into tiles of TILE x TILE placements, each tile's key patch (the tile and the
    query's reach around it) transformed at (TILE + q)^2, where the circular correlation of its first TILE
    outputs equals the linear one. So a query is transformed at (TILE + q)^2 however large the map, and the
    products are summed channel by channel (one tile-sized buffer, not an R x C stack of spectra): on a
    128-cell map 2-2.5x faster than one transform at (U + q)^2 (benchmarks/bench_localize.py)."""

    def __init__(self, key: torch.Tensor, query_cells: int, tile: int = TILE) -> None:
        C, U, V = key.shape
        q, h = query_cells, query_cells // 2
        self.shape, self.q = (U, V), q
        self.T = (min(tile, U), min(tile, V))
        self.n = (-(-U // self.T[0]), -(-V // self.T[1]))
        self.P = (self.T[0] + q, self.T[1] + q)
        # key index -h .. n * T + q - h - 1 covers every tile's patch; zeros (unobserved) beyond the map
        padded = F.pad(key, (h, self.n[1] * self.T[1] + q - h - V, h, self.n[0] * self.T[0] + q - h - U))
        patches = padded.unfold(1, self.P[0], self.T[0]).unfold(2, self.P[1], self.T[1])  # (C, nu, nv, Pu, Pv)
        patches = patches.permute(1, 2, 0, 3, 4).reshape(-1, C, *self.P)
        self.spectrum = torch.fft.rfft2(patches)  # (tiles, C, Pu, Pv // 2 + 1)

    def correlate(self, query: torch.Tensor) -> torch.Tensor:
        """query (R, C, q, q) -> scores (R, U, V), as correlate_direct."""
        R, C = query.shape[:2]
        Qc = torch.fft.rfft2(query, s=self.P).conj()  # (R, C, Pu, Pv // 2 + 1)
        acc = self.spectrum[:, None, 0] * Qc[None, :, 0]
        for c in range(1, C):  # c[n] = sum_m K[n + m] Q[m], summed over channels as we go
            acc = acc + self.spectrum[:, None, c] * Qc[None, :, c]
        corr = torch.fft.irfft2(acc, s=self.P)[..., : self.T[0], : self.T[1]]  # (tiles, R, Tu, Tv), no wrap-around
        (nu, nv), (Tu, Tv) = self.n, self.T
        corr = corr.reshape(nu, nv, R, Tu, Tv).permute(2, 0, 3, 1, 4).reshape(R, nu * Tu, nv * Tv)
        return corr[:, : self.shape[0], : self.shape[1]]


def correlate_window(key: torch.Tensor, query: torch.Tensor, u0: int, v0: int, size_u: int, size_v: int) -> torch.Tensor:
    """Scores (R, size_u, size_v) for corner points i in [u0, u0 + size_u), j in [v0, v0 + size_v): only the
    key cells those placements touch are read, so the cost follows the window, not the map."""
    C, U, V = key.shape
    q = query.shape[-1]
    h = q // 2
    lo_u, lo_v = u0 - h, v0 - h
    hi_u, hi_v = u0 + size_u - 1 - h + q, v0 + size_v - 1 - h + q  # exclusive
    au, bu, av, bv = max(lo_u, 0), min(hi_u, U), max(lo_v, 0), min(hi_v, V)  # the reach inside the key
    if bu <= au or bv <= av:  # a window wholly off the map (a cloud that drifted off it) touches no key cell
        return query.new_zeros(query.shape[0], size_u, size_v)
    patch = F.pad(key[:, au:bu, av:bv], (av - lo_v, hi_v - bv, au - lo_u, hi_u - bu))
    return F.conv2d(patch[None], query)[0]
