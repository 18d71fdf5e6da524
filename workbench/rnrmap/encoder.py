"""The encoder: RGB-D (+ gamma(q)) -> latent codes C_t (D per pixel, half resolution) and weights beta."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from workbench.rnrmap.camera import backproject, positional_encoding, scale_intrinsics_t
from workbench.rnrmap.config import ModelConfig

DEPTH_SCALE_M = 5.0  # depth enters the network divided by this


class Encoder(nn.Module):
    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        c_in = 4 + (6 * config.pe_bands if config.positional_encoding else 0)
        w = config.encoder_width
        # The first layer already works at half resolution: the latents live there, and on two
        # CPU cores a full-resolution layer would cost as much as the rest of the model.
        self.net = nn.Sequential(
            nn.Conv2d(c_in, w, 3, stride=2, padding=1), nn.ReLU(inplace=True),
            nn.Conv2d(w, w, 3, padding=1), nn.ReLU(inplace=True),
            nn.Conv2d(w, w, 3, padding=1), nn.ReLU(inplace=True),
            nn.Conv2d(w, config.latent_dim + 1, 1),
        )

    def inputs(self, rgb: torch.Tensor, depth_m: torch.Tensor, K: torch.Tensor, T_world_camera: torch.Tensor
               ) -> torch.Tensor:
        """The network's input (B, 4 [+ 6 L], H, W) in the dtype of its weights, written plane by plane:
        gamma(q) on whole planes, not concatenated from 3-wide pieces: the whole call 1.25-1.36x faster here."""
        B, H, W = depth_m.shape
        L = self.config.pe_bands if self.config.positional_encoding else 0
        x = rgb.new_empty(B, 4 + 6 * L, H, W, dtype=torch.promote_types(rgb.dtype, depth_m.dtype))
        x[:, :3] = rgb
        x[:, 3] = depth_m / DEPTH_SCALE_M
        if L:
            q = backproject(depth_m, K, T_world_camera).permute(0, 3, 1, 2)  # (B, 3, H, W)
            positional_encoding(q, L, out=x[:, 4:], dim=1)
            x[:, 4:] *= (depth_m > 0)[:, None]
        return x.to(self.net[0].weight.dtype)

    def forward(self, rgb: torch.Tensor, depth_m: torch.Tensor, K: torch.Tensor, T_world_camera: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """rgb (B, 3, H, W) in [0, 1], depth (B, H, W) m, K (B, 3, 3), T (B, 4, 4) ->
        latents (B, D, h, w) unit-norm, weights beta (B, h, w) (sum 1 over valid pixels, or 1 each
        without weighting), world points (B, h, w, 3) and valid mask (B, h, w), at half resolution."""
        out = self.net(self.inputs(rgb, depth_m, K, T_world_camera))
        # a bfloat16 copy's (the localizer's queries, precision.py) back to the inputs' float format
        out = out.to(torch.promote_types(rgb.dtype, depth_m.dtype))
        latents = F.normalize(out[:, :-1], dim=1)
        logits = out[:, -1]
        h, w = latents.shape[-2:]
        depth_half = depth_m[:, : 2 * h : 2, : 2 * w : 2]  # the pixel each stride-2 output is centred on
        K_half = scale_intrinsics_t(K, 0.5)
        K_half[:, 0, 2] = K[:, 0, 2] / 2.0  # stride-2 sampling keeps pixel 0 at pixel 0
        K_half[:, 1, 2] = K[:, 1, 2] / 2.0
        points = backproject(depth_half, K_half, T_world_camera)
        valid = depth_half > 0
        if self.config.weighted:
            logits = logits.masked_fill(~valid, float("-inf"))
            beta = torch.softmax(logits.flatten(1), dim=1).view_as(logits)
            beta = torch.nan_to_num(beta, nan=0.0)  # an image with no valid depth has no weight at all
        else:
            beta = valid.to(latents.dtype)
        return latents, beta, points, valid
