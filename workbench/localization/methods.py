"""The localization methods of Table II in one harness, plus the trivial baseline (odometry alone).

Each method sees the same observations and odometry increments and returns an estimate per frame:
`odometry` dead reckoning from the start pose; `rnrmap` / `rnrmap++` the argmax of the heatmap;
`rnrmap-pf` / `rnrmap++-pf` the particle filter on the heatmap (RNR-Nav); `locnerf` particles weighted by
rendered depth (1 / MSE^4, multinomial resampling, annealed noise); `optim` RNR-Map's pose refinement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from workbench.localization.depth_scan import DepthScan
from workbench.localization.heatmap import Heatmap
from workbench.localization.localizer import CorrelationLocalizer
from workbench.localization.method_names import ENCODER_OF, METHODS  # noqa: F401 - re-exported
from workbench.localization.particle_filter import FilterConfig, MotionNoise, ParticleFilter, sample_motion, weighted_mean
from workbench.localization.pose2d import compose, egocentric, wrap_angle
from workbench.localization.query_history import QueryHistory
from workbench.localization.render_probe import camera_directions, camera_pose, ray_depths, render_small
from workbench.rnrmap.camera import ray_depth, scale_intrinsics_t
from workbench.rnrmap.mapfile import OCC_FREE, RNRMap
from workbench.rnrmap.model import RNRMapModel

GLOBAL_WINDOW_SHARE = 0.35  # a cloud whose box covers more of the map than this is searched globally (FFT)
WINDOW_MARGIN_M = 0.5


@dataclass
class Observation:
    rgb: torch.Tensor  # (1, 3, H, W) in [0, 1], standardised
    depth: torch.Tensor  # (1, H, W) metres
    K: torch.Tensor  # (1, 3, 3)
    T: np.ndarray  # gravity-aligned camera pose (only height, roll, pitch are used by the methods)


@dataclass
class StepResult:
    estimate: np.ndarray
    particles: np.ndarray | None = None
    weights: np.ndarray | None = None
    heatmap: Heatmap | None = None
    info: dict[str, Any] = field(default_factory=dict)


class OdometryOnly:
    """The baseline every method must beat: the start pose and the odometry increments, nothing else."""

    def __init__(self) -> None:
        self.pose = np.zeros(3)

    def start(self, obs: Observation, prior: np.ndarray | None) -> StepResult:
        self.pose = np.asarray(prior, float)
        return StepResult(self.pose.copy())

    def step(self, obs: Observation, d: np.ndarray) -> StepResult:
        self.pose = compose(self.pose, d)
        return StepResult(self.pose.copy())


class CorrelationArgmax:
    """RNR-Map's localizer alone: every frame searched over the whole map, the best cell and heading."""

    def __init__(self, loc: CorrelationLocalizer) -> None:
        self.loc = loc

    def start(self, obs: Observation, prior: np.ndarray | None) -> StepResult:
        return self.step(obs, np.zeros(3))

    def step(self, obs: Observation, d: np.ndarray) -> StepResult:
        H = self.loc.global_heatmap(self.loc.encode(obs.rgb, obs.depth, obs.K, obs.T))
        return StepResult(H.best(), heatmap=H, info={"search": "global"})


