"""SessionReader: opens a finished v1 session and yields time-associated RGB-D frames."""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import SeekingReader

from recorders.errors import UserInputError, require_file
from recorders.messages import CameraSample, Frame
from recorders.session import codec, topics
from recorders.session.associate import TUM_TOLERANCE_S, associate
from recorders.session.info import SessionInfo
from recorders.trajectory import Trajectory

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class FrameConfig:
    """How frames are put together from the session's topics."""

    pose_source: str = "auto"  # "auto": ground truth if present, else the first /poses/*; "none"; or a name
    tolerance_s: float = TUM_TOLERANCE_S  # colour-depth and colour-pose association (TUM default)
    require_pose: bool = False  # drop frames without a pose from the chosen source
    every: int = 1  # keep every n-th associated frame


@dataclass
class Association:
    """Which colour and depth messages form frames, and why the others were dropped."""

    color_stamps_ns: np.ndarray
    depth_stamps_ns: np.ndarray
    pose_source: str | None
    frames: list[tuple[int, int]] = field(default_factory=list)  # (colour index, depth index)
    poses: np.ndarray | None = None  # (F, 4, 4) for `frames`, None without a pose source
    odom_poses: np.ndarray | None = None  # (F, 4, 4) or None without odometry
    odom_valid: np.ndarray | None = None  # (F,) bool
    dropped: dict[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "color": int(len(self.color_stamps_ns)),
            "depth": int(len(self.depth_stamps_ns)),
            "frames": len(self.frames),
            "pose_source": self.pose_source,
            "dropped": dict(self.dropped),
        }


