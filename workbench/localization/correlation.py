"""Cross-correlation of the key map's features with every rotated query's features.

`correlate_direct` is the reference (a grouped conv2d over the whole map); `KeySpectrum` caches the key's
FFT once per map for global search; `correlate_window` is the direct correlation restricted to a window
of candidate cells (tracking). All three give the same scores: score[r, i, j] = sum over channels and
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


class KeySpectrum:
    """rfft2 of the key features, zero-padded so that circular correlation equals linear correlation."""

    def __init__(self, key: torch.Tensor, query_cells: int) -> None:
        C, U, V = key.shape
        self.shape = (U, V)
        self.q = query_cells
        self.L = (U + query_cells, V + query_cells)
        self.spectrum = torch.fft.rfft2(key, s=self.L)  # (C, Lu, Lv // 2 + 1)

    def correlate(self, query: torch.Tensor) -> torch.Tensor:
        """query (R, C, q, q) -> scores (R, U, V), as correlate_direct."""
        Qf = torch.fft.rfft2(query, s=self.L)
        corr = torch.fft.irfft2((self.spectrum[None] * Qf.conj()).sum(1), s=self.L)  # c[n] = sum_m K[n + m] Q[m]
        h = self.q // 2
        corr = torch.roll(corr, shifts=(h, h), dims=(-2, -1))  # out[i] = c[i - h]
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
