"""Image metrics as NeRF evaluations compute them: PSNR, SSIM and AlexNet-LPIPS on [0, 1] RGB.

PSNR and SSIM follow mip-NeRF's `compute_ssim` (equivalently skimage's `structural_similarity` with
`gaussian_weights=True, use_sample_covariance=False, data_range=1`), so our numbers are comparable
with the papers'. LPIPS is the lpips package's v0.1 AlexNet metric rebuilt in plain torch, because
torchvision is not available here; it only runs when both weight files are already on the machine
(nothing is ever downloaded), otherwise it reports why it is missing and the score is null.
"""

from __future__ import annotations

import importlib.util
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

SSIM_WINDOW = 11
SSIM_SIGMA = 1.5
SSIM_K1 = 0.01
SSIM_K2 = 0.03

ALEXNET_FILE = "alexnet-owt-7be5be79.pth"  # torchvision's ImageNet AlexNet, as torch.hub caches it
LPIPS_LIN_FILE = "alex.pth"  # lpips/weights/v0.1/alex.pth
# torchvision `alexnet().features` indices of the five convolutions and their weight shapes.
ALEXNET_CONVS: dict[int, tuple[int, int, int]] = {  # index -> (out, in, kernel)
    0: (64, 3, 11),
    3: (192, 64, 5),
    6: (384, 192, 3),
    8: (256, 384, 3),
    10: (256, 256, 3),
}
LPIPS_CHANNELS = (64, 192, 384, 256, 256)  # relu1..relu5; lin{k}.model.1.weight is (1, C_k, 1, 1)
LPIPS_SHIFT = (-0.030, -0.088, -0.188)
LPIPS_SCALE = (0.458, 0.448, 0.450)
LPIPS_MIN_SIZE = 31  # smaller inputs vanish before relu5 (conv s4, two 3x3/2 max-pools)


def as_float_image(image: np.ndarray | torch.Tensor) -> np.ndarray:
    """(H, W, 3) uint8 or float in [0, 1] -> float64 (H, W, 3); uint8 is divided by 255."""
    if isinstance(image, torch.Tensor):
        image = image.detach().cpu().numpy()
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got shape {image.shape}")
    if image.dtype == np.uint8:
        return image.astype(np.float64) / 255.0
    return image.astype(np.float64)


