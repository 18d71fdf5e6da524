"""`rnrnav build-map`: a session -> RNR-Map++ (M, N) and an occupancy grid, logged to Rerun."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from recorders.errors import UserInputError
from recorders.session import topics
from recorders.session.reader import FrameConfig, SessionReader
from recorders.progress import progress
from workbench.rnrmap.camera import standardize
from workbench.rnrmap.checkpoint import load_checkpoint, model_hash, shipped
from workbench.rnrmap.gravity import GravityAlignment, session_alignment, world_points
from workbench.rnrmap.wall_alignment import MIN_STRENGTH, turn_about_z, wall_direction
from workbench.truth_frame import fit_ground_truth
from workbench.rnrmap.mapfile import OCC_FREE, OCC_OCCUPIED, RNRMap
from workbench.rnrmap.model import RNRMapModel
from workbench.rnrmap.registration import MapFrame, normalized

OCC_RESOLUTION_M = 0.05
OBSTACLE_BAND_M = (0.1, 1.2)  # heights that block the Jackal; below is floor


@dataclass(frozen=True)
class BuildMapConfig:
    session: Path
    out: Path
    model: Path | None = None  # checkpoint directory; None = the shipped rnrmap++
    every: int = 10
    pose_source: str = "auto"
    rrd: Path | None = None
    overwrite: bool = False
    gravity: str = "auto"  # "auto": estimate the z-up, floor-at-0 world; "keep": the pose source is that already
    progress: bool = False
    connect: str | None = None  # also stream the map view to the Rerun viewer at this address
    refine_steps: int = 0  # > 0: the codes fitted to the frames by rendering (workbench.rnrmap.refinement)
    align_walls: bool = False  # turn the world about z so the walls run along the grid (wall_alignment.py)


@dataclass
class BuildMapResult:
    path: Path
    frames: int
    cells_observed: int
    wall_s: float
    ms_per_frame: float
    gravity: dict[str, Any]
    points_outside_share: float  # depth points that fell outside the map's extent (dropped from M and occupancy)
    refinement: dict[str, Any] | None = None
    walls: dict[str, Any] | None = None  # with --align-walls: the direction found and whether the world was turned

    def to_dict(self) -> dict[str, Any]:
        return {"path": str(self.path), "frames": self.frames, "cells_observed": self.cells_observed,
                "wall_s": round(self.wall_s, 3), "ms_per_frame": round(self.ms_per_frame, 2),
                "gravity": {k: v for k, v in self.gravity.items() if k != "T"},
                "points_outside_share": round(self.points_outside_share, 4), "refinement": self.refinement,
                "walls": self.walls}

    def warnings(self) -> list[str]:
        out = []
        if self.points_outside_share > 0.01:
            out.append(f"{100 * self.points_outside_share:.1f} % of the depth points lie outside the map's "
                       f"extent and are not in it")
        if self.walls is not None and not self.walls["turned"]:
            out.append(f"--align-walls: no dominant wall direction (agreement {self.walls['strength']:.2f} < "
                       f"{MIN_STRENGTH}, {self.walls['normals']} wall normals): the world was not turned")
        return out


def load_model(model: Path | None, variant: str = "rnrmap++") -> tuple[RNRMapModel, dict[str, Any]]:
    return load_checkpoint(model if model is not None else shipped(variant))


def posed_frames(reader: SessionReader, pose_source: str, every: int):
    """Standardised (rgb, depth, K, T) of every `every`-th frame that has a pose (T in the source's frame)."""
    for f in reader.frames(FrameConfig(pose_source=pose_source, require_pose=True, every=every)):
        rgb, depth, K = standardize(f.color, f.depth_m, f.K)
        yield rgb, depth, K, f.T_world_camera, f


def aligned(frames: list[tuple], alignment: GravityAlignment) -> list[tuple]:
    return [(rgb, depth, K, alignment.apply(T)) for rgb, depth, K, T in frames]


def to_tensors(rgb: np.ndarray, depth: np.ndarray, K: np.ndarray, T: np.ndarray) -> tuple[torch.Tensor, ...]:
    return (torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1)))[None].float() / 255.0,
            torch.from_numpy(depth)[None], torch.from_numpy(K).float()[None], torch.from_numpy(T).float()[None])


