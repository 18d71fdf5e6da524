"""What the workbench draws in Rerun: RNR-Map++ maps, localization replays (estimate, truth, particles,
heatmap, errors), navigation episodes and training curves, each command with its own blueprint. Paths
come from recorders/rerun_layout.py; opening a recording, cameras and trajectories from
recorders/rerun_bridge.py."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from recorders.rerun_bridge import open_recording, set_frame_time
from recorders.rerun_layout import (APPLICATION_ID, FRAME_TIMELINE, LOCALIZATION, LOCALIZATION_PLOTS, MAP,
                                    NAVIGATION, NAVIGATION_LOG, TRAIN, TRAIN_STEP, TRAJECTORY, WORLD, episode)

ESTIMATE_COLOUR, TRUTH_COLOUR = (60, 140, 240), (40, 200, 80)
MAP_IMAGES = ("latent_pca", "weights", "occupancy")  # images of the grid: 2-D views, not the 3-D scene
SCENE = ["+ $origin/**"] + [f"- /{MAP}/{name}" for name in MAP_IMAGES]


def _rr() -> Any:
    import rerun as rr

    return rr


# --- blueprints: one per command ------------------------------------------------------------------

def map_blueprint() -> Any:
    """build-map: the cells and trajectory in 3-D beside the images of M, N and the occupancy."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial3DView(origin=WORLD, contents=SCENE, name="Map and trajectory"),
        rrb.Vertical(rrb.Spatial2DView(origin=f"{MAP}/latent_pca", name="Codes M (PCA)"),
                     rrb.Spatial2DView(origin=f"{MAP}/weights", name="Weights N"),
                     rrb.Spatial2DView(origin=f"{MAP}/occupancy", name="Occupancy")),
        column_shares=[3, 2]), collapse_panels=True)


def localization_blueprint() -> Any:
    """localize: the floor with estimate, truth and particles; the heatmap; the errors over frames."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial3DView(origin=WORLD, contents=SCENE, name="Estimate, truth, particles"),
        rrb.Vertical(rrb.Spatial2DView(origin=f"{LOCALIZATION_PLOTS}/heatmap", name="Heatmap H (best heading)"),
                     rrb.TimeSeriesView(origin=LOCALIZATION_PLOTS, contents=["$origin/error_m"], name="Position error (m)"),
                     rrb.TimeSeriesView(origin=LOCALIZATION_PLOTS, contents=["$origin/error_deg"],
                                        name="Heading error (deg)")),
        column_shares=[3, 2]), rrb.TimePanel(timeline=FRAME_TIMELINE), collapse_panels=True)


def navigation_blueprint() -> Any:
    """navigate: the planning grid with every episode's poses, goals and paths; the actions taken."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial3DView(origin=NAVIGATION, name="Episodes on the planning grid"),
        rrb.TextLogView(origin=NAVIGATION_LOG, name="Actions"), column_shares=[3, 1]),
        rrb.TimePanel(timeline=FRAME_TIMELINE), collapse_panels=True)


def training_blueprint() -> Any:
    import rerun.blueprint as rrb

    return rrb.Blueprint(rrb.Horizontal(
        rrb.TimeSeriesView(origin=TRAIN, name="Losses and PSNR"),
        rrb.Vertical(rrb.Spatial2DView(origin=f"{TRAIN}/sample/target", name="Target"),
                     rrb.Spatial2DView(origin=f"{TRAIN}/sample/render", name="Render"))),
        rrb.TimePanel(timeline=TRAIN_STEP), collapse_panels=True)


# --- maps ---------------------------------------------------------------------------------------

def log_map(rec: Any, latent_rgb: np.ndarray, weights: np.ndarray, occupancy: np.ndarray, cell_m: float,
            origin_xy: tuple[float, float], occupancy_resolution_m: float) -> None:
    """PCA colours of M, the weight mask N and the occupancy as images, plus M as coloured cells in 3-D.

    Map images are indexed [u, v] = [x, y]; they are logged transposed so that image rows run along y."""
    rr = _rr()
    rec.log(f"{MAP}/latent_pca", rr.Image(np.ascontiguousarray(latent_rgb.transpose(1, 0, 2))), static=True)
    rec.log(f"{MAP}/weights", rr.DepthImage(np.ascontiguousarray(weights.T.astype(np.float32)), colormap="viridis"),
            static=True)
    palette = np.array([[40, 40, 40], [230, 230, 230], [200, 40, 40]], np.uint8)
    rec.log(f"{MAP}/occupancy", rr.Image(palette[occupancy.clip(0, 2)]), static=True)
    u, v = np.nonzero(weights > 0)
    centres = np.stack([origin_xy[0] + (u + 0.5) * cell_m, origin_xy[1] + (v + 0.5) * cell_m, np.zeros(len(u))], axis=1)
    rec.log(f"{MAP}/cells", rr.Boxes3D(centers=centres, half_sizes=[[cell_m / 2, cell_m / 2, 0.01]] * len(u),
                                       colors=latent_rgb[u, v]), static=True)


# --- localization replays -----------------------------------------------------------------------

def _pose_arrow(pose: np.ndarray) -> dict[str, list]:
    return {"origins": [[pose[0], pose[1], 0.02]], "vectors": [[0.4 * np.cos(pose[2]), 0.4 * np.sin(pose[2]), 0]]}


