"""Per-map refinement: the codes of a built map fitted to the frames that built it, by rendering them
with the decoder frozen, as generalisable radiance fields are fine-tuned per scene (MVSNeRF, IBRNet).

The encoder's map is what the paper builds in real time from a single pass; refinement spends seconds
to minutes per map for fidelity where the encoder alone falls short (real scenes unlike its training
data). Only observed cells change: what the map never saw stays empty. Reported apart from the encoder's
map everywhere (`build-map --refine`, eval-render's "refined" rows), never in its place.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch

from recorders.progress import progress
from workbench.rnrmap.model import RNRMapModel
from workbench.rnrmap.registration import MapFrame, observed
from workbench.rnrmap.training import render_loss


@dataclass(frozen=True)
class RefineConfig:
    steps: int = 300
    crops: int = 4  # target crops per step
    crop: int = 64  # crop side in standardised pixels (rays at half that, as in training)
    lr: float = 0.02  # Adam on the codes (0.05 fits worse on teddy: 15.2 against 15.9 dB Full PSNR at 400 steps)
    depth_weight: float = 0.3  # the shipped checkpoints' last training phase
    free_space_weight: float = 1.0
    seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class RefineResult:
    M: torch.Tensor  # (D, U, V) refined codes
    first_psnr: float  # mean crop PSNR over the first tenth of the steps
    last_psnr: float  # ... over the last tenth
    wall_s: float
    psnr_curve: list[float]  # mean crop PSNR of each tenth of the steps


    def to_dict(self, config: RefineConfig) -> dict[str, Any]:
        return {**config.to_dict(), "first_psnr": round(self.first_psnr, 3), "last_psnr": round(self.last_psnr, 3),
                "wall_s": round(self.wall_s, 2), "psnr_curve": [round(p, 3) for p in self.psnr_curve]}


def _crops(frames: list[tuple], rng: np.random.Generator, n: int, side: int) -> dict[str, torch.Tensor]:
    """n random crops (one random frame each) as target tensors, K shifted to the crop."""
    idx = rng.integers(len(frames), size=n)
    rgbs, depths, Ks, Ts = [], [], [], []
    for i in idx:
        rgb, depth, K, T = frames[int(i)]
        H, W = depth.shape
        c = min(side, H, W) // 2 * 2
        y0 = int(rng.integers(0, H - c + 1)) // 2 * 2
        x0 = int(rng.integers(0, W - c + 1)) // 2 * 2
        Kc = np.array(K, np.float32).copy()
        Kc[0, 2] -= x0
        Kc[1, 2] -= y0
        rgbs.append(torch.from_numpy(np.ascontiguousarray(rgb[y0:y0 + c, x0:x0 + c].transpose(2, 0, 1))).float() / 255.0)
        depths.append(torch.from_numpy(np.ascontiguousarray(depth[y0:y0 + c, x0:x0 + c])))
        Ks.append(torch.from_numpy(Kc))
        Ts.append(torch.from_numpy(np.asarray(T, np.float32)))
    return {"rgb": torch.stack(rgbs), "depth": torch.stack(depths), "K": torch.stack(Ks), "T": torch.stack(Ts)}


def refine_map(model: RNRMapModel, M: torch.Tensor, N: torch.Tensor, frame: MapFrame, frames: list[tuple],
               config: RefineConfig = RefineConfig(), show_progress: bool = False) -> RefineResult:
    """Adam on the codes M (D, U, V) of the observed cells of N (U, V), minimising training's render loss
    on random crops of `frames` (standardised, gravity-aligned (rgb, depth, K, T)); the model is untouched."""
    if config.steps < 1:
        raise ValueError("refinement needs at least one step")
    t0 = time.perf_counter()
    rng = np.random.default_rng(config.seed)
    torch.manual_seed(config.seed)
    decoder = model.decoder
    was_training = decoder.training
    decoder.eval()
    params = list(decoder.parameters())
    grads = [p.requires_grad for p in params]
    for p in params:
        p.requires_grad_(False)
    keep = observed(N).to(M.dtype)[None]
    codes = M.detach().clone().requires_grad_(True)
    opt = torch.optim.Adam([codes], lr=config.lr)
    psnrs: list[float] = []
    try:
        with torch.enable_grad():
            for _ in progress(range(config.steps), config.steps, "refine", show_progress):
                b = _crops(frames, rng, config.crops, config.crop)
                h, w = b["rgb"].shape[-2:]
                Mb = (codes * keep)[None].expand(len(b["K"]), -1, -1, -1)
                Nb = N[None].expand(len(b["K"]), -1, -1)
                out = decoder(Mb, Nb, frame, b["K"], b["T"], h, w, depth_hint_m=b["depth"])
                loss, stats = render_loss(out, b["rgb"], b["depth"], model.config, config.depth_weight,
                                          config.free_space_weight)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                psnrs.append(stats["psnr"])
    finally:
        for p, g in zip(params, grads):
            p.requires_grad_(g)
        decoder.train(was_training)
    tenths = [float(np.mean(part)) for part in np.array_split(np.array(psnrs), min(10, len(psnrs)))]
    return RefineResult((codes * keep).detach(), tenths[0], tenths[-1], time.perf_counter() - t0, tenths)