class CorrelationFilter:
    """RNR-Nav: the particle filter on the heatmap, searched in a window around the cloud while tracking.
    A much better match elsewhere on the map, frame after frame, gets particles injected ("inject"), or
    starts a rival cloud that takes over only when it keeps explaining the frames better as the odometry
    moves both ("rival"; FilterConfig.recovery)."""

    def __init__(self, loc: CorrelationLocalizer, n_particles: int, rng: np.random.Generator,
                 cfg: FilterConfig = FilterConfig()) -> None:
        self.loc = loc
        self.n, self.rng, self.cfg = n_particles, rng, cfg
        self.pf = ParticleFilter(n_particles, rng, cfg)
        self.frames = 0
        self.suspect = 0  # "inject": consecutive frames on which the global best beat the cloud's window
        self.since_collapse = 0  # frames since the cloud's score last collapsed
        self.candidate: np.ndarray | None = None  # the last suspect frame's global best, moved by the odometry since
        self.rival: ParticleFilter | None = None
        self.evidence = 0.0  # the rival's summed log-likelihood advantage over the cloud
        self.rival_age = 0
        self.scan = DepthScan(loc.map) if cfg.depth_weight > 0 else None
        self.points = np.zeros((0, 2))  # this frame's depth scan (egocentric floor points)
        self.history = QueryHistory(cfg.history)
        self.query_frames = 1  # the frames in the last query map
        self.current: Any = None  # this frame's codes (FrameCodes)

    def _depth(self, pf: ParticleFilter) -> np.ndarray | None:
        """depth_weight x the depth scan's mean log-likelihood at each particle; None without a depth term."""
        if self.scan is None:
            return None
        return self.cfg.depth_weight * self.scan.log_likelihood(self.points, pf.particles)

    def _observe(self, obs: Observation, d: np.ndarray | None) -> Any:
        """This frame's query map (with the frames kept before it; d: the increment since the last frame,
        None on the first) and its depth scan. Each frame is encoded once; the kept ones' codes are binned again."""
        if self.scan is not None:
            self.points = self.scan.points(obs)
        self.current = self.loc.codes(obs.rgb, obs.depth, obs.K, obs.T)
        codes, placed = self.history.frames(self.current, d)
        self.query_frames = len(codes)
        return self.loc.combine(codes, placed)

    def _single(self, query: Any) -> Any:
        """The query map of this frame alone (the query itself when the history held no other)."""
        return query if self.query_frames == 1 else self.loc.combine([self.current], np.zeros((1, 3)))

    def start(self, obs: Observation, prior: np.ndarray | None) -> StepResult:
        query = self._observe(obs, None)
        if prior is None:
            H, search = self.loc.global_heatmap(query), "global"
            self.pf.init_from_heatmap(H)
        else:  # the score averages start from the cloud's own window, as tracking scores it: seeded with the
            # map's global best, a start the heatmap does not rank first read as a collapse on the next frames
            # and the cloud was injected elsewhere (a corridor driven from its true start, 3 frames in)
            self.pf.init_at(np.asarray(prior, float))
            H, search = self._heatmap(self.pf, query)
        self.pf.update(H, self._depth(self.pf))
        self.pf.track_score(H.raw_score())
        return self._result(H, search)

    def _heatmap(self, pf: ParticleFilter, query: Any) -> tuple[Heatmap, str]:
        """The heatmap around a cloud: a window, or the whole map when the cloud covers much of it."""
        lo, hi, yaw, yaw_dev = pf.spread()
        lo, hi = lo - WINDOW_MARGIN_M, hi + WINDOW_MARGIN_M
        g = self.loc.frame.grid
        if self.loc.window_cells(lo, hi) > GLOBAL_WINDOW_SHARE * g.size_u * g.size_v:
            return self.loc.global_heatmap(query), "global"
        # headings: exactly the cloud's (each particle's two neighbouring bins); F_q's cost follows the bins, and a
        # 10-degree margin beyond them scored the same on held-out apartments (docs/results/localization.md, session 22)
        return self.loc.window_heatmap(query, lo, hi, yaw, yaw_dev), "window"

    def step(self, obs: Observation, d: np.ndarray) -> StepResult:
        cfg = self.cfg
        self.pf.predict(d)
        if self.candidate is not None:
            self.candidate = compose(self.candidate, d)
        query = self._observe(obs, d)
        H, search = self._heatmap(self.pf, query)
        collapsed = self.pf.track_score(H.raw_score())
        self.since_collapse = 0 if collapsed else self.since_collapse + 1
        self.pf.injected = 0
        self.frames += 1
        if self.rival is not None:
            won = self._test_rival(query, H, d)
            if won is not None:
                self.pf.adopt(self.rival, won[0].raw_score())
                self.rival = None
                return self._result(*won)
        else:
            periodic = cfg.global_check_every > 0 and self.frames % cfg.global_check_every == 0
            check = search != "global" and (self.suspect > 0 or periodic)
            if collapsed or check:  # look everywhere: is some other place a much better match?
                single = self._single(query)  # compared on this frame alone (FilterConfig.global_gap)
                Hs = H if single is query else self._heatmap(self.pf, single)[0]
                G = Hs if search == "global" else self.loc.global_heatmap(single)
                # a blank view matches badly everywhere (collapsed, not beaten)
                beaten = G.raw_score() > Hs.raw_score() + cfg.global_gap
                if cfg.recovery == "rival":
                    if beaten and search != "global":
                        self.rival = ParticleFilter(self.n, self.rng, cfg)
                        self.rival.init_from_heatmap(G)
                        self.rival.update(G, self._depth(self.rival))
                        self.evidence, self.rival_age = 0.0, 0
                else:  # one look-alike view beats the cloud once: ask for it on consecutive frames
                    self.suspect = self._confirmations(G) if beaten else 0
                    if self.suspect >= cfg.global_confirm and self._full_query_agrees(query, H, search):
                        self.pf.inject(G)
                        H, search, self.suspect = G, "global", 0
                        self.history.reset()  # the frames kept may be from before a kidnapping
        self.pf.update(H, self._depth(self.pf))
        return self._result(H, search)

    def _confirmations(self, G: Heatmap) -> int:
        """Consecutive frames on which the global best beat the cloud, this one included; with the
        consistency test on, only those whose bests are one place under the odometry count."""
        best, prev, r = G.best(), self.candidate, self.cfg.confirm_radius_m
        self.candidate = best
        if r > 0 and self.suspect > 0 and prev is not None:
            near = math.hypot(*(best[:2] - prev[:2])) < r and abs(wrap_angle(best[2] - prev[2])) < self.cfg.confirm_yaw
            if not near:
                return 1  # another place: its count starts again
        return self.suspect + 1

    def _full_query_agrees(self, query: Any, H: Heatmap, search: str) -> bool:
        """Whether the full query map's global best also beats the cloud's window (FilterConfig.full_query_gap);
        True after a recent collapse, on single-frame queries, and when the cloud was searched globally. Failing
        it, the confirmations stand and the next frame asks again."""
        gap = self.cfg.full_query_gap
        if gap is None or self.query_frames == 1 or search == "global" or self.since_collapse < self.cfg.global_confirm:
            return True
        return self.loc.global_heatmap(query).raw_score() > H.raw_score() + gap

    def _test_rival(self, query: Any, H: Heatmap, d: np.ndarray) -> tuple[Heatmap, str] | None:
        """Move and weigh the rival beside the cloud; its heatmap and search when it has won."""
        cfg, rival = self.cfg, self.rival
        assert rival is not None
        rival.predict(d)
        Hr, search_r = self._heatmap(rival, query)
        gain = rival.log_likelihood(Hr, self._depth(rival)) - self.pf.log_likelihood(H, self._depth(self.pf))
        self.evidence += float(np.clip(gain, -cfg.likelihood_floor, cfg.likelihood_floor))
        rival.update(Hr, self._depth(rival))
        self.rival_age += 1
        if self.evidence >= cfg.switch_evidence:
            return Hr, search_r
        a, b = rival.estimate(), self.pf.estimate()
        same_place = math.hypot(*(a[:2] - b[:2])) < 0.5 and abs(wrap_angle(a[2] - b[2])) < math.radians(30)
        if self.evidence <= -cfg.switch_evidence or self.rival_age >= cfg.rival_frames or same_place:
            self.rival = None
        return None

    def _result(self, H: Heatmap, search: str) -> StepResult:
        return StepResult(self.pf.estimate(), self.pf.particles.copy(), self.pf.weights.copy(), H,
                          {"search": search, "raw_score": H.raw_score(), "injected": self.pf.injected,
                           "score_fast": self.pf.score_fast, "score_slow": self.pf.score_slow,
                           "rival_evidence": self.evidence if self.rival is not None else None})


