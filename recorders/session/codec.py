"""ROS 2 CDR encoding and decoding of the session's messages, through the rosbags typestore.

The schema text written into the MCAP file comes from the same typestore, so every ROS 2 tool
(rerun, Foxglove, ros2 bag, evo) decodes the file with the definitions it expects.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import cv2
import numpy as np
from rosbags.typesys import Stores, get_typestore

from recorders import geometry
from recorders.session import topics

# OpenCV prints its own "[ERROR] can't read header" lines below Python for undecodable files; we
# report those ourselves in one line, so its logging is silenced.
cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)

TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
_T = TYPESTORE.types


@lru_cache(maxsize=None)
def schema_text(typename: str) -> str:
    """The ros2msg schema text (with its dependencies) for a message type."""
    text, _ = TYPESTORE.generate_msgdef(typename, ros_version=2)
    return text


def serialize(msg: Any, typename: str) -> bytes:
    return bytes(TYPESTORE.serialize_cdr(msg, typename))


def deserialize(data: bytes | memoryview, typename: str) -> Any:
    return TYPESTORE.deserialize_cdr(data, typename)


def _header(stamp_ns: int, frame_id: str) -> Any:
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return _T["std_msgs/msg/Header"](stamp=_T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame_id)


def stamp_ns_of(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _pose_msg(T: np.ndarray) -> Any:
    t, q = geometry.split_pose(T)
    return _T["geometry_msgs/msg/Pose"](
        position=_T["geometry_msgs/msg/Point"](x=float(t[0]), y=float(t[1]), z=float(t[2])),
        orientation=_T["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )


def pose_of(pose_msg: Any) -> np.ndarray:
    """geometry_msgs Pose -> (4, 4)."""
    p, o = pose_msg.position, pose_msg.orientation
    return geometry.pose_matrix(np.array([p.x, p.y, p.z]), np.array([o.x, o.y, o.z, o.w]))


def transform_of(tf_msg: Any) -> np.ndarray:
    """geometry_msgs Transform -> (4, 4)."""
    t, r = tf_msg.translation, tf_msg.rotation
    return geometry.pose_matrix(np.array([t.x, t.y, t.z]), np.array([r.x, r.y, r.z, r.w]))


def _vec3(v: np.ndarray) -> Any:
    return _T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


# --- encoders -----------------------------------------------------------------------------------

def encode_compressed_image(stamp_ns: int, data: bytes, fmt: str) -> bytes:
    msg = _T["sensor_msgs/msg/CompressedImage"](
        header=_header(stamp_ns, topics.CAMERA_FRAME), format=fmt, data=np.frombuffer(data, dtype=np.uint8)
    )
    return serialize(msg, "sensor_msgs/msg/CompressedImage")


def encode_depth_image(stamp_ns: int, depth_mm: np.ndarray) -> bytes:
    depth_mm = np.ascontiguousarray(depth_mm, dtype="<u2")
    h, w = depth_mm.shape
    msg = _T["sensor_msgs/msg/Image"](
        header=_header(stamp_ns, topics.CAMERA_FRAME), height=h, width=w, encoding="16UC1",
        is_bigendian=0, step=2 * w, data=depth_mm.view(np.uint8).reshape(-1),
    )
    return serialize(msg, "sensor_msgs/msg/Image")


def encode_camera_info(stamp_ns: int, K: np.ndarray, width: int, height: int, distortion: tuple[float, ...]) -> bytes:
    K = np.asarray(K, dtype=np.float64)
    P = np.zeros((3, 4))
    P[:, :3] = K
    msg = _T["sensor_msgs/msg/CameraInfo"](
        header=_header(stamp_ns, topics.CAMERA_FRAME), height=int(height), width=int(width),
        distortion_model="plumb_bob", d=np.asarray(distortion, dtype=np.float64), k=K.reshape(-1),
        r=np.eye(3).reshape(-1), p=P.reshape(-1), binning_x=0, binning_y=0,
        roi=_T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
    )
    return serialize(msg, "sensor_msgs/msg/CameraInfo")


def encode_odometry(stamp_ns: int, T_odom_base: np.ndarray, linear: np.ndarray, angular: np.ndarray) -> bytes:
    msg = _T["nav_msgs/msg/Odometry"](
        header=_header(stamp_ns, topics.ODOM_FRAME), child_frame_id=topics.BASE_FRAME,
        pose=_T["geometry_msgs/msg/PoseWithCovariance"](pose=_pose_msg(T_odom_base), covariance=np.zeros(36)),
        twist=_T["geometry_msgs/msg/TwistWithCovariance"](
            twist=_T["geometry_msgs/msg/Twist"](linear=_vec3(linear), angular=_vec3(angular)), covariance=np.zeros(36)
        ),
    )
    return serialize(msg, "nav_msgs/msg/Odometry")


def encode_pose_stamped(stamp_ns: int, T_world_camera: np.ndarray) -> bytes:
    msg = _T["geometry_msgs/msg/PoseStamped"](header=_header(stamp_ns, topics.WORLD_FRAME), pose=_pose_msg(T_world_camera))
    return serialize(msg, "geometry_msgs/msg/PoseStamped")


def encode_static_tf(stamp_ns: int, T_base_camera: np.ndarray) -> bytes:
    t, q = geometry.split_pose(T_base_camera)
    tf = _T["geometry_msgs/msg/TransformStamped"](
        header=_header(stamp_ns, topics.BASE_FRAME), child_frame_id=topics.CAMERA_FRAME,
        transform=_T["geometry_msgs/msg/Transform"](
            translation=_vec3(t),
            rotation=_T["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        ),
    )
    return serialize(_T["tf2_msgs/msg/TFMessage"](transforms=[tf]), "tf2_msgs/msg/TFMessage")


# --- image payloads -----------------------------------------------------------------------------

def encode_color(rgb: np.ndarray, fmt: str, jpeg_quality: int = 95) -> bytes:
    """(H, W, 3) uint8 RGB -> JPEG or PNG bytes."""
    bgr = cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2BGR)
    params = [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality] if fmt == "jpeg" else [cv2.IMWRITE_PNG_COMPRESSION, 1]
    ok, buf = cv2.imencode(".jpg" if fmt == "jpeg" else ".png", bgr, params)
    if not ok:
        raise ValueError(f"could not encode colour image as {fmt}")
    return buf.tobytes()


def decode_color(data: bytes | np.ndarray) -> np.ndarray | None:
    """JPEG/PNG bytes -> (H, W, 3) uint8 RGB, or None if the bytes are not an image."""
    buf = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data
    if buf.size == 0:
        return None
    bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    if bgr is None:
        return None
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
