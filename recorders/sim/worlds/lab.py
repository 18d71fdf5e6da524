"""`lab`: a 10 x 8 m laboratory with furniture and five visually distinct landmarks (evaluation only)."""

from __future__ import annotations

import numpy as np

from recorders.sim import materials as mt
from recorders.sim import posters
from recorders.sim.scene import Material, SceneBuilder, World

WIDTH_M, DEPTH_M, HEIGHT_M = 10.0, 8.0, 2.8
POSTER_OFFSET_M = 0.01  # posters sit just in front of their wall


def make_lab() -> World:
    rng = np.random.default_rng(1001)
    b = SceneBuilder("lab")
    wall = b.add_material(Material("lab_wall", mt.plaster(rng), 2.0))
    floor = b.add_material(Material("lab_floor", mt.tiles(rng), 0.6))
    ceiling = b.add_material(Material("lab_ceiling", mt.concrete(rng), 2.0))
    bench = b.add_material(Material("bench_body", mt.metal(rng), 1.0))
    bench_top = b.add_material(Material("bench_top", mt.wood(rng), 1.2))
    table_top = b.add_material(Material("table_top", mt.marble(rng), 1.0))
    chair = b.add_material(Material("chair", mt.fabric(rng), 0.5))
    red = b.add_material(Material("red_cabinet", mt.paint(rng, (190, 30, 30)), 1.0))
    shelf = b.add_material(Material("shelf", mt.wood(rng), 1.0))
    books = b.add_material(Material("bookshelf", posters.bookshelf(5), stretch=True))
    poster_a = b.add_material(Material("poster_teddy", posters.photo(3), stretch=True))
    poster_b = b.add_material(Material("poster_office", posters.photo(30, crop="left"), stretch=True))
    board = b.add_material(Material("whiteboard", posters.whiteboard(7), stretch=True))

    b.add_room(np.array([0.0, 0.0]), np.array([WIDTH_M, DEPTH_M]), HEIGHT_M, wall, floor, ceiling)
    # Benches along the south wall, an island in the middle, chairs by the benches.
    for x0, x1 in ((1.0, 4.0), (6.0, 9.0)):
        b.add_box(np.array([x0, 0.2, 0.0]), np.array([x1, 1.0, 0.9]), bench, top=bench_top)
        for xc in np.arange(x0 + 0.6, x1, 1.2):
            b.add_box(np.array([xc - 0.22, 1.25, 0.0]), np.array([xc + 0.22, 1.7, 0.45]), chair)
    b.add_box(np.array([4.0, 3.5, 0.0]), np.array([6.2, 4.6, 0.8]), bench, top=table_top)
    # Landmark 1: the red cabinet against the west wall.
    b.add_box(np.array([0.0, 5.4, 0.0]), np.array([0.55, 7.4, 1.3]), red)
    b.add_landmark("red_cabinet", np.array([0.55, 6.4, 0.8]), np.array([1.0, 0.0, 0.0]))
    # Landmark 2: the bookshelf against the east wall.
    b.add_box(np.array([9.6, 3.8, 0.0]), np.array([WIDTH_M, 6.6, 2.0]), shelf)
    x = 9.6 - POSTER_OFFSET_M
    b.add_quad(np.array([[x, 6.5, 0.05], [x, 3.9, 0.05], [x, 3.9, 1.95], [x, 6.5, 1.95]]), books)
    b.add_landmark("bookshelf", np.array([9.6, 5.2, 1.0]), np.array([-1.0, 0.0, 0.0]))
    # Landmark 3 and 4: photographs on the north and west walls.
    y = DEPTH_M - POSTER_OFFSET_M
    b.add_quad(np.array([[2.0, y, 0.5], [3.4, y, 0.5], [3.4, y, 1.9], [2.0, y, 1.9]]), poster_a)
    b.add_landmark("poster_teddy", np.array([2.7, y, 1.2]), np.array([0.0, -1.0, 0.0]))
    x = POSTER_OFFSET_M
    b.add_quad(np.array([[x, 1.9, 0.5], [x, 3.3, 0.5], [x, 3.3, 1.9], [x, 1.9, 1.9]]), poster_b)
    b.add_landmark("poster_office", np.array([x, 2.6, 1.2]), np.array([1.0, 0.0, 0.0]))
    # Landmark 5: the whiteboard on the north wall, east of the poster.
    b.add_quad(np.array([[6.2, y, 0.6], [8.6, y, 0.6], [8.6, y, 1.8], [6.2, y, 1.8]]), board)
    b.add_landmark("whiteboard", np.array([7.4, y, 1.2]), np.array([0.0, -1.0, 0.0]))
    return b.build()
