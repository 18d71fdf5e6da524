"""RNRMapModel: encoder + registration + decoder, the one object training, mapping and rendering use."""

from __future__ import annotations

import torch
from torch import nn

from workbench.rnrmap.config import ModelConfig
from workbench.rnrmap.decoder import Decoder
from workbench.rnrmap.encoder import Encoder
from workbench.rnrmap.registration import MapFrame, fuse, normalized, register


class RNRMapModel(nn.Module):
    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        self.encoder = Encoder(config)
        self.decoder = Decoder(config)

    def local_maps(self, rgb: torch.Tensor, depth_m: torch.Tensor, K: torch.Tensor, T_world_camera: torch.Tensor,
                   frame: MapFrame) -> tuple[torch.Tensor, torch.Tensor]:
        """F_reg of each frame: (B, 3, H, W), (B, H, W), (B, 3, 3), (B, 4, 4) -> S (B, D, U, V), N (B, U, V)."""
        latents, beta, points, valid = self.encoder(rgb, depth_m, K, T_world_camera)
        return register(latents, beta, points, valid, frame)

    def render(self, S: torch.Tensor, N: torch.Tensor, frame: MapFrame, K: torch.Tensor, T_world_camera: torch.Tensor,
               height: int, width: int, depth_hint_m: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """Render from global maps S (B, D, U, V), N (B, U, V) (B = 1 is shared by every pose): see Decoder.forward."""
        if S.shape[0] == 1 and K.shape[0] > 1:
            S, N = S.expand(K.shape[0], -1, -1, -1), N.expand(K.shape[0], -1, -1)
        return self.decoder(normalized(S, N), N, frame, K, T_world_camera, height, width, depth_hint_m)

    def forward(self, ctx_rgb: torch.Tensor, ctx_depth: torch.Tensor, ctx_K: torch.Tensor, ctx_T: torch.Tensor,
                tgt_K: torch.Tensor, tgt_T: torch.Tensor, height: int, width: int, frame: MapFrame,
                tgt_depth: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """The autoencoder pass of training: a global map from the context frames, rendered at the targets.
        (Going through forward() is what lets DistributedDataParallel synchronise the gradients.)"""
        S, N = fuse(*self.local_maps(ctx_rgb, ctx_depth, ctx_K, ctx_T, frame))
        return self.render(S[None], N[None], frame, tgt_K, tgt_T, height, width, depth_hint_m=tgt_depth)