class SessionReader:
    """Read access to one finished session file. Raises UserInputError for anything wrong with it."""

    def __init__(self, path: str | Path, require_session: bool = True) -> None:
        """`require_session=False` also opens foreign MCAP files (then `info` is None)."""
        self.path = require_file(path, "session file")
        self._file = open(self.path, "rb")
        head = self._file.read(8)
        if head != MCAP_MAGIC:
            self._file.close()
            raise UserInputError(self.path, "not an MCAP file (bad magic bytes)")
        if not _ends_with_magic(self._file):
            self.close()
            raise UserInputError(self.path, f"is an unfinished recording (killed, or still being written: no MCAP "
                                 f"footer); salvage it with `rnrnav recover {self.path} --out {_salvage_name(self.path)}`")
        self._file.seek(0)
        self._reader = SeekingReader(self._file, validate_crcs=True)
        try:
            self.summary = self._reader.get_summary()
        except (McapError, EOFError, ValueError, OSError) as exc:
            self.close()
            raise UserInputError(self.path, f"MCAP is truncated or corrupt ({exc}); salvage it with "
                                 f"`rnrnav recover {self.path} --out {_salvage_name(self.path)}`") from None
        if self.summary is None or self.summary.statistics is None:
            self.close()
            raise UserInputError(self.path, "MCAP has no summary (an unfinished recording?); salvage it with "
                                 f"`rnrnav recover {self.path} --out {_salvage_name(self.path)}`")
        self.info = self._read_info(require_session)
        self._scan_cache: tuple[dict[str, np.ndarray], dict[str, list[tuple[int, Any]]]] | None = None
        self.topic_types = {ch.topic: self.summary.schemas[ch.schema_id].name
                            for ch in self.summary.channels.values() if ch.schema_id in self.summary.schemas}
        stats = self.summary.statistics.channel_message_counts
        self.topic_counts = {ch.topic: int(stats.get(cid, 0)) for cid, ch in self.summary.channels.items()}

    def metadata(self) -> dict[str, dict[str, str]]:
        """All MCAP metadata records by name."""
        try:
            return {rec.name: dict(rec.metadata) for rec in self._reader.iter_metadata()}
        except (McapError, EOFError, ValueError) as exc:
            self.close()
            raise UserInputError(self.path, f"cannot read MCAP metadata ({exc})") from None

    def _read_info(self, require_session: bool) -> SessionInfo | None:
        meta = self.metadata()
        if topics.METADATA_NAME in meta:
            try:
                return SessionInfo.from_metadata(meta[topics.METADATA_NAME], str(self.path))
            except UserInputError:
                self.close()
                raise
        if not require_session:
            return None
        self.close()
        raise UserInputError(self.path, f"not an rnrnav session (no '{topics.METADATA_NAME}' metadata record); "
                             "import a foreign bag or MCAP with `rnrnav import bag`")

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> "SessionReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- raw access -----------------------------------------------------------------------------

    def messages(self, topic_names: list[str], log_time_order: bool = True) -> Iterator[tuple[str, int, bytes]]:
        """(topic, log_time_ns, CDR bytes) of the given topics, undecoded."""
        wanted = [t for t in topic_names if t in self.topic_types]
        if not wanted:
            return
        try:
            for _, channel, message in self._reader.iter_messages(topics=wanted, log_time_order=log_time_order):
                yield channel.topic, message.log_time, message.data
        except (McapError, EOFError, ValueError) as exc:
            raise UserInputError(self.path, f"corrupt MCAP data ({exc}); try `rnrnav recover`") from None

    def _scan(self) -> tuple[dict[str, np.ndarray], dict[str, list[tuple[int, Any]]]]:
        """One pass over the file: log times of every topic, and the small topics decoded.

        Every chunk holds every topic, so reading topics one by one would decompress the whole
        file each time; this reads it once and caches the result."""
        if self._scan_cache is None:
            small = {t for t in self.topic_types
                     if t in (topics.CAMERA_INFO, topics.ODOM, topics.TF_STATIC) or topics.pose_source_of(t)}
            stamps: dict[str, list[int]] = {t: [] for t in self.topic_types}
            decoded: dict[str, list[tuple[int, Any]]] = {t: [] for t in small}
            for topic, t, data in self.messages(list(self.topic_types)):
                stamps[topic].append(t)
                if topic in small:
                    decoded[topic].append((t, codec.deserialize(data, self.topic_types[topic])))
            self._scan_cache = ({t: np.asarray(v, dtype=np.int64) for t, v in stamps.items()}, decoded)
        return self._scan_cache

    def decoded(self, topic: str) -> list[tuple[int, Any]]:
        """(log time, message) of a small topic (poses, odometry, camera_info, tf_static)."""
        if topic in (topics.COLOR, topics.DEPTH):
            raise ValueError(f"{topic} is not decoded in bulk: use frames() or messages()")
        return self._scan()[1].get(topic, [])

    def stamps(self, topic: str) -> np.ndarray:
        """Log times of a topic's messages, in time order."""
        return self._scan()[0].get(topic, np.zeros(0, dtype=np.int64))

    # --- small topics ---------------------------------------------------------------------------

    def pose_sources(self) -> list[str]:
        names = [topics.pose_source_of(t) for t in self.topic_types]
        return sorted((n for n in names if n), key=lambda n: (n != topics.GROUND_TRUTH_SOURCE, n))

    def trajectory(self, source: str) -> Trajectory:
        """Camera poses of a pose source (camera-to-world, optical frame)."""
        topic = topics.pose_topic(source)
        if topic not in self.topic_types:
            raise UserInputError(self.path, f"no pose source {source!r} (has: {', '.join(self.pose_sources()) or 'none'})")
        stamps, poses = [], []
        for t, msg in self.decoded(topic):
            stamps.append(t)
            poses.append(codec.pose_of(msg.pose))
        return Trajectory.from_lists(stamps, poses)

    def odometry(self) -> Trajectory | None:
        """Base poses in the odom frame as the robot reported them; None when the session has none."""
        if topics.ODOM not in self.topic_types:
            return None
        stamps, poses = [], []
        for t, msg in self.decoded(topics.ODOM):
            stamps.append(t)
            poses.append(codec.pose_of(msg.pose.pose))
        return Trajectory.from_lists(stamps, poses)

    def camera_infos(self) -> list[CameraSample]:
        out = []
        for t, msg in self.decoded(topics.CAMERA_INFO):
            out.append(CameraSample(t, np.asarray(msg.k, dtype=np.float64).reshape(3, 3), int(msg.width),
                                    int(msg.height), tuple(float(x) for x in msg.d)))
        return out

    def static_transform(self) -> np.ndarray | None:
        """base_link -> camera_color_optical_frame, or None when the session has no /tf_static."""
        for _, msg in self.decoded(topics.TF_STATIC):
            for tf in msg.transforms:
                if tf.child_frame_id == topics.CAMERA_FRAME:
                    return codec.transform_of(tf.transform)
        return None

    # --- frames ---------------------------------------------------------------------------------

    def resolve_pose_source(self, requested: str) -> str | None:
        sources = self.pose_sources()
        if requested == "none":
            return None
        if requested == "auto":
            return sources[0] if sources else None
        if requested not in sources:
            raise UserInputError(self.path, f"no pose source {requested!r} (has: {', '.join(sources) or 'none'})")
        return requested

    def associate(self, config: FrameConfig = FrameConfig()) -> Association:
        """Pair colour with depth (TUM semantics), attach poses and odometry, count what is dropped."""
        if topics.COLOR not in self.topic_types:
            raise UserInputError(self.path, f"session has no colour topic {topics.COLOR}")
        if topics.DEPTH not in self.topic_types:
            raise UserInputError(self.path, f"session has no depth topic {topics.DEPTH}")
        tol = int(round(config.tolerance_s * 1e9))
        c = self.stamps(topics.COLOR)
        d = self.stamps(topics.DEPTH)
        source = self.resolve_pose_source(config.pose_source)
        assoc = Association(c, d, source)
        pairs = associate(c, d, tol)
        assoc.dropped["color_without_depth"] = len(c) - len(pairs)
        assoc.dropped["depth_without_color"] = len(d) - len(pairs)
        frame_stamps = c[[i for i, _ in pairs]] if pairs else np.zeros(0, dtype=np.int64)
        keep = np.ones(len(pairs), dtype=bool)
        poses = None
        if source is not None:
            poses, valid = self.trajectory(source).sample(frame_stamps, tol)
            assoc.dropped["without_pose"] = int((~valid).sum()) if config.require_pose else 0
            if config.require_pose:
                keep &= valid
            else:
                poses = np.where(valid[:, None, None], poses, np.nan)
        odom = self.odometry()
        odom_poses = odom_valid = None
        if odom is not None:
            odom_poses, odom_valid = odom.sample(frame_stamps, tol)
        idx = np.flatnonzero(keep)[:: max(1, config.every)]
        assoc.frames = [pairs[k] for k in idx]
        assoc.poses = None if poses is None else poses[idx]
        if odom_poses is not None:
            assoc.odom_poses, assoc.odom_valid = odom_poses[idx], odom_valid[idx]
        return assoc

    def frames(self, config: FrameConfig = FrameConfig()) -> Iterator[Frame]:
        """Decoded frames in colour-time order. Poses are None where the source has none in tolerance."""
        assoc = self.associate(config)
        infos = self.camera_infos()
        if not infos:
            raise UserInputError(self.path, f"session has no camera intrinsics ({topics.CAMERA_INFO})")
        info_stamps = np.array([i.stamp_ns for i in infos], dtype=np.int64)
        for k, cdata, ddata in self.paired_messages(assoc):
            yield self._decode_frame(k, assoc, cdata, ddata, infos, info_stamps)

    def paired_messages(self, assoc: Association) -> Iterator[tuple[int, bytes, bytes]]:
        """(frame index, colour CDR, depth CDR) of the associated frames, in frame order, in one pass
        over the file; only the few messages between the two halves of a pair are held in memory."""
        # Keyed by each message's position in its topic (the scan used the same log-time order),
        # not by stamp: bags can repeat a header stamp.
        c_of = {i: k for k, (i, _) in enumerate(assoc.frames)}
        d_of = {j: k for k, (_, j) in enumerate(assoc.frames)}
        position = {topics.COLOR: 0, topics.DEPTH: 0}
        got_c: dict[int, bytes] = {}
        got_d: dict[int, bytes] = {}
        ready: list[int] = []
        next_k = 0
        for topic, _, data in self.messages([topics.COLOR, topics.DEPTH]):
            is_color = topic == topics.COLOR
            k = (c_of if is_color else d_of).get(position[topic])
            position[topic] += 1
            if k is None:
                continue
            (got_c if is_color else got_d)[k] = data
            if k in got_c and k in got_d:
                heapq.heappush(ready, k)
            while ready and ready[0] == next_k:
                k = heapq.heappop(ready)
                yield k, got_c.pop(k), got_d.pop(k)
                next_k += 1
        if next_k != len(assoc.frames):
            raise UserInputError(self.path, f"only {next_k} of {len(assoc.frames)} frames could be read back")

    def _decode_frame(self, k: int, assoc: Association, cdata: bytes, ddata: bytes,
                      infos: list[CameraSample], info_stamps: np.ndarray) -> Frame:
        i, j = assoc.frames[k]
        cmsg = codec.deserialize(cdata, topics.TYPES[topics.COLOR])
        rgb = codec.decode_color(cmsg.data)
        if rgb is None:
            raise UserInputError(self.path, f"colour message at {assoc.color_stamps_ns[i]} ns is not a decodable "
                                 f"image (format {cmsg.format!r})")
        dmsg = codec.deserialize(ddata, topics.TYPES[topics.DEPTH])
        depth_m = depth_to_metres(dmsg, self.path)
        n = max(0, int(np.searchsorted(info_stamps, assoc.color_stamps_ns[i], side="right")) - 1)
        pose = None
        if assoc.poses is not None and np.all(np.isfinite(assoc.poses[k])):
            pose = assoc.poses[k]
        odom = None
        if assoc.odom_poses is not None and assoc.odom_valid[k]:
            odom = assoc.odom_poses[k]
        return Frame(k, int(assoc.color_stamps_ns[i]), int(assoc.depth_stamps_ns[j]), rgb, depth_m,
                     infos[n].K, pose, odom)


