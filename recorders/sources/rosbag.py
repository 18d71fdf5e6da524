"""ROS 1 .bag files, ROS 2 bag folders and .mcap files as session samples, topics found by type.

A bag is someone else's recording, so anything wrong with it (missing, corrupt, an unknown
encoding, an absent topic) is a UserInputError naming the bag: one line, exit 2.
Pose topics are taken as they are: `ground_truth_topic` must hold *camera* poses in the world
(camera-to-world, optical frame), as sessions define them; other PoseStamped /
PoseWithCovarianceStamped topics (e.g. /amcl_pose, a base pose in `map`) become named pose
sources without any frame change.
"""

from __future__ import annotations

import os
import re
import struct
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import cv2
import numpy as np
from rosbags.highlevel import AnyReader

from recorders import geometry
from recorders.errors import UserInputError
from recorders.messages import (CameraSample, ColorSample, DepthSample, OdometrySample, PoseSample, Sample,
                                StaticTransformSample)
from recorders.session import codec, topics
from recorders.session.info import SessionInfo

IMAGE, COMPRESSED = "sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"
CAMERA_INFO, ODOMETRY, TF = "sensor_msgs/msg/CameraInfo", "nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage"
POSE_TYPES = ("geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/PoseWithCovarianceStamped")
COLOR_ENCODINGS = {"rgb8": (3, -1), "bgr8": (3, cv2.COLOR_BGR2RGB), "rgba8": (4, cv2.COLOR_RGBA2RGB),
                   "bgra8": (4, cv2.COLOR_BGRA2RGB), "mono8": (1, cv2.COLOR_GRAY2RGB)}
DEPTH_ENCODINGS = ("16UC1", "mono16", "32FC1")
ROLES = ("color", "depth", "info", "odom", "gt")
# Anything rosbags or its decompressors (zstd, lz4, bz2) raise while parsing means the bag is
# damaged or not a bag; only those calls are wrapped, so our own bugs still surface.
_BAG_ERRORS = (Exception,)
_MAGIC = {b"\xff\xd8\xff": "jpeg", b"\x89PNG": "png"}


def _stamp(msg: Any, log_ns: int) -> int:
    """Header stamp (sensor time); the bag's log time for messages that left it zero."""
    t = codec.stamp_ns_of(msg.header)
    return t if t > 0 else int(log_ns)


def _pixels(msg: Any, dtype: Any, channels: int) -> np.ndarray:
    """sensor_msgs/Image payload -> (H, W[, C]) array, honouring step and endianness."""
    h, w = int(msg.height), int(msg.width)
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    row = w * channels * dt.itemsize
    step = int(msg.step) or row
    raw = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    if h == 0 or w == 0 or step < row or raw.size < h * step:
        raise ValueError(f"{w}x{h} image ({msg.encoding}) with step {step} has only {raw.size} bytes")
    img = np.ascontiguousarray(raw[: h * step].reshape(h, step)[:, :row]).view(dt)
    return img.reshape((h, w, channels) if channels > 1 else (h, w))


def decode_color(msg: Any, msgtype: str, stamp_ns: int = 0) -> ColorSample:
    """Image (colour encodings) or CompressedImage (JPEG/PNG) -> ColorSample; compressed bytes
    are kept for pass-through after one decode that proves they are an image."""
    if msgtype == IMAGE:
        if msg.encoding not in COLOR_ENCODINGS:
            raise ValueError(f"unknown colour encoding {msg.encoding!r} (expected {', '.join(COLOR_ENCODINGS)})")
        channels, conversion = COLOR_ENCODINGS[msg.encoding]
        img = _pixels(msg, np.uint8, channels)
        return ColorSample(stamp_ns, rgb=np.ascontiguousarray(img if conversion < 0 else cv2.cvtColor(img, conversion)))
    data = np.asarray(msg.data, dtype=np.uint8).tobytes()
    rgb = codec.decode_color(data) if data else None  # (cv2 raises on an empty buffer)
    if rgb is None:
        raise ValueError(f"compressed colour image (format {msg.format!r}) is not a decodable JPEG/PNG")
    fmt = next((f for magic, f in _MAGIC.items() if data.startswith(magic)), None)
    return ColorSample(stamp_ns, rgb=rgb, encoded=data if fmt else None, encoded_format=fmt)


