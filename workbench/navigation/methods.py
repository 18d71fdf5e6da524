"""What each navigation method localizes the goal image and the robot with (Table III's rows + baseline)."""

from __future__ import annotations

import numpy as np

from workbench.localization.depth_scan import DepthScan
from workbench.localization.heatmap import Heatmap
from workbench.localization.localizer import CorrelationLocalizer
from workbench.localization.methods import (CorrelationArgmax, CorrelationFilter, Observation, OdometryOnly,
                                            RenderOptimization, StepResult, free_area_m2)
from workbench.localization.particle_filter import FilterConfig, particle_count
from workbench.localization.query_history import HistoryConfig
from workbench.rnrmap.mapfile import RNRMap
from workbench.rnrmap.model import RNRMapModel


# The refinement renders every iteration (10 per step): on frames shrunk to half size it renders a quarter of
# the rays (about 1,100 rays, still 5x the 200 pixels of its colour loss), so an episode of hundreds of steps
# finishes on 2 cores.
OPTIM_SCALE = 0.5
# --goal-check depth: how many of the heatmap's best placements are re-ranked, and the weight of the depth
# likelihood (mean log-likelihood per point) against log softmax(H); set on lab_random frames (never a goal
# image): single frames within 0.5 m rose from 39 % to 57 % there, corridor_random 7 % to 26 %.
DEPTH_CHECK_TOP = 2000
DEPTH_CHECK_WEIGHT = 50.0


class GoalLocator:
    """The goal image on the map: the best cell and heading of the correlation heatmap, and how well it
    matched (the raw best logit; a goal below a threshold is not localized). With `depth_weight` > 0 (an
    option beside the paper's protocol), the heatmap's `top` best placements are re-ranked by
    log softmax(H) + depth_weight x the depth image's likelihood on the map's occupancy (depth_scan.py)."""

    def __init__(self, loc: CorrelationLocalizer, depth_weight: float = 0.0, top: int = DEPTH_CHECK_TOP) -> None:
        self.loc = loc
        self.depth_weight, self.top = depth_weight, top
        # unseen cells scored by their distance to a wall, as when DEPTH_CHECK_WEIGHT was set and measured
        self.scan = DepthScan(loc.map, unseen_m=None) if depth_weight > 0 else None

    def locate(self, obs: Observation) -> tuple[np.ndarray, float]:
        H = self.loc.global_heatmap(self.loc.encode(obs.rgb, obs.depth, obs.K, obs.T))
        return self._best(H, obs), H.raw_score()

    def candidates(self, obs: Observation, k: int, separation_m: float) -> tuple[np.ndarray, float]:
        """The best placement (as `locate`) and then the heatmap's next-best distinct places: (k', 3), k' <= k."""
        H = self.loc.global_heatmap(self.loc.encode(obs.rgb, obs.depth, obs.K, obs.T))
        best = self._best(H, obs)
        others = [p for p in H.distinct_best(k, separation_m) if np.hypot(*(p[:2] - best[:2])) >= separation_m]
        return np.array([best] + others[: k - 1]), H.raw_score()

    def _best(self, H: Heatmap, obs: Observation) -> np.ndarray:
        if self.scan is None:
            return H.best()
        lp = H.log_probs()
        flat = lp.reshape(-1)
        top = np.argpartition(-flat, min(self.top, flat.size) - 1)[: self.top]
        a, rest = np.divmod(top, lp.shape[1] * lp.shape[2])
        i, j = np.divmod(rest, lp.shape[2])
        candidates = H.pose_of(i, j, a)
        score = flat[top] + self.depth_weight * self.scan.log_likelihood(self.scan.points(obs), candidates)
        return candidates[int(np.argmax(score))]


class LocalizedOptimization:
    """RNR-Map with optimisation: the first image localized by RNR-Map's localizer (argmax), then the
    render-and-optimise refinement from the odometry prior at every step."""

    def __init__(self, loc: CorrelationLocalizer, optim: RenderOptimization) -> None:
        self.argmax, self.optim = CorrelationArgmax(loc), optim

    def start(self, obs: Observation, prior: np.ndarray | None) -> StepResult:
        first = self.argmax.start(obs, None).estimate if prior is None else prior
        return self.optim.start(obs, first)

    def step(self, obs: Observation, d: np.ndarray) -> StepResult:
        return self.optim.step(obs, d)


def make_tracker(method: str, loc: CorrelationLocalizer, encoder: RNRMapModel, rnrmap: RNRMap,
                 rng: np.random.Generator, depth_weight: float = 0.0, query_frames: int = HistoryConfig.frames):
    """A fresh tracker for one episode; `depth_weight` > 0 adds the depth scan to rnrnav's filter (beside the paper);
    `query_frames` is its query map's frames, as `rnrnav localize` (1: the paper's single frame)."""
    if method == "rnrnav":
        return CorrelationFilter(loc, particle_count(free_area_m2(rnrmap)), rng,
                                 FilterConfig(depth_weight=depth_weight, history=HistoryConfig(frames=query_frames)))
    if method == "rnrmap-optim":
        return LocalizedOptimization(loc, RenderOptimization(encoder, rnrmap, rng, scale=OPTIM_SCALE))
    if method == "odometry":
        return OdometryOnly()
    raise ValueError(f"unknown navigation method {method!r}")
