"""`corridor`: 30 x 2 m of long plain walls with doors and four landmarks (evaluation only).

Monotonous on purpose: the paper's corridor is where image-based localization struggles.
"""

from __future__ import annotations

import numpy as np

from recorders.sim import materials as mt
from recorders.sim import posters
from recorders.sim.scene import Material, SceneBuilder, World

LENGTH_M, WIDTH_M, HEIGHT_M = 30.0, 2.0, 2.6
DOOR_W, DOOR_H = 0.9, 2.05


def make_corridor() -> World:
    rng = np.random.default_rng(2002)
    b = SceneBuilder("corridor")
    wall = b.add_material(Material("corridor_wall", mt.paint(rng, (214, 206, 188)), 2.0))
    floor = b.add_material(Material("corridor_floor", mt.concrete(rng), 1.5))
    ceiling = b.add_material(Material("corridor_ceiling", mt.paint(rng, (236, 236, 232)), 2.0))
    door = b.add_material(Material("door", mt.wood(rng), 1.0))
    red = b.add_material(Material("fire_extinguisher", mt.paint(rng, (200, 20, 20)), 0.5))
    bench = b.add_material(Material("bench", mt.wood(rng), 1.2))
    notice = b.add_material(Material("notice_board", posters.photo(12), stretch=True))
    exit_sign = b.add_material(Material("exit_sign", posters.sign("EXIT ->", (255, 255, 255), (20, 140, 60)), stretch=True))

    b.add_room(np.array([0.0, 0.0]), np.array([LENGTH_M, WIDTH_M]), HEIGHT_M, wall, floor, ceiling)
    # Doors: flat panels on both walls every 5 m, alternating sides.
    e = 0.01
    for k, xc in enumerate(np.arange(2.5, LENGTH_M - 1.0, 5.0)):
        x0, x1 = xc - DOOR_W / 2, xc + DOOR_W / 2
        if k % 2 == 0:
            b.add_quad(np.array([[x1, e, 0.0], [x0, e, 0.0], [x0, e, DOOR_H], [x1, e, DOOR_H]]), door)
        else:
            y = WIDTH_M - e
            b.add_quad(np.array([[x0, y, 0.0], [x1, y, 0.0], [x1, y, DOOR_H], [x0, y, DOOR_H]]), door)
    # Landmark 1: a fire extinguisher cabinet on the south wall (it sticks out: an obstacle).
    b.add_box(np.array([7.0, 0.0, 0.4]), np.array([7.4, 0.22, 1.1]), red)
    b.add_landmark("fire_extinguisher", np.array([7.2, 0.22, 0.8]), np.array([0.0, 1.0, 0.0]))
    # Landmark 2: a notice board with a photograph on the north wall.
    y = WIDTH_M - e
    b.add_quad(np.array([[13.4, y, 0.7], [14.8, y, 0.7], [14.8, y, 1.7], [13.4, y, 1.7]]), notice)
    b.add_landmark("notice_board", np.array([14.1, y, 1.2]), np.array([0.0, -1.0, 0.0]))
    # Landmark 3: a bench along the south wall.
    b.add_box(np.array([20.0, 0.0, 0.0]), np.array([21.6, 0.42, 0.45]), bench)
    b.add_landmark("bench", np.array([20.8, 0.42, 0.3]), np.array([0.0, 1.0, 0.0]))
    # Landmark 4: the exit sign on the east end wall.
    x = LENGTH_M - e
    b.add_quad(np.array([[x, 1.4, 1.7], [x, 0.6, 1.7], [x, 0.6, 2.3], [x, 1.4, 2.3]]), exit_sign)
    b.add_landmark("exit_sign", np.array([x, 1.0, 2.0]), np.array([-1.0, 0.0, 0.0]))
    return b.build()