def free_cells(rnrmap: RNRMap) -> np.ndarray:
    """World (x, y) of the free occupancy cells (floor seen, nothing in the obstacle band)."""
    occ = rnrmap.occupancy.numpy()
    iy, ix = np.nonzero(occ == OCC_FREE)
    r = rnrmap.occupancy_resolution_m
    return np.column_stack([rnrmap.occupancy_origin[0] + (ix + 0.5) * r, rnrmap.occupancy_origin[1] + (iy + 0.5) * r])


def free_area_m2(rnrmap: RNRMap) -> float:
    return float((rnrmap.occupancy.numpy() == OCC_FREE).sum()) * rnrmap.occupancy_resolution_m ** 2


class LocNeRF:
    """Loc-NeRF's filter on our renderer: particles weighted by 1 / MSE^4 of the rendered depth of a few random
    pixels, multinomial resampling every frame, motion noise annealed as the cloud converges."""

    def __init__(self, model: RNRMapModel, rnrmap: RNRMap, n_particles: int, rng: np.random.Generator,
                 pixels: int = 8) -> None:
        self.model, self.map, self.n, self.rng, self.pixels = model, rnrmap, n_particles, rng, pixels
        self.particles = np.zeros((n_particles, 3))
        self.weights = np.full(n_particles, 1.0 / n_particles)
        self.frames = 0

    def start(self, obs: Observation, prior: np.ndarray | None) -> StepResult:
        if prior is None:  # global: uniform over the free space and every heading, as Loc-NeRF's global mode
            free = free_cells(self.map)
            xy = free[self.rng.integers(len(free), size=self.n)] if len(free) else np.zeros((self.n, 2))
            self.particles = np.column_stack([xy, self.rng.uniform(-math.pi, math.pi, self.n)])
        else:
            p = np.asarray(prior, float)
            self.particles = np.column_stack([p[0] + self.rng.normal(0, 0.25, self.n), p[1] + self.rng.normal(0, 0.25, self.n),
                                              p[2] + self.rng.normal(0, math.radians(10), self.n)])
        return self._weigh(obs)

    def step(self, obs: Observation, d: np.ndarray) -> StepResult:
        self.frames += 1
        anneal = max(0.2, 1.0 / (1 + 0.1 * self.frames))  # Loc-NeRF shrinks its noise as it converges
        noise = MotionNoise(0.2, 0.2, 0.2, 0.2, min_xy_m=0.1 * anneal, min_yaw_rad=math.radians(5) * anneal)
        self.particles = sample_motion(self.particles, d, noise, self.rng)
        return self._weigh(obs)

    def _weigh(self, obs: Observation) -> StepResult:
        depth = obs.depth[0].numpy()
        vs, us = np.nonzero(depth > 0)
        if len(us) == 0:
            return StepResult(weighted_mean(self.particles, self.weights), self.particles.copy(), self.weights.copy())
        pick = self.rng.choice(len(us), min(self.pixels, len(us)), replace=False)
        pix = np.column_stack([us[pick], vs[pick]]).astype(np.float64)
        dirs = camera_directions(obs.K[0], pix)
        T = camera_pose(torch.from_numpy(self.particles).float(), torch.from_numpy(egocentric(obs.T)).float())
        rendered = ray_depths(self.model, self.map.M, self.map.N, self.map.frame, T, dirs)
        observed = torch.from_numpy(depth[vs[pick], us[pick]]).float()
        mse = ((rendered - observed[None]) ** 2).mean(1).numpy() + 1e-6
        logw = -4.0 * np.log(mse)
        w = np.exp(logw - logw.max())
        self.weights = w / w.sum()
        est = weighted_mean(self.particles, self.weights)
        result = StepResult(est, self.particles.copy(), self.weights.copy(), info={"pixels": len(pick)})
        idx = self.rng.choice(self.n, self.n, p=self.weights)  # multinomial, every frame
        self.particles, self.weights = self.particles[idx], np.full(self.n, 1.0 / self.n)
        return result


