"""The particle filter over (x, y, yaw) fed by odometry and weighted by the localizer's heatmap, with
AMCL's recovery: short- and long-term averages of the raw match score, and a global search when the
short-term average collapses (a kidnapped robot); the place it finds gets particles injected, or becomes
a rival cloud that must out-match the current one over several frames (FilterConfig.recovery)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from workbench.localization.heatmap import Heatmap
from workbench.localization.method_names import RECOVERIES
from workbench.localization.pose2d import wrap_angle
from workbench.localization.query_history import HistoryConfig

MAX_PARTICLES = 500  # the paper's


@dataclass(frozen=True)
class MotionNoise:
    """The noise of Probabilistic Robotics' odometry motion model (AMCL's alpha1..alpha4, applied in the
    previous pose's frame by sample_motion): alpha1 rotation from rotation, alpha2 rotation from
    translation, alpha3 translation from translation, alpha4 translation from rotation; plus a floor so a
    standing robot's cloud keeps some spread. AMCL's 0.2 let the cloud spread 45 % of each step's travel.
    0.05 tracked best on a held-out training apartment (tune_30) with the rot1-trans-rot2 model, and again
    with the frame-local one on held-out apartments 31-36 (two seeds each, global start, every 6th frame):
    mean RR 69.0 % against 70.0 % at 0.02 and 64.7 % at 0.1 (10 of 12 runs)."""

    alpha1: float = 0.05
    alpha2: float = 0.05
    alpha3: float = 0.05
    alpha4: float = 0.05
    min_xy_m: float = 0.01
    min_yaw_rad: float = math.radians(0.5)


@dataclass(frozen=True)
class FilterConfig:
    particles_per_m2: float = 20.0
    min_particles: int = 100
    max_particles: int = MAX_PARTICLES
    motion: MotionNoise = MotionNoise()
    alpha_slow: float = 0.05
    alpha_fast: float = 0.5
    recovery_drop: float = 5.0  # search globally when the fast average of the raw score falls this far below the slow one
    # A cloud that locked onto a look-alike place matches there about as well as it used to, so the
    # averages do not collapse: every `global_check_every` frames the whole map is searched too. What a
    # global best that beats the cloud's window by `global_gap` logits does depends on `recovery`:
    # - "inject" (the default): on `global_confirm` consecutive frames, the lowest-weight `inject_share`
    #   of the particles are drawn from the global heatmap;
    # - "rival": it starts a rival cloud there; both are moved by the same odometry and weighed on every
    #   frame, and the rival replaces the cloud once its marginal likelihood has beaten the cloud's by
    #   `switch_evidence` logits in sum (each frame's difference clipped to `likelihood_floor`), or is
    #   dropped after `rival_frames` frames, or when the cloud wins by as much. Since the motion model's
    #   fix: better in the long corridor (30.9 against 23.9 % RR), worse on held-out apartments (75.9
    #   against 78.2) and hallways (49.3 against 57.6) (docs/results/localization.md).
    recovery: str = "inject"
    global_check_every: int = 10
    # 6, not 3: on held-out apartments 31-36 (two seeds each) a gap of 3 injected the cloud into
    # look-alike rooms while it was tracking well; mean RR 78.2 % at 6, 69.0 % at 3, 74.9 % at 9,
    # against odometry alone's 71.8 % (docs/results/localization.md, "The motion model's turn").
    # The recovery compares single frames even when the filter's query holds several (query_history.py):
    # their scores run higher everywhere, look-alikes included, and frames kept from before a kidnapping
    # are placed wrong by the odometry (held-out apartments kidnapped at 30 s: 59.2 % RR with a gap of 9 on
    # three-frame queries, against 65.9 % on single frames). 4.5 since the networks are averaged over quarter
    # turns (network.turn_averaged), whose logits spread less: held-out apartments 80.4 % RR at 4.5 against 79.8 %
    # at 6, kidnapped at 30 s 66.8 against 64.7 % (as trained, at 6: 80.1 and 66.6 %).
    global_gap: float = 4.5
    global_confirm: int = 3
    # The confirming frames' global bests must be one place, carried by the odometry from frame to frame,
    # within this distance (and `confirm_yaw`): a kidnapped robot's true place is found again and again,
    # while look-alikes that beat a well-tracking cloud come and go. 0 turns the test off. On held-out
    # apartments 31-36 (two seeds, global start) mean RR 79.6 % against 78.5 % without it; kidnapped at
    # 30 s there, 65.9 against 63.1 %, 8 of 12 runs recovered within 30 frames against 6
    # (docs/results/localization.md, "The confirmations must agree"). 4 or 5 confirming frames instead
    # of 3 did worse on both.
    confirm_radius_m: float = 1.0
    confirm_yaw: float = math.radians(30)
    # Three confirming single frames are not enough while the cloud's own score holds: a look-alike that follows
    # the odometry (a room turned by 90 degrees) beats a well-tracking cloud on single frames again and again.
    # Without a collapse in the last `global_confirm` frames, the filter's full query map (this frame and the
    # kept ones) must agree: its global best must beat the cloud's window by `full_query_gap` logits too (scores
    # on several frames run higher everywhere, so the bar is higher than `global_gap`). A collapse (a
    # kidnapping, mostly) skips this test: the kept frames may be from before it. Logged checks on held-out
    # apartments and hallways: the injections that moved a cloud within 0.5 m of the truth away had a full-query
    # gap of 4.1-6.4, those that found the truth without a collapse 7.0-9.8 (one at 0.6, two frames after a
    # kidnapping). At 7 there (two seeds, global start): RR 80.4 % against 80.3 % without the test, kidnapped at
    # 30 s 67.5 against 66.7 %, hallways 55.1 against 55.0 %; 6 gave 80.8 / 67.2 / 55.0, 8 gave 80.3 / 67.3 /
    # 55.1 (docs/results/localization.md). None turns the test off.
    full_query_gap: float | None = 7.0
    inject_share: float = 0.5
    switch_evidence: float = 20.0
    rival_frames: int = 20
    # The heatmap is now and then confidently wrong (a repeated wall, a blank view): its log-probabilities
    # are floored, so one bad frame cannot wipe out the right hypothesis. Tempering them (a power of 0.5)
    # was tried on a held-out training apartment and tracked worse (0.53 m against 0.19 m untempered).
    likelihood_floor: float = 12.0  # no particle falls more than this below the best one
    # Beside the paper (0 there): each particle's weight also multiplied by the depth image's likelihood on
    # the map's occupancy (depth_scan.py, AMCL's likelihood field) to this power, the mean log-likelihood
    # per point times depth_weight. The heatmap tells places apart, the depth scan pins the pose within one.
    depth_weight: float = 0.0
    # The query map holds this frame and the last ones kept before it, placed by the odometry
    # (query_history.py); frames = 1 is the paper's single frame.
    history: HistoryConfig = HistoryConfig()

    def __post_init__(self) -> None:
        if self.recovery not in RECOVERIES:  # a misspelt one would silently run "inject"
            raise ValueError(f"recovery {self.recovery!r} is not one of {RECOVERIES}")


def particle_count(free_area_m2: float, cfg: FilterConfig = FilterConfig()) -> int:
    """N_p proportional to the free area of the map, within [min, max]."""
    return int(np.clip(round(free_area_m2 * cfg.particles_per_m2), cfg.min_particles, cfg.max_particles))


def sample_motion(particles: np.ndarray, d: np.ndarray, noise: MotionNoise, rng: np.random.Generator) -> np.ndarray:
    """Each particle moved by the odometry increment d = (dx, dy, dyaw) (in the previous pose's frame), the
    increment perturbed in that frame: heading sd sqrt(alpha1 dyaw^2 + alpha2 trans^2), each translation
    axis sd sqrt(alpha3 trans^2 + alpha4 dyaw^2). Not sample_motion_model_odometry's rot1-trans-rot2
    decomposition: the pose tracked is the camera's, which sits ahead of the axle, so a turn on the spot
    moves it a few centimetres sideways; the decomposition read that as a 90-degree rot1 and spread the
    heading by about 29 degrees per 17-degree turn (on the Jackal's mount, every 6th frame)."""
    n = len(particles)
    trans = math.hypot(d[0], d[1])
    a = noise
    sd_yaw = math.sqrt(a.alpha1 * d[2] ** 2 + a.alpha2 * trans ** 2 + a.min_yaw_rad ** 2)
    sd_t = math.sqrt(a.alpha3 * trans ** 2 + a.alpha4 * d[2] ** 2 + a.min_xy_m ** 2)
    dx = d[0] + rng.normal(0, sd_t, n)
    dy = d[1] + rng.normal(0, sd_t, n)
    c, s = np.cos(particles[:, 2]), np.sin(particles[:, 2])
    out = particles.copy()
    out[:, 0] += c * dx - s * dy
    out[:, 1] += s * dx + c * dy
    out[:, 2] = wrap_angle(particles[:, 2] + d[2] + rng.normal(0, sd_yaw, n))
    return out


def systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    n = len(weights)
    positions = (rng.uniform() + np.arange(n)) / n
    return np.minimum(np.searchsorted(np.cumsum(weights), positions), n - 1)


def weighted_mean(particles: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Eq. 8: the weighted mean position; the heading from the weighted means of sin and cos."""
    x = float(np.sum(weights * particles[:, 0]))
    y = float(np.sum(weights * particles[:, 1]))
    yaw = math.atan2(float(np.sum(weights * np.sin(particles[:, 2]))), float(np.sum(weights * np.cos(particles[:, 2]))))
    return np.array([x, y, yaw])


class ParticleFilter:
    def __init__(self, n: int, rng: np.random.Generator, cfg: FilterConfig = FilterConfig()) -> None:
        self.n = n
        self.rng = rng
        self.cfg = cfg
        self.particles = np.zeros((n, 3))
        self.weights = np.full(n, 1.0 / n)
        self.score_slow: float | None = None
        self.score_fast: float | None = None
        self.injected = 0  # particles injected at the last update

    def init_from_heatmap(self, H: Heatmap) -> None:
        self.particles = H.sample(self.n, self.rng)
        self.weights = np.full(self.n, 1.0 / self.n)

    def init_at(self, pose: np.ndarray, sd_xy_m: float = 0.25, sd_yaw_rad: float = math.radians(10)) -> None:
        self.particles = np.column_stack([pose[0] + self.rng.normal(0, sd_xy_m, self.n),
                                          pose[1] + self.rng.normal(0, sd_xy_m, self.n),
                                          wrap_angle(pose[2] + self.rng.normal(0, sd_yaw_rad, self.n))])
        self.weights = np.full(self.n, 1.0 / self.n)

    def predict(self, d: np.ndarray) -> None:
        self.particles = sample_motion(self.particles, d, self.cfg.motion, self.rng)

    def update(self, H: Heatmap, extra: np.ndarray | None = None) -> None:
        """Weights times softmax(H) at each particle (times exp(extra), another measurement's log-likelihood
        per particle); systematic resampling when N_eff < N_p / 2."""
        lp = H.log_prob_at(self.particles)
        if extra is not None:
            lp = lp + extra
        lp = np.maximum(lp, lp.max() - self.cfg.likelihood_floor)
        logw = np.log(self.weights + 1e-300) + lp
        w = np.exp(logw - logw.max())
        self.weights = w / w.sum()
        if 1.0 / np.sum(self.weights ** 2) < self.n / 2:
            idx = systematic_resample(self.weights, self.rng)
            self.particles = self.particles[idx]
            self.weights = np.full(self.n, 1.0 / self.n)

    def log_likelihood(self, H: Heatmap, extra: np.ndarray | None = None) -> float:
        """log sum_i w_i exp(logit_i): how well the cloud as a whole explains this frame, comparable between
        clouds (raw logits, not the softmax of their windows), before the update."""
        lg = H.logits_at(self.particles)
        if extra is not None:
            lg = lg + extra
        return float(np.logaddexp.reduce(np.log(self.weights + 1e-300) + lg))

    def adopt(self, other: "ParticleFilter", score: float) -> None:
        """Take over another cloud (a rival that won), its particles and weights, and restart the averages."""
        self.particles, self.weights = other.particles.copy(), other.weights.copy()
        self.score_slow = self.score_fast = score
        self.injected = self.n

    def track_score(self, score: float) -> bool:
        """Feed the raw match score; True when the short-term average has collapsed below the long-term one."""
        if self.score_slow is None:
            self.score_slow = self.score_fast = score
            return False
        self.score_slow += self.cfg.alpha_slow * (score - self.score_slow)
        self.score_fast += self.cfg.alpha_fast * (score - self.score_fast)
        return self.score_fast < self.score_slow - self.cfg.recovery_drop

    def inject(self, H: Heatmap) -> None:
        """Replace the lowest-weight share of the particles by poses drawn from a global heatmap."""
        k = int(self.n * self.cfg.inject_share)
        worst = np.argsort(self.weights)[:k]
        self.particles[worst] = H.sample(k, self.rng)
        self.weights[:] = 1.0 / self.n
        self.score_fast = self.score_slow  # one injection per collapse
        self.injected = k

    def estimate(self) -> np.ndarray:
        return weighted_mean(self.particles, self.weights)

    def spread(self) -> tuple[np.ndarray, np.ndarray, float, float]:
        """Bounding box (lo xy, hi xy) of the cloud, the estimate's heading and the largest deviation from it."""
        yaw = float(self.estimate()[2])
        dev = np.abs(wrap_angle(self.particles[:, 2] - yaw))
        return self.particles[:, :2].min(0), self.particles[:, :2].max(0), yaw, float(dev.max())