def log_localization_step(rec: Any, stamp_ns: int, index: int, estimate: np.ndarray, truth: np.ndarray,
                          error_m: float, error_deg: float, particles: np.ndarray | None = None,
                          weights: np.ndarray | None = None, heatmap: np.ndarray | None = None) -> None:
    """One replayed frame: estimate and truth on the floor (arrows along the heading), particles coloured by
    weight, the heatmap (best heading per cell) as an image, the errors as time series."""
    rr = _rr()
    set_frame_time(rec, stamp_ns, index)
    for name, pose, colour in (("estimate", estimate, ESTIMATE_COLOUR), ("ground_truth", truth, TRUTH_COLOUR)):
        rec.log(f"{LOCALIZATION}/{name}", rr.Arrows3D(**_pose_arrow(pose), colors=[colour]))
    if particles is not None and weights is not None:
        w = weights / max(float(weights.max()), 1e-12)
        colours = np.column_stack([255 * w, 80 + 0 * w, 255 * (1 - w)]).astype(np.uint8)
        pts = np.column_stack([particles[:, :2], np.full(len(particles), 0.01)]).astype(np.float32)
        rec.log(f"{LOCALIZATION}/particles", rr.Points3D(pts, colors=colours, radii=0.03))
    if heatmap is not None:
        rec.log(f"{LOCALIZATION_PLOTS}/heatmap", rr.DepthImage(heatmap, colormap="turbo"))
    rec.log(f"{LOCALIZATION_PLOTS}/error_m", rr.Scalars(float(error_m)))
    rec.log(f"{LOCALIZATION_PLOTS}/error_deg", rr.Scalars(float(error_deg)))


# --- navigation episodes ------------------------------------------------------------------------

def log_navigation_grid(rec: Any, blocked: np.ndarray, origin_xy: np.ndarray, resolution_m: float) -> None:
    """The planning grid once, as points on the floor (blocked cells only: the free space is what is left)."""
    rr = _rr()
    iy, ix = np.nonzero(blocked[::2, ::2])
    pts = np.column_stack([origin_xy[0] + (2 * ix + 1) * resolution_m, origin_xy[1] + (2 * iy + 1) * resolution_m,
                           np.zeros(len(ix))]).astype(np.float32)
    rec.log(f"{NAVIGATION}/blocked", rr.Points3D(pts, colors=[(90, 90, 90)], radii=resolution_m), static=True)


def log_navigation_step(rec: Any, index_of_episode: int, stamp_ns: int, index: int, estimate: np.ndarray,
                        truth: np.ndarray, goal: np.ndarray, goal_estimate: np.ndarray, path: np.ndarray | None,
                        action: str) -> None:
    """One action of an episode: estimated and true base poses (arrows), the goal (true, as localized), the path."""
    rr = _rr()
    set_frame_time(rec, stamp_ns, index)
    base = f"{NAVIGATION}/{episode(index_of_episode)}"
    for name, pose, colour in (("estimate", estimate, ESTIMATE_COLOUR), ("ground_truth", truth, TRUTH_COLOUR)):
        rec.log(f"{base}/{name}", rr.Arrows3D(**_pose_arrow(pose), colors=[colour]))
    rec.log(f"{base}/goal", rr.Points3D([[goal[0], goal[1], 0.02], [goal_estimate[0], goal_estimate[1], 0.02]],
                                        colors=[(220, 40, 40), (200, 40, 200)], radii=0.08))
    if path is not None:
        rec.log(f"{base}/path", rr.LineStrips3D([np.column_stack([path, np.full(len(path), 0.01)])],
                                                colors=[(255, 170, 0)]))
    rec.log(f"{NAVIGATION_LOG}/{episode(index_of_episode)}/action", rr.TextLog(action))


# --- training logs ------------------------------------------------------------------------------

def open_training_log(path: str | Path, name: str, connect: str | None = None) -> Any:
    rr = _rr()
    rec = rr.RecordingStream(APPLICATION_ID)
    if connect:
        rec.set_sinks(rr.FileSink(str(path)), rr.GrpcSink(connect), default_blueprint=training_blueprint())
    else:
        rec.save(str(path), default_blueprint=training_blueprint())
    rec.send_recording_name(name)
    return rec


def log_training_step(rec: Any, step: int, stats: dict[str, float]) -> None:
    rr = _rr()
    rec.set_time(TRAIN_STEP, sequence=int(step))
    for key, value in stats.items():
        rec.log(f"{TRAIN}/{key}", rr.Scalars(float(value)))


def log_training_sample(rec: Any, step: int, target_rgb: np.ndarray, rendered_rgb: np.ndarray) -> None:
    rr = _rr()
    rec.set_time(TRAIN_STEP, sequence=int(step))
    rec.log(f"{TRAIN}/sample/target", rr.Image(target_rgb))
    rec.log(f"{TRAIN}/sample/render", rr.Image(rendered_rgb))


__all__ = ["open_recording", "map_blueprint", "localization_blueprint", "navigation_blueprint", "training_blueprint",
           "log_map", "log_localization_step", "log_navigation_grid", "log_navigation_step", "open_training_log",
           "log_training_step", "log_training_sample", "TRAJECTORY"]
