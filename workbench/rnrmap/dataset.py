"""Training data: sessions -> standardised frames in memory; random windows -> (context, targets) examples."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from recorders.session.reader import FrameConfig, SessionReader
from workbench.rnrmap.camera import standardize
from workbench.rnrmap.gravity import session_alignment


@dataclass
class Scene:
    """One session's frames at fx = fy = 128: rgb (N, 3, H, W) uint8, depth (N, H, W) float32 m,
    K (N, 3, 3), T_world_camera (N, 4, 4), all torch tensors."""

    name: str
    rgb: torch.Tensor
    depth: torch.Tensor
    K: torch.Tensor
    T: torch.Tensor

    def __len__(self) -> int:
        return int(self.rgb.shape[0])


def load_scene(path: str | Path, every: int = 3, pose_source: str = "auto", max_frames: int | None = None,
               gravity: str = "auto") -> Scene:
    """Every `every`-th posed RGB-D frame of a session, standardised, in the gravity-aligned world that
    build-map and eval-render use (so the height and position encodings mean the same at training)."""
    frames = []
    with SessionReader(path) as reader:
        for f in reader.frames(FrameConfig(pose_source=pose_source, require_pose=True, every=every)):
            frames.append(standardize(f.color, f.depth_m, f.K) + (f.T_world_camera,))
            if max_frames is not None and len(frames) >= max_frames:
                break
    if not frames:
        raise ValueError(f"{path}: no posed RGB-D frames")
    alignment = session_alignment(frames, gravity, path)
    return Scene(Path(path).stem,
                 torch.stack([torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1))) for rgb, *_ in frames]),
                 torch.stack([torch.from_numpy(depth) for _, depth, _, _ in frames]),
                 torch.stack([torch.from_numpy(K).float() for _, _, K, _ in frames]),
                 torch.stack([torch.from_numpy(alignment.apply(T)).float() for *_, T in frames]))


@dataclass(frozen=True)
class WindowConfig:
    window: int = 12  # frames a training example spans (after `every`)
    context: int = 4  # frames the map is built from
    targets: int = 4  # rendered: half of them context frames ("seen"), half others (rays are cheap next to the encoder)
    crop: int = 64  # target crop side in standardised pixels (rays are cast at half that)


def sample_example(scenes: list[Scene], rng: np.random.Generator, cfg: WindowConfig) -> dict[str, torch.Tensor]:
    """A random window of a random scene: context frames for the map, target crops to render."""
    scene = scenes[int(rng.integers(len(scenes)))]
    n = len(scene)
    span = min(cfg.window, n)
    start = int(rng.integers(0, n - span + 1))
    idx = np.arange(start, start + span)
    ctx = np.sort(rng.choice(idx, size=min(cfg.context, span), replace=False))
    others = np.setdiff1d(idx, ctx)
    n_seen = max(1, cfg.targets // 2)  # half the targets are context frames ("seen"), half are not
    n_other = min(cfg.targets - n_seen, len(others))
    tgt = [int(i) for i in rng.choice(ctx, size=min(n_seen, len(ctx)), replace=False)]
    tgt += [int(i) for i in rng.choice(others, size=n_other, replace=False)] if n_other else []
    H, W = scene.depth.shape[1:]
    c = min(cfg.crop, H, W) // 2 * 2
    y0 = [int(rng.integers(0, H - c + 1)) // 2 * 2 for _ in tgt]
    x0 = [int(rng.integers(0, W - c + 1)) // 2 * 2 for _ in tgt]
    K_t = scene.K[tgt].clone()
    K_t[:, 0, 2] -= torch.tensor(x0, dtype=K_t.dtype)
    K_t[:, 1, 2] -= torch.tensor(y0, dtype=K_t.dtype)
    def crop(a: torch.Tensor, k: int) -> torch.Tensor:
        return a[tgt[k], ..., y0[k] : y0[k] + c, x0[k] : x0[k] + c]

    return {
        "ctx_rgb": scene.rgb[ctx].float() / 255.0, "ctx_depth": scene.depth[ctx], "ctx_K": scene.K[ctx], "ctx_T": scene.T[ctx],
        "tgt_rgb": torch.stack([crop(scene.rgb, k) for k in range(len(tgt))]).float() / 255.0,
        "tgt_depth": torch.stack([crop(scene.depth, k) for k in range(len(tgt))]),
        "tgt_K": K_t, "tgt_T": scene.T[tgt],
    }
