"""The Robot protocol (what navigation talks to) and its first implementation, the simulated Jackal.

A live ROS 2 adapter for the real Jackal implements the same two calls later.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from recorders.messages import OdometrySample
from recorders.sim.jackal import Action, Jackal, JackalConfig, OdometryNoise
from recorders.sim.kinect import KinectConfig, KinectModel
from recorders.sim.renderer import Renderer
from recorders.sim.scene import World

SIM_EPOCH_NS = 1_800_000_000 * 1_000_000_000  # a fixed clock start keeps recordings byte-identical
PHYSICS_HZ = 150  # a common multiple of the odometry (50 Hz) and camera (30 Hz) rates: exact stamps
CONTROL_DT_S = 1.0 / PHYSICS_HZ


@dataclass(frozen=True)
class Observation:
    """What the camera sees now: RGB (H, W, 3) uint8, depth (H, W) uint16 mm, K (3, 3)."""

    stamp_ns: int
    rgb: np.ndarray
    depth_mm: np.ndarray
    K: np.ndarray


class Robot(Protocol):
    """What navigation may use of a robot: the camera's frame, one discrete action (returning the wheel
    odometry after it), and where the camera sits on the base (the /tf_static mount)."""

    def observe(self) -> Observation: ...

    def act(self, action: Action) -> OdometrySample: ...

    def camera_mount(self) -> np.ndarray: ...


class SimRobot:
    """A Jackal with a Kinect in a World: renders on observe(), drives the discrete actions on act()."""

    def __init__(self, world: World, start: tuple[float, float, float], seed: int = 0,
                 kinect: KinectConfig = KinectConfig(), jackal: JackalConfig = JackalConfig(),
                 odometry_noise: OdometryNoise = OdometryNoise()) -> None:
        self.world = world
        self.jackal = Jackal(world, jackal, odometry_noise, start=start, seed=seed)
        self.kinect = KinectModel(kinect, seed=seed + 1)
        self.intrinsics = kinect.intrinsics()
        self.renderer = Renderer(world)
        self.steps = 0

    @property
    def stamp_ns(self) -> int:
        return SIM_EPOCH_NS + int(round(self.steps * CONTROL_DT_S * 1e9))

    def observe(self) -> Observation:
        render = self.renderer.render(self.jackal.T_world_camera(), self.intrinsics)
        return Observation(self.stamp_ns, self.kinect.color(render.rgb), self.kinect.depth_mm(render.depth_m),
                           self.intrinsics.K)

    def step(self, v: float, w: float) -> bool:
        """One control step of velocity commands; True on a collision."""
        collided = self.jackal.step(v, w, CONTROL_DT_S)
        self.steps += 1
        return collided

    def act(self, action: Action) -> OdometrySample:
        for _ in self.jackal.execute(action, CONTROL_DT_S):
            self.steps += 1
        return self.jackal.odometry(self.stamp_ns)

    def camera_mount(self) -> np.ndarray:
        """base_link -> camera optical frame (4, 4), as the robot's /tf_static publishes it."""
        return self.jackal.T_base_camera()