def _ends_with_magic(f: Any) -> bool:
    """A finished MCAP ends with the magic bytes after its footer; a killed or live recording does not."""
    f.seek(0, 2)
    if f.tell() < 2 * len(MCAP_MAGIC):
        return False
    f.seek(-len(MCAP_MAGIC), 2)
    return f.read(len(MCAP_MAGIC)) == MCAP_MAGIC


def _salvage_name(path: Path) -> str:
    """Where `rnrnav recover` should write: NAME.mcap for NAME.mcap.partial, else NAME_recovered.mcap."""
    if path.name.endswith(".partial"):
        return str(path.with_name(path.name[: -len(".partial")]))
    return str(path.with_name(path.stem + "_recovered.mcap"))


def depth_to_metres(msg: Any, path: Path) -> np.ndarray:
    """sensor_msgs/Image (16UC1 mm or 32FC1 m) -> (H, W) float32 metres, 0 where invalid."""
    h, w = int(msg.height), int(msg.width)
    raw = np.asarray(msg.data, dtype=np.uint8)
    if msg.encoding in ("16UC1", "mono16"):
        dtype = ">u2" if msg.is_bigendian else "<u2"
        depth = raw.view(dtype).reshape(h, int(msg.step) // 2)[:, :w].astype(np.float32) * 1e-3
    elif msg.encoding == "32FC1":
        dtype = ">f4" if msg.is_bigendian else "<f4"
        depth = raw.view(dtype).reshape(h, int(msg.step) // 4)[:, :w].astype(np.float32)
        depth[~np.isfinite(depth)] = 0.0
    else:
        raise UserInputError(path, f"unknown depth encoding {msg.encoding!r} (expected 16UC1 or 32FC1)")
    return depth
