"""A simulated Clearpath Jackal: exact unicycle motion in a World, drifting wheel odometry, body jitter.

The true planar pose moves on exact arcs and never enters occupied space (the disc of
`radius_m` is checked at <= 2 cm spacing along every step), so ground truth is always physically
possible. Odometry integrates the same increments seen through `OdometryNoise`, starting at
identity at the start pose, so `T_world_odom` is the start pose and drift is the only difference.
The camera rides on a body that rocks slightly while moving (an Ornstein-Uhlenbeck process), which
makes ground-truth camera poses differ from the planar odometry like on the real robot.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from recorders.messages import OdometrySample
from recorders.sim.scene import World

FORWARD_M = 0.25  # the paper's discrete actions: forward 0.25 m, turn 10 degrees
TURN_RAD = math.radians(10.0)
COLLISION_CHECK_SPACING_M = 0.02


class Action(enum.Enum):
    """RNR-Nav's discrete action space."""

    FORWARD = "forward"
    TURN_LEFT = "turn_left"
    TURN_RIGHT = "turn_right"
    STOP = "stop"


@dataclass(frozen=True)
class JackalConfig:
    """Body, camera mounting and speed limits of the robot (Jackal with a Kinect v1 on a mast)."""

    radius_m: float = 0.25
    camera_height_m: float = 0.50
    camera_forward_m: float = 0.12
    camera_pitch_rad: float = math.radians(-3.0)  # elevation of the optical axis; negative looks down
    jitter_rp_std_rad: float = math.radians(0.7)  # body roll/pitch while moving (stationary std)
    jitter_height_std_m: float = 0.006
    jitter_tau_s: float = 0.25  # OU time constant: how fast the rocking decorrelates / dies out
    max_speed_mps: float = 1.0
    max_turn_rps: float = 1.5
    action_speed_mps: float = 0.5  # discrete actions are driven as smooth motion at these speeds
    action_turn_rps: float = 1.0


@dataclass(frozen=True)
class OdometryNoise:
    """Wheel-odometry drift: the probabilistic-robotics odometry model plus a calibration error.

    Per control step with true increments ds (metres along the heading, signed) and dth (radians):

        ds'  = ds  * (1 + e_s)  + n_s,   n_s ~ N(0, k_dd |ds| + k_dt |dth|)
        dth' = dth * (1 + e_th) + n_th,  n_th ~ N(0, k_td |ds| + k_tt |dth|)

    and the odometry pose is advanced along the arc (ds', dth'). Variances are per metre / per
    radian, so they add up independently of the control rate: after a straight drive of D metres the
    random along-track error has std sqrt(k_dd D) and the heading error std sqrt(k_td D) (cross-track
    then grows like sqrt(k_td D^3 / 3)); after turning T radians in place the heading error has std
    sqrt(k_tt T). e_s, e_th are the robot's systematic wheel-radius / track-width miscalibration,
    drawn once from `seed` with std `scale_std` / `turn_scale_std` (same seed, same robot), so their
    error (e_s D, e_th T) is a bias that does not average out over runs.

    Defaults: 2 % of 1 m (0.9 % of 5 m) random along-track, 2 % of a full turn (7 deg) random
    heading, 0.6 deg per metre of heading random walk while driving straight, 0.5 % systematic.
    Standing still adds no error.
    """

    k_dd: float = 4e-4  # m^2 per m driven
    k_dt: float = 1e-5  # m^2 per rad turned (slip while turning)
    k_td: float = 1e-4  # rad^2 per m driven
    k_tt: float = 2.5e-3  # rad^2 per rad turned
    scale_std: float = 0.005
    turn_scale_std: float = 0.005
    seed: int = 0

    @classmethod
    def none(cls) -> "OdometryNoise":
        """Perfect odometry (odometry equals truth)."""
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def systematic(self) -> tuple[float, float]:
        """(e_s, e_th): this robot's relative distance and turning scale errors."""
        z = np.random.default_rng([self.seed, 0x0D0]).standard_normal(2)
        return float(z[0] * self.scale_std), float(z[1] * self.turn_scale_std)

    def expected_std(self, distance_m: float, turned_rad: float = 0.0) -> tuple[float, float]:
        """(along-track m, heading rad) std of the random error after `distance_m` straight + `turned_rad` in place."""
        d, t = abs(distance_m), abs(turned_rad)
        return math.sqrt(self.k_dd * d + self.k_dt * t), math.sqrt(self.k_td * d + self.k_tt * t)

    def expected_bias(self, distance_m: float, turned_rad: float = 0.0) -> tuple[float, float]:
        """(along-track m, heading rad) systematic error for the same motion."""
        e_s, e_th = self.systematic()
        return e_s * distance_m, e_th * turned_rad

    def corrupt(self, ds: float, dth: float, systematic: tuple[float, float],
                z: np.ndarray) -> tuple[float, float]:
        """The increments the wheels report, given two standard normals `z`."""
        var_s = self.k_dd * abs(ds) + self.k_dt * abs(dth)
        var_t = self.k_td * abs(ds) + self.k_tt * abs(dth)
        return (ds * (1.0 + systematic[0]) + math.sqrt(var_s) * float(z[0]),
                dth * (1.0 + systematic[1]) + math.sqrt(var_t) * float(z[1]))


