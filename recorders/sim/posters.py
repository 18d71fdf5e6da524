"""Real photographs as posters: square crops of the shipped TUM sample's colour frames (CC BY 4.0).

They give the evaluation worlds landmarks with real visual detail without any download.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from recorders.sim.scene import TEXTURE_SIZE

PHOTO_DIR = Path(__file__).resolve().parents[2] / "samples" / "tum_fr3_teddy_36" / "rgb"


@lru_cache(maxsize=None)
def photo_files() -> tuple[Path, ...]:
    files = tuple(sorted(PHOTO_DIR.glob("*.jpg")))
    if not files:
        raise FileNotFoundError(f"no poster photographs in {PHOTO_DIR}")
    return files


def photo(index: int, crop: str = "center", border_rgb: tuple[int, int, int] | None = (235, 235, 230)) -> np.ndarray:
    """A TEXTURE_SIZE square RGB texture from photograph `index` (wrapping), optionally framed."""
    files = photo_files()
    bgr = cv2.imread(str(files[index % len(files)]), cv2.IMREAD_COLOR)
    h, w = bgr.shape[:2]
    s = min(h, w)
    x0 = {"left": 0, "center": (w - s) // 2, "right": w - s}[crop]
    img = cv2.resize(bgr[(h - s) // 2 : (h - s) // 2 + s, x0 : x0 + s], (TEXTURE_SIZE, TEXTURE_SIZE),
                     interpolation=cv2.INTER_AREA)
    rgb = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    if border_rgb is not None:
        b = TEXTURE_SIZE // 20
        rgb[:b], rgb[-b:], rgb[:, :b], rgb[:, -b:] = border_rgb, border_rgb, border_rgb, border_rgb
    return rgb


def sign(text: str, fg: tuple[int, int, int], bg: tuple[int, int, int], seed: int = 0) -> np.ndarray:
    """A printed sign or notice (text on a plain background) as a texture."""
    img = np.full((TEXTURE_SIZE, TEXTURE_SIZE, 3), bg, np.uint8)
    words = text.split()
    rows = [" ".join(words[i : i + 2]) for i in range(0, len(words), 2)]
    for k, row in enumerate(rows):
        cv2.putText(img, row, (14, 60 + 56 * k), cv2.FONT_HERSHEY_DUPLEX, 1.2, fg, 3, cv2.LINE_AA)
    return img


def whiteboard(seed: int) -> np.ndarray:
    """A whiteboard with seeded marker scribbles, diagrams and text."""
    rng = np.random.default_rng(seed)
    img = np.full((TEXTURE_SIZE, TEXTURE_SIZE, 3), (246, 246, 242), np.uint8)
    colors = [(20, 40, 160), (180, 30, 30), (20, 120, 40), (30, 30, 30)]
    for _ in range(14):
        pts = np.cumsum(rng.integers(-18, 19, size=(8, 2)), axis=0) + rng.integers(30, 226, size=2)
        cv2.polylines(img, [pts.astype(np.int32)], False, colors[int(rng.integers(4))], 2, cv2.LINE_AA)
    for k in range(4):
        cv2.putText(img, f"x{k}=f(t)+{int(rng.integers(9))}", (12, 40 + 60 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.8,
                    colors[k % 4], 2, cv2.LINE_AA)
    cv2.rectangle(img, (150, 150), (230, 220), colors[0], 2)
    cv2.circle(img, (60, 200), 30, colors[1], 2)
    img[:6], img[-6:], img[:, :6], img[:, -6:] = 160, 160, 160, 160
    return img


def bookshelf(seed: int) -> np.ndarray:
    """Shelves of book spines in seeded colours and widths (stretched over a shelf's front)."""
    rng = np.random.default_rng(seed)
    img = np.full((TEXTURE_SIZE, TEXTURE_SIZE, 3), (96, 66, 40), np.uint8)
    rows = 5
    h = TEXTURE_SIZE // rows
    for r in range(rows):
        x = 4
        while x < TEXTURE_SIZE - 8:
            w = int(rng.integers(5, 14))
            top = r * h + int(rng.integers(6, 16))
            color = tuple(int(c) for c in rng.integers(30, 230, size=3))
            cv2.rectangle(img, (x, top), (min(x + w, TEXTURE_SIZE - 5), (r + 1) * h - 5), color, -1)
            cv2.line(img, (x, top + 6), (min(x + w, TEXTURE_SIZE - 5), top + 6), (235, 220, 180), 1)
            x += w + int(rng.integers(0, 3))
        img[(r + 1) * h - 5 : (r + 1) * h] = (70, 45, 25)
    return img
