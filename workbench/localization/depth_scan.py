"""The depth image as a check on a pose: its points in the obstacle band, placed at a candidate planar
pose, should land on the map's occupied cells. The likelihood field of probabilistic robotics (AMCL's
`likelihood_field` model): a Gaussian of the distance to the nearest occupied cell, mixed with a uniform
floor so that clutter the survey never saw costs little. Used to re-rank the correlation localizer's best
placements of a single image (the navigation goal), where its heatmap alone confuses look-alike places,
and as a second measurement in the particle filter's weights (FilterConfig.depth_weight)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

from workbench.localization.pose2d import egocentric
from workbench.mapping import OBSTACLE_BAND_M
from workbench.rnrmap.mapfile import OCC_FREE, OCC_OCCUPIED, RNRMap

if TYPE_CHECKING:
    from workbench.localization.methods import Observation

SIGMA_M = 0.10  # spread of a hit around the occupied cell
HIT_SHARE = 0.8  # the rest: a point the map does not explain (new clutter, a person, a missed wall)
MAX_RANGE_M = 4.5  # the Kinect v1's reliable depth
MAX_POINTS = 400  # subsampled, seeded: enough to tell walls apart, cheap for thousands of candidates
PIXEL_STRIDE = 3


class DepthScan:
    def __init__(self, rnrmap: RNRMap, sigma_m: float = SIGMA_M, hit_share: float = HIT_SHARE,
                 unseen_m: float | None = SIGMA_M) -> None:
        occ = rnrmap.occupancy.numpy()
        self.resolution_m = float(rnrmap.occupancy_resolution_m)
        self.origin = np.asarray(rnrmap.occupancy_origin, dtype=np.float64)
        # distance (m) of every cell to the nearest occupied one; a map without obstacles checks nothing
        self.distance = cv2.distanceTransform((occ != OCC_OCCUPIED).astype(np.uint8), cv2.DIST_L2, 5) * self.resolution_m
        self.sigma_m, self.hit_share = sigma_m, hit_share
        self.miss = (1.0 - hit_share) * self.resolution_m  # uniform density over a cell's width, per point
        # Log-likelihood of a point in each cell. A cell the survey never saw says little: scored by their
        # distance to a wall, a drive's points in a room the survey missed (or on a wall's far side) pulled
        # the pose towards wherever they met a mapped wall (on a held-out apartment every point far from the
        # map lay in unseen cells, and a pose 0.5 m from the truth out-scored it). So an unseen cell scores as
        # a point `unseen_m` (1 sigma) from a wall, or better when it lies nearer one; None scores it by its
        # distance, as a seen cell. Scoring it as a hit instead lets a pose push the whole scan out of the
        # mapped rooms for free.
        self.table = self._point_log_likelihood(self.distance)
        if unseen_m is not None:
            unseen = (occ != OCC_OCCUPIED) & (occ != OCC_FREE)
            self.table[unseen] = np.maximum(self.table[unseen], self._point_log_likelihood(np.float32(unseen_m)))
        # beyond the grid the survey saw nothing either; a one-cell border holds that score, so a lookup
        # needs no bounds test
        far = self._point_log_likelihood(np.float32(10 * sigma_m if unseen_m is None else unseen_m))
        self.table = np.pad(self.table, 1, constant_values=far)

    def _point_log_likelihood(self, d: np.ndarray) -> np.ndarray:
        return np.log(self.hit_share * np.exp(-0.5 * (d / self.sigma_m) ** 2) + self.miss).astype(np.float32)

    def points(self, obs: "Observation") -> np.ndarray:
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
        pts = points.astype(np.float32)
        c = np.cos(poses[:, 2]).astype(np.float32)[:, None]
        s = np.sin(poses[:, 2]).astype(np.float32)[:, None]
        x0 = ((poses[:, 0] - self.origin[0]) / self.resolution_m).astype(np.float32)[:, None]
        y0 = ((poses[:, 1] - self.origin[1]) / self.resolution_m).astype(np.float32)[:, None]
        px, py = pts[None, :, 0] / self.resolution_m, pts[None, :, 1] / self.resolution_m
        h, w = self.table.shape  # with the border: cell (i, j) of the map is (i + 1, j + 1) here
        ix = np.floor(x0 + c * px - s * py).astype(np.int32) + 1
        iy = np.floor(y0 + s * px + c * py).astype(np.int32) + 1
        np.clip(ix, 0, w - 1, out=ix)
        np.clip(iy, 0, h - 1, out=iy)
        return self.table.ravel()[iy * w + ix].mean(axis=1, dtype=np.float64)
