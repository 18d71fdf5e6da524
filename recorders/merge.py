"""`rnrnav merge S.mcap --odom BAG --out merged.mcap`: the robot's wheel odometry, recorded with its own ROS
tools beside the Kinect recorder, added to the session as /odom.

The two recorders run on different clocks when the robot's ROS time is not wall time (the shared
Jackal bag starts near 47 s): the odometry's stamps are shifted by `clock_offset_s` (given, or 0), and
the merge refuses to proceed unless the shifted range overlaps the session's frames.

Odometry describes the camera's motion only through the camera mount (base_link -> camera, /tf_static).
A session without one (identity: handheld data) would silently turn a robot's wheel odometry into a
wrong motion prior for `rnrnav poses`, so the merge refuses it unless the mount is given (`mount`, or
read from another bag or session with `mount_from`); a given mount replaces the session's /tf_static.
The copy's header says `source_kind: merged`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from recorders import __version__, geometry
from recorders.errors import UserInputError
from recorders.messages import OdometrySample
from recorders.session import topics
from recorders.session.reader import SessionReader
from recorders.session.rewrite import copy_with, odometry_messages, static_transform_message
from recorders.sources.rosbag import BagSource

HANDHELD_ROBOTS = ("handheld", "none")


@dataclass(frozen=True)
class MergeConfig:
    session: Path
    odom_bag: Path
    out: Path
    topic: str | None = None  # default: auto-detected nav_msgs/Odometry topic
    clock_offset_s: float = 0.0  # added to the odometry stamps
    overwrite: bool = False
    mount: tuple[float, ...] | None = None  # X Y Z QX QY QZ QW: base_link -> camera_color_optical_frame
    mount_from: Path | None = None  # a bag or session whose TF holds the mount
    robot: str = "jackal"  # the header's robot when the session was handheld


@dataclass
class MergeResult:
    out: Path
    odometry_messages: int
    clock_offset_s: float
    overlap_s: float
    session_range_s: tuple[float, float]
    odometry_range_s: tuple[float, float]
    mount: str = "session"  # where the camera mount came from: session, --mount, or the --mount-from path
    replaced_odometry: int = 0  # /odom messages the session had before (the bag's replace them)

    def to_dict(self) -> dict[str, Any]:
        return {"out": str(self.out), "odometry_messages": self.odometry_messages, "clock_offset_s": self.clock_offset_s,
                "overlap_s": round(self.overlap_s, 3), "session_range_s": list(self.session_range_s),
                "odometry_range_s": list(self.odometry_range_s), "mount": self.mount,
                "source_kind": "merged", "replaced_odometry": self.replaced_odometry}

    def write_metrics(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")


def is_identity_mount(T: np.ndarray | None) -> bool:
    """No mount at all, or the identity that handheld data writes: the camera is not on a robot."""
    return T is None or bool(np.allclose(T, np.eye(4), atol=1e-9))


def mount_matrix(values: tuple[float, ...]) -> np.ndarray:
    """X Y Z QX QY QZ QW -> T_base_camera; a zero or non-finite quaternion is the user's mistake."""
    v = np.asarray(values, dtype=np.float64)
    if v.shape != (7,) or not np.all(np.isfinite(v)):
        raise UserInputError(None, f"--mount needs 7 finite numbers X Y Z QX QY QZ QW, got {list(values)}")
    if np.linalg.norm(v[3:]) < 1e-6:
        raise UserInputError(None, "--mount: the quaternion QX QY QZ QW is zero (no rotation is 0 0 0 1)")
    return geometry.pose_matrix(v[:3], v[3:])


def mount_from(path: Path) -> np.ndarray:
    """The camera mount of another recording: a session's /tf_static, or a bag's TF to its colour frame."""
    if not Path(path).exists():
        raise UserInputError(path, "no such bag or session")
    try:
        with SessionReader(path) as reader:
            T = reader.static_transform()
    except UserInputError:
        try:
            T = BagSource(Path(path)).static_transform()
        except UserInputError as exc:
            raise UserInputError(path, f"cannot read a camera mount from it: {exc.problem}") from None
    if is_identity_mount(T):
        raise UserInputError(path, "has no camera mount (no base_link -> camera transform in its TF)")
    return T


