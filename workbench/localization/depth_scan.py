"""The depth image as a check on a pose: its points in the obstacle band, placed at a candidate planar
pose, should land on the map's occupied cells. The likelihood field of probabilistic robotics (AMCL's
`likelihood_field` model): a Gaussian of the distance to the nearest occupied cell, mixed with a uniform
floor so that clutter the survey never saw costs little. Used to re-rank the correlation localizer's best
placements of a single image (the navigation goal), where its heatmap alone confuses look-alike places."""

from __future__ import annotations

import cv2
import numpy as np

from workbench.localization.methods import Observation
from workbench.localization.pose2d import egocentric
from workbench.mapping import OBSTACLE_BAND_M
from workbench.rnrmap.mapfile import OCC_OCCUPIED, RNRMap

SIGMA_M = 0.10  # spread of a hit around the occupied cell
HIT_SHARE = 0.8  # the rest: a point the map does not explain (new clutter, a person, a missed wall)
MAX_RANGE_M = 4.5  # the Kinect v1's reliable depth
MAX_POINTS = 400  # subsampled, seeded: enough to tell walls apart, cheap for thousands of candidates
PIXEL_STRIDE = 3


class DepthScan:
    def __init__(self, rnrmap: RNRMap, sigma_m: float = SIGMA_M, hit_share: float = HIT_SHARE) -> None:
        occ = rnrmap.occupancy.numpy()
        self.resolution_m = float(rnrmap.occupancy_resolution_m)
        self.origin = np.asarray(rnrmap.occupancy_origin, dtype=np.float64)
        # distance (m) of every cell to the nearest occupied one; a map without obstacles checks nothing
        self.distance = cv2.distanceTransform((occ != OCC_OCCUPIED).astype(np.uint8), cv2.DIST_L2, 5) * self.resolution_m
        self.sigma_m, self.hit_share = sigma_m, hit_share
        self.miss = (1.0 - hit_share) * self.resolution_m  # uniform density over a cell's width, per point

    def points(self, obs: Observation) -> np.ndarray:
        """(P, 2) obstacle-band points of the frame in its egocentric floor frame (camera at the origin,
        heading +x): the frame's height, roll and pitch come from the gravity alignment, not its position."""
        depth = obs.depth[0].numpy()
        K = obs.K[0].numpy()
        v, u = np.mgrid[0:depth.shape[0]:PIXEL_STRIDE, 0:depth.shape[1]:PIXEL_STRIDE]
        z = depth[v, u]
        ok = (z > 0.3) & (z < MAX_RANGE_M)
        x = (u[ok] + 0.5 - K[0, 2]) / K[0, 0] * z[ok]
        y = (v[ok] + 0.5 - K[1, 2]) / K[1, 1] * z[ok]
        P = np.stack([x, y, z[ok], np.ones_like(x)], axis=1) @ egocentric(obs.T).T
        P = P[(P[:, 2] > OBSTACLE_BAND_M[0]) & (P[:, 2] < OBSTACLE_BAND_M[1])][:, :2]
        if len(P) > MAX_POINTS:
            P = P[np.random.default_rng(0).choice(len(P), MAX_POINTS, replace=False)]
        return P

    def log_likelihood(self, points: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """(N,) mean log-likelihood per point of `points` (P, 2) seen from each planar pose (N, 3)."""
        if len(points) == 0:
            return np.zeros(len(poses))
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        X = poses[:, 0:1] + c * points[None, :, 0] - s * points[None, :, 1]
        Y = poses[:, 1:2] + s * points[None, :, 0] + c * points[None, :, 1]
        ix = np.floor((X - self.origin[0]) / self.resolution_m).astype(np.int64)
        iy = np.floor((Y - self.origin[1]) / self.resolution_m).astype(np.int64)
        h, w = self.distance.shape
        inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        d = np.where(inside, self.distance[iy.clip(0, h - 1), ix.clip(0, w - 1)], 10 * self.sigma_m)
        return np.log(self.hit_share * np.exp(-0.5 * (d / self.sigma_m) ** 2) + self.miss).mean(axis=1)
