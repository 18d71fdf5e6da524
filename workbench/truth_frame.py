"""Ground truth in a map's world. A map built from recovered poses lives in their frame (anchored at the
survey's first pose), not the data set's or the simulator's: to score a replay or an episode on it, the
referee needs the rigid transform from the ground truth's world to the map's. `build-map` fits it once,
on the survey's frames that carry both (Umeyama, no scale), and stores it in the map; every scorer reads
it from there. The localizers and the navigator never see it."""

from __future__ import annotations

from typing import Any

import numpy as np

from recorders.alignment import DISPLAY_TOLERANCE_NS, DegenerateAlignmentError, umeyama
from recorders.errors import UserInputError
from recorders.session import topics
from recorders.session.reader import SessionReader

MIN_COMMON_FRAMES = 3


def fit_ground_truth(reader: SessionReader, source: str) -> dict[str, Any] | None:
    """{"T": 4x4 ground-truth world -> `source`'s world, "rmse_m", "frames"}, or None where the session has no
    ground truth (or `source` is the ground truth)."""
    if source == topics.GROUND_TRUTH_SOURCE or topics.GROUND_TRUTH_SOURCE not in reader.pose_sources():
        return None
    truth, est = reader.trajectory(topics.GROUND_TRUTH_SOURCE), reader.trajectory(source)
    # mocap or a bag's truth runs on its own clock: each recovered pose against the truth at its stamp
    at, valid = truth.sample(est.stamps_ns, DISPLAY_TOLERANCE_NS)
    if valid.sum() < MIN_COMMON_FRAMES:
        return None
    src, dst = at[valid][:, :3, 3], est.poses[valid][:, :3, 3]
    try:
        R, t, _ = umeyama(src, dst)
    except DegenerateAlignmentError:  # a survey standing still or driving one straight line
        return None
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    rmse = float(np.sqrt(np.mean(np.sum((src @ R.T + t - dst) ** 2, axis=1))))
    return {"T": T.tolist(), "rmse_m": round(rmse, 4), "frames": int(valid.sum())}


def ground_truth_to_map(info: dict[str, Any], map_path: Any) -> np.ndarray:
    """The 4 x 4 taking ground-truth poses into the map's (gravity-aligned) world."""
    gravity = np.asarray(info["gravity"]["T"], dtype=np.float64)
    if info.get("pose_source") == topics.GROUND_TRUTH_SOURCE:
        return gravity
    fit = info.get("ground_truth_fit")
    if fit is None:
        raise UserInputError(map_path, f"was built from {info.get('pose_source')!r} poses, and its session's ground truth "
                             "could not be fitted to them (none, too few poses within 20 ms, a survey on one line, or "
                             "an older map): ground truth cannot be placed in its world to score against")
    return gravity @ np.asarray(fit["T"], dtype=np.float64)
