"""The one module that talks to Rerun. Entity paths are constants so every tool lays data out alike.

Layout (RDF camera, world z up):
  world                         view coordinates
  world/camera                  Transform3D camera-to-world, per frame
  world/camera/image            Pinhole (K, resolution, RDF)
  world/camera/image/rgb        EncodedImage (the session's JPEG/PNG bytes)
  world/camera/image/depth      DepthImage (uint16 mm, meter = 1000)
  world/trajectory/<source>     LineStrips3D of a pose source (ground_truth, orb, ...)
  world/trajectory/<source>_aligned_to_ground_truth
                                a recovered source moved onto the ground truth (SE(3) Umeyama, as eval-traj)
  world/trajectory/odometry     LineStrips3D of wheel odometry, aligned to the world at the first frame
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from recorders import geometry

WORLD = "world"
CAMERA = "world/camera"
IMAGE = "world/camera/image"
RGB = "world/camera/image/rgb"
DEPTH = "world/camera/image/depth"
TRAJECTORY = "world/trajectory"
TIMELINE = "time"
FRAME_TIMELINE = "frame"
APPLICATION_ID = "rnrnav"

TRAJECTORY_COLORS = {"ground_truth": (40, 200, 80), "odometry": (230, 120, 30)}
DEFAULT_TRAJECTORY_COLOR = (60, 140, 240)


def _rr() -> Any:
    import rerun as rr  # heavy: imported only where Rerun is used

    return rr


def open_recording(path: str | Path, recording_name: str) -> Any:
    """A recording stream that saves to `path`, with the session blueprint as default."""
    rr = _rr()
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.save(str(path), default_blueprint=session_blueprint())
    rec.send_recording_name(recording_name)
    rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    return rec


def session_blueprint() -> Any:
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin=WORLD, name="World"),
            rrb.Vertical(
                rrb.Spatial2DView(origin=IMAGE, contents=["$origin/rgb"], name="Colour"),
                rrb.Spatial2DView(origin=IMAGE, contents=["$origin/depth"], name="Depth"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def set_frame_time(rec: Any, stamp_ns: int, index: int) -> None:
    rec.set_time(TIMELINE, timestamp=np.datetime64(int(stamp_ns), "ns"))
    rec.set_time(FRAME_TIMELINE, sequence=int(index))


def log_pinhole(rec: Any, K: np.ndarray, width: int, height: int, static: bool = True) -> None:
    rr = _rr()
    rec.log(IMAGE, rr.Pinhole(image_from_camera=np.asarray(K, dtype=np.float32), resolution=[width, height],
                              camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.3), static=static)


def log_camera_pose(rec: Any, T_world_camera: np.ndarray) -> None:
    rr = _rr()
    t, q = geometry.split_pose(T_world_camera)
    rec.log(CAMERA, rr.Transform3D(translation=t, quaternion=q))


def log_encoded_color(rec: Any, data: bytes, fmt: str) -> None:
    rr = _rr()
    rec.log(RGB, rr.EncodedImage(contents=bytes(data), media_type="image/jpeg" if fmt == "jpeg" else "image/png"))


def log_depth_mm(rec: Any, depth_mm: np.ndarray) -> None:
    rr = _rr()
    rec.log(DEPTH, rr.DepthImage(depth_mm, meter=1000.0, colormap="turbo"))


def log_trajectory(rec: Any, name: str, positions: np.ndarray) -> None:
    """A whole trajectory as one static line strip (the camera pose shows where it is in time)."""
    rr = _rr()
    if len(positions) < 2:
        return
    color = TRAJECTORY_COLORS.get(name, DEFAULT_TRAJECTORY_COLOR)
    rec.log(f"{TRAJECTORY}/{name}", rr.LineStrips3D([np.asarray(positions, dtype=np.float32)], colors=[color],
                                                    radii=[0.01], labels=[name]), static=True)


def aligned_name(name: str, reference: str) -> str:
    """The entity name of a trajectory drawn after alignment: the overlay says it was moved."""
    return f"{name}_aligned_to_{reference}"


def close(rec: Any) -> None:
    rec.flush()
    rec.disconnect()


# --- training logs ------------------------------------------------------------------------------

TRAIN_STEP = "step"


def open_training_log(path: str | Path, name: str) -> Any:
    rr = _rr()
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.save(str(path))
    rec.send_recording_name(name)
    return rec


def log_training_step(rec: Any, step: int, stats: dict[str, float]) -> None:
    rr = _rr()
    rec.set_time(TRAIN_STEP, sequence=int(step))
    for key, value in stats.items():
        rec.log(f"train/{key}", rr.Scalars(float(value)))


def log_training_sample(rec: Any, step: int, target_rgb: np.ndarray, rendered_rgb: np.ndarray) -> None:
    rr = _rr()
    rec.set_time(TRAIN_STEP, sequence=int(step))
    rec.log("train/sample/target", rr.Image(target_rgb))
    rec.log("train/sample/render", rr.Image(rendered_rgb))


# --- maps ---------------------------------------------------------------------------------------

MAP = "world/map"


def log_map(rec: Any, latent_rgb: np.ndarray, weights: np.ndarray, occupancy: np.ndarray, cell_m: float,
            origin_xy: tuple[float, float], occupancy_resolution_m: float) -> None:
    """PCA colours of M, the weight mask N and the occupancy as images, plus M as coloured cells in 3-D.

    Map images are indexed [u, v] = [x, y]; they are logged transposed so that image rows run along y."""
    rr = _rr()
    rec.log(f"{MAP}/latent_pca", rr.Image(np.ascontiguousarray(latent_rgb.transpose(1, 0, 2))), static=True)
    rec.log(f"{MAP}/weights", rr.DepthImage(np.ascontiguousarray(weights.T.astype(np.float32)), colormap="viridis"), static=True)
    palette = np.array([[40, 40, 40], [230, 230, 230], [200, 40, 40]], np.uint8)
    rec.log(f"{MAP}/occupancy", rr.Image(palette[occupancy.clip(0, 2)]), static=True)
    u, v = np.nonzero(weights > 0)
    centres = np.stack([origin_xy[0] + (u + 0.5) * cell_m, origin_xy[1] + (v + 0.5) * cell_m, np.zeros(len(u))], axis=1)
    rec.log(f"{MAP}/cells", rr.Boxes3D(centers=centres, half_sizes=[[cell_m / 2, cell_m / 2, 0.01]] * len(u),
                                         colors=latent_rgb[u, v]), static=True)


def log_keyframes(rec: Any, name: str, positions: np.ndarray) -> None:
    """Keyframe camera centres of a pose source, as points beside its trajectory."""
    rr = _rr()
    rec.log(f"{TRAJECTORY}/{name}/keyframes", rr.Points3D(np.asarray(positions, dtype=np.float32), radii=0.03,
                                                          colors=[TRAJECTORY_COLORS.get(name, DEFAULT_TRAJECTORY_COLOR)]),
            static=True)


# --- localization replays -----------------------------------------------------------------------

LOCALIZATION = "world/localization"
LOCALIZATION_PLOTS = "localization"


def log_localization_step(rec: Any, stamp_ns: int, index: int, estimate: np.ndarray, truth: np.ndarray,
                          error_m: float, error_deg: float, particles: np.ndarray | None = None,
                          weights: np.ndarray | None = None, heatmap: np.ndarray | None = None) -> None:
    """One replayed frame: estimate and truth on the floor (arrows along the heading), particles coloured by
    weight, the heatmap (best heading per cell) as an image, the errors as time series."""
    rr = _rr()
    set_frame_time(rec, stamp_ns, index)
    for name, pose, colour in (("estimate", estimate, (60, 140, 240)), ("ground_truth", truth, (40, 200, 80))):
        origin = [[pose[0], pose[1], 0.02]]
        rec.log(f"{LOCALIZATION}/{name}", rr.Arrows3D(origins=origin, vectors=[[0.4 * np.cos(pose[2]), 0.4 * np.sin(pose[2]), 0]],
                                                      colors=[colour]))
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

NAVIGATION = "world/navigation"


def log_navigation_grid(rec: Any, blocked: np.ndarray, origin_xy: np.ndarray, resolution_m: float) -> None:
    """The planning grid once, as points on the floor (blocked cells only: the free space is what is left)."""
    rr = _rr()
    iy, ix = np.nonzero(blocked[::2, ::2])
    pts = np.column_stack([origin_xy[0] + (2 * ix + 1) * resolution_m, origin_xy[1] + (2 * iy + 1) * resolution_m,
                           np.zeros(len(ix))]).astype(np.float32)
    rec.log(f"{NAVIGATION}/blocked", rr.Points3D(pts, colors=[(90, 90, 90)], radii=resolution_m), static=True)


def log_navigation_step(rec: Any, episode: int, stamp_ns: int, index: int, estimate: np.ndarray, truth: np.ndarray,
                        goal: np.ndarray, goal_estimate: np.ndarray, path: np.ndarray | None, action: str) -> None:
    """One action of an episode: estimated and true base poses (arrows), the goal (true, as localized), the path."""
    rr = _rr()
    set_frame_time(rec, stamp_ns, index)
    base = f"{NAVIGATION}/episode_{episode:02d}"
    for name, pose, colour in (("estimate", estimate, (60, 140, 240)), ("ground_truth", truth, (40, 200, 80))):
        rec.log(f"{base}/{name}", rr.Arrows3D(origins=[[pose[0], pose[1], 0.02]],
                                              vectors=[[0.4 * np.cos(pose[2]), 0.4 * np.sin(pose[2]), 0]], colors=[colour]))
    rec.log(f"{base}/goal", rr.Points3D([[goal[0], goal[1], 0.02], [goal_estimate[0], goal_estimate[1], 0.02]],
                                        colors=[(220, 40, 40), (200, 40, 200)], radii=0.08))
    if path is not None:
        rec.log(f"{base}/path", rr.LineStrips3D([np.column_stack([path, np.full(len(path), 0.01)])],
                                                colors=[(255, 170, 0)]))
    rec.log(f"navigation/episode_{episode:02d}/action", rr.TextLog(action))