@torch.no_grad()
def map_from_frames(model: RNRMapModel, frames: list[tuple], frame: MapFrame, show_progress: bool = False
                    ) -> tuple[torch.Tensor, torch.Tensor, float]:
    """Fuse F_reg of each frame into the global map; returns S (D, U, V), N (U, V), seconds spent in F_reg."""
    g = model.config.grid
    S = torch.zeros(model.config.latent_dim, g.size_u, g.size_v)
    N = torch.zeros(g.size_u, g.size_v)
    spent = 0.0
    for rgb, depth, K, T in progress(frames, len(frames), "map", show_progress):
        t0 = time.perf_counter()
        s, n = model.local_maps(*to_tensors(rgb, depth, K, T), frame)
        spent += time.perf_counter() - t0
        S += s[0]
        N += n[0]
    return S, N, spent


def occupancy_from_points(points: np.ndarray, frame: MapFrame, resolution_m: float = OCC_RESOLUTION_M) -> tuple[np.ndarray, tuple[float, float]]:
    """Occupancy (Y, X) uint8 over the map's area: occupied where points lie in the obstacle band, free
    where only floor points were seen, unknown elsewhere."""
    g = frame.grid
    nx = int(round(g.size_u * g.cell_m / resolution_m))
    ny = int(round(g.size_v * g.cell_m / resolution_m))
    occ = np.zeros((ny, nx), np.uint8)
    if len(points) == 0:
        return occ, (frame.origin_x, frame.origin_y)
    ix = np.floor((points[:, 0] - frame.origin_x) / resolution_m).astype(int)
    iy = np.floor((points[:, 1] - frame.origin_y) / resolution_m).astype(int)
    ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    z = points[:, 2]
    floor = ok & (z < OBSTACLE_BAND_M[0])
    block = ok & (z >= OBSTACLE_BAND_M[0]) & (z <= OBSTACLE_BAND_M[1])
    occ[iy[floor], ix[floor]] = OCC_FREE
    occ[iy[block], ix[block]] = OCC_OCCUPIED
    return occ, (frame.origin_x, frame.origin_y)


def outside_share(points: np.ndarray, frame: MapFrame) -> float:
    """Share of points whose cell lies outside the grid."""
    if len(points) == 0:
        return 0.0
    g = frame.grid
    u = np.floor((points[:, 0] - frame.origin_x) / g.cell_m)
    v = np.floor((points[:, 1] - frame.origin_y) / g.cell_m)
    return float(((u < 0) | (u >= g.size_u) | (v < 0) | (v >= g.size_v)).mean())


