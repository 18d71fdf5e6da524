"""`rnrnav render MAP --pose ...`: an image of the map from any pose and intrinsics."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from recorders import geometry
from recorders.errors import UserInputError
from workbench.rnrmap.camera import standard_size
from workbench.rnrmap.checkpoint import load_checkpoint, shipped
from workbench.rnrmap.mapfile import RNRMap
from workbench.rnrmap.model import RNRMapModel

KINECT_K = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])


@dataclass(frozen=True)
class RenderConfig:
    map_path: Path
    out: Path
    pose: tuple[float, ...]  # tx ty tz qx qy qz qw: camera-to-world, optical frame
    model: Path | None = None  # None: the shipped checkpoint of the map's variant
    K: tuple[float, float, float, float] = (525.0, 525.0, 319.5, 239.5)
    size: tuple[int, int] = (640, 480)


def model_for_map(rnr: RNRMap, model_dir: Path | None) -> RNRMapModel:
    """The checkpoint the map was built with (checked by sha256): a map from another model is refused."""
    d = model_dir if model_dir is not None else shipped(str(rnr.info.get("variant", "rnrmap++")))
    model, manifest = load_checkpoint(d)
    if manifest.get("sha256") != rnr.info.get("model_sha256"):
        raise UserInputError(d, f"this checkpoint did not build the map (map model {str(rnr.info.get('model_sha256'))[:12]}, "
                             f"checkpoint {str(manifest.get('sha256'))[:12]})")
    return model


@torch.no_grad()
def render_view(model: RNRMapModel, rnr: RNRMap, T_world_camera: np.ndarray, K: np.ndarray, width: int, height: int) -> np.ndarray:
    """(height, width, 3) uint8: rendered at fx = fy = 128 and resized to the requested camera."""
    w, h, K_std = standard_size(K, width, height)
    out = model.render(rnr.S[None], rnr.N[None], rnr.frame, torch.from_numpy(K_std).float()[None],
                       torch.from_numpy(T_world_camera).float()[None], h, w)
    rgb = (out["rgb"][0].permute(1, 2, 0).numpy() * 255 + 0.5).astype(np.uint8)
    return cv2.resize(rgb, (width, height), interpolation=cv2.INTER_LINEAR)


def render_map(config: RenderConfig) -> Path:
    if len(config.pose) != 7 or not np.all(np.isfinite(config.pose)):
        raise UserInputError(None, "--pose needs 7 finite numbers: tx ty tz qx qy qz qw")
    T = geometry.pose_matrix(np.array(config.pose[:3]), np.array(config.pose[3:]))
    rnr = RNRMap.load(config.map_path)
    model = model_for_map(rnr, config.model)
    fx, fy, cx, cy = config.K
    rgb = render_view(model, rnr, T, np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), *config.size)
    out = Path(config.out)
    if not cv2.imwrite(str(out), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise UserInputError(out, "cannot write the image (unknown extension or unwritable folder)")
    return out
