"""`rnrnav sim record`: a simulated Jackal driving a route, recorded exactly like the real robot.

Odometry at 50 Hz (one control step each), RGB-D at the Kinect's 30 Hz rendered at the pose of
that instant, the true camera pose as /ground_truth/pose, and base_link -> camera on /tf_static.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterator

import numpy as np

from recorders.errors import UserInputError
from recorders.messages import CameraSample, ColorSample, DepthSample, PoseSample, Sample, StaticTransformSample
from recorders.recorder import RecorderConfig, RecordingResult, record
from recorders.session.info import SessionInfo
from recorders.sim.jackal import JackalConfig
from recorders.sim.kinect import KinectConfig
from recorders.sim.robot import CONTROL_DT_S, PHYSICS_HZ, SimRobot
from recorders.sim.route_names import ROUTES
from recorders.sim.routes import route_commands
from recorders.sim.worlds import make_world

_END = object()
ODOM_HZ = 50


@dataclass(frozen=True)
class SimConfig:
    world: str = "lab"  # lab, corridor, apartment:SEED or hallway:SEED
    route: str = "survey"
    seconds: float | None = 60.0  # None: drive the route's tour once (survey, landmarks) and stop when it ends
    seed: int = 0
    width: int = 640
    height: int = 480
    camera_height_m: float | None = None  # None: the Jackal's mast (0.5 m); training data also uses handheld heights
    camera_pitch_deg: float | None = None  # None: the mast's -3 degrees; negative looks down


class SimSource:
    """A Source (see recorders/sources/base.py) backed by the simulator."""

    def __init__(self, config: SimConfig) -> None:
        if config.route not in ROUTES:
            raise ValueError(f"unknown route {config.route!r}; expected one of {', '.join(ROUTES)}")
        self.config = config
        self.world = make_world(config.world)
        if config.camera_height_m is not None:
            ceiling = float(self.world.vertices[:, 2].max())
            if not 0.0 < config.camera_height_m < ceiling:
                raise UserInputError(None, f"--camera-height {config.camera_height_m:g}: the camera must be above the "
                                           f"floor and below the ceiling of {config.world} (0 < M < {ceiling:g} m)")
        if config.camera_pitch_deg is not None and not -90.0 <= config.camera_pitch_deg <= 90.0:
            raise UserInputError(None, f"--camera-pitch {config.camera_pitch_deg:g}: must be within -90..90 degrees "
                                       "(negative looks down)")
        if config.seconds is None and config.route in ("random", "views"):
            raise ValueError(f"the {config.route} route has no end: give it a duration")
        self.rng = np.random.default_rng(config.seed)
        kinect = KinectConfig(width=config.width, height=config.height)
        self.kinect = kinect
        start_xy = self.world.sample_free(self.rng, 0.6)
        jackal = JackalConfig()
        if config.camera_height_m is not None:
            jackal = replace(jackal, camera_height_m=float(config.camera_height_m))
        if config.camera_pitch_deg is not None:
            jackal = replace(jackal, camera_pitch_rad=math.radians(float(config.camera_pitch_deg)))
        self.robot = SimRobot(self.world, (*start_xy, float(self.rng.uniform(-np.pi, np.pi))), config.seed, kinect,
                              jackal)

    def info(self) -> SessionInfo:
        c = self.config
        return SessionInfo(source_kind="sim", robot="jackal_sim", camera_model="kinect_v1_sim",
                           source=f"sim world={c.world} route={c.route} seed={c.seed} {c.width}x{c.height}"
                                  + (f" camera_height={c.camera_height_m:g}" if c.camera_height_m is not None else "")
                                  + (f" camera_pitch={c.camera_pitch_deg:g}" if c.camera_pitch_deg is not None else ""),
                           description=f"simulated Jackal in {c.world}, route {c.route}")

    def samples(self) -> Iterator[Sample | tuple[Sample, ...]]:
        robot = self.robot
        K = robot.intrinsics.K
        w, h = robot.intrinsics.width, robot.intrinsics.height
        odom_every = PHYSICS_HZ // ODOM_HZ
        frame_every = PHYSICS_HZ // int(self.kinect.rate_hz)
        yield StaticTransformSample(robot.stamp_ns, robot.jackal.T_base_camera())
        whole_tour = self.config.seconds is None
        commands = route_commands(self.world, robot.jackal, self.config.route, self.rng, CONTROL_DT_S,
                                  repeat=not whole_tour)
        n_steps = None if whole_tour else int(round(self.config.seconds * PHYSICS_HZ))
        ended = False
        for step in itertools.count():
            if step % odom_every == 0:
                yield robot.jackal.odometry(robot.stamp_ns)
            if step % frame_every == 0:
                stamp = robot.stamp_ns
                obs = robot.observe()
                yield (CameraSample(stamp, K, w, h), ColorSample(stamp, rgb=obs.rgb), DepthSample(stamp, obs.depth_mm))
                yield PoseSample(stamp, "ground_truth", robot.jackal.T_world_camera())
            if step == n_steps or (ended and step % frame_every == 0):
                break
            # the route drives jackal.step for one control step; a tour driven once ends with its last frame
            ended = next(commands, _END) is _END and whole_tour
            robot.steps += 1


def record_simulation(config: SimConfig, out: Path, overwrite: bool = False,
                      color_format: str = "jpeg", on_progress=None) -> RecordingResult:
    """Drive the route for `config.seconds` of simulated time and write the session (nothing dropped)."""
    out = Path(out)
    if out.exists() and not overwrite:
        raise UserInputError(out, "already exists (pass --force to overwrite it)")
    if out.suffix != ".mcap":
        raise UserInputError(out, "session files must end in .mcap")
    try:
        source = SimSource(config)
    except ValueError as exc:
        raise UserInputError(None, str(exc)) from None
    return record(source.samples(), out, source.info(), RecorderConfig(color_format=color_format, live=False),
                  on_progress)
