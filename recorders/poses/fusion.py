"""Wheel odometry and vision in one factor graph (GTSAM), so that every frame of a robot's session is posed.

Nodes: every RGB-D frame's camera pose. Factors:
- odometry between consecutive frames: the base's motion from /odom moved to the camera through the mount,
  variances growing with the motion (ODOM_VAR_*); frames where vision fails keep a pose from the wheels;
- vision: the ORB tracker's keyframe chain, every tracked frame to its keyframe, and its loop closures
  (Huber on the chain, Cauchy on loops, so one wrong match cannot drag the graph); dense RGB-D alignment's
  keyframe edges and loops (dense_tracking.py) with their own information matrices (Huber);
- the floor: a robot's base keeps its height and its roll and pitch while it drives; a prior on those three
  per frame (yaw and position free), carried to the camera through the mount, re-centred once;
- the gauge: frame 0 at its odometry pose through the mount (z up, floor at z = 0).
GTSAM (Levenberg-Marquardt on the sparse graph) replaces the dense hand-written Gauss-Newton: thousands of
frames solve in seconds.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from recorders import geometry

# Wheel odometry between two frames, in the base frame (documented defaults, the probabilistic-robotics model:
# variances per metre driven and per radian turned; the simulated Jackal's are the same kind).
ODOM_VAR_YAW_0 = math.radians(0.05) ** 2
ODOM_VAR_YAW_PER_M = 1e-4  # rad^2 per metre driven (0.6 deg per metre as a random walk)
ODOM_VAR_YAW_PER_RAD = 2.5e-3  # rad^2 per radian turned (2 % of a full turn)
ODOM_VAR_T_0 = 0.001 ** 2
ODOM_VAR_T_PER_M = 4e-4  # m^2 per metre driven (2 % of 1 m)
ODOM_VAR_T_PER_RAD = 1e-5  # m^2 per radian turned (slip)
ODOM_VAR_TILT = math.radians(0.5) ** 2  # per frame: the body rocks, the wheels do not see it
ODOM_VAR_HEIGHT = 0.005 ** 2
# Vision and loop sigmas: the ORB tracker's keyframe steps are off by a median 4 mm / 0.1 deg on the simulated
# surveys, 2 cm / 0.7 deg at p90 and up to 1.2 m on a look-alike (which the gate below removes).
VISION_SIGMA_T_M = 0.01  # a tracked frame to its keyframe
VISION_SIGMA_R_RAD = math.radians(0.5)
CHAIN_SIGMA_T_M = 0.01  # keyframe to keyframe
CHAIN_SIGMA_R_RAD = math.radians(0.5)
LOOP_SIGMA_T_M = 0.10
LOOP_SIGMA_R_RAD = math.radians(3.0)
# The floor, per frame: loose, since every frame has one and the body rocks (0.7 deg in the simulator). With the
# dense front end measuring the tilt, 2 cm / 1.5 deg held it back: held-out survey 0.0044 -> 0.0038 m at
# 5 cm / 5 deg (docs/poses.md), and ORB with the wheels alone improved too.
FLOOR_SIGMA_HEIGHT_M = 0.05
FLOOR_SIGMA_TILT_RAD = math.radians(5.0)
FREE = 1e3  # sigma of an unconstrained component
# A visual measurement the wheels contradict is a wrong match (a look-alike place, repeated tiles): it is left
# out. Tolerances grow with the path the wheels drove between the two frames (their drift) and are planar:
# the body's roll and pitch are real motion the camera sees and the wheels do not.
GATE_T_M, GATE_T_SHARE = 0.025, 0.05
GATE_YAW_RAD, GATE_YAW_PER_M = math.radians(1.5), math.radians(1.0)
GATE_TURN_SIGMAS = 3.0  # and by up to 3 sigma of the odometry model's heading noise over the angle turned (slip)
# a loop closure exists to correct the drift of a long way round: its gate is the wheels' worst drift
LOOP_GATE_T_M, LOOP_GATE_T_SHARE = 0.10, 0.03
LOOP_GATE_YAW_RAD, LOOP_GATE_YAW_PER_M = math.radians(3.0), math.radians(0.5)


@dataclass
class VisualConstraints:
    """What the tracker measured, as relative poses between frame indices."""

    chain: list[tuple[int, int, np.ndarray]] = field(default_factory=list)  # keyframe -> next keyframe
    members: list[tuple[int, int, np.ndarray]] = field(default_factory=list)  # keyframe -> tracked frame
    loops: list[tuple[int, int, np.ndarray]] = field(default_factory=list)
    tracked: set[int] = field(default_factory=set)
    # dense RGB-D alignment (dense_alignment.py): reference frame -> frame, with its (6, 6) information
    dense: list[tuple[int, int, np.ndarray, np.ndarray]] = field(default_factory=list)
    dense_loops: list[tuple[int, int, np.ndarray, np.ndarray]] = field(default_factory=list)
    dense_tracked: set[int] = field(default_factory=set)  # frames dense alignment measured where ORB failed


def _yaw_of(R: np.ndarray) -> float:
    """Heading change about the world's vertical of a camera-frame rotation (camera y points down)."""
    v = R @ np.array([0.0, 0.0, 1.0])  # where the optical axis went
    return math.atan2(v[0], v[2])


