"""Apartment furniture as local boxes: width along the wall, depth away from it, height up.

Each builder returns (width, depth, boxes); the planner in apartment.py places them against walls.
`MENUS` says which pieces each kind of room gets, and how likely each is.
"""

from __future__ import annotations

import numpy as np

Box = tuple[float, float, float, float, float, float, str, "str | None", bool]  # lo, hi, material, top, bottom


def box(x0: float, y0: float, z0: float, x1: float, y1: float, z1: float, key: str, top: str | None = None,
       bottom: bool = False) -> Box:
    return (x0, y0, z0, x1, y1, z1, key, top, bottom)


def legs(w: float, d: float, h: float, key: str, t: float = 0.045) -> list[Box]:
    return [box(x, y, 0, x + t, y + t, h, key) for x in (0.03, w - 0.03 - t) for y in (0.03, d - 0.03 - t)]


def table(rng: np.random.Generator, w: float, d: float, h: float) -> tuple[float, float, list[Box]]:
    return w, d, [box(0, 0, h - 0.035, w, d, h, "top", bottom=True), *legs(w, d, h - 0.035, "metal")]


def chair(rng: np.random.Generator) -> tuple[float, float, list[Box]]:
    body = str(rng.choice(["body_a", "body_b", "metal"]))
    return 0.45, 0.47, [*legs(0.45, 0.47, 0.43, body, 0.035), box(0, 0, 0.43, 0.45, 0.47, 0.47, body, "fabric_b"),
                        box(0.02, 0, 0.47, 0.43, 0.04, 0.9, body)]


def sofa(rng: np.random.Generator, w: float) -> tuple[float, float, list[Box]]:
    d, n = 0.9, (1 if w < 1.2 else int(rng.integers(2, 4)))
    boxes = [box(0, 0, 0.06, w, d, 0.42, "fabric_a"), box(0, 0, 0.42, w, 0.22, 0.86, "fabric_a"),
             box(0, 0.22, 0.42, 0.18, d, 0.64, "fabric_a"), box(w - 0.18, 0.22, 0.42, w, d, 0.64, "fabric_a")]
    boxes += [box(0.04, 0.04, 0, 0.1, 0.1, 0.06, "body_a"), box(w - 0.1, d - 0.1, 0, w - 0.04, d - 0.04, 0.06, "body_a")]
    cw = (w - 0.36) / n
    boxes += [box(0.18 + k * cw + 0.005, 0.22, 0.42, 0.18 + (k + 1) * cw - 0.005, d - 0.02, 0.52, "fabric_b")
              for k in range(n)]
    return w, d, boxes


def bed(rng: np.random.Generator) -> tuple[float, float, list[Box]]:
    w, d = float(rng.choice([0.9, 1.4, 1.6, 1.8])), 2.05
    boxes = [box(0, 0, 0, w, 0.06, 1.0, "body_a"), box(0, 0.06, 0, w, d, 0.32, "body_a"),
             box(0.03, 0.08, 0.32, w - 0.03, d - 0.03, 0.55, "fabric_b"),
             box(0.005, 0.62, 0.5, w - 0.005, d - 0.005, 0.6, "fabric_a")]
    n = 1 if w < 1.2 else 2
    pw = (w - 0.2) / n
    boxes += [box(0.1 + k * pw + 0.02, 0.12, 0.55, 0.1 + (k + 1) * pw - 0.02, 0.5, 0.68, "fabric_b") for k in range(n)]
    return w, d, boxes


def drawers(w: float, d: float, h: float, rows: int, body: str) -> list[Box]:
    """A carcass with a top slab, drawer fronts and handles."""
    boxes = [box(0, 0, 0, w, d - 0.02, h - 0.03, body), box(0, 0, h - 0.03, w, d, h, body, "top")]
    rh = (h - 0.1) / rows
    for k in range(rows):
        z0 = 0.07 + k * rh
        boxes.append(box(0.02, d - 0.02, z0 + 0.01, w - 0.02, d, z0 + rh - 0.01, "door"))
        boxes.append(box(w / 2 - 0.08, d, z0 + rh / 2 - 0.01, w / 2 + 0.08, d + 0.02, z0 + rh / 2 + 0.01, "metal"))
    return boxes


def dresser(rng: np.random.Generator) -> tuple[float, float, list[Box]]:
    w, d, h = float(rng.uniform(0.8, 1.4)), 0.45, float(rng.uniform(0.75, 0.95))
    return w, d + 0.02, drawers(w, d, h, 3, str(rng.choice(["body_a", "body_b"])))


def nightstand(rng: np.random.Generator) -> tuple[float, float, list[Box]]:
    return 0.45, 0.42, drawers(0.45, 0.4, 0.55, 2, "body_a")


def wardrobe(rng: np.random.Generator) -> tuple[float, float, list[Box]]:
    w, d, h = float(rng.uniform(1.0, 2.0)), 0.6, float(rng.uniform(2.0, 2.2))
    body, n = str(rng.choice(["body_a", "body_b"])), int(np.ceil(w / 0.55))
    boxes = [box(0, 0, 0, w, d - 0.02, h, body)]
    for k in range(n):
        x0, x1 = k * w / n, (k + 1) * w / n
        boxes.append(box(x0 + 0.005, d - 0.02, 0.03, x1 - 0.005, d, h - 0.03, "door"))
        hx = x1 - 0.06 if k % 2 == 0 else x0 + 0.04
        boxes.append(box(hx, d, 0.95, hx + 0.02, d + 0.02, 1.25, "metal"))
    return w, d + 0.02, boxes