def wrap_angle(a: float) -> float:
    """Angle in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def arc(x: float, y: float, yaw: float, ds: np.ndarray | float,
        dth: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose after moving `ds` along a circular arc while turning `dth` (exact unicycle step).

    The chord of the arc is ds * sin(dth/2) / (dth/2) along the mean heading; np.sinc keeps the
    straight-line limit exact."""
    ds, dth = np.asarray(ds, float), np.asarray(dth, float)
    chord = ds * np.sinc(dth / (2.0 * np.pi))
    heading = yaw + 0.5 * dth
    return x + chord * np.cos(heading), y + chord * np.sin(heading), yaw + dth


def planar_matrix(x: float, y: float, yaw: float) -> np.ndarray:
    """(4, 4) transform of a planar pose at z = 0."""
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[0, 3], T[1, 3] = x, y
    return T


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


# optical axes in base_link: x right = base -y, y down = base -z, z forward = base +x (columns)
_R_BASE_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


class Jackal:
    """The simulated robot: true pose, odometry pose, time, body jitter, collision count."""

    def __init__(self, world: World, config: JackalConfig = JackalConfig(), noise: OdometryNoise = OdometryNoise(),
                 start: tuple[float, float, float] = (0.0, 0.0, 0.0), seed: int = 0) -> None:
        x, y, yaw = (float(v) for v in start)
        if not world.is_free(x, y, config.radius_m):
            raise ValueError(f"start pose ({x:.2f}, {y:.2f}) is not free for a robot of radius {config.radius_m} m")
        self.world, self.config, self.noise = world, config, noise
        self._free = world.free_space(config.radius_m)
        self.x, self.y, self.yaw = x, y, wrap_angle(yaw)
        self.start = (x, y, self.yaw)
        self.odom = (0.0, 0.0, 0.0)  # odometry pose (x, y, yaw) in the odom frame
        self.time_s = 0.0
        self.jitter = np.zeros(3)  # roll, pitch (rad), height offset (m)
        self.command = (0.0, 0.0)  # last commanded (v, w) after clamping
        self.twist = (0.0, 0.0)  # true (v, w) of the last step (zero after a collision)
        self.odom_twist = (0.0, 0.0)  # what the wheels reported for the last step
        self.collisions = 0
        self.distance_m = 0.0  # true path length driven
        odo_seq, jitter_seq = np.random.SeedSequence(seed).spawn(2)  # independent streams
        self._odo_rng = np.random.default_rng(odo_seq)
        self._jitter_rng = np.random.default_rng(jitter_seq)
        self._systematic = noise.systematic()
        self._T_base_camera = self._make_T_base_camera()

    @property
    def pose(self) -> tuple[float, float, float]:
        """True planar pose (x, y, yaw) in the world."""
        return self.x, self.y, self.yaw

    # -- motion ---------------------------------------------------------------------------------------

    def step(self, v: float, w: float, dt: float) -> bool:
        """Drive at (v, w) for dt seconds; True (and no motion) when the disc would hit something."""
        if not dt > 0:
            raise ValueError(f"dt must be positive, got {dt}")
        c = self.config
        v = float(np.clip(v, -c.max_speed_mps, c.max_speed_mps))
        w = float(np.clip(w, -c.max_turn_rps, c.max_turn_rps))
        self.command = (v, w)
        ds, dth = v * dt, w * dt
        hit = False
        if ds != 0.0 or dth != 0.0:
            n = max(1, math.ceil(abs(ds) / COLLISION_CHECK_SPACING_M))
            f = np.arange(1, n + 1) / n
            px, py, _ = arc(self.x, self.y, self.yaw, ds * f, dth * f)
            # turning in place never changes the disc's footprint, so only translation is checked
            hit = ds != 0.0 and not bool(self._free.is_free(np.column_stack([px, py])).all())
            if hit:
                self.collisions += 1
                ds = dth = 0.0
            else:
                self.x, self.y, self.yaw = float(px[-1]), float(py[-1]), wrap_angle(self.yaw + dth)
                self.distance_m += abs(ds)
        self.twist = (ds / dt, dth / dt)
        self._advance_odometry(ds, dth, dt)
        self._advance_jitter(moving=ds != 0.0 or dth != 0.0, dt=dt)
        self.time_s += dt
        return hit

    def execute(self, action: Action, dt: float) -> Iterator[bool]:
        """Perform one discrete action as steps of dt at the action speeds, yielding each step's collision flag.

        The speed is rounded so that a whole number of steps covers exactly 0.25 m / 10 deg; the action
        ends early at a collision. STOP yields nothing."""
        c = self.config
        if action is Action.STOP:
            return
        if action is Action.FORWARD:
            amount, rate = FORWARD_M, c.action_speed_mps
        elif action in (Action.TURN_LEFT, Action.TURN_RIGHT):
            amount, rate = TURN_RAD, c.action_turn_rps
        else:
            raise ValueError(f"unknown action {action!r}")
        n = max(1, math.ceil(amount / (rate * dt) - 1e-9))
        speed = amount / (n * dt)
        v, w = (speed, 0.0) if action is Action.FORWARD else (0.0, speed if action is Action.TURN_LEFT else -speed)
        for _ in range(n):
            hit = self.step(v, w, dt)
            yield hit
            if hit:
                return

    def _advance_odometry(self, ds: float, dth: float, dt: float) -> None:
        z = self._odo_rng.standard_normal(2)  # drawn every step so the stream does not depend on motion
        ds_o, dth_o = self.noise.corrupt(ds, dth, self._systematic, z)
        ox, oy, oyaw = self.odom
        nx, ny, nyaw = arc(ox, oy, oyaw, ds_o, dth_o)
        self.odom = (float(nx), float(ny), wrap_angle(float(nyaw)))
        self.odom_twist = (ds_o / dt, dth_o / dt)

    def _advance_jitter(self, moving: bool, dt: float) -> None:
        """Exact OU update: decays with tau, driven to the configured std only while the wheels turn."""
        c = self.config
        a = math.exp(-dt / c.jitter_tau_s)
        z = self._jitter_rng.standard_normal(3)
        if moving:
            std = np.array([c.jitter_rp_std_rad, c.jitter_rp_std_rad, c.jitter_height_std_m])
            self.jitter = a * self.jitter + std * math.sqrt(1.0 - a * a) * z
        else:
            self.jitter = a * self.jitter

    # -- frames ---------------------------------------------------------------------------------------

    def T_world_base(self) -> np.ndarray:
        """base_link in the world, with the body's roll, pitch and height jitter."""
        roll, pitch, dz = self.jitter
        T = planar_matrix(self.x, self.y, self.yaw)
        T[:3, :3] = T[:3, :3] @ _rot_y(float(pitch)) @ _rot_x(float(roll))
        T[2, 3] = float(dz)
        return T

    def _make_T_base_camera(self) -> np.ndarray:
        c = self.config
        T = np.eye(4)
        # rotating about optical +x by the elevation tilts optical z toward optical -y (up): negative looks down
        T[:3, :3] = _R_BASE_OPTICAL @ _rot_x(c.camera_pitch_rad)
        T[:3, 3] = (c.camera_forward_m, 0.0, c.camera_height_m)
        return T

    def T_base_camera(self) -> np.ndarray:
        """Fixed mounting: base_link -> camera optical frame (x right, y down, z forward)."""
        return self._T_base_camera.copy()

    def T_world_camera(self) -> np.ndarray:
        return self.T_world_base() @ self._T_base_camera

    def T_world_odom(self) -> np.ndarray:
        """The odom frame is the start pose."""
        return planar_matrix(*self.start)

    def T_odom_base(self) -> np.ndarray:
        """Planar (z = 0) odometry pose, as the wheel odometry reports it."""
        return planar_matrix(*self.odom)

    def odometry(self, stamp_ns: int) -> OdometrySample:
        """What the robot's odometry topic would publish now: pose in odom and the body twist it measured."""
        v, w = self.odom_twist
        return OdometrySample(int(stamp_ns), self.T_odom_base(), np.array([v, 0.0, 0.0]), np.array([0.0, 0.0, w]))
