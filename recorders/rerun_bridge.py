"""The session side of Rerun: open a recording (to a file, and to a running viewer with --connect),
the camera, its images, trajectories, keyframes; the session blueprint. Entity paths come from
rerun_layout.py; maps, localization, navigation and training are logged by workbench/rerun_views.py
(recorders know sessions, not maps).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from recorders import geometry

from recorders.rerun_layout import (APPLICATION_ID, CAMERA, DEPTH, FRAME_TIMELINE, IMAGE, RGB, TIMELINE,  # noqa: F401
                                    TRAJECTORY, WORLD)

TRAJECTORY_COLORS = {"ground_truth": (40, 200, 80), "odometry": (230, 120, 30)}
DEFAULT_TRAJECTORY_COLOR = (60, 140, 240)


def _rr() -> Any:
    import rerun as rr  # heavy: imported only where Rerun is used

    return rr


def open_recording(path: str | Path, recording_name: str, blueprint: Any = None, connect: str | None = None) -> Any:
    """A recording stream saved to `path` (and streamed to the viewer at `connect`, a rerun+http://... URL),
    with the command's blueprint (the session blueprint by default)."""
    rr = _rr()
    rec = rr.RecordingStream(APPLICATION_ID)
    blueprint = blueprint if blueprint is not None else session_blueprint()
    if connect:
        rec.set_sinks(rr.FileSink(str(path)), rr.GrpcSink(connect), default_blueprint=blueprint)
    else:
        rec.save(str(path), default_blueprint=blueprint)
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


def log_keyframes(rec: Any, name: str, positions: np.ndarray) -> None:
    """Keyframe camera centres of a pose source, as points beside its trajectory."""
    rr = _rr()
    rec.log(f"{TRAJECTORY}/{name}/keyframes", rr.Points3D(np.asarray(positions, dtype=np.float32), radii=0.03,
                                                          colors=[TRAJECTORY_COLORS.get(name, DEFAULT_TRAJECTORY_COLOR)]),
            static=True)
