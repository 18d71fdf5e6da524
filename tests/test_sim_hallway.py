"""Seeded hallways: deterministic, long and narrow, connected, doors and posters facing into the corridor."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from recorders.sim.jackal import JackalConfig
from recorders.sim.worlds import make_world
from recorders.sim.worlds.hallway import make_hallway
from workbench.rnrmap.leakage import EVALUATION_WORLDS

ROBOT_RADIUS_M = JackalConfig().radius_m  # what the routes drive
SEEDS = range(8)


@pytest.fixture(scope="module")
def hallways():
    return {s: make_hallway(s) for s in SEEDS}


def _quad_normals(world) -> np.ndarray:
    """Outward normal of every triangle (the renderer's visible side)."""
    v = world.vertices[world.triangles]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_hallways_are_deterministic_and_distinct(hallways):
    prints = set()
    for seed, world in hallways.items():
        again = make_hallway(seed)
        assert again.name == world.name == f"hallway_{seed}"
        assert np.array_equal(again.vertices, world.vertices) and np.array_equal(again.tri_material, world.tri_material)
        assert all(np.array_equal(a.texture, b.texture) for a, b in zip(again.materials, world.materials))
        prints.add(hash(world.vertices.tobytes()))
    assert len(prints) == len(hallways)
    assert make_world("hallway:3").name == "hallway_3" and "hallway_3" not in EVALUATION_WORLDS


def test_a_hallway_is_a_long_narrow_connected_corridor(hallways):
    axes = set()
    for seed, world in hallways.items():
        size = world.vertices[:, :2].max(axis=0) - world.vertices[:, :2].min(axis=0)
        long_, short = max(size), min(size)
        assert 14.0 <= long_ <= 26.0 and 1.6 <= short <= 3.0, (seed, size)
        axes.add(int(np.argmax(size)))
        free = ~world.free_space(ROBOT_RADIUS_M).occupied
        assert cv2.connectedComponents(free.astype(np.uint8), connectivity=4)[0] - 1 == 1, seed
        free_area = free.sum() * world.occupancy.resolution_m ** 2
        assert free_area >= 0.2 * long_ * short, (seed, free_area)
    assert axes == {0, 1}  # both orientations occur


def test_doors_and_posters_face_into_the_corridor(hallways):
    for seed, world in hallways.items():
        names = [m.name for m in world.materials]
        door_ids = [i for i, n in enumerate(names) if n.startswith("door_")]
        assert door_ids, seed
        lo, hi = world.vertices.min(axis=0), world.vertices.max(axis=0)
        centre = (lo + hi) / 2
        normals, v = _quad_normals(world), world.vertices[world.triangles].mean(axis=1)
        for i in door_ids + [i for i, n in enumerate(names) if n.startswith("poster")]:
            sel = world.tri_material == i
            assert sel.any(), (seed, names[i])
            towards = ((centre - v[sel])[:, :2] * normals[sel][:, :2]).sum(axis=1)
            assert (towards > 0).all(), (seed, names[i])  # seen from inside, not culled from behind
        assert 1 <= len(world.landmarks) <= 3
        for lm in world.landmarks:
            assert world.occupancy.is_free(np.array([lm.position[:2] + 0.3 * lm.normal[:2]]))[0], (seed, lm.name)