def shrunk(obs: Observation, scale: float) -> Observation:
    """The same frame `scale` times the size: colour by area, depth by nearest (never mixing two surfaces)."""
    H, W = obs.depth.shape[-2:]
    h, w = max(4, int(round(H * scale))) // 2 * 2, max(4, int(round(W * scale))) // 2 * 2
    rgb = F.interpolate(obs.rgb, size=(h, w), mode="area")
    depth = F.interpolate(obs.depth[:, None], size=(h, w), mode="nearest-exact")[:, 0]
    return Observation(rgb, depth, scale_intrinsics_t(obs.K, w / W), obs.T)


class RenderOptimization:
    """RNR-Map's refinement: from the odometry prior, Adam on (x, y, yaw), learning rate 1e-3, 10 iterations,
    200 random pixels, loss L1 colour + L1 depth / 10; the lowest-loss pose is kept."""

    def __init__(self, model: RNRMapModel, rnrmap: RNRMap, rng: np.random.Generator, iterations: int = 10,
                 lr: float = 1e-3, pixels: int = 200, scale: float = 1.0) -> None:
        self.model, self.map, self.rng = model, rnrmap, rng
        self.iterations, self.lr, self.pixels = iterations, lr, pixels
        self.scale = scale  # < 1: the frame is shrunk first, so each iteration renders scale^2 as many rays
        self.pose = np.zeros(3)
        for p in model.parameters():
            p.requires_grad_(False)

    def start(self, obs: Observation, prior: np.ndarray | None) -> StepResult:
        self.pose = np.asarray(prior, float)
        return self._refine(obs)

    def step(self, obs: Observation, d: np.ndarray) -> StepResult:
        self.pose = compose(self.pose, d)
        return self._refine(obs)

    def _refine(self, obs: Observation) -> StepResult:
        if self.scale != 1.0:
            obs = shrunk(obs, self.scale)
        H, W = obs.depth.shape[-2:]
        h, w = H // 2, W // 2
        target_rgb = F.interpolate(obs.rgb, size=(h, w), mode="area")
        target_depth = ray_depth(obs.depth, h, w)  # the observed depth at the output resolution
        rays_depth = ray_depth(target_depth, h // 2, w // 2)
        pick = torch.from_numpy(self.rng.choice(h * w, min(self.pixels, h * w), replace=False))
        x = torch.tensor(self.pose, dtype=torch.float32, requires_grad=True)
        opt = torch.optim.Adam([x], lr=self.lr)
        T_ego = torch.from_numpy(egocentric(obs.T)).float()
        best, best_loss = self.pose.copy(), math.inf
        for _ in range(self.iterations):
            out = render_small(self.model, self.map.M, self.map.N, self.map.frame, camera_pose(x[None], T_ego),
                               obs.K, H, W, target_depth)
            colour = (out["rgb"] - target_rgb).abs().sum(1).flatten()[pick].mean()
            valid = rays_depth > 0
            dl = (out["depth"] - rays_depth).abs()[valid].mean() if valid.any() else colour * 0
            loss = colour + dl / 10
            if loss.item() < best_loss:
                best, best_loss = x.detach().double().numpy().copy(), loss.item()
            opt.zero_grad()
            loss.backward()
            opt.step()
        self.pose = best
        return StepResult(best.copy(), info={"loss": best_loss})
