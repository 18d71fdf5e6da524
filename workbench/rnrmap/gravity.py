"""Gravity alignment: the rigid transform that takes a session's pose frame to the map's world
(z up, the floor at z = 0), estimated from the data rather than assumed.

The up direction starts from the cameras (a handheld or mounted Kinect is held near upright: the
mean of their optical -y axes), is refined by the dominant horizontal plane among the depth points
(RANSAC, normals within 45 degrees of that guess: floor, desk or any level surface gives the same
normal), and the floor is the lowest well-supported level plane below the cameras.

A frame already level (within Z_UP_TOLERANCE_DEG) is kept, only its floor moved to z = 0: a robot's or a
simulator's world means something (landmarks, goals). An estimated frame is arbitrary (the first
camera's, a data set's), so it is made canonical like a robot's odom frame: the first camera above the
origin, heading along +x. The same session in any rigid frame then gives the same map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from recorders.errors import UserInputError
from recorders.pinhole import backproject

Z_UP_TOLERANCE_DEG = 3.0  # a frame this close to level is kept unrotated (only the floor height is fixed): the plane fit is good to 1-2 degrees
MIN_CAMERA_AGREEMENT = 0.5  # |mean of the cameras' up vectors|: below this they point in all directions
PLANE_INLIER_M = 0.03
MIN_PLANE_SHARE = 0.05  # the level plane must hold this share of the points
MIN_FLOOR_SHARE = 0.01  # the floor band must hold this share of the points
RANSAC_ITERATIONS = 300  # at least; more until the best plane so far would have been found (RANSAC_CONFIDENCE)
RANSAC_MAX_ITERATIONS = 5000  # about 0.3 s on 20,000 points
RANSAC_CONFIDENCE = 0.999  # chance that a plane holding the best plane's share of the points was sampled once
LOW_BELOW_CAMERAS_M = 0.3  # RANSAC draws its planes through points this far below the cameras (along their up)


@dataclass(frozen=True)
class GravityAlignment:
    """T (4, 4) maps the pose source's frame to the map's world; `method` says how it was found."""

    T: np.ndarray
    method: str  # "estimated", "level" (source already z-up: floor shift only) or "kept" (told so)
    tilt_deg: float  # angle between the source's z axis and the estimated up
    floor_points_share: float
    walls_yaw_deg: float = 0.0  # the turn about z T includes, so the walls run along the grid (--align-walls)

    def apply(self, T_world_camera: np.ndarray) -> np.ndarray:
        return self.T @ T_world_camera

    def to_dict(self) -> dict[str, Any]:
        return {"T": self.T.tolist(), "method": self.method, "tilt_deg": round(self.tilt_deg, 3),
                "floor_points_share": round(self.floor_points_share, 4), "walls_yaw_deg": round(self.walls_yaw_deg, 3)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "GravityAlignment":
        return cls(np.asarray(data["T"], dtype=np.float64), str(data["method"]), float(data["tilt_deg"]),
                   float(data["floor_points_share"]), float(data.get("walls_yaw_deg", 0.0)))

    @classmethod
    def identity(cls) -> "GravityAlignment":
        return cls(np.eye(4), "kept", 0.0, 0.0)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector a to unit vector b (no spin about b)."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v, c = np.cross(a, b), float(np.dot(a, b))
    if c < -1 + 1e-9:  # opposite: half a turn about any axis perpendicular to a
        axis = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def _level_plane_normal(points: np.ndarray, up0: np.ndarray, rng: np.random.Generator,
                        low: np.ndarray | None = None) -> tuple[np.ndarray, float] | None:
    """Normal (pointing along up0) and inlier share of the best plane whose normal is within 45 degrees of up0.

    Planes are drawn through three of the `low` points (those well below the cameras, where the floor is) and
    scored by their inliers less the points lying under them: nothing lies under a floor, while a plane
    slanted through a corner or a sofa has points on both sides (one held 11 % of an apartment drive's points,
    the floor 8 %). Drawn until a plane with the best one's share of the low points would have been drawn with
    RANSAC_CONFIDENCE: a fixed 300 draws missed a floor holding 23 % of a 4 s survey's points."""
    n_pts = len(points)
    pool = np.flatnonzero(low) if low is not None and int(np.sum(low)) >= 100 else np.arange(n_pts)
    best, best_score, best_count = None, 0, 0
    cos45 = math.cos(math.radians(45))
    needed, it = RANSAC_ITERATIONS, 0
    while it < min(needed, RANSAC_MAX_ITERATIONS):
        it += 1
        p = points[rng.choice(pool, 3, replace=False)]
        n = np.cross(p[1] - p[0], p[2] - p[0])
        norm = np.linalg.norm(n)
        if norm < 1e-9:
            continue
        n /= norm
        if np.dot(n, up0) < 0:
            n = -n
        if np.dot(n, up0) < cos45:
            continue
        d = (points - p[0]) @ n
        inlier = np.abs(d) < PLANE_INLIER_M
        count = int(inlier.sum())
        score = count - int((d < -2 * PLANE_INLIER_M).sum())
        if score > best_score:
            best, best_score, best_count = (n, p[0]), score, count
            w3 = (inlier[pool].sum() / len(pool)) ** 3
            needed = max(RANSAC_ITERATIONS, math.ceil(math.log(1 - RANSAC_CONFIDENCE) / math.log1p(-w3))) if w3 < 1 else 0
    if best is None or best_count < MIN_PLANE_SHARE * n_pts:
        return None
    n, p0 = best
    inliers = points[np.abs((points - p0) @ n) < PLANE_INLIER_M]
    centred = inliers - inliers.mean(0)
    n = np.linalg.svd(centred, full_matrices=False)[2][-1]  # least-squares refit on the inliers
    return (n if np.dot(n, up0) > 0 else -n), best_count / n_pts


