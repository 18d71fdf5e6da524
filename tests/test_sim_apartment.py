"""Procedural materials (tileable, detailed, fast) and seeded apartments (deterministic, connected, furnished)."""

from __future__ import annotations


import cv2
import numpy as np
import pytest

from recorders.sim import materials as mt
from recorders.sim.scene import TEXTURE_SIZE
from recorders.sim.worlds import make_world
from recorders.sim.worlds.apartment import ROBOT_RADIUS_M, generate_apartment, make_apartment

SEEDS = range(10)
GENERATORS = {**mt.GENERATORS, "paint": lambda rng: mt.paint(rng, (200, 180, 160))}
PLAIN = {"plaster", "paint"}  # deliberately subtle; everything else is a visible pattern


def _seam(img: np.ndarray) -> list[tuple[float, float, float]]:
    """(wrap-around edge difference, largest and mean adjacent difference) for rows, then columns."""
    out = []
    for a in (img.astype(float), img.astype(float).transpose(1, 0, 2)):
        adjacent = np.abs(np.diff(a, axis=0)).mean(axis=(1, 2))
        out.append((float(np.abs(a[0] - a[-1]).mean()), float(adjacent.max()), float(adjacent.mean())))
    return out


def _tileable(images: list[np.ndarray]) -> bool:
    """Every edge is no worse than the texture's own steps, and on average like a typical step."""
    stats = [s for img in images for s in _seam(img)]
    worst_ok = all(edge <= 1.5 * biggest + 1.0 for edge, biggest, _ in stats)
    return worst_ok and sum(e for e, _, _ in stats) <= 2.5 * sum(m for _, _, m in stats) + 1.0


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_textures_tile_seamlessly_and_have_detail(name):
    images = [GENERATORS[name](np.random.default_rng(seed)) for seed in range(4)]
    for img in images:
        assert img.shape == (TEXTURE_SIZE, TEXTURE_SIZE, 3) and img.dtype == np.uint8
        assert img.mean(axis=2).std() > (3.0 if name in PLAIN else 6.0)
    assert _tileable(images)
    again = GENERATORS[name](np.random.default_rng(0))
    assert np.array_equal(again, images[0])
    assert not np.array_equal(images[0], images[1])


def test_the_seam_check_catches_a_texture_that_does_not_tile():
    rng = np.random.default_rng(0)
    for sigma in (1.0, 4.0):  # a crop of smooth noise: no wrap-around
        img = cv2.GaussianBlur(rng.normal(128, 60, (300, 300, 3)), (0, 0), sigma)[:TEXTURE_SIZE, :TEXTURE_SIZE]
        assert not _tileable([np.clip(img, 0, 255).astype(np.uint8)])


@pytest.mark.parametrize("role", sorted(mt.ROLE_KINDS))
def test_random_material_per_role(role):
    seen = set()
    for seed in range(12):
        m = mt.random_material(np.random.default_rng(seed), role)
        assert m.texture.shape == (TEXTURE_SIZE, TEXTURE_SIZE, 3) and m.texture.dtype == np.uint8
        assert 0.2 <= m.metres_per_repeat <= 2.5 and not m.stretch
        assert m.name.startswith(role)
        seen.add(m.name)
    assert len(seen) >= 2  # the role draws from several generators
    f = mt.flat((10, 20, 30), "dot")
    assert f.name == "dot" and np.all(f.texture == np.array([10, 20, 30], np.uint8))


@pytest.fixture(scope="module")
def apartments():
    out = {}
    for seed in SEEDS:
        out[seed] = generate_apartment(seed)
    return out


def _components(free: np.ndarray) -> int:
    return cv2.connectedComponents(free.astype(np.uint8), connectivity=4)[0] - 1


def test_apartments_are_deterministic_and_distinct(apartments):
    fingerprints = set()
    for seed, (world, _) in apartments.items():
        again = make_apartment(seed)
        assert again.name == world.name == f"apartment_{seed}"
        for attr in ("vertices", "triangles", "tri_uv", "tri_material"):
            assert np.array_equal(getattr(again, attr), getattr(world, attr)), (seed, attr)
        assert [m.name for m in again.materials] == [m.name for m in world.materials]
        assert all(np.array_equal(a.texture, b.texture) for a, b in zip(again.materials, world.materials))
        assert [(lm.name, tuple(lm.position)) for lm in again.landmarks] == \
               [(lm.name, tuple(lm.position)) for lm in world.landmarks]
        fingerprints.add(hash(world.vertices.tobytes()))
    assert len(fingerprints) == len(apartments)