def metres_to_mm(depth_m: np.ndarray) -> np.ndarray:
    """Float metres -> uint16 millimetres; NaN, inf, <= 0 and beyond 65.535 m become 0 (no reading)."""
    with np.errstate(invalid="ignore", over="ignore"):
        mm = np.rint(np.asarray(depth_m, dtype=np.float64) * 1000.0)
        ok = np.isfinite(mm) & (mm > 0) & (mm <= 65535)
    return np.where(ok, mm, 0).astype(np.uint16)


def decode_depth(msg: Any, msgtype: str) -> np.ndarray:
    """Image 16UC1/mono16 (mm) or 32FC1 (m), or CompressedImage compressedDepth -> uint16 mm."""
    if msgtype == IMAGE:
        if msg.encoding in ("16UC1", "mono16"):
            return _pixels(msg, np.uint16, 1).astype(np.uint16)
        if msg.encoding == "32FC1":
            return metres_to_mm(_pixels(msg, np.float32, 1))
        raise ValueError(f"unknown depth encoding {msg.encoding!r} (expected {', '.join(DEPTH_ENCODINGS)} "
                         "or a compressedDepth CompressedImage)")
    fmt = str(msg.format)
    encoding = fmt.split(";")[0].strip()
    data = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    qa = qb = 0.0
    if "compresseddepth" in fmt.lower():  # image_transport compressed_depth: ConfigHeader, then PNG
        if "rvl" in fmt.lower() or data.size <= 12:
            raise ValueError(f"unsupported or empty depth encoding {fmt!r} (expected compressedDepth PNG)")
        _, qa, qb = struct.unpack("<iff", data[:12].tobytes())  # int32 format, float32 depthParam[2]
        data = data[12:]
    png = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if png is None or png.dtype != np.uint16 or png.ndim != 2:
        raise ValueError(f"depth encoding {fmt!r}: the payload is not a 16-bit single-channel PNG")
    if encoding == "32FC1":  # inverse-depth quantisation, 0 = no reading
        with np.errstate(divide="ignore", invalid="ignore"):
            return metres_to_mm(np.where(png > 0, qa / (png.astype(np.float64) - qb), 0.0))
    if encoding in ("16UC1", "mono16") or ";" not in fmt:
        return png
    raise ValueError(f"unknown depth encoding {fmt!r} (expected 16UC1 or 32FC1 compressedDepth)")


def _pose(msg: Any) -> np.ndarray:
    """PoseStamped, PoseWithCovarianceStamped or Odometry -> (4, 4)."""
    return codec.pose_of(getattr(msg.pose, "pose", msg.pose))


def _chain(edges: dict[tuple[str, str], np.ndarray], start: str, goal: str) -> np.ndarray | None:
    """T_start_goal through the TF tree (edges parent->child, walked either way), None if unconnected."""
    graph: dict[str, list[tuple[str, np.ndarray]]] = {}
    for (parent, child), T in edges.items():
        graph.setdefault(parent, []).append((child, T))
        graph.setdefault(child, []).append((parent, geometry.invert(T)))
    reached, todo = {start: np.eye(4)}, deque([start])
    while todo:
        f = todo.popleft()
        if f == goal:
            return reached[f]
        for nxt, T in graph.get(f, ()):
            if nxt not in reached:
                reached[nxt] = reached[f] @ T
                todo.append(nxt)
    return None


