"""The map-conditioned renderer (as in RNR-Map / GSN): rays through the map, an MLP per sample on the
bilinearly looked-up latent and the encoded height, volume rendering of features, a 2-D net to RGB.

Rays are cast at half the standardised resolution; the 2-D network upsamples x2 (pixel shuffle).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from workbench.rnrmap.camera import pixel_rays, positional_encoding, ray_depth, scale_intrinsics_t
from workbench.rnrmap.config import ModelConfig
from workbench.rnrmap.registration import MapFrame, observed


class Decoder(nn.Module):
    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        c_in = config.latent_dim + 2 + 2 * config.height_pe_bands  # latent, in-cell offset, gamma(height)
        w = config.mlp_width
        self.mlp = nn.Sequential(nn.Linear(c_in, w), nn.ReLU(inplace=True), nn.Linear(w, w), nn.ReLU(inplace=True),
                                 nn.Linear(w, 1 + config.feature_dim))
        f = config.feature_dim
        r = config.render_width
        self.to_rgb = nn.Sequential(nn.Conv2d(f + 1, r, 3, padding=1), nn.ReLU(inplace=True),
                                    nn.Conv2d(r, r, 3, padding=1), nn.ReLU(inplace=True),
                                    nn.Conv2d(r, 3 * 4, 3, padding=1), nn.PixelShuffle(2))

    def _field(self, M: torch.Tensor, occ: torch.Tensor, frame: MapFrame, pts: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Density (B, R, S) and features (B, R, S, F) at world points pts (B, R, S, 3)."""
        B, R, S, _ = pts.shape
        cu = frame.cell_coords(pts[..., :2])  # (B, R, S, 2) continuous (u, v)
        U, V = frame.grid.size_u, frame.grid.size_v
        grid = torch.stack([2 * cu[..., 1] / V - 1, 2 * cu[..., 0] / U - 1], dim=-1).view(B, R * S, 1, 2)
        lat = F.grid_sample(M, grid, mode="bilinear", padding_mode="zeros", align_corners=False)  # (B, D, RS, 1)
        mask = F.grid_sample(occ[:, None], grid, mode="bilinear", padding_mode="zeros", align_corners=False)
        lat = lat[..., 0].permute(0, 2, 1).reshape(B, R, S, -1)
        mask = mask[:, 0, :, 0].reshape(B, R, S)
        offset = cu - torch.floor(cu) - 0.5
        height = positional_encoding(pts[..., 2:3].expand(-1, -1, -1, 3), self.config.height_pe_bands)[..., ::3]
        out = self.mlp(torch.cat([lat, offset, height], dim=-1))
        density = F.softplus(out[..., 0] - 1.0) * mask  # no map, no matter
        return density, out[..., 1:]

    @staticmethod
    def _composite(density: torch.Tensor, feats: torch.Tensor, t: torch.Tensor, ray_norm: torch.Tensor
                   ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Volume rendering along t (B, R, S) -> features (B, R, F), depth (B, R), opacity (B, R), weights.
        t is optical depth (rays have z = 1); `ray_norm` (B, R) turns its steps into distance travelled,
        so a corner ray crosses the same density as thickly as the centre ray."""
        delta = torch.diff(t, dim=-1, append=t[..., -1:] + 1e3) * ray_norm[..., None]
        alpha = 1.0 - torch.exp(-density * delta)
        trans = torch.cumprod(torch.cat([torch.ones_like(alpha[..., :1]), 1.0 - alpha + 1e-7], dim=-1), dim=-1)[..., :-1]
        w = alpha * trans
        return (w[..., None] * feats).sum(-2), (w * t).sum(-1), w.sum(-1), w

    def forward(self, M: torch.Tensor, N: torch.Tensor, frame: MapFrame, K: torch.Tensor, T_world_camera: torch.Tensor,
                height: int, width: int, depth_hint_m: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """Render images (B, 3, height, width) in [0, 1] of maps M (B, D, U, V) / N (B, U, V) at poses
        T (B, 4, 4) with standardised K (B, 3, 3). `depth_hint_m` (B, height, width), training only,
        puts half of the samples around the observed depth."""
        c = self.config
        h, w = height // 2, width // 2
        K_half = scale_intrinsics_t(K, 0.5)
        origin, dirs = pixel_rays(K_half, T_world_camera, h, w)
        B = dirs.shape[0]
        dirs = dirs.reshape(B, h * w, 3)
        ray_norm = dirs.norm(dim=-1)
        occ = observed(N).to(M.dtype)
        if depth_hint_m is not None:
            t = self._training_samples(ray_depth(depth_hint_m, h, w).reshape(B, h * w), c.train_samples)
        else:
            t = self._stratified(B, h * w, c.eval_samples, M.device, M.dtype, jitter=False)
        pts = origin[:, None, None, :] + dirs[:, :, None, :] * t[..., None]
        density, feats = self._field(M, occ, frame, pts)
        if depth_hint_m is None and c.eval_fine_samples > 0:
            with torch.no_grad():
                _, _, _, wts = self._composite(density, feats, t, ray_norm)
                t_fine = self._importance(t, wts, c.eval_fine_samples)
            t = torch.sort(torch.cat([t, t_fine], dim=-1), dim=-1).values
            pts = origin[:, None, None, :] + dirs[:, :, None, :] * t[..., None]
            density, feats = self._field(M, occ, frame, pts)
        feat, depth, acc, weights = self._composite(density, feats, t, ray_norm)
        img = torch.cat([feat, acc[..., None]], dim=-1).permute(0, 2, 1).reshape(B, -1, h, w)
        rgb = torch.sigmoid(self.to_rgb(img))
        if rgb.shape[-2:] != (height, width):
            rgb = F.pad(rgb, (0, width - rgb.shape[-1], 0, height - rgb.shape[-2]), mode="replicate")
        return {"rgb": rgb, "depth": depth.view(B, h, w), "opacity": acc.view(B, h, w),
                "weights": weights.view(B, h, w, -1), "t": t.view(B, h, w, -1)}

    def _stratified(self, B: int, R: int, S: int, device, dtype, jitter: bool) -> torch.Tensor:
        c = self.config
        edges = torch.linspace(c.near_m, c.far_m, S + 1, device=device, dtype=dtype)
        u = torch.rand(B, R, S, device=device, dtype=dtype) if jitter else torch.full((B, R, S), 0.5, device=device, dtype=dtype)
        return edges[:-1] + (edges[1:] - edges[:-1]) * u

    def _training_samples(self, depth: torch.Tensor, S: int) -> torch.Tensor:
        """Half stratified over [near, far], half within +-0.3 m of the observed depth (where valid)."""
        c = self.config
        B, R = depth.shape
        coarse = self._stratified(B, R, S - S // 2, depth.device, depth.dtype, jitter=True)
        k = S // 2
        offs = (torch.arange(k, device=depth.device, dtype=depth.dtype) + torch.rand(B, R, k, device=depth.device,
                dtype=depth.dtype)) / k * 0.6 - 0.3
        near = (depth[..., None] + offs).clamp(c.near_m, c.far_m)
        fallback = self._stratified(B, R, k, depth.device, depth.dtype, jitter=True)
        near = torch.where(depth[..., None] > 0, near, fallback)
        return torch.sort(torch.cat([coarse, near], dim=-1), dim=-1).values

    @staticmethod
    def _importance(t: torch.Tensor, w: torch.Tensor, n: int) -> torch.Tensor:
        """n deterministic samples from the coarse weights' piecewise-constant pdf (bins centred on t)."""
        pdf = (w + 1e-5) / (w + 1e-5).sum(-1, keepdim=True)
        cdf = torch.cumsum(pdf, dim=-1)
        u = ((torch.arange(n, device=t.device, dtype=t.dtype) + 0.5) / n).expand(*cdf.shape[:-1], n).contiguous()
        idx = torch.searchsorted(cdf, u).clamp(max=t.shape[-1] - 1)
        below = torch.gather(cdf, -1, idx) - torch.gather(pdf, -1, idx)
        frac = ((u - below) / torch.gather(pdf, -1, idx)).clamp(0.0, 1.0)
        spacing = torch.diff(t, dim=-1, append=t[..., -1:] + (t[..., -1:] - t[..., -2:-1]))
        return torch.gather(t, -1, idx) + (frac - 0.5) * torch.gather(spacing, -1, idx)
