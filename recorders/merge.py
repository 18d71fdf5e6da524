"""`rnrnav merge S.mcap --odom BAG --out merged.mcap`: the robot's wheel odometry, recorded with its own ROS
tools beside the Kinect recorder, added to the session as /odom.

The two recorders run on different clocks when the robot's ROS time is not wall time (the shared
Jackal bag starts near 47 s): the odometry's stamps are shifted by `clock_offset_s` (given, or 0), and
the merge refuses to proceed unless the shifted range overlaps the session's frames.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from recorders.errors import UserInputError
from recorders.messages import OdometrySample
from recorders.session import topics
from recorders.session.reader import SessionReader
from recorders.session.rewrite import copy_with_odometry
from recorders.sources.rosbag import BagSource


@dataclass(frozen=True)
class MergeConfig:
    session: Path
    odom_bag: Path
    out: Path
    topic: str | None = None  # default: auto-detected nav_msgs/Odometry topic
    clock_offset_s: float = 0.0  # added to the odometry stamps
    overwrite: bool = False


@dataclass
class MergeResult:
    out: Path
    odometry_messages: int
    clock_offset_s: float
    overlap_s: float
    session_range_s: tuple[float, float]
    odometry_range_s: tuple[float, float]

    def to_dict(self) -> dict[str, Any]:
        return {"out": str(self.out), "odometry_messages": self.odometry_messages, "clock_offset_s": self.clock_offset_s,
                "overlap_s": round(self.overlap_s, 3), "session_range_s": list(self.session_range_s),
                "odometry_range_s": list(self.odometry_range_s)}

    def write_metrics(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")


def merge_odometry(config: MergeConfig) -> MergeResult:
    with SessionReader(config.session) as reader:
        stamps = reader.stamps(topics.COLOR)
        if len(stamps) == 0:
            raise UserInputError(config.session, "has no colour frames to merge odometry into")
        s0, s1 = int(stamps[0]), int(stamps[-1])
    offset_ns = int(round(config.clock_offset_s * 1e9))
    source = BagSource(Path(config.odom_bag), odom_topic=config.topic, odometry_only=True)
    odom = [OdometrySample(s.stamp_ns + offset_ns, s.T_odom_base, s.linear_velocity, s.angular_velocity)
            for s in source.samples() if isinstance(s, OdometrySample)]
    if not odom:
        raise UserInputError(config.odom_bag, "has no nav_msgs/Odometry messages")
    o0, o1 = min(o.stamp_ns for o in odom), max(o.stamp_ns for o in odom)
    overlap = min(s1, o1) - max(s0, o0)
    if overlap <= 0:
        raise UserInputError(config.odom_bag, f"odometry {o0 / 1e9:.3f}-{o1 / 1e9:.3f} s does not overlap the session's "
                             f"frames {s0 / 1e9:.3f}-{s1 / 1e9:.3f} s; pass --clock-offset SEC (e.g. "
                             f"{(s0 - o0) / 1e9:.3f} aligns the starts)")
    meta = {"rnrnav.merge": {"odom_bag": str(config.odom_bag), "topic": config.topic or "auto",
                             "clock_offset_s": f"{config.clock_offset_s:.9f}", "overlap_s": f"{overlap / 1e9:.3f}"}}
    copy_with_odometry(config.session, config.out, odom, meta, config.overwrite)
    return MergeResult(Path(config.out), len(odom), config.clock_offset_s, overlap / 1e9, (s0 / 1e9, s1 / 1e9),
                       (o0 / 1e9, o1 / 1e9))