def _pair(pred: np.ndarray | torch.Tensor, gt: np.ndarray | torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    p, g = as_float_image(pred), as_float_image(gt)
    if p.shape != g.shape:
        raise ValueError(f"prediction {p.shape} and ground truth {g.shape} differ in shape")
    return p, g


def psnr(pred: np.ndarray | torch.Tensor, gt: np.ndarray | torch.Tensor) -> float:
    """PSNR in dB for data range 1, MSE over all pixels and channels; identical images give inf."""
    p, g = _pair(pred, gt)
    mse = float(np.mean((p - g) ** 2))
    return float("inf") if mse == 0.0 else -10.0 * math.log10(mse)


def gaussian_window(size: int = SSIM_WINDOW, sigma: float = SSIM_SIGMA) -> np.ndarray:
    """(size,) normalised 1-D Gaussian taps centred on the middle tap (mip-NeRF / skimage)."""
    x = np.arange(size, dtype=np.float64) - (size - 1) / 2.0
    w = np.exp(-0.5 * (x / sigma) ** 2)
    return w / w.sum()


def _ssim_from_moments(mu_x, mu_y, ex2, ey2, exy, xp):  # noqa: ANN001 - numpy or torch arrays alike
    """SSIM map from Gaussian-weighted moments E[x], E[y], E[x^2], E[y^2], E[xy]; `xp` is numpy or torch."""
    mu_xx, mu_yy, mu_xy = mu_x * mu_x, mu_y * mu_y, mu_x * mu_y
    var_x = (ex2 - mu_xx).clip(min=0.0)
    var_y = (ey2 - mu_yy).clip(min=0.0)
    cov = exy - mu_xy
    # Same clipping as mip-NeRF: |cov| <= sqrt(var_x var_y) (Cauchy-Schwarz, lost only to rounding).
    cov = xp.sign(cov) * xp.minimum(xp.sqrt(var_x * var_y), xp.abs(cov))
    c1, c2 = SSIM_K1**2, SSIM_K2**2  # data range 1
    return ((2 * mu_xy + c1) * (2 * cov + c2)) / ((mu_xx + mu_yy + c1) * (var_x + var_y + c2))


def _check_ssim_size(h: int, w: int) -> None:
    if min(h, w) < SSIM_WINDOW:
        raise ValueError(f"SSIM needs images at least {SSIM_WINDOW} px on each side, got {h}x{w}")


def _blur_valid(z: np.ndarray, taps: np.ndarray) -> np.ndarray:
    """(H, W, C) -> (H-10, W-10, C): separable Gaussian, 'valid' region, as 11 shifted sums per axis
    (no torch here: tiny torch CPU ops pay an OpenMP start-up cost that dwarfs this work)."""
    n = len(taps)
    h, w = z.shape[0] - n + 1, z.shape[1] - n + 1
    rows = sum(taps[k] * z[k : k + h] for k in range(n))
    return sum(taps[k] * rows[:, k : k + w] for k in range(n))


def ssim(pred: np.ndarray | torch.Tensor, gt: np.ndarray | torch.Tensor) -> float:
    """SSIM of two (H, W, 3) images in [0, 1] (uint8 accepted): the one SSIM of the workbench."""
    x, y = _pair(pred, gt)
    _check_ssim_size(x.shape[0], x.shape[1])
    taps = gaussian_window()
    blur = lambda z: _blur_valid(z, taps)  # noqa: E731
    return float(_ssim_from_moments(blur(x), blur(y), blur(x * x), blur(y * y), blur(x * y), np).mean())


class _AlexFeatures(nn.Module):
    """torchvision's `alexnet().features` up to relu5, returning relu1..relu5.

    Attribute names mirror the torchvision indices (`features.0` ... `features.10`), so its state dict
    loads directly from `alexnet-owt-7be5be79.pth` after dropping the classifier keys."""

    def __init__(self) -> None:
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv2d(3, 64, 11, stride=4, padding=2), nn.ReLU(inplace=True), nn.MaxPool2d(3, 2),
            nn.Conv2d(64, 192, 5, padding=2), nn.ReLU(inplace=True), nn.MaxPool2d(3, 2),
            nn.Conv2d(192, 384, 3, padding=1), nn.ReLU(inplace=True),
            nn.Conv2d(384, 256, 3, padding=1), nn.ReLU(inplace=True),
            nn.Conv2d(256, 256, 3, padding=1), nn.ReLU(inplace=True),
        )  # fmt: skip

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        """(B, 3, H, W) -> five maps (B, C_k, H_k, W_k), taken after each ReLU as lpips' slices do."""
        taps = {1, 4, 7, 9, 11}
        out = []
        for i, layer in enumerate(self.features):
            x = layer(x)
            if i in taps:
                out.append(x)
        return out


def default_search_dirs() -> list[Path]:
    """Where torch.hub caches checkpoints ($TORCH_HOME/hub/checkpoints) and ~/.cache/torch/hub/checkpoints."""
    dirs = [Path(torch.hub.get_dir()) / "checkpoints"]
    if os.environ.get("TORCH_HOME"):
        dirs.append(Path(os.environ["TORCH_HOME"]) / "hub" / "checkpoints")
    dirs.append(Path.home() / ".cache" / "torch" / "hub" / "checkpoints")
    return list(dict.fromkeys(dirs))


def lpips_package_weights_dir() -> Path | None:
    """lpips' bundled weights/v0.1 folder when the package is installed; located, never imported
    (importing lpips would import torchvision)."""
    try:
        spec = importlib.util.find_spec("lpips")
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin:
        return None
    return Path(spec.origin).parent / "weights" / "v0.1"


def _find(name: str, dirs: Sequence[Path]) -> Path | None:
    for d in dirs:
        if (d / name).is_file():
            return d / name
    return None


def _load_state(path: Path) -> dict[str, torch.Tensor]:
    state = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(state, dict):
        raise ValueError(f"{path} does not hold a state dict")
    return state


def _check_shapes(state: dict[str, torch.Tensor], expected: dict[str, tuple[int, ...]], path: Path) -> None:
    for key, shape in expected.items():
        if key not in state:
            raise ValueError(f"{path} lacks key {key!r}")
        if tuple(state[key].shape) != shape:
            raise ValueError(f"{path}: {key} has shape {tuple(state[key].shape)}, expected {shape}")


