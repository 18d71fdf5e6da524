"""Ray-cast rendering of a World with Embree (through embreex): colour by texture lookup, true depth.

Rays leave the camera through pixel centres with unnormalised directions (x, y, 1) in the
optical frame, so Embree's hit distance is the depth z itself. The colour of a hit is its
material's texel at the barycentric interpolation of the triangle's texture coordinates, shaded
by a headlight and a ceiling light so that geometry reads in the image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

from recorders.pinhole import ray_grid
from recorders.sim.scene import TEXTURE_SIZE, World

AMBIENT, HEADLIGHT, CEILING_LIGHT = 0.40, 0.45, 0.25


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


@dataclass(frozen=True)
class Render:
    """True (noise-free) images: `rgb` (H, W, 3) float32 in [0, 1], `depth_m` (H, W) float32 (0 = no hit)."""

    rgb: np.ndarray
    depth_m: np.ndarray


class Renderer:
    """Holds the Embree scene and the texture atlas of one world; renders any pose and intrinsics."""

    def __init__(self, world: World) -> None:
        self.world = world
        self._scene = rtcore_scene.EmbreeScene()
        TriangleMesh(self._scene, world.vertices[world.triangles].astype(np.float32))
        # One flat texel table so that a texel lookup is a single take(): index (m * S + y) * S + x.
        self._atlas = np.stack([m.texture for m in world.materials]).reshape(-1, 3)
        uv = world.tri_uv.astype(np.float32)
        # Per triangle: uv0, uv1 - uv0, uv2 - uv0 (the affine texture map of its barycentrics).
        self._tri_tex = np.concatenate([uv[:, 0], uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]], axis=1)
        self._tri_base = (world.tri_material.astype(np.int64) * TEXTURE_SIZE * TEXTURE_SIZE)
        self._normals = world.tri_normals
        n = self._normals
        self._tri_ceiling = (AMBIENT + CEILING_LIGHT * (np.clip(n[:, 2], 0, 1) * 0.5 + 0.5 * (1 - np.abs(n[:, 2])))
                             ).astype(np.float32)
        self._rays: dict[Intrinsics, tuple[np.ndarray, np.ndarray]] = {}

    def _camera_rays(self, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
        """(H*W, 3) optical-frame directions with z = 1, and the same normalised; cached per intrinsics."""
        if intr not in self._rays:
            d = ray_grid(intr.K, intr.height, intr.width).reshape(-1, 3)
            self._rays[intr] = (d.astype(np.float32), (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32))
        return self._rays[intr]

    def render(self, T_world_camera: np.ndarray, intr: Intrinsics) -> Render:
        dirs_cam, unit_cam = self._camera_rays(intr)
        R = T_world_camera[:3, :3].astype(np.float32)
        dirs = dirs_cam @ R.T
        origins = np.broadcast_to(T_world_camera[:3, 3].astype(np.float32), dirs.shape).copy()
        hit = self._scene.run(origins, dirs, output=1)
        prim = hit["primID"]
        ok = prim >= 0
        n = dirs.shape[0]
        depth = np.zeros(n, np.float32)
        depth[ok] = hit["tfar"][ok]
        rgb = np.zeros((n, 3), np.float32)
        if ok.any():
            idx = np.flatnonzero(ok)
            rgb[idx] = self._shade(prim[idx], hit["u"][idx], hit["v"][idx], unit_cam[idx], R)
        return Render(rgb.reshape(intr.height, intr.width, 3), depth.reshape(intr.height, intr.width))

    def _shade(self, prim: np.ndarray, bu: np.ndarray, bv: np.ndarray, view_cam: np.ndarray,
               R_world_camera: np.ndarray) -> np.ndarray:
        """Texel of each hit times its light: ambient + ceiling light (per triangle) + headlight."""
        t = self._tri_tex[prim]  # (N, 6)
        tu = t[:, 0] + bu * t[:, 2] + bv * t[:, 4]
        tv = t[:, 1] + bu * t[:, 3] + bv * t[:, 5]
        tu -= np.floor(tu)  # tiling; posters span exactly [0, 1]
        tv -= np.floor(tv)
        tx = (tu * TEXTURE_SIZE).astype(np.int64)
        ty = ((1.0 - tv) * TEXTURE_SIZE).astype(np.int64)
        np.clip(ty, 0, TEXTURE_SIZE - 1, out=ty)
        np.clip(tx, 0, TEXTURE_SIZE - 1, out=tx)
        texel = self._atlas.take(self._tri_base[prim] + ty * TEXTURE_SIZE + tx, axis=0)
        normal_cam = self._normals @ R_world_camera  # (T, 3): normals in the camera frame, once per frame
        head = np.abs(np.einsum("ij,ij->i", normal_cam[prim], view_cam))
        light = (self._tri_ceiling[prim] + HEADLIGHT * head) * (1.0 / 255.0)
        return texel * light[:, None]