def agrees_with_wheels(Z: np.ndarray, O: np.ndarray, path_m: float, loop: bool = False, turned_rad: float = 0.0) -> bool:
    """Does the visual relative pose Z agree with the wheels' O, within their drift over path_m driven and
    turned_rad turned (the sum of |turn| between the two frames)?"""
    D = geometry.invert(O) @ Z
    dt = float(np.hypot(D[0, 3], D[2, 3]))  # on the floor: camera x and z
    if loop:
        return (dt <= LOOP_GATE_T_M + LOOP_GATE_T_SHARE * path_m
                and abs(_yaw_of(D[:3, :3])) <= LOOP_GATE_YAW_RAD + LOOP_GATE_YAW_PER_M * path_m)
    slip = GATE_TURN_SIGMAS * math.sqrt(ODOM_VAR_YAW_PER_RAD * max(turned_rad, abs(_yaw_of(O[:3, :3]))))
    return (dt <= GATE_T_M + GATE_T_SHARE * path_m
            and abs(_yaw_of(D[:3, :3])) <= GATE_YAW_RAD + GATE_YAW_PER_M * path_m + slip)


@dataclass
class FusionResult:
    poses: dict[int, np.ndarray]  # every frame with odometry
    quality: dict[int, str]  # "tracked" (vision and wheels) or "odometry" (wheels only)
    solve_s: float
    factors: int
    error_before: float
    error_after: float
    rejected: int = 0  # visual measurements the wheels contradicted


def _pose3(T: np.ndarray):
    import gtsam

    return gtsam.Pose3(np.asarray(T, dtype=np.float64))


def _sigmas(rot: float, trans: float):
    import gtsam

    return gtsam.noiseModel.Diagonal.Sigmas(np.array([rot] * 3 + [trans] * 3))


def odometry_noise(Z: np.ndarray, T_base_camera: np.ndarray):
    """Noise of the wheels' camera motion Z between two frames: the probabilistic-robotics
    odometry model in the base frame: variances growing linearly with the distance driven and the angle
    turned (so they add up over frames whatever the frame rate), heading and along-track from the wheels,
    roll, pitch and height loose (the wheels do not see the body rock; the floor prior holds them)."""
    B = T_base_camera @ Z @ geometry.invert(T_base_camera)  # the base's motion
    ds = float(np.hypot(B[0, 3], B[1, 3]))
    dth = abs(math.atan2(B[1, 0], B[0, 0]))
    var_yaw = ODOM_VAR_YAW_0 + ODOM_VAR_YAW_PER_M * ds + ODOM_VAR_YAW_PER_RAD * dth
    var_along = ODOM_VAR_T_0 + ODOM_VAR_T_PER_M * ds + ODOM_VAR_T_PER_RAD * dth
    var_side = ODOM_VAR_T_0 + ODOM_VAR_T_PER_RAD * dth
    sigma_base = np.sqrt([ODOM_VAR_TILT, ODOM_VAR_TILT, var_yaw, var_along, var_side, ODOM_VAR_HEIGHT])
    return _base_noise_on_camera(sigma_base, T_base_camera)


def _base_noise_on_camera(sigma_base: np.ndarray, T_base_camera: np.ndarray):
    """Sigmas in the base's tangent carried into the camera's through the mount: a camera perturbed by xi_c is
    its base perturbed by xi_b = Ad_M xi_c, so Sigma_c = Ad_M^-1 Sigma_b Ad_M^-T."""
    import gtsam

    A = _pose3(geometry.invert(T_base_camera)).AdjointMap()
    return gtsam.noiseModel.Gaussian.Covariance(A @ np.diag(np.asarray(sigma_base) ** 2) @ A.T)