def _hint(s0: int, raw_o0: int) -> str:
    return f"pass --clock-offset {(s0 - raw_o0) / 1e9:.3f} (that offset aligns the starts)"


def merge_odometry(config: MergeConfig) -> MergeResult:
    if config.mount is not None and config.mount_from is not None:
        raise UserInputError(None, "give the camera mount once: --mount or --mount-from, not both")
    given = mount_matrix(config.mount) if config.mount is not None else None
    if config.mount_from is not None:
        given = mount_from(config.mount_from)
    if given is not None and is_identity_mount(given):
        raise UserInputError(None, "--mount is the identity, which is what handheld data has; a robot's camera "
                             "optical frame (z forward) is always rotated against base_link (x forward)")
    with SessionReader(config.session) as reader:
        stamps = reader.stamps(topics.COLOR)
        if len(stamps) == 0:
            raise UserInputError(config.session, "has no colour frames to merge odometry into")
        s0, s1 = int(stamps[0]), int(stamps[-1])
        info = reader.info
        session_mount = reader.static_transform()
        tf_stamps = reader.stamps(topics.TF_STATIC)
        replaced = int(reader.topic_counts.get(topics.ODOM, 0))
    if given is None and is_identity_mount(session_mount):
        raise UserInputError(config.session, f"has no camera mount (its /tf_static is the identity; robot "
                             f"{info.robot!r}): a robot's odometry does not describe this camera's motion. Pass the "
                             "mount, base_link -> camera_color_optical_frame: --mount X Y Z QX QY QZ QW, "
                             "or --mount-from BAG")
    offset_ns = int(round(config.clock_offset_s * 1e9))
    source = BagSource(Path(config.odom_bag), odom_topic=config.topic, odometry_only=True)
    odom = [OdometrySample(s.stamp_ns + offset_ns, s.T_odom_base, s.linear_velocity, s.angular_velocity)
            for s in source.samples() if isinstance(s, OdometrySample)]
    if not odom:
        raise UserInputError(config.odom_bag, "has no nav_msgs/Odometry messages")
    o0, o1 = min(o.stamp_ns for o in odom), max(o.stamp_ns for o in odom)
    overlap = min(s1, o1) - max(s0, o0)
    if overlap <= 0:
        raise UserInputError(config.odom_bag, f"odometry {o0 / 1e9:.3f}-{o1 / 1e9:.3f} s (after --clock-offset "
                             f"{config.clock_offset_s:g}) does not overlap the session's frames "
                             f"{s0 / 1e9:.3f}-{s1 / 1e9:.3f} s; {_hint(s0, o0 - offset_ns)}")
    mount_origin = "session" if given is None else ("--mount" if config.mount is not None else str(config.mount_from))
    extra = odometry_messages(odom)
    if given is not None:
        extra.append(static_transform_message(int(tf_stamps[0]) if len(tf_stamps) else s0, given))
    merged = replace(info, source_kind="merged",
                     robot=config.robot if info.robot in HANDHELD_ROBOTS else info.robot,
                     created_at=datetime.now(timezone.utc).isoformat(timespec="seconds"), tool_version=__version__,
                     description=f"{info.source_kind} session {config.session.name} with odometry from "
                                 f"{Path(config.odom_bag).name}" + (f"; was: {info.description}" if info.description else ""))
    meta = {topics.METADATA_NAME: merged.to_metadata(),
            "rnrnav.merge": {"session": str(config.session), "odom_bag": str(config.odom_bag),
                             "topic": config.topic or "auto", "clock_offset_s": f"{config.clock_offset_s:.9f}",
                             "overlap_s": f"{overlap / 1e9:.3f}", "mount": mount_origin,
                             "source_kind_before": info.source_kind}}
    copy_with(config.session, config.out, extra, meta, config.overwrite)
    return MergeResult(Path(config.out), len(odom), config.clock_offset_s, overlap / 1e9, (s0 / 1e9, s1 / 1e9),
                       (o0 / 1e9, o1 / 1e9), mount_origin, replaced)
