"""The #7 renderer as a measurement model: volume-rendered depth of a few rays per candidate pose (Loc-NeRF),
and a differentiable low-resolution render at one pose (RNR-Map's pose refinement).

Colour comes out of RNR-Map's 2-D network, which needs a neighbourhood of rays, so the per-ray probe
compares depth only; the refinement renders a whole small image and compares colour and depth."""

from __future__ import annotations

import numpy as np
import torch

from workbench.rnrmap.camera import scale_intrinsics_t
from workbench.rnrmap.model import RNRMapModel
from workbench.rnrmap.registration import MapFrame, observed


def camera_pose(planar: torch.Tensor, T_ego: torch.Tensor) -> torch.Tensor:
    """Full camera poses (P, 4, 4) from planar poses (P, 3) and the egocentric camera (4, 4) (height, tilt);
    differentiable in `planar`."""
    c, s = torch.cos(planar[:, 2]), torch.sin(planar[:, 2])
    z, o = torch.zeros_like(c), torch.ones_like(c)
    Rz = torch.stack([torch.stack([c, -s, z], -1), torch.stack([s, c, z], -1), torch.stack([z, z, o], -1)], -2)
    T = T_ego.to(planar.dtype).expand(planar.shape[0], 4, 4).clone()
    T[:, :3, :3] = Rz @ T_ego[:3, :3].to(planar.dtype)
    T[:, 0, 3] = planar[:, 0]
    T[:, 1, 3] = planar[:, 1]
    return T


@torch.no_grad()
def ray_depths(model: RNRMapModel, M: torch.Tensor, N: torch.Tensor, frame: MapFrame, T: torch.Tensor,
               dirs_cam: torch.Tensor, samples: int = 16, fine: int = 8) -> torch.Tensor:
    """Rendered depth (P, R) along camera-frame directions dirs_cam (R, 3) (z = 1) from poses T (P, 4, 4)."""
    dec = model.decoder
    P, R = T.shape[0], dirs_cam.shape[0]
    dirs = torch.einsum("pij,rj->pri", T[:, :3, :3], dirs_cam)  # (P, R, 3)
    origin = T[:, :3, 3]
    norm = dirs.norm(dim=-1)
    occ = observed(N)[None].to(M.dtype)
    Mb = M[None]
    t = dec._stratified(1, P * R, samples, M.device, M.dtype, jitter=False).view(P, R, samples)
    pts = origin[:, None, None] + dirs[:, :, None] * t[..., None]
    dens, feats = dec._field(Mb, occ, frame, pts.reshape(1, P * R, samples, 3))
    _, _, _, w = dec._composite(dens, feats, t.reshape(1, P * R, samples), norm.reshape(1, P * R))
    if fine:
        t = torch.sort(torch.cat([t.reshape(1, P * R, -1), dec._importance(t.reshape(1, P * R, -1), w, fine)], -1), -1).values
        pts = origin.repeat_interleave(R, 0)[None, :, None] + dirs.reshape(1, P * R, 1, 3) * t[..., None]
        dens, feats = dec._field(Mb, occ, frame, pts)
        _, _, _, w = dec._composite(dens, feats, t, norm.reshape(1, P * R))
    depth = (w * t.reshape(w.shape)).sum(-1) + (1 - w.sum(-1)) * model.config.far_m  # nothing hit: far
    return depth.view(P, R)


def camera_directions(K: torch.Tensor, pixels: np.ndarray) -> torch.Tensor:
    """Camera-frame directions (R, 3) with z = 1 through pixel centres (R, 2) (u, v) of a standardised image."""
    u = torch.from_numpy(pixels[:, 0]).float()
    v = torch.from_numpy(pixels[:, 1]).float()
    return torch.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], torch.ones_like(u)], -1)


def render_small(model: RNRMapModel, M: torch.Tensor, N: torch.Tensor, frame: MapFrame, T: torch.Tensor,
                 K: torch.Tensor, height: int, width: int, depth_hint: torch.Tensor) -> dict[str, torch.Tensor]:
    """A differentiable render (1, 3, height // 2, width // 2) at half the standardised resolution, samples
    placed around the observed depth (depth_hint (1, height // 2, width // 2))."""
    K_half = scale_intrinsics_t(K, 0.5)
    return model.decoder(M[None], N[None], frame, K_half, T, height // 2, width // 2, depth_hint)  # M is already S / N