def _source_name(topic: str) -> str:
    """A pose topic as a session pose-source name: [A-Za-z0-9_-] only, never 'ground_truth'."""
    name = re.sub(r"[^A-Za-z0-9_-]", "_", topic.strip("/")) or "pose"
    return name + "_topic" if name == topics.GROUND_TRUTH_SOURCE else name


@dataclass(frozen=True)
class BagSource:
    """Samples of one ROS bag/MCAP in log-time order; topics auto-detected unless given."""

    path: Path
    color_topic: str | None = None
    depth_topic: str | None = None
    camera_info_topic: str | None = None
    odom_topic: str | None = None
    ground_truth_topic: str | None = None
    odometry_only: bool = False
    _plan: dict[str, Any] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not Path(self.path).exists():
            raise UserInputError(self.path, "no such bag file or folder")
        with self._open() as reader:
            object.__setattr__(self, "_plan", self._make_plan(reader))

    @contextmanager
    def _open(self) -> Iterator[AnyReader]:
        try:
            reader = AnyReader([Path(self.path)], default_typestore=codec.TYPESTORE)
            reader.open()
        except _BAG_ERRORS as exc:
            raise UserInputError(self.path, f"not a readable ROS bag or MCAP ({exc})") from None
        try:
            yield reader
        finally:
            reader.close()

    def _read(self, reader: AnyReader, names: set[str]) -> Iterator[tuple[str, str, int, Any]]:
        """(topic, type, log time, message) of the named topics, read errors made one-line."""
        conns = [c for c in reader.connections if c.topic in names]
        if not conns:
            return
        try:
            for conn, log_ns, raw in reader.messages(connections=conns):
                yield conn.topic, conn.msgtype, log_ns, reader.deserialize(raw, conn.msgtype)
        except _BAG_ERRORS as exc:
            raise UserInputError(self.path, f"corrupt or truncated bag ({type(exc).__name__}: {exc})") from None

    def _first(self, reader: AnyReader, topic: str) -> Any:
        return next((m for *_, m in self._read(reader, {topic})), None)  # None: no messages

    def _fail(self, problem: str, types: dict[str, str]) -> UserInputError:
        listing = ", ".join(f"{t} [{ty.replace('/msg/', '/')}]" for t, ty in sorted(types.items())) or "none"
        return UserInputError(self.path, f"{problem} (topics: {listing})")

    def _make_plan(self, reader: AnyReader) -> dict[str, Any]:
        """Which topic plays which role, checked, with each role's first message."""
        types = {name: info.msgtype or "?" for name, info in reader.topics.items()}
        given = dict(zip(ROLES, (self.color_topic, self.depth_topic, self.camera_info_topic, self.odom_topic,
                                 self.ground_truth_topic)))
        want = {"color": (IMAGE, COMPRESSED), "depth": (IMAGE, COMPRESSED), "info": (CAMERA_INFO,),
                "odom": (ODOMETRY,), "gt": POSE_TYPES + (ODOMETRY,)}
        for role, topic in given.items():
            if topic is not None and topic not in types:
                raise self._fail(f"no topic {topic!r} in the bag", types)
            if topic is not None and types[topic] not in want[role]:
                raise self._fail(f"topic {topic} is a {types[topic]}, expected {' or '.join(want[role])}", types)
        plan: dict[str, Any] = {"types": types, "first": {}, **given}
        if plan["odom"] is None:
            odoms = [t for t, ty in types.items() if ty == ODOMETRY]
            plan["odom"] = min(odoms, key=lambda t: (t != "/odom", t), default=None)
        plan["poses"] = sorted(t for t, ty in types.items() if ty in POSE_TYPES and t != plan["gt"])
        if self.odometry_only:
            plan["color"] = plan["depth"] = plan["info"] = None
            if plan["odom"] is None:
                raise self._fail("no odometry topic (nav_msgs/Odometry) for an --odometry-only import", types)
        else:
            self._find_camera(reader, plan)
        for role in ("color", "depth", "info", "odom"):
            first = plan["first"][role] = None if plan[role] is None else self._first(reader, plan[role])
            if first is None and plan[role] is not None and role != "odom":
                raise UserInputError(self.path, f"{role} topic {plan[role]} has no messages")
            try:  # decode one image up front: a bad encoding fails before any file is written
                if role in ("color", "depth") and first is not None:
                    (decode_color if role == "color" else decode_depth)(first, types[plan[role]])
            except ValueError as exc:
                raise UserInputError(self.path, f"{role} topic {plan[role]}: {exc}") from None
        return plan

    def _find_camera(self, reader: AnyReader, plan: dict[str, Any]) -> None:
        """Colour, depth and camera_info topics by message type and the first message's encoding."""
        types = plan["types"]
        color, depth, named_depth = [], [], []
        for t, ty in types.items():
            if t in (plan["color"], plan["depth"]) or ty not in (IMAGE, COMPRESSED):
                continue
            if (msg := self._first(reader, t)) is None:
                continue
            kind = msg.encoding if ty == IMAGE else str(msg.format)
            packed_depth = ty == COMPRESSED and "compresseddepth" in kind.lower()
            if (kind in COLOR_ENCODINGS) if ty == IMAGE else (not packed_depth and "depth" not in t):
                color.append(t)
            elif (ty == IMAGE and kind in DEPTH_ENCODINGS) or packed_depth:
                depth.append(t)
            elif "depth" in t:
                named_depth.append(t)  # an unknown encoding: chosen only so that the error names it
        if plan["depth"] is None:  # prefer 'depth' names, registered to colour, uncompressed
            plan["depth"] = min(depth or named_depth, default=None, key=lambda t: (
                "depth" not in t, not re.search("align|regist", t), types[t] == COMPRESSED, t))
        if plan["color"] is None:  # prefer 'color'/'rgb' names, not 'depth', uncompressed
            plan["color"] = min(color, default=None, key=lambda t: (
                not re.search("colou?r|rgb", t), "depth" in t, types[t] == COMPRESSED, t))
        missing = [r for r in ("depth", "color") if plan[r] is None]
        if missing:
            what = {"depth": "depth topic (Image 16UC1/mono16/32FC1 or CompressedImage compressedDepth)",
                    "color": "colour topic (Image rgb8/bgr8/rgba8/bgra8/mono8 or CompressedImage)"}
            raise self._fail(f"no {' and no '.join(what[r] for r in missing)}; name it with --depth-topic/"
                             "--color-topic, or import odometry alone with --odometry-only", types)
        if plan["info"] is None:  # the one sharing most of the colour topic's namespace
            ns = plan["color"].strip("/").split("/")
            infos = [t for t, ty in types.items() if ty == CAMERA_INFO]
            plan["info"] = min(infos, default=None,
                               key=lambda t: (-len(os.path.commonprefix([ns, t.strip("/").split("/")])), t))
        if plan["info"] is None:
            raise self._fail("no camera_info topic (sensor_msgs/CameraInfo); the colour intrinsics are needed", types)

    def _static_transform(self, reader: AnyReader) -> np.ndarray:
        """base_link -> colour frame through static TF (/tf_static, else /tf edges that never change)."""
        plan = self._plan
        goal = plan["first"]["color"].header.frame_id.lstrip("/")  # ROS 1 frame ids may start with '/'
        odom = plan["first"]["odom"]
        starts = ([odom.child_frame_id.lstrip("/")] if odom is not None and odom.child_frame_id else []) + ["base_link"]
        for topic in ("/tf_static", "/tf"):
            if plan["types"].get(topic) != TF or not goal:
                continue
            edges: dict[tuple[str, str], np.ndarray] = {}
            varying: set[tuple[str, str]] = set()
            for *_, msg in self._read(reader, {topic}):
                for tf in msg.transforms:
                    key = (tf.header.frame_id.lstrip("/"), tf.child_frame_id.lstrip("/"))
                    T = codec.transform_of(tf.transform)
                    if topic == "/tf" and key in edges and not np.allclose(edges[key], T, atol=1e-6):
                        varying.add(key)
                    edges[key] = T  # /tf_static: the latest wins, as in tf2
            edges = {k: v for k, v in edges.items() if k not in varying}
            for start in starts:
                T = _chain(edges, start, goal)
                if T is not None and geometry.is_finite_pose(T):
                    return T
        return np.eye(4)

    def static_transform(self) -> np.ndarray:
        """base_link -> colour frame from the bag's TF (identity when it has none), e.g. for `merge --mount-from`."""
        with self._open() as reader:
            return self._static_transform(reader)

    def info(self) -> SessionInfo:
        plan = self._plan
        robot = "jackal" if any(t.startswith("/jackal") for t in plan["types"]) else "unknown"
        used = ", ".join(f"{r}={plan[r]}" for r in ROLES if plan[r])
        return SessionInfo(source_kind="bag", robot=robot, camera_model="pinhole", source=str(self.path),
                           description=f"ROS bag import: {used}; poses: {', '.join(plan['poses']) or 'none'}")

    def samples(self) -> Iterator[Sample | tuple[Sample, ...]]:
        plan = self._plan
        roles = {plan[r]: r for r in ROLES if plan[r]}
        roles.update({t: "pose" for t in plan["poses"]})
        with self._open() as reader:
            if plan["color"] is not None:
                yield StaticTransformSample(_stamp(plan["first"]["color"], 0), self._static_transform(reader))
            info, size = plan["first"]["info"], None
            for topic, msgtype, log_ns, msg in self._read(reader, set(roles)):
                role, stamp = roles[topic], _stamp(msg, log_ns)
                if role == "info":
                    info = msg
                    continue
                if role in ("odom", "gt", "pose"):
                    T = _pose(msg)
                    if not geometry.is_finite_pose(T):
                        continue  # an uninitialised pose (zero quaternion) carries no information
                    if role != "odom":
                        yield PoseSample(stamp, topics.GROUND_TRUTH_SOURCE if role == "gt" else _source_name(topic), T)
                        continue
                    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
                    yield OdometrySample(stamp, T, np.array([lin.x, lin.y, lin.z]), np.array([ang.x, ang.y, ang.z]))
                    continue
                try:
                    image = decode_color(msg, msgtype, stamp) if role == "color" else decode_depth(msg, msgtype)
                except ValueError as exc:
                    raise UserInputError(self.path, f"{role} topic {topic} at {stamp} ns: {exc}") from None
                hw = (image.rgb if role == "color" else image).shape[:2]
                size = size or hw
                if hw != size:
                    raise UserInputError(self.path, f"{role} image on {topic} is {hw[1]}x{hw[0]} but the first "
                                         f"image was {size[1]}x{size[0]}; depth must be registered to colour")
                yield (self._camera(info, stamp, hw), image) if role == "color" else DepthSample(stamp, image)

    def _camera(self, msg: Any, stamp: int, hw: tuple[int, int]) -> CameraSample:
        """CameraInfo (ROS 2 `k`/`d`, ROS 1 `K`/`D`) -> CameraSample for an image of size `hw`."""
        K = np.asarray(msg.k if hasattr(msg, "k") else msg.K, dtype=np.float64).reshape(3, 3)
        dist = tuple(float(x) for x in (msg.d if hasattr(msg, "d") else msg.D))
        name = self._plan["info"]
        if (msg.width, msg.height) not in ((0, 0), (hw[1], hw[0])):
            raise UserInputError(self.path, f"camera_info {name} is for {msg.width}x{msg.height} images but the "
                                 f"colour images are {hw[1]}x{hw[0]}")
        if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise UserInputError(self.path, f"camera_info {name} has no valid intrinsics (K={K.ravel().tolist()})")
        return CameraSample(stamp, K, hw[1], hw[0], dist or (0.0,) * 5)
