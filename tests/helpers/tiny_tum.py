"""Build tiny TUM-format folders in a temp dir (real frames from the repo sample or synthetic ones)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


def write_synthetic_tum(root: Path, n: int = 12, size: tuple[int, int] = (64, 48), with_gt: bool = True,
                        rate_hz: float = 30.0, t0: float = 1000.0) -> Path:
    """A TUM folder of `n` synthetic frames (gradient colour, a tilted-plane depth), ground truth
    along x at 0.1 m per frame."""
    w, h = size
    (root / "rgb").mkdir(parents=True, exist_ok=True)
    (root / "depth").mkdir(exist_ok=True)
    rgb_lines, depth_lines, gt_lines = [], [], []
    for i in range(n):
        t = t0 + i / rate_hz
        img = np.zeros((h, w, 3), np.uint8)
        img[..., 0] = np.linspace(0, 255, w, dtype=np.uint8)[None, :]
        img[..., 1] = (i * 20) % 256
        img[..., 2] = np.linspace(0, 255, h, dtype=np.uint8)[:, None]
        depth = (np.full((h, w), 5000 * 1.5) + np.arange(w)[None, :] * 10).astype(np.uint16)  # 1.5 m + ramp
        depth[0, 0] = 0
        cv2.imwrite(str(root / "rgb" / f"{t:.6f}.png"), img[..., ::-1])
        cv2.imwrite(str(root / "depth" / f"{t:.6f}.png"), depth)
        rgb_lines.append(f"{t:.6f} rgb/{t:.6f}.png")
        depth_lines.append(f"{t + 0.0001:.6f} depth/{t:.6f}.png")
        gt_lines.append(f"{t:.4f} {0.1 * i:.4f} 0.0000 1.0000 0.0 0.0 0.0 1.0")
    (root / "rgb.txt").write_text("# color images\n" + "\n".join(rgb_lines) + "\n")
    (root / "depth.txt").write_text("# depth maps\n" + "\n".join(depth_lines) + "\n")
    if with_gt:
        (root / "groundtruth.txt").write_text("# timestamp tx ty tz qx qy qz qw\n" + "\n".join(gt_lines) + "\n")
    return root
