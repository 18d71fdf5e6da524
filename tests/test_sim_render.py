"""Ray-cast rendering and the Kinect v1 model against analytic geometry."""

from __future__ import annotations

import numpy as np

from recorders import geometry
from recorders.sim.kinect import KinectConfig, KinectModel
from recorders.sim.renderer import Renderer
from recorders.sim.scene import Material, SceneBuilder

# Optical frame looking along world +x: z_cam = +x, x_cam = -y, y_cam = -z.
R_LOOK_X = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def _checker() -> np.ndarray:
    y, x = np.mgrid[0:256, 0:256]
    return np.where(((x // 32) + (y // 32)) % 2 == 0, 220, 40).astype(np.uint8)[..., None].repeat(3, axis=2)


def _room(size: float = 20.0):
    b = SceneBuilder("box")
    m = b.add_material(Material("checker", _checker(), 1.0))
    b.add_room(np.array([-size / 2, -size / 2]), np.array([size / 2, size / 2]), 3.0, m, m, m)
    return b.build()


def _camera(position, pitch_rad: float = 0.0) -> np.ndarray:
    pitch = geometry.quat_to_matrix(np.array([0, np.sin(pitch_rad / 2), 0, np.cos(pitch_rad / 2)]))  # about +y
    T = np.eye(4)
    T[:3, :3] = pitch @ R_LOOK_X
    T[:3, 3] = position
    return T


def test_wall_facing_the_camera_has_constant_depth():
    world = _room(6.0)  # walls at x = +-3
    intr = KinectConfig(width=64, height=48, noise=False).intrinsics()
    render = Renderer(world).render(_camera([0.0, 0.0, 1.5]), intr)
    assert np.allclose(render.depth_m, 3.0, atol=1e-5)
    assert render.rgb.min() >= 0 and render.rgb.max() <= 1 and render.rgb.std() > 0.05  # texture visible


def test_floor_depth_matches_the_analytic_range():
    world = _room()
    config = KinectConfig(width=80, height=60, noise=False)
    intr = config.intrinsics()
    pitch = np.radians(30)  # looking down at the floor
    T = _camera([0.0, 0.0, 0.5], pitch)
    depth = Renderer(world).render(T, intr).depth_m
    v, u = np.mgrid[0 : intr.height, 0 : intr.width]
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, dtype=float)], -1) @ T[:3, :3].T
    t_floor = -0.5 / rays[..., 2]
    floor = (rays[..., 2] < 0) & (t_floor < 8.0)
    assert floor.sum() > 1000
    assert np.allclose(depth[floor], t_floor[floor], rtol=1e-4)
    kinect = KinectModel(config, seed=0).depth_mm(depth)  # noise off: only the range cut applies
    inside = floor & (t_floor >= 0.5) & (t_floor <= 4.5)
    assert np.all(np.abs(kinect[inside] / 1000.0 - t_floor[inside]) <= 0.0006)
    assert np.all(kinect[floor & (t_floor > 4.6)] == 0)


def test_kinect_noise_grows_with_the_square_of_range():
    config = KinectConfig(width=160, height=120, speckle_dropout_prob=0.0)
    model = KinectModel(config, seed=3)
    for z in (1.0, 2.0, 3.5):
        measured = model.depth_mm(np.full((120, 160), z, np.float32)) / 1000.0
        err = measured[measured > 0] - z
        expected = np.sqrt((config.depth_noise_k * z * z) ** 2 + (z * z / (config.disparity_focal_px * config.baseline_m) / 8) ** 2 / 12)
        assert abs(err.std() - expected) < 0.35 * expected, (z, err.std(), expected)
        assert abs(err.mean()) < 0.2 * expected + 1e-3
    assert (model.depth_mm(np.full((10, 10), 5.0, np.float32)) == 0).all()  # beyond 4.5 m
    assert (model.depth_mm(np.full((10, 10), 0.3, np.float32)) == 0).all()  # nearer than 0.5 m


def test_depth_edges_drop_out():
    depth = np.full((60, 80), 3.0, np.float32)
    depth[:, 40:] = 1.5  # a step edge
    out = KinectModel(KinectConfig(width=80, height=60, speckle_dropout_prob=0.0), seed=1).depth_mm(depth)
    edge = out[:, 39:41]  # the two columns beside the jump
    assert 0.55 < (edge == 0).mean() < 0.85  # dropout probability 0.7
    assert (out[:, :30] == 0).mean() < 0.01


def test_colour_noise_and_exposure_are_seeded():
    rgb = np.full((20, 20, 3), 0.5, np.float32)
    a = KinectModel(KinectConfig(), seed=5).color(rgb)
    b = KinectModel(KinectConfig(), seed=5).color(rgb)
    c = KinectModel(KinectConfig(), seed=6).color(rgb)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert 120 < a.mean() < 135 and a.std() > 1.0