def build_map(config: BuildMapConfig) -> BuildMapResult:
    out = Path(config.out)
    if out.exists() and not config.overwrite:
        raise UserInputError(out, "already exists (pass --force to overwrite it)")
    if config.every < 1:
        raise UserInputError(None, "--every must be at least 1")
    if config.refine_steps < 0:
        raise UserInputError(None, "--refine must be 0 (off) or a number of steps")
    model, manifest = load_model(config.model)
    t0 = time.perf_counter()
    with SessionReader(config.session) as reader:
        if not all(reader.topic_counts.get(t, 0) for t in (topics.COLOR, topics.DEPTH)):
            raise UserInputError(config.session, "has no camera frames (an odometry-only session): nothing to map")
        source = reader.resolve_pose_source(config.pose_source)
        if source is None:
            raise UserInputError(config.session, "has no poses: recover them first (`rnrnav poses`)")
        frames, camera = [], None
        for rgb, depth, K, T, f in progress(posed_frames(reader, source, config.every), None, "read", config.progress):
            frames.append((rgb, depth, K, T))
            camera = camera or {"K": np.asarray(f.K).tolist(), "width": int(f.depth_m.shape[1]),
                                "height": int(f.depth_m.shape[0])}
        truth_fit = fit_ground_truth(reader, source)  # where the data set's truth lies in this map (scoring only)
    if not frames:
        raise UserInputError(config.session, f"no RGB-D frames with a {source!r} pose")
    alignment = session_alignment(frames, config.gravity, config.session)
    walls = None
    if config.align_walls:
        alignment, walls = with_walls_on_grid(alignment, aligned(frames, alignment))
    frames = aligned(frames, alignment)
    points = np.concatenate([world_points(depth, K, T) for _, depth, K, T in frames])
    cams = [T[:3, 3] for *_, T in frames]
    centre = np.mean(cams, axis=0)
    frame = MapFrame.centred_on(float(centre[0]), float(centre[1]), model.config.grid)
    S, N, spent = map_from_frames(model, frames, frame, config.progress)
    occ, occ_origin = occupancy_from_points(points, frame)
    M, refinement = normalized(S, N), None
    if config.refine_steps > 0:
        from workbench.rnrmap.refinement import RefineConfig, refine_map

        rcfg = RefineConfig(steps=config.refine_steps)
        fit = refine_map(model, M, N, frame, frames, rcfg, config.progress)
        M, refinement = fit.M, fit.to_dict(rcfg)
    rnr = RNRMap(M, N, frame, torch.from_numpy(occ), occ_origin, OCC_RESOLUTION_M, {
        "variant": model.config.variant, "model_sha256": model_hash(manifest), "model_config": model.config.to_json(),
        "pose_source": source, "session": str(config.session), "frames": len(frames), "every": config.every,
        "gravity": alignment.to_dict(), "camera": camera, "session_path": str(Path(config.session).resolve()),
        "ground_truth_fit": truth_fit, "refinement": refinement})
    rnr.save(out)
    if config.rrd is not None:
        from recorders import rerun_bridge
        from workbench import rerun_views

        rec = rerun_bridge.open_recording(config.rrd, f"map {out.name}", rerun_views.map_blueprint(), config.connect)
        rerun_views.log_map(rec, pca_rgb(rnr.M, rnr.N), rnr.N.numpy(), occ, frame.grid.cell_m,
                            (frame.origin_x, frame.origin_y), OCC_RESOLUTION_M)
        rerun_bridge.log_trajectory(rec, source, np.array(cams))
        rerun_bridge.close(rec)
    return BuildMapResult(out, len(frames), int((N > 0).sum()), time.perf_counter() - t0, 1000 * spent / len(frames),
                          alignment.to_dict(), outside_share(points, frame), refinement, walls)


def with_walls_on_grid(alignment: GravityAlignment, frames: list[tuple]) -> tuple[GravityAlignment, dict[str, Any]]:
    """The alignment turned about z so the walls the (gravity-aligned) frames see run along x and y, and what
    was found; the alignment as it was where no wall direction stands out."""
    wd = wall_direction(frames)
    found = {"yaw_deg": round(math.degrees(wd.yaw_rad), 3), "strength": round(wd.strength, 3),
             "normals": wd.normals, "turned": wd.found}
    if not wd.found:
        return alignment, found
    turned = dataclasses.replace(alignment, T=turn_about_z(-wd.yaw_rad) @ alignment.T,
                                 walls_yaw_deg=alignment.walls_yaw_deg - math.degrees(wd.yaw_rad))
    return turned, found


def pca_rgb(M: torch.Tensor, N: torch.Tensor) -> np.ndarray:
    """(U, V, 3) uint8: the first three principal components of the observed cells' codes as colours."""
    D, U, V = M.shape
    obs = (N > 0).flatten()
    img = np.zeros((U * V, 3), np.uint8)
    if obs.sum() >= 3:
        X = M.flatten(1).T[obs].double()
        X = X - X.mean(0)
        _, _, Vt = torch.linalg.svd(X, full_matrices=False)
        Y = X @ Vt[:3].T
        lo, hi = Y.quantile(0.02, dim=0), Y.quantile(0.98, dim=0)
        img[obs.numpy()] = ((Y - lo) / (hi - lo + 1e-9)).clamp(0, 1).mul(255).byte().numpy()
    return img.reshape(U, V, 3)