def floor_prior(T_current: np.ndarray, T_mount_world: np.ndarray) -> np.ndarray:
    """The pose the floor says the camera has: the current position and heading on the floor, the mount's
    height and tilt (T_mount_world: the camera on the robot standing at the origin)."""
    z = T_current[:3, 2]
    yaw = math.atan2(z[1], z[0])
    c, s = math.cos(yaw), math.sin(yaw)
    z0 = T_mount_world[:3, 2]
    yaw0 = math.atan2(z0[1], z0[0])
    c0, s0 = math.cos(-yaw0), math.sin(-yaw0)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ np.array([[c0, -s0, 0], [s0, c0, 0], [0, 0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = Rz @ T_mount_world[:3, :3]
    T[:2, 3] = T_current[:2, 3]
    T[2, 3] = T_mount_world[2, 3]
    return T


def floor_noise_model(T_base_camera: np.ndarray):
    """The floor's sigmas are the base's (roll, pitch, height; yaw and position free), carried into the camera's
    tangent through the mount (a pitched camera's forward motion is not a change of height)."""
    sigma_base = np.array([FLOOR_SIGMA_TILT_RAD, FLOOR_SIGMA_TILT_RAD, FREE, FREE, FREE, FLOOR_SIGMA_HEIGHT_M])
    return _base_noise_on_camera(sigma_base, T_base_camera)


def fuse(odometry_camera: dict[int, np.ndarray], vision: VisualConstraints, T_mount_world: np.ndarray,
         floor: bool = True) -> FusionResult:
    """odometry_camera: frame -> camera pose by the wheels alone (odom frame = world); returns every frame's
    pose after fusing. Frame indices must be consecutive integers where odometry exists."""
    import gtsam

    frames = sorted(odometry_camera)
    X = gtsam.symbol_shorthand.X
    graph = gtsam.NonlinearFactorGraph()
    initial = gtsam.Values()
    for f in frames:
        initial.insert(X(f), _pose3(odometry_camera[f]))
    graph.add(gtsam.PriorFactorPose3(X(frames[0]), _pose3(odometry_camera[frames[0]]),
                                     gtsam.noiseModel.Isotropic.Sigma(6, 1e-6)))
    steps = [geometry.invert(odometry_camera[a]) @ odometry_camera[b] for a, b in zip(frames[:-1], frames[1:])]
    for a, b, Z in zip(frames[:-1], frames[1:], steps):
        graph.add(gtsam.BetweenFactorPose3(X(a), X(b), _pose3(Z), odometry_noise(Z, T_mount_world)))
    huber = gtsam.noiseModel.mEstimator.Huber.Create(1.345)
    cauchy = gtsam.noiseModel.mEstimator.Cauchy.Create(1.0)
    vis = gtsam.noiseModel.Robust.Create(huber, _sigmas(VISION_SIGMA_R_RAD, VISION_SIGMA_T_M))
    chain = gtsam.noiseModel.Robust.Create(huber, _sigmas(CHAIN_SIGMA_R_RAD, CHAIN_SIGMA_T_M))
    loop = gtsam.noiseModel.Robust.Create(cauchy, _sigmas(LOOP_SIGMA_R_RAD, LOOP_SIGMA_T_M))
    known = set(frames)
    pos = np.array([odometry_camera[f][:3, 3] for f in frames])
    along = dict(zip(frames, np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])))
    turned = dict(zip(frames, np.concatenate([[0.0], np.cumsum([abs(_yaw_of(Z[:3, :3])) for Z in steps])])))
    rejected = 0
    for edges, noise in ((vision.chain, chain), (vision.members, vis), (vision.loops, loop)):
        for a, b, Z in edges:
            if a in known and b in known and a != b:
                O = geometry.invert(odometry_camera[a]) @ odometry_camera[b]
                if not agrees_with_wheels(Z, O, abs(along[b] - along[a]), edges is vision.loops,
                                          abs(turned[b] - turned[a])):
                    rejected += 1
                    continue
                graph.add(gtsam.BetweenFactorPose3(X(a), X(b), _pose3(Z), noise))
    dense_added: set[int] = set()  # frames a dense measurement in the graph reaches
    # Dense loops take the local gate and Huber, not the loop gate and Cauchy of ORB's: they are aligned from the
    # tracker's own estimate within 0.5 m and 20 deg, so they cannot jump to a look-alike place elsewhere, and the
    # loop gate (no slip term) rejected the right ones after turns on the spot (held-out survey: ATE 0.0089 m
    # this way, 0.035 m with the loop gate and Cauchy).
    for a, b, Z, info in vision.dense + vision.dense_loops:
        if a in known and b in known and a != b:
            O = geometry.invert(odometry_camera[a]) @ odometry_camera[b]
            if not agrees_with_wheels(Z, O, abs(along[b] - along[a]), turned_rad=abs(turned[b] - turned[a])):
                rejected += 1
                continue
            noise = gtsam.noiseModel.Robust.Create(huber, gtsam.noiseModel.Gaussian.Information(info + np.eye(6) * 1e-6))
            graph.add(gtsam.BetweenFactorPose3(X(a), X(b), _pose3(Z), noise))
            dense_added.add(b)
    floor_noise = floor_noise_model(T_mount_world)
    t0 = time.perf_counter()
    current = initial
    error_before = graph.error(initial)
    n_base = graph.size()
    for _ in range(2 if floor else 1):
        g = gtsam.NonlinearFactorGraph(graph)
        if floor:
            for f in frames:
                g.add(gtsam.PriorFactorPose3(X(f), _pose3(floor_prior(current.atPose3(X(f)).matrix(), T_mount_world)),
                                             floor_noise))
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(50)
        current = gtsam.LevenbergMarquardtOptimizer(g, current, params).optimize()
    solve_s = time.perf_counter() - t0
    poses = {f: current.atPose3(X(f)).matrix() for f in frames}
    dense_tracked = vision.dense_tracked & dense_added  # only what the graph kept
    quality = {f: "tracked" if f in vision.tracked else "dense" if f in dense_tracked else "odometry" for f in frames}
    return FusionResult(poses, quality, solve_s, n_base + (len(frames) if floor else 0), float(error_before),
                        float(graph.error(current)), rejected)