def estimate_alignment(T_world_camera: np.ndarray, points: np.ndarray, seed: int = 0) -> GravityAlignment:
    """From camera poses (N, 4, 4) and depth points (P, 3) in the pose source's frame.
    Raises ValueError (saying why) when the up direction or the floor cannot be found."""
    if len(T_world_camera) == 0 or len(points) < 100:
        raise ValueError("too few posed frames or depth points to find the floor")
    ups = -T_world_camera[:, :3, 1]
    mean_up = ups.mean(0)
    if np.linalg.norm(mean_up) < MIN_CAMERA_AGREEMENT:
        raise ValueError(f"cannot tell which way is up: the cameras point in all directions "
                         f"(agreement {np.linalg.norm(mean_up):.2f} < {MIN_CAMERA_AGREEMENT})")
    up0 = mean_up / np.linalg.norm(mean_up)
    rng = np.random.default_rng(seed)
    if len(points) > 20000:
        points = points[rng.choice(len(points), 20000, replace=False)]
    low = points @ up0 < np.median(T_world_camera[:, :3, 3] @ up0) - LOW_BELOW_CAMERAS_M
    plane = _level_plane_normal(points, up0, rng, low)
    if plane is None:
        raise ValueError("cannot tell which way is up: no level surface (floor, table) among the depth points")
    up, _ = plane
    heights = points @ up
    cams = T_world_camera[:, :3, 3] @ up
    below = heights[heights < np.median(cams) - 0.2]
    floor = _floor_height(below, len(points))
    if floor is None:
        raise ValueError("no floor seen: no level plane below the cameras holds enough depth points")
    floor_z, share = floor
    tilt = math.degrees(math.acos(float(np.clip(up[2], -1, 1))))
    T = np.eye(4)
    if tilt < Z_UP_TOLERANCE_DEG:
        method = "level"
        floor_z = float(np.median(points[np.abs(heights - floor_z) < PLANE_INLIER_M][:, 2]))
        T[2, 3] = -floor_z
    else:
        method = "estimated"
        R = rotation_between(up, np.array([0.0, 0.0, 1.0]))
        first = T_world_camera[0]
        heading = R @ first[:3, 2]  # the first camera's optical axis, levelled
        yaw = math.atan2(heading[1], heading[0]) if np.hypot(heading[0], heading[1]) > 1e-6 else 0.0
        c, s = math.cos(-yaw), math.sin(-yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ R
        T[:3, :3] = R
        T[:3, 3] = -R @ first[:3, 3]  # x, y: the first camera above the origin
        T[2, 3] = -floor_z  # z: (R p)_z = up . p, so the floor lands at 0
    return GravityAlignment(T, method, tilt, share)


def _floor_height(heights: np.ndarray, total: int) -> tuple[float, float] | None:
    """The lowest 2 cm band (with its neighbours) holding at least MIN_FLOOR_SHARE of all points."""
    if len(heights) == 0:
        return None
    bins = np.arange(heights.min(), heights.max() + 0.04, 0.02)
    counts, edges = np.histogram(heights, bins=bins)
    band = np.convolve(counts, np.ones(3), mode="same")
    for i, c in enumerate(band):
        if c >= MIN_FLOOR_SHARE * total:
            lo, hi = max(0, i - 1), min(len(counts), i + 2)
            j = lo + int(np.argmax(counts[lo:hi]))  # the peak of that band
            centre = 0.5 * (edges[j] + edges[j + 1])
            near = heights[np.abs(heights - centre) < PLANE_INLIER_M]
            return float(np.median(near)), len(near) / total
    return None


def alignment_for(T_world_camera: np.ndarray, points: np.ndarray, mode: str, session: Any) -> GravityAlignment:
    """`mode` "auto" estimates (one clear line naming the session when it cannot), "keep" trusts the source."""
    if mode == "keep":
        return GravityAlignment.identity()
    if mode != "auto":
        raise UserInputError(None, f"--gravity must be auto or keep, not {mode!r}")
    try:
        return estimate_alignment(T_world_camera, points)
    except ValueError as exc:
        raise UserInputError(session, f"{exc}; if its poses are already z-up with the floor at z = 0, "
                             "pass --gravity keep") from None


def world_points(depth_m: np.ndarray, K: np.ndarray, T: np.ndarray, stride: int = 4) -> np.ndarray:
    """(P, 3) world points of every `stride`-th valid depth pixel."""
    return backproject(depth_m[::stride, ::stride], K, T, stride)


def session_alignment(frames: list[tuple], mode: str, session: Any) -> GravityAlignment:
    """The gravity alignment of a session's frames (rgb, depth, K, T in the pose source's frame): what
    build-map, eval-render and training all use, so the networks see one world."""
    if mode == "keep":
        return GravityAlignment.identity()
    step = max(1, len(frames) // 60)  # 60 frames are plenty to find the floor
    Ts = np.array([f[3] for f in frames[::step]])
    pts = np.concatenate([world_points(f[1], f[2], f[3], stride=4) for f in frames[::step]])
    return alignment_for(Ts, pts, mode, session)