def bookshelf(rng: np.random.Generator) -> tuple[float, float, list[Box]]:
    w, d, h = float(rng.uniform(0.8, 1.6)), 0.32, float(rng.uniform(1.7, 2.1))
    body, t = str(rng.choice(["body_a", "body_b"])), 0.025
    boxes = [box(0, 0, 0, t, d, h, body), box(w - t, 0, 0, w, d, h, body), box(t, 0, 0, w - t, 0.015, h, body),
             box(t, 0, 0, w - t, d, 0.08, body), box(t, 0, h - t, w - t, d, h, body)]
    levels = int((h - 0.1) // 0.36)
    lh = (h - 0.08 - t) / levels
    for k in range(levels):
        z = 0.08 + k * lh
        if k:
            boxes.append(box(t, 0.015, z - t, w - t, d, z, body))
        x = t + rng.uniform(0.0, 0.1)
        while x < w - t - 0.06:
            if rng.random() < 0.12:
                x += rng.uniform(0.05, 0.2)
                continue
            bw = rng.uniform(0.02, 0.05)
            if x + bw > w - t - 0.005:
                break
            bh, bd = rng.uniform(0.15, min(0.3, lh - 0.04)), rng.uniform(0.17, d - 0.04)
            boxes.append(box(x, 0.015, z, x + bw, 0.015 + bd, z + bh, f"book{int(rng.integers(4))}"))
            x += bw + 0.002
    return w, d, boxes


def tv_stand(rng: np.random.Generator) -> tuple[float, float, list[Box]]:
    w, d, h = float(rng.uniform(1.2, 1.8)), 0.42, 0.5
    tw, th = float(rng.uniform(0.9, min(1.3, w))), float(rng.uniform(0.55, 0.75))
    x0 = (w - tw) / 2
    boxes = drawers(w, d - 0.02, h, 1, "body_b")
    boxes += [box(w / 2 - 0.12, 0.1, h, w / 2 + 0.12, 0.3, h + 0.06, "screen"),
              box(x0, 0.17, h + 0.06, x0 + tw, 0.22, h + 0.06 + th, "screen")]
    return w, d, boxes


def counter(rng: np.random.Generator, w: float) -> tuple[float, float, list[Box]]:
    d, body = 0.62, str(rng.choice(["body_a", "body_b"]))
    boxes = [box(0, 0, 0, w, d - 0.06, 0.1, "plinth"), box(0, 0, 0.1, w, d - 0.04, 0.87, body),
             box(0, 0, 0.87, w, d, 0.9, "top"), box(0, 0, 1.45, w, 0.35, 2.1, body, bottom=True)]
    n = max(1, int(round(w / 0.6)))
    for k in range(n):
        x0, x1 = k * w / n + 0.005, (k + 1) * w / n - 0.005
        boxes += [box(x0, d - 0.04, 0.12, x1, d - 0.02, 0.85, "door"), box(x0, 0.35, 1.47, x1, 0.37, 2.08, "door")]
    sx = float(rng.uniform(0.1, max(0.1, w - 0.7)))
    boxes.append(box(sx, 0.12, 0.9, sx + 0.55, 0.5, 0.905, "metal"))
    return w, d, boxes


def fridge(rng: np.random.Generator) -> tuple[float, float, list[Box]]:
    h = float(rng.uniform(1.7, 1.95))
    return 0.62, 0.68, [box(0, 0, 0, 0.62, 0.64, h, "metal"), box(0.01, 0.64, 0.02, 0.61, 0.66, 0.95, "metal"),
                        box(0.01, 0.64, 0.97, 0.61, 0.66, h - 0.02, "metal"),
                        box(0.52, 0.66, 0.75, 0.54, 0.68, 1.2, "plinth")]


def plant(rng: np.random.Generator) -> tuple[float, float, list[Box]]:
    h = float(rng.uniform(0.9, 1.5))
    return 0.42, 0.42, [box(0.06, 0.06, 0, 0.36, 0.36, 0.36, "pot"), box(0, 0, 0.36, 0.42, 0.42, h * 0.75, "leaves"),
                        box(0.08, 0.08, h * 0.75, 0.34, 0.34, h, "leaves")]


FURNITURE = {"bed": bed, "dresser": dresser, "nightstand": nightstand, "wardrobe": wardrobe,
             "bookshelf": bookshelf, "tv_stand": tv_stand, "fridge": fridge, "plant": plant,
             "armchair": lambda rng: sofa(rng, 0.85)}
MENUS = {  # per room kind: (piece, probability), in placement order
    "living": [("sofa", 1.0), ("tv_stand", 0.8), ("bookshelf", 0.8), ("armchair", 0.5), ("plant", 0.6),
               ("dresser", 0.3), ("plant", 0.3)],
    "bedroom": [("bed", 1.0), ("nightstand", 0.8), ("wardrobe", 0.9), ("dresser", 0.4), ("desk", 0.35),
                ("plant", 0.3)],
    "kitchen": [("counter", 1.0), ("fridge", 0.8), ("dining", 0.7), ("bookshelf", 0.2), ("plant", 0.3)],
    "office": [("desk", 1.0), ("bookshelf", 0.9), ("bookshelf", 0.5), ("dresser", 0.5), ("armchair", 0.3),
               ("plant", 0.5)],
    "dining": [("dining", 1.0), ("dresser", 0.8), ("bookshelf", 0.5), ("plant", 0.5)],
}
