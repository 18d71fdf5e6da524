"""Input standardisation (fx = fy = 128) and the pixel geometry shared by encoder and renderer."""

from __future__ import annotations

import cv2
import numpy as np
import torch

from recorders.pinhole import scale_intrinsics
from workbench.rnrmap.config import STANDARD_FOCAL_PX


def standard_size(K: np.ndarray, width: int, height: int, focal_px: float = STANDARD_FOCAL_PX) -> tuple[int, int, np.ndarray]:
    """(width, height, K') of an image resized so that fx = fy = `focal_px` (Kinect 640x480 -> about 156x117)."""
    sx, sy = focal_px / float(K[0, 0]), focal_px / float(K[1, 1])
    w, h = max(8, int(round(width * sx))), max(8, int(round(height * sy)))
    return w, h, scale_intrinsics(K, w / width, h / height)  # the exact scale of the rounded size


def standardize(rgb: np.ndarray, depth_m: np.ndarray, K: np.ndarray,
                focal_px: float = STANDARD_FOCAL_PX) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Resize colour (area) and depth (nearest: never mixes a foreground and a background depth).

    Depth uses INTER_NEAREST_EXACT, which samples the source pixel under each target pixel's centre
    (plain INTER_NEAREST takes the one half a target pixel up-left of where K' says)."""
    h0, w0 = depth_m.shape
    w, h, K2 = standard_size(K, w0, h0, focal_px)
    rgb_s = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
    depth_s = cv2.resize(depth_m.astype(np.float32), (w, h), interpolation=cv2.INTER_NEAREST_EXACT)
    return rgb_s, depth_s, K2


# A 2 x 2 block whose valid depths differ more than this straddles an edge. Relative, because a floor seen
# at a grazing angle changes its depth by about z^2 / (f h) per pixel: far floor is no edge.
BLOCK_DEPTH_SPREAD_REL = 0.05
BLOCK_DEPTH_SPREAD_M = 0.05


def ray_depth(depth_m: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Depth (B, height, width) seen by rays cast at half resolution: a half-resolution ray passes through
    the centre of a 2 x 2 block of full-resolution pixels (2i + 0.5), so its depth is the mean of the block's
    valid depths; blocks with no valid depth, or straddling a depth edge, are 0 (unknown)."""
    B = depth_m.shape[0]
    d = depth_m[:, : 2 * height, : 2 * width].reshape(B, height, 2, width, 2).permute(0, 1, 3, 2, 4).reshape(B, height, width, 4)
    valid = d > 0
    n = valid.sum(-1)
    mean = (d * valid).sum(-1) / n.clamp_min(1)
    hi = torch.where(valid, d, torch.zeros_like(d)).amax(-1)
    lo = torch.where(valid, d, torch.full_like(d, float("inf"))).amin(-1)
    ok = (n > 0) & (hi - lo <= BLOCK_DEPTH_SPREAD_M + BLOCK_DEPTH_SPREAD_REL * mean)
    return torch.where(ok, mean, torch.zeros_like(mean))


def scale_intrinsics_t(K: torch.Tensor, factor: float) -> torch.Tensor:
    """K (..., 3, 3) of the same camera on an image `factor` times the size (pixel centres kept)."""
    K = K.clone()  # same formula as recorders.pinhole.scale_intrinsics, on tensors (batched, differentiable)
    K[..., 0, 0] *= factor
    K[..., 1, 1] *= factor
    K[..., 0, 2] = (K[..., 0, 2] + 0.5) * factor - 0.5
    K[..., 1, 2] = (K[..., 1, 2] + 0.5) * factor - 0.5
    return K


def pixel_rays(K: torch.Tensor, T_world_camera: torch.Tensor, height: int, width: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Ray origins (B, 3) and world directions (B, H, W, 3) with optical z = 1 (so t is depth)."""
    dev, dt = K.device, K.dtype
    v, u = torch.meshgrid(torch.arange(height, device=dev, dtype=dt), torch.arange(width, device=dev, dtype=dt), indexing="ij")
    x = (u[None] - K[:, 0, 2, None, None]) / K[:, 0, 0, None, None]
    y = (v[None] - K[:, 1, 2, None, None]) / K[:, 1, 1, None, None]
    d_cam = torch.stack([x, y, torch.ones_like(x)], dim=-1)  # (B, H, W, 3)
    R = T_world_camera[:, :3, :3]
    d_world = torch.einsum("bij,bhwj->bhwi", R, d_cam)
    return T_world_camera[:, :3, 3], d_world


def backproject(depth_m: torch.Tensor, K: torch.Tensor, T_world_camera: torch.Tensor) -> torch.Tensor:
    """World positions (B, H, W, 3) of every pixel of depth (B, H, W) (invalid pixels land on the camera)."""
    origin, dirs = pixel_rays(K, T_world_camera, depth_m.shape[1], depth_m.shape[2])
    return origin[:, None, None, :] + dirs * depth_m[..., None]


def positional_encoding(q: torch.Tensor, bands: int, out: torch.Tensor | None = None, dim: int = -1) -> torch.Tensor:
    """gamma(q) of eq. 5 along `dim`: 3 -> 6 * bands entries, [sin(2^k q), cos(2^k q)] for k < bands, written into
    `out` when given. With dim=1 on (B, 3, H, W) points, whole planes at a time (the encoder: no 3-wide pieces)."""
    dim = dim % q.dim()
    shape = (1,) * dim + (bands, 1) + (1,) * (q.dim() - dim - 1)
    freqs = 2.0 ** torch.arange(bands, device=q.device, dtype=q.dtype).view(shape)
    x = q.unsqueeze(dim) * freqs  # (..., L, 3, ...)
    if out is None or (torch.is_grad_enabled() and (q.requires_grad or out.requires_grad)):  # sin(out=) has no gradient
        enc = torch.stack([torch.sin(x), torch.cos(x)], dim + 1).flatten(dim, dim + 2)
        return enc if out is None else out.copy_(enc)
    parts = out.unflatten(dim, (bands, 2, 3))
    torch.sin(x, out=parts.select(dim + 1, 0))
    torch.cos(x, out=parts.select(dim + 1, 1))
    return out