def _expected_alex() -> dict[str, tuple[int, ...]]:
    """Keys and shapes Lpips needs from torchvision's AlexNet state dict."""
    out: dict[str, tuple[int, ...]] = {}
    for idx, (c_out, c_in, k) in ALEXNET_CONVS.items():
        out[f"features.{idx}.weight"] = (c_out, c_in, k, k)
        out[f"features.{idx}.bias"] = (c_out,)
    return out


def _expected_lin() -> dict[str, tuple[int, ...]]:
    """Keys and shapes Lpips needs from lpips' v0.1 alex.pth (Dropout is model.0, the conv model.1)."""
    return {f"lin{k}.model.1.weight": (1, c, 1, 1) for k, c in enumerate(LPIPS_CHANNELS)}


class Lpips:
    """LPIPS v0.1 with AlexNet (lpips.LPIPS(net='alex')): scaled input -> relu1..relu5 -> unit-normalise
    channels -> squared difference -> learned 1x1 weights -> spatial mean -> sum over layers.

    Weight files and the keys they must hold (as torchvision and lpips save them):
      - `alexnet-owt-7be5be79.pth`: `features.{0,3,6,8,10}.weight` (64,3,11,11) (192,64,5,5)
        (384,192,3,3) (256,384,3,3) (256,256,3,3) and `.bias` (C_out,); `classifier.*` is ignored.
      - `alex.pth`: `lin{0..4}.model.1.weight`, (1, C_k, 1, 1) for C = 64, 192, 384, 256, 256.
    Build it with `load`; the constructor takes already-checked state dicts.
    """

    def __init__(self, alex: dict[str, torch.Tensor], lin: dict[str, torch.Tensor]) -> None:
        self.net = _AlexFeatures()
        self.net.load_state_dict({k: alex[k].float() for k in _expected_alex()})
        self.net.requires_grad_(False).eval()
        self.lins = [lin[k].float().clone() for k in _expected_lin()]  # (1, C_k, 1, 1) each
        self.shift = torch.tensor(LPIPS_SHIFT).view(1, 3, 1, 1)
        self.scale = torch.tensor(LPIPS_SCALE).view(1, 3, 1, 1)
        self.device = torch.device("cpu")

    @classmethod
    def load(cls, search_dirs: Sequence[str | Path] | None = None) -> tuple["Lpips | None", str]:
        """(metric, where its weights came from) or (None, what is missing). Looks in `search_dirs`
        first, then the torch hub cache, and for `alex.pth` also the installed lpips package."""
        dirs = [Path(d) for d in (search_dirs or [])] + default_search_dirs()
        lin_dirs = list(dirs)
        pkg = lpips_package_weights_dir()
        if pkg is not None:
            lin_dirs.append(pkg)
        alex_path, lin_path = _find(ALEXNET_FILE, dirs), _find(LPIPS_LIN_FILE, lin_dirs)
        missing = []
        if alex_path is None:
            where = ", ".join(str(d) for d in dirs)
            missing.append(f"ImageNet AlexNet weights {ALEXNET_FILE} (looked in {where})")
        if lin_path is None:
            where = ", ".join(str(d) for d in lin_dirs)
            missing.append(f"LPIPS v0.1 linear weights {LPIPS_LIN_FILE} (looked in {where})")
        if missing:
            return None, "LPIPS not computed: missing " + "; ".join(missing)
        assert alex_path is not None and lin_path is not None
        try:
            alex, lin = _load_state(alex_path), _load_state(lin_path)
            _check_shapes(alex, _expected_alex(), alex_path)
            _check_shapes(lin, _expected_lin(), lin_path)
        except (ValueError, RuntimeError, OSError, EOFError) as exc:  # a corrupt or foreign file
            return None, f"LPIPS not computed: unusable weights: {exc}"
        return cls(alex, lin), f"LPIPS (AlexNet, v0.1) from {alex_path} and {lin_path}"

    def to(self, device: str | torch.device) -> "Lpips":
        """Moves the network (and where inputs are sent) to `device`."""
        self.device = torch.device(device)
        self.net.to(self.device)
        self.lins = [w.to(self.device) for w in self.lins]
        self.shift, self.scale = self.shift.to(self.device), self.scale.to(self.device)
        return self

    @torch.no_grad()
    def batch(self, pred: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
        """Per-image LPIPS (B,) of (B, 3, H, W) images in [0, 1] (lpips' normalize=True)."""
        if pred.shape != gt.shape or pred.ndim != 4 or pred.shape[1] != 3:
            raise ValueError(f"expected two (B, 3, H, W) tensors of one shape, got {tuple(pred.shape)}, {tuple(gt.shape)}")
        if min(pred.shape[2:]) < LPIPS_MIN_SIZE:
            raise ValueError(f"LPIPS (AlexNet) needs images at least {LPIPS_MIN_SIZE} px on each side")
        scaled = [((2 * t.to(self.device, torch.float32) - 1) - self.shift) / self.scale for t in (pred, gt)]
        total = torch.zeros(pred.shape[0], device=self.device)
        for f0, f1, w in zip(self.net(scaled[0]), self.net(scaled[1]), self.lins):
            n0 = f0 / (f0.pow(2).sum(dim=1, keepdim=True).sqrt() + 1e-10)
            n1 = f1 / (f1.pow(2).sum(dim=1, keepdim=True).sqrt() + 1e-10)
            total += ((n0 - n1) ** 2 * w).sum(dim=1).mean(dim=(1, 2))
        return total

    def __call__(self, pred: np.ndarray | torch.Tensor, gt: np.ndarray | torch.Tensor) -> float:
        """LPIPS of two (H, W, 3) images in [0, 1] (uint8 accepted); lower is more similar."""
        p, g = _pair(pred, gt)
        to_bchw = lambda a: torch.from_numpy(np.ascontiguousarray(a.transpose(2, 0, 1))).float()[None]  # noqa: E731
        return float(self.batch(to_bchw(p), to_bchw(g))[0])


@dataclass
class ImageMetrics:
    """Per-image PSNR / SSIM / LPIPS over an evaluation split; `summary()` averages over images
    (mean of per-image PSNR, as NeRF papers report it). LPIPS stays None with a reason when the
    metric could not be loaded."""

    lpips: Lpips | None = None
    lpips_reason: str | None = None
    psnrs: list[float] = field(default_factory=list)
    ssims: list[float] = field(default_factory=list)
    lpipss: list[float] = field(default_factory=list)

    @classmethod
    def create(cls, search_dirs: Sequence[str | Path] | None = None) -> "ImageMetrics":
        """An accumulator with LPIPS when its weights are on the machine."""
        model, reason = Lpips.load(search_dirs)
        return cls(lpips=model, lpips_reason=None if model is not None else reason)

    def add(self, pred: np.ndarray | torch.Tensor, gt: np.ndarray | torch.Tensor) -> dict[str, float | None]:
        """Scores one (H, W, 3) render against its ground truth and keeps them."""
        scores: dict[str, float | None] = {"psnr": psnr(pred, gt), "ssim": ssim(pred, gt), "lpips": None}
        self.psnrs.append(scores["psnr"])  # type: ignore[arg-type]
        self.ssims.append(scores["ssim"])  # type: ignore[arg-type]
        if self.lpips is not None:
            scores["lpips"] = self.lpips(pred, gt)
            self.lpipss.append(scores["lpips"])
        return scores

    def __len__(self) -> int:
        return len(self.psnrs)

    def summary(self) -> dict[str, float | int | str | None]:
        """Means and sample standard deviations (0 for a single image; None for none)."""

        def mean_std(values: list[float]) -> tuple[float | None, float | None]:
            if not values:
                return None, None
            a = np.asarray(values, dtype=np.float64)
            if np.isinf(a).any():  # an identical render: inf PSNR, whose spread is undefined
                return float(a.mean()), float("nan")
            return float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else 0.0

        psnr_m, psnr_s = mean_std(self.psnrs)
        ssim_m, ssim_s = mean_std(self.ssims)
        lp_m, lp_s = mean_std(self.lpipss) if self.lpips is not None else (None, None)
        return {
            "psnr": psnr_m, "ssim": ssim_m, "lpips": lp_m,
            "psnr_std": psnr_s, "ssim_std": ssim_s, "lpips_std": lp_s,
            "n": len(self.psnrs),
            "lpips_reason": None if self.lpips is not None else (self.lpips_reason or "LPIPS not loaded"),
        }  # fmt: skip
