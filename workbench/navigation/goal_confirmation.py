"""`--goal-check confirm`, beside the paper's protocol: the goal image is localized on the map as usual, but
the robot does not take the heatmap's best place on trust. On arriving there it turns to the goal's heading
and compares what it sees with the goal image itself; if the two views do not match, it drives on to the
heatmap's next-best distinct place, and so on for a few places.

Why: a goal image is one close view of a wall or an object (about 22 observed cells), and its best placement
on the map is often a look-alike place, while the right place is often among the next few: on held-out
apartments 31-36 the best place lies within 0.5 m of the truth for 18 % of 89 close views, one of the 5
places for 39 % (benchmarks/goal_views.py). Two images of the same view, by contrast, are easy to tell
from two different views: ORB matches that agree on one homography.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

# Places visited at most (the heatmap's best and the next ones, each 0.75 m or more from the others).
GOAL_CANDIDATES = 5
CANDIDATE_SEPARATION_M = 0.75
# ORB matches consistent with one homography (RANSAC, 4 px) for two views to count as the same. Set on
# held-out apartments 31-36, never lab or corridor (benchmarks/goal_views.py): of 349 views within about
# 0.15 m and 4 degrees of a goal view 83 % reach 40, of 1,676 views of other places (more than 1 m away)
# 0.12 % do (at most 43; a bar of 30 takes 92 % and 0.18 %, 50 takes 73 % and none). Repeated textures
# (floor tiles, a building's look-alike signs and posters) give other places their 20-40 matches.
MIN_INLIERS = 40
RANSAC_PX = 4.0
MAX_RELATIVE_M = 3.0  # a relative pose farther than this from a matching view is a wrong PnP solution


class ViewMatcher:
    """Does a robot's frame show what the goal image shows? ORB features of both, cross-checked Hamming
    matches, and the inliers of a homography between them. Both frames come from the same camera (K)."""

    def __init__(self, goal_rgb: np.ndarray, K: np.ndarray, min_inliers: int = MIN_INLIERS) -> None:
        self.min_inliers = min_inliers
        self.K = np.asarray(K, float)
        self.goal = orb_features(goal_rgb)

    def correspondences(self, rgb: np.ndarray | None, features: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Pixel pairs (n, 2) + (n, 2), goal image and this frame, that agree on one homography (`features`:
        the frame's, from `orb_features()`, where they were computed before)."""
        none = np.zeros((0, 2), np.float32)
        kg, dg = self.goal
        kq, dq = features if features is not None else orb_features(rgb)
        if dg is None or dq is None or len(kg) < 8 or len(kq) < 8:
            return none, none
        matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(dg, dq)
        if len(matches) < 8:
            return none, none
        pg = np.float32([kg[m.queryIdx].pt for m in matches])
        pq = np.float32([kq[m.trainIdx].pt for m in matches])
        _, mask = cv2.findHomography(pg, pq, cv2.RANSAC, RANSAC_PX)
        if mask is None:
            return none, none
        keep = mask.ravel().astype(bool)
        return pg[keep], pq[keep]

    def inliers(self, rgb: np.ndarray) -> int:
        return len(self.correspondences(rgb)[0])

    def matches(self, rgb: np.ndarray) -> bool:
        return self.inliers(rgb) >= self.min_inliers

    def check(self, rgb: np.ndarray, depth_mm: np.ndarray) -> tuple[bool, np.ndarray | None]:
        """(the views match, where the goal camera stands relative to this one): a planar pose (forward, left,
        turn) in this camera's frame from the matches lifted to 3-D through this frame's depth, PnP against the
        goal image (the two cameras share the Kinect's intrinsics); None when they do not match or PnP fails.
        One feature match serves both answers."""
        matched, rel, _ = self.check_counted(rgb, depth_mm)
        return matched, rel

    def check_counted(self, rgb: np.ndarray | None, depth_mm: np.ndarray, features: tuple | None = None
                      ) -> tuple[bool, np.ndarray | None, int]:
        """`check`, and the number of homography inliers it decided on."""
        pg, pq = self.correspondences(rgb, features)
        if len(pg) < self.min_inliers:
            return False, None, len(pg)
        return True, self._relative_pose(pg, pq, depth_mm), len(pg)

    def _relative_pose(self, pg: np.ndarray, pq: np.ndarray, depth_mm: np.ndarray) -> np.ndarray | None:
        K = self.K
        u, v = np.round(pq[:, 0]).astype(int), np.round(pq[:, 1]).astype(int)
        h, w = depth_mm.shape
        ok = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        z = np.zeros(len(u))
        z[ok] = depth_mm[v[ok], u[ok]] / 1000.0
        ok &= z > 0
        if ok.sum() < 8:
            return None
        Kinv = np.linalg.inv(K)
        pts = (Kinv @ np.vstack([pq[ok, 0], pq[ok, 1], np.ones(ok.sum())])).T * z[ok, None]
        found, rvec, tvec, inl = cv2.solvePnPRansac(pts.astype(np.float64), pg[ok].astype(np.float64), K.astype(np.float64),
                                                   None, reprojectionError=3.0, iterationsCount=200)
        if not found or inl is None or len(inl) < 8:
            return None
        R, _ = cv2.Rodrigues(rvec)  # this camera's points -> the goal camera's frame
        centre = -R.T @ tvec.ravel()  # the goal camera's centre in this camera's frame (x right, y down, z ahead)
        ahead = R.T @ np.array([0.0, 0.0, 1.0])  # its optical axis in this camera's frame
        rel = np.array([centre[2], -centre[0], np.arctan2(-ahead[0], ahead[2])])
        return rel if np.hypot(rel[0], rel[1]) < MAX_RELATIVE_M else None


@dataclass
class GoalConfirmation:
    """What the navigator needs to confirm a goal on arrival: the places to try after the first (camera
    poses on the map, best first) and the matcher of the goal image."""

    alternatives: list[np.ndarray]
    matcher: ViewMatcher


def orb_features(rgb: np.ndarray) -> tuple:
    """A frame's ORB keypoints and descriptors, as every view match here uses them. Small images (the
    navigation Kinect is 160 x 120): a low FAST threshold and a small patch."""
    orb = cv2.ORB_create(500, fastThreshold=5, edgeThreshold=8, patchSize=15)
    return orb.detectAndCompute(_grey(rgb), None)


def _grey(rgb: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
