"""`rnrnav render MAP (--pose ... | --frame N)`: an image of the map from any pose and intrinsics.

Poses are given in the map session's own pose frame; the map's gravity alignment takes them into the
map's world. The camera defaults to the map session's, scaled to the requested size.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from recorders import geometry
from recorders.errors import UserInputError
from recorders.pinhole import intrinsics_matrix, kinect_v1_K, scale_intrinsics
from recorders.session.reader import FrameConfig, SessionReader
from workbench.rnrmap.camera import standard_size
from workbench.rnrmap.checkpoint import load_checkpoint, shipped
from workbench.rnrmap.gravity import GravityAlignment
from workbench.rnrmap.mapfile import RNRMap
from workbench.rnrmap.model import RNRMapModel
from workbench.rnrmap.registration import observed

MAX_RAYS = 320 * 240  # rays are cast at half the fx = fy = 128 image; beyond this a render needs gigabytes
FAR_FROM_MAP_M = 2.0


@dataclass(frozen=True)
class RenderConfig:
    map_path: Path
    out: Path
    pose: tuple[float, ...] | None  # tx ty tz qx qy qz qw: camera-to-world, optical frame, session's pose frame
    model: Path | None = None  # None: the shipped checkpoint of the map's variant
    K: tuple[float, float, float, float] | None = None  # fx fy cx cy at `size`; None: the session's camera
    size: tuple[int, int] | None = None  # None: the session's image size
    frame: int | None = None  # render at this session frame's pose instead of `pose`


@dataclass
class RenderResult:
    path: Path
    size: tuple[int, int]
    K: list[float]
    pose_world: list[list[float]]
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"path": str(self.path), "size": list(self.size), "intrinsics": self.K, "T_world_camera": self.pose_world,
                "warnings": self.warnings}


def model_for_map(rnr: RNRMap, model_dir: Path | None) -> RNRMapModel:
    """The checkpoint the map was built with (checked by sha256): a map from another model is refused."""
    d = model_dir if model_dir is not None else shipped(str(rnr.info.get("variant", "rnrmap++")))
    model, manifest = load_checkpoint(d)
    if manifest.get("sha256") != rnr.info.get("model_sha256"):
        raise UserInputError(d, f"this checkpoint did not build the map (map model {str(rnr.info.get('model_sha256'))[:12]}, "
                             f"checkpoint {str(manifest.get('sha256'))[:12]})")
    return model


def map_alignment(rnr: RNRMap) -> GravityAlignment:
    """The map's gravity alignment (maps from before alignment existed were built in the session's frame)."""
    g = rnr.info.get("gravity")
    return GravityAlignment.from_dict(g) if g else GravityAlignment.identity()


@torch.no_grad()
def render_view(model: RNRMapModel, rnr: RNRMap, T_world_camera: np.ndarray, K: np.ndarray, width: int, height: int) -> np.ndarray:
    """(height, width, 3) uint8 at a pose in the map's world: rendered at fx = fy = 128, resized to the camera."""
    w, h, K_std = standard_size(K, width, height)
    if (w // 2) * (h // 2) > MAX_RAYS:
        raise UserInputError(None, f"a {width}x{height} camera with fx {K[0, 0]:g} casts {w // 2}x{h // 2} rays (at half "
                             f"of fx = 128), more than {MAX_RAYS} (memory): use a smaller size or a longer focal length")
    out = model.render(rnr.S[None], rnr.N[None], rnr.frame, torch.from_numpy(K_std).float()[None],
                       torch.from_numpy(T_world_camera).float()[None], h, w)
    rgb = (out["rgb"][0].permute(1, 2, 0).numpy() * 255 + 0.5).astype(np.uint8)
    return cv2.resize(rgb, (width, height), interpolation=cv2.INTER_LINEAR)


def _session_camera(rnr: RNRMap) -> tuple[np.ndarray, tuple[int, int]]:
    cam = rnr.info.get("camera")
    if cam:
        return np.asarray(cam["K"], dtype=np.float64), (int(cam["width"]), int(cam["height"]))
    return kinect_v1_K(), (640, 480)  # maps from before the camera was stored


def _camera(rnr: RNRMap, config: RenderConfig) -> tuple[np.ndarray, tuple[int, int]]:
    K0, size0 = _session_camera(rnr)
    size = config.size or size0
    if config.K is not None:
        return intrinsics_matrix(*config.K), size
    return scale_intrinsics(K0, size[0] / size0[0], size[1] / size0[1]), size


def _frame_pose(rnr: RNRMap, index: int) -> np.ndarray:
    """The pose (session frame) of the index-th posed RGB-D frame of the map's session."""
    path = Path(str(rnr.info.get("session_path") or rnr.info.get("session", "")))
    if not path.is_file():
        raise UserInputError(path, "the map's session is not there any more: render with --pose instead of --frame")
    if index < 0:
        raise UserInputError(None, "--frame must be 0 or more")
    count = 0
    with SessionReader(path) as reader:
        for f in reader.frames(FrameConfig(pose_source=str(rnr.info.get("pose_source", "auto")), require_pose=True)):
            if count == index:
                return f.T_world_camera
            count += 1
    raise UserInputError(path, f"has only {count} posed RGB-D frames; --frame {index} is not one of them")


def _pose_from_args(pose: tuple[float, ...]) -> np.ndarray:
    if len(pose) != 7 or not np.all(np.isfinite(pose)):
        raise UserInputError(None, "--pose needs 7 finite numbers: tx ty tz qx qy qz qw")
    q = np.array(pose[3:])
    if np.linalg.norm(q) < 1e-6:
        raise UserInputError(None, "--pose has a zero quaternion (qx qy qz qw = 0 0 0 0): no rotation is defined")
    return geometry.pose_matrix(np.array(pose[:3]), q / np.linalg.norm(q))


def distance_to_map(rnr: RNRMap, xy: np.ndarray) -> float:
    """Metres from a point to the nearest observed cell centre of the map."""
    u, v = np.nonzero(observed(rnr.N).numpy())
    if len(u) == 0:
        return float("inf")
    s = rnr.frame.grid.cell_m
    centres = np.stack([rnr.frame.origin_x + (u + 0.5) * s, rnr.frame.origin_y + (v + 0.5) * s], axis=1)
    return float(np.min(np.linalg.norm(centres - xy, axis=1)))


def render_map(config: RenderConfig) -> RenderResult:
    rnr = RNRMap.load(config.map_path)
    if config.frame is not None:
        T_session = _frame_pose(rnr, config.frame)
    elif config.pose is not None:
        T_session = _pose_from_args(config.pose)
    else:
        raise UserInputError(None, "give --pose or --frame")
    T = map_alignment(rnr).apply(T_session)
    K, (width, height) = _camera(rnr, config)
    model = model_for_map(rnr, config.model)
    warnings = []
    far = distance_to_map(rnr, T[:2, 3])
    if far > FAR_FROM_MAP_M:
        warnings.append(f"the camera is {far:.1f} m from the nearest mapped cell: expect an empty render")
    rgb = render_view(model, rnr, T, K, width, height)
    out = Path(config.out)
    if not cv2.imwrite(str(out), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise UserInputError(out, "cannot write the image (unknown extension or unwritable folder)")
    return RenderResult(out, (width, height), [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])],
                        T.tolist(), warnings)
