"""`--method colmap`: pycolmap refinement (SIFT features, exhaustive matching, triangulation from the ORB
poses, bundle adjustment) of a subset of frames, with metric scale fixed by the measured depth.

The refined frames are placed back into the ORB world frame (rigid alignment of their centres after
the depth-derived scale), and every other frame moves with its nearest refined neighbour.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2  # before pycolmap: both bundle image libraries, and cv2 must bind its own
import numpy as np
import pycolmap

from recorders import geometry
from recorders.alignment import umeyama
from recorders.errors import UserInputError
from recorders.native_output import captured_output
from recorders.session.reader import FrameConfig, SessionReader

MAX_IMAGES = 60


def refine_with_colmap(reader: SessionReader, stamps: list[int], poses: dict[int, np.ndarray]) -> tuple[dict[int, np.ndarray], dict[str, Any]]:
    if len(poses) < 3:
        raise UserInputError(reader.path, "ORB tracked fewer than 3 frames: nothing for pycolmap to refine")
    # COLMAP's progress logging would drown the command's own output: errors only.
    pycolmap.logging.minloglevel = 2
    pycolmap.logging.stderrthreshold = 2
    pycolmap.logging.verbose_level = 0
    tracked = sorted(poses)
    step = max(1, int(np.ceil(len(tracked) / MAX_IMAGES)))
    chosen = set(tracked[::step])
    t0 = time.perf_counter()
    root = Path(tempfile.mkdtemp(prefix="rnrnav-colmap-"))
    try:
        (root / "images").mkdir()
        depth_of: dict[str, np.ndarray] = {}
        index_of: dict[str, int] = {}
        K = None
        for f in reader.frames(FrameConfig(pose_source="none")):
            if f.index not in chosen:
                continue
            name = f"{f.index:06d}.jpg"
            cv2.imwrite(str(root / "images" / name), cv2.cvtColor(f.color, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 95])
            depth_of[name], index_of[name], K = f.depth_m, f.index, f.K
        db = root / "database.db"
        opts = pycolmap.ImageReaderOptions()
        opts.camera_model = "PINHOLE"
        opts.camera_params = f"{K[0, 0]},{K[1, 1]},{K[0, 2]},{K[1, 2]}"
        pycolmap.extract_features(db, root / "images", camera_mode=pycolmap.CameraMode.SINGLE, reader_options=opts,
                                  device=pycolmap.Device.cpu)
        pycolmap.match_exhaustive(db, device=pycolmap.Device.cpu)
        database = pycolmap.Database.open(str(db))
        cameras, images = database.read_all_cameras(), database.read_all_images()
        database.close()
        rec = pycolmap.Reconstruction()
        rec.add_camera_with_trivial_rig(cameras[0])
        for im in images:
            T_cw = geometry.invert(poses[index_of[im.name]])
            rec.add_image_with_trivial_frame(pycolmap.Image(name=im.name, camera_id=im.camera_id, image_id=im.image_id),
                                             pycolmap.Rigid3d(pycolmap.Rotation3d(T_cw[:3, :3]), T_cw[:3, 3]))
        (root / "sparse").mkdir()
        rec = pycolmap.triangulate_points(rec, db, root / "images", root / "sparse")
        before = rec.compute_mean_reprojection_error()
        ba = pycolmap.BundleAdjustmentOptions()
        ba.refine_focal_length = ba.refine_principal_point = ba.refine_extra_params = False
        ba.print_summary = False
        with captured_output():  # its heading and timer lines bypass pycolmap.logging
            pycolmap.bundle_adjustment(rec, ba)
        after = rec.compute_mean_reprojection_error()
        refined: dict[int, np.ndarray] = {}
        ratios = []
        for im in rec.images.values():
            M = im.cam_from_world().matrix() if callable(im.cam_from_world) else im.cam_from_world.matrix()
            T_cw = np.vstack([M, [0, 0, 0, 1]])
            refined[index_of[im.name]] = geometry.invert(T_cw)
            depth = depth_of[im.name]
            for p2 in im.get_observation_points2D():
                X = rec.points3D[p2.point3D_id].xyz
                z = (T_cw[:3, :3] @ X + T_cw[:3, 3])[2]
                u, v = int(round(p2.xy[0])), int(round(p2.xy[1]))
                if 0 <= v < depth.shape[0] and 0 <= u < depth.shape[1] and depth[v, u] > 0 and z > 0:
                    ratios.append(depth[v, u] / z)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    if len(refined) < 3 or len(ratios) < 20:
        raise UserInputError(reader.path, f"pycolmap refined only {len(refined)} images with {len(ratios)} depth checks")
    scale = float(np.median(ratios))
    ids = sorted(refined)
    for i in ids:
        refined[i] = refined[i].copy()
        refined[i][:3, 3] *= scale
    R, t, _ = umeyama(np.array([refined[i][:3, 3] for i in ids]), np.array([poses[i][:3, 3] for i in ids]))
    align = np.eye(4)
    align[:3, :3], align[:3, 3] = R, t
    refined = {i: align @ refined[i] for i in ids}
    out = {}
    anchors = np.array(ids)
    for i in tracked:  # every frame follows its nearest refined frame
        a = int(anchors[np.argmin(np.abs(anchors - i))])
        out[i] = refined[a] @ geometry.invert(poses[a]) @ poses[i]
    return out, {"colmap_images": len(refined), "colmap_points": rec.num_points3D(),
                 "reprojection_px_before_ba": round(before, 3), "reprojection_px_after_ba": round(after, 3),
                 "depth_scale": round(scale, 5), "colmap_s": round(time.perf_counter() - t0, 1)}