def test_footprint_rooms_walls_and_furniture(apartments):
    for seed, (world, plan) in apartments.items():
        W, D = plan.size
        assert 7.0 <= W <= 14.0 and 6.0 <= D <= 10.0 and 2.4 <= plan.height <= 2.8
        lo, hi = world.vertices.min(axis=0), world.vertices.max(axis=0)
        assert np.allclose(lo, [0, 0, 0], atol=1e-4) and np.allclose(hi, [W, D, plan.height], atol=1e-4)
        assert 2 <= len(plan.rooms) <= 5 and len(plan.walls) == len(plan.rooms) - 1
        grid = world.occupancy
        for w in plan.walls:  # the wall blocks, its doorway does not
            assert 0.8 <= w.door.b - w.door.a <= 1.3
            mid = (w.door.a + w.door.b) / 2
            solid = w.door.a - 0.2 if w.door.a - w.start > 0.3 else w.door.b + 0.2
            pt = (lambda v: [v, w.coord]) if w.axis == 0 else (lambda v: [w.coord, v])
            assert not grid.is_free(np.array([pt(solid)]))[0] and grid.is_free(np.array([pt(mid)]))[0]
        blocking = [p for p in plan.pieces if min(b[2] for b in p.boxes) < 0.6]
        assert len(blocking) >= 5, seed
        for p in plan.pieces:
            x0, y0, x1, y1 = plan.rooms[p.room].inner
            assert x0 - 1e-6 <= p.footprint[0] and p.footprint[2] <= x1 + 1e-6
            assert y0 - 1e-6 <= p.footprint[1] and p.footprint[3] <= y1 + 1e-6


def test_free_space_is_connected_and_roomy(apartments):
    for seed, (world, plan) in apartments.items():
        free = ~world.free_space(ROBOT_RADIUS_M).occupied
        assert _components(free) == 1, seed
        assert cv2.connectedComponents(free.astype(np.uint8), connectivity=8)[0] - 1 == 1
        fraction = free.sum() * world.occupancy.resolution_m ** 2 / (plan.size[0] * plan.size[1])
        assert fraction >= 0.4, (seed, fraction)
        for room in plan.rooms:  # every room is part of it
            x0, y0, x1, y1 = room.inner
            grid = world.free_space(ROBOT_RADIUS_M)
            ys, xs = np.meshgrid(np.arange(y0, y1, 0.1), np.arange(x0, x1, 0.1))
            assert grid.is_free(np.stack([xs.ravel(), ys.ravel()], 1)).any()


def test_landmarks_are_posters_on_walls_facing_free_space(apartments):
    for seed, (world, plan) in apartments.items():
        assert 2 <= len(world.landmarks) <= 4, seed
        assert len({lm.name for lm in world.landmarks}) == len(world.landmarks)
        inflated = world.free_space(ROBOT_RADIUS_M)
        for lm in world.landmarks:
            n = lm.normal
            assert abs(n[2]) < 1e-9 and np.isclose(np.linalg.norm(n), 1.0) and 0.5 < lm.position[2] < plan.height
            behind = lm.position[:2] - np.outer([0.0, 0.025, 0.05], n[:2])
            assert not world.occupancy.is_free(behind).all(), (seed, lm.name)  # within 5 cm of the wall
            assert world.occupancy.is_free(np.array([lm.position[:2] + 0.3 * n[:2]]))[0]
            x, y, yaw = lm.viewpoint(1.5)
            assert inflated.is_free(np.array([[x, y]]))[0], (seed, lm.name)
            assert np.isclose(np.cos(yaw), -n[0]) and np.isclose(np.sin(yaw), -n[1])


def test_make_world_builds_a_seeded_apartment():
    assert make_world("apartment:3").name == "apartment_3"
