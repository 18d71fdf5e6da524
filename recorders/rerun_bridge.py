"""The one module that talks to Rerun. Entity paths are constants so every tool lays data out alike.

Layout (RDF camera, world z up):
  world                         view coordinates
  world/camera                  Transform3D camera-to-world, per frame
  world/camera/image            Pinhole (K, resolution, RDF)
  world/camera/image/rgb        EncodedImage (the session's JPEG/PNG bytes)
  world/camera/image/depth      DepthImage (uint16 mm, meter = 1000)
  world/trajectory/<source>     LineStrips3D of a pose source (ground_truth, orb, ...)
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


def close(rec: Any) -> None:
    rec.flush()
    rec.disconnect()
