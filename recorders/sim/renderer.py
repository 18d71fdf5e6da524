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
        self._atlas = np.stack([m.texture for m in world.materials]).astype(np.float32) / 255.0  # (M, S, S, 3)
        self._stretch = np.array([m.stretch for m in world.materials], dtype=bool)
        self._normals = world.tri_normals
        self._rays: dict[Intrinsics, np.ndarray] = {}

    def _camera_rays(self, intr: Intrinsics) -> np.ndarray:
        """(H*W, 3) optical-frame directions with z = 1, cached per intrinsics."""
        if intr not in self._rays:
            u, v = np.meshgrid(np.arange(intr.width, dtype=np.float64), np.arange(intr.height, dtype=np.float64))
            d = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1)
            self._rays[intr] = d.reshape(-1, 3)
        return self._rays[intr]

    def render(self, T_world_camera: np.ndarray, intr: Intrinsics) -> Render:
        dirs_cam = self._camera_rays(intr)
        R, t = T_world_camera[:3, :3], T_world_camera[:3, 3]
        dirs = (dirs_cam @ R.T).astype(np.float32)
        origins = np.broadcast_to(t.astype(np.float32), dirs.shape).copy()
        hit = self._scene.run(origins, dirs, output=1)
        prim = hit["primID"]
        ok = prim >= 0
        n = dirs.shape[0]
        depth = np.zeros(n, np.float32)
        depth[ok] = hit["tfar"][ok]
        rgb = np.zeros((n, 3), np.float32)
        if ok.any():
            rgb[ok] = self._shade(prim[ok], hit["u"][ok], hit["v"][ok], dirs[ok])
        return Render(rgb.reshape(intr.height, intr.width, 3), depth.reshape(intr.height, intr.width))

    def _shade(self, prim: np.ndarray, bu: np.ndarray, bv: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        w = self.world
        uv = w.tri_uv[prim]  # (N, 3, 2)
        b0 = (1.0 - bu - bv)[:, None]
        tex = b0 * uv[:, 0] + bu[:, None] * uv[:, 1] + bv[:, None] * uv[:, 2]
        mat = w.tri_material[prim]
        stretch = self._stretch[mat]
        tex = np.where(stretch[:, None], np.clip(tex, 0.0, 0.999999), tex - np.floor(tex))
        tx = (tex[:, 0] * TEXTURE_SIZE).astype(np.int32)
        ty = ((1.0 - tex[:, 1]) * TEXTURE_SIZE).astype(np.int32).clip(0, TEXTURE_SIZE - 1)
        albedo = self._atlas[mat, ty, tx]
        normal = self._normals[prim]
        view = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
        head = np.abs(np.einsum("ij,ij->i", normal, view))
        ceiling = np.clip(normal[:, 2], 0.0, 1.0) * 0.5 + 0.5 * (1.0 - np.abs(normal[:, 2]))
        light = AMBIENT + HEADLIGHT * head + CEILING_LIGHT * ceiling
        return albedo * light[:, None]
