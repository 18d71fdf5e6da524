"""Small hand-made worlds for simulator tests."""

from __future__ import annotations

import numpy as np

from recorders.sim.scene import Material, SceneBuilder


def box_room(name: str) -> tuple[SceneBuilder, int]:
    """A 6 x 4 m room (x in [-1, 5], y in [-2, 2]) with a 0.8 m box at (2, 0); returns the builder and
    its one flat material, so a test can add more before build()."""
    b = SceneBuilder(name)
    m = b.add_material(Material("m", np.full((256, 256, 3), 128, np.uint8)))
    b.add_room((-1, -2), (5, 2), 2.5, m, m, m)
    b.add_box((1.6, -0.4, 0.0), (2.4, 0.4, 0.8), m)
    return b, m
