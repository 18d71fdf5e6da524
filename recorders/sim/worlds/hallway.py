"""`hallway:SEED`: seeded random corridors, for training data where the walls' appearance is the only cue.

The apartments teach a localizer that geometry tells places apart: rooms, furniture and doorways differ.
In a corridor they do not: two parallel walls look the same every few metres, in both directions, and
what tells one stretch from another is the colour of a door, a poster, a cabinet. These worlds have that
character (plain walls, doors as flat panels, a few wall items and boxes), with every dimension, spacing
and material drawn from the seed, so they are never the evaluation `corridor`.
"""

from __future__ import annotations

import numpy as np

from recorders.sim import materials as mt
from recorders.sim.scene import Material, SceneBuilder, World

DOOR_H = 2.05
EPS_M = 0.01  # panels sit this far in front of their wall
ROBOT_CLEARANCE_M = 0.8  # boxes leave at least this much of the corridor's width free


def _spans(rng: np.random.Generator, length: float, regular: bool) -> list[float]:
    """Door centres along one wall: evenly spaced (a monotonous corridor) or at random gaps."""
    if regular:
        step = rng.uniform(3.0, 7.0)
        first = rng.uniform(1.0, step)
        return [float(x) for x in np.arange(first, length - 0.8, step)]
    out, x = [], rng.uniform(0.8, 3.0)
    while x < length - 0.8:
        out.append(float(x))
        x += rng.uniform(1.6, 6.0)
    return out


def make_hallway(seed: int) -> World:
    rng = np.random.default_rng(30_000 + seed)
    b = SceneBuilder(f"hallway_{seed}")
    length, width, height = rng.uniform(14.0, 26.0), rng.uniform(1.6, 3.0), rng.uniform(2.4, 3.0)
    along_y = bool(rng.integers(2))  # the corridor runs along x or along y

    def xy(s: float, t: float) -> tuple[float, float]:
        """A point `s` along the corridor and `t` across it, in world coordinates."""
        return (t, s) if along_y else (s, t)

    def quad(s0: float, s1: float, t: float, z0: float, z1: float, mat: int, facing: float) -> None:
        """A panel on the wall at across-position t, visible from the side `facing` (+1: from larger t)."""
        a, c = (s0, s1) if (facing > 0) == along_y else (s1, s0)
        p, q = xy(a, t), xy(c, t)
        b.add_quad(np.array([[*p, z0], [*q, z0], [*q, z1], [*p, z1]]), mat)

    def box(s0: float, s1: float, t0: float, t1: float, z1: float, mat: int) -> None:
        lo, hi = xy(s0, t0), xy(s1, t1)
        b.add_box(np.array([min(lo[0], hi[0]), min(lo[1], hi[1]), 0.0]),
                  np.array([max(lo[0], hi[0]), max(lo[1], hi[1]), z1]), mat)

    wall = b.add_material(mt.random_material(rng, "wall", kind=str(rng.choice(["paint", "plaster", "paint"]))))
    floor = b.add_material(mt.random_material(rng, "floor"))
    ceiling = b.add_material(mt.random_material(rng, "ceiling"))
    doors = [b.add_material(mt.random_material(rng, "door")) for _ in range(int(rng.integers(1, 3)))]
    lo, hi = xy(0.0, 0.0), xy(length, width)
    b.add_room(np.array(lo), np.array(hi), height, wall, floor, ceiling)

    regular = bool(rng.random() < 0.5)
    door_w = rng.uniform(0.8, 1.1)
    for side, t, facing in ((0, EPS_M, 1.0), (1, width - EPS_M, -1.0)):
        for k, s in enumerate(_spans(rng, length, regular)):
            if regular and side == 1 and rng.random() < 0.5:
                s = min(length - 0.6, s + rng.uniform(0.5, 2.5))  # the far wall's doors offset, or opposite
            quad(s - door_w / 2, s + door_w / 2, t, 0.0, DOOR_H, doors[(k + side) % len(doors)], facing)

    # Boxes and wall items: the few things that tell one stretch from another. Posters are landmarks,
    # never hidden behind a box.
    boxes: list[tuple[int, float, float]] = []
    for _ in range(int(rng.integers(0, 3))):
        depth = min(rng.uniform(0.2, 0.5), width - ROBOT_CLEARANCE_M - 0.2)
        if depth < 0.15:
            break
        s, side, span = rng.uniform(1.0, length - 2.0), int(rng.integers(2)), rng.uniform(0.4, 1.6)
        t0, t1 = (0.0, depth) if side == 0 else (width - depth, width)
        box(s, s + span, t0, t1, rng.uniform(0.4, 1.2), b.add_material(mt.random_material(rng, "furniture")))
        boxes.append((side, s, s + span))
    for k in range(int(rng.integers(1, 4))):
        w, z0 = rng.uniform(0.6, 1.4), rng.uniform(0.6, 1.0)
        for _ in range(20):
            s, side = rng.uniform(1.0, length - 1.0), int(rng.integers(2))
            if all(bs != side or s + w / 2 < a - 0.1 or s - w / 2 > c + 0.1 for bs, a, c in boxes):
                break
        else:
            continue
        poster = b.add_material(Material(f"poster{k}", mt.poster(rng), stretch=True))
        t, facing = (2 * EPS_M, 1.0) if side == 0 else (width - 2 * EPS_M, -1.0)
        quad(s - w / 2, s + w / 2, t, z0, z0 + rng.uniform(0.5, 1.0), poster, facing)
        p, n = xy(s, t), xy(0.0, facing)
        b.add_landmark(f"poster_{k}", np.array([*p, z0 + 0.4]), np.array([n[0], n[1], 0.0]))
    return b.build()
