"""`rnrnav import bag`: tiny ROS 1 / ROS 2 bags written here with rosbags, plus the two shared real bags."""

from __future__ import annotations

import struct
from pathlib import Path

import cv2
import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin, Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from recorders import geometry
from recorders.importing import ImportConfig, import_dataset
from recorders.session import codec, topics
from recorders.session.reader import SessionReader
from tests.conftest import shared

W, H, N = 64, 48, 6
T0 = 1_700_000_000_000_000_000
K = np.array([[50.0, 0, 31.5], [0, 51.0, 23.5], [0, 0, 1]])
K_DEPTH = np.array([[40.0, 0, 30.0], [0, 40.0, 22.0], [0, 0, 1]])
T_BASE_LINK = geometry.pose_matrix(np.array([0.2, 0.0, 0.5]), np.array([0.0, 0.1305262, 0.0, 0.9914449]))
T_LINK_OPTICAL = geometry.pose_matrix(np.zeros(3), np.array([-0.5, 0.5, -0.5, 0.5]))

ROS1 = get_typestore(Stores.ROS1_NOETIC)
ROS1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
ROS2 = codec.TYPESTORE


def color_image(i: int) -> np.ndarray:
    """Smooth RGB gradients (JPEG-friendly) that change from frame to frame."""
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[..., 0] = np.linspace(0, 255, W, dtype=np.uint8)[None, :]
    rgb[..., 1] = 40 * i
    rgb[..., 2] = np.linspace(255, 0, H, dtype=np.uint8)[:, None]
    return rgb


def depth_image(i: int) -> np.ndarray:
    mm = (1500 + 10 * np.arange(W)[None, :] + 100 * i + np.zeros((H, 1))).astype(np.uint16)
    mm[0, :5] = 0
    return mm


class Bag:
    """Builds ROS 1 or ROS 2 messages with the right typestore and writes them sorted by time."""

    def __init__(self, ros1: bool) -> None:
        self.ros1, self.ts = ros1, ROS1 if ros1 else ROS2
        self.T = self.ts.types
        self.msgs: list[tuple[int, str, str, object]] = []

    def header(self, t: int, frame: str) -> object:
        stamp = self.T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
        extra = {"seq": 0} if self.ros1 else {}
        return self.T["std_msgs/msg/Header"](**extra, stamp=stamp, frame_id=frame)

    def add(self, topic: str, typename: str, t: int, **fields: object) -> None:
        self.msgs.append((t, topic, typename, self.T[typename](**fields)))

    def image(self, topic: str, t: int, arr: np.ndarray, encoding: str) -> None:
        data = np.ascontiguousarray(arr).view(np.uint8).reshape(-1)
        self.add(topic, "sensor_msgs/msg/Image", t, header=self.header(t, "camera_color_optical_frame"),
                 height=arr.shape[0], width=arr.shape[1], encoding=encoding, is_bigendian=0,
                 step=data.size // arr.shape[0], data=data)

    def compressed(self, topic: str, t: int, data: bytes, fmt: str) -> None:
        self.add(topic, "sensor_msgs/msg/CompressedImage", t, header=self.header(t, "camera_color_optical_frame"),
                 format=fmt, data=np.frombuffer(data, np.uint8))

    def camera_info(self, topic: str, t: int, k: np.ndarray) -> None:
        names = ("D", "K", "R", "P") if self.ros1 else ("d", "k", "r", "p")
        P = np.hstack([k, np.zeros((3, 1))])
        values = (np.zeros(5), k.reshape(-1), np.eye(3).reshape(-1), P.reshape(-1))
        roi = self.T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        self.add(topic, "sensor_msgs/msg/CameraInfo", t, header=self.header(t, "camera_color_optical_frame"), height=H,
                 width=W, distortion_model="plumb_bob", binning_x=0, binning_y=0, roi=roi, **dict(zip(names, values)))

    def _pose(self, T: np.ndarray) -> object:
        t, q = geometry.split_pose(T)
        return self.T["geometry_msgs/msg/Pose"](
            position=self.T["geometry_msgs/msg/Point"](x=t[0], y=t[1], z=t[2]),
            orientation=self.T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]))

    def odom(self, topic: str, t: int, x: float) -> None:
        v = self.T["geometry_msgs/msg/Vector3"]
        cov = np.zeros(36)
        self.add(topic, "nav_msgs/msg/Odometry", t, header=self.header(t, "odom"), child_frame_id="base_link",
                 pose=self.T["geometry_msgs/msg/PoseWithCovariance"](pose=self._pose(geometry.pose_matrix(
                     np.array([x, 0, 0]), np.array([0, 0, 0, 1.0]))), covariance=cov),
                 twist=self.T["geometry_msgs/msg/TwistWithCovariance"](twist=self.T["geometry_msgs/msg/Twist"](
                     linear=v(x=0.5, y=0, z=0), angular=v(x=0, y=0, z=0.1)), covariance=cov))

    def pose(self, topic: str, t: int, T: np.ndarray) -> None:
        self.add(topic, "geometry_msgs/msg/PoseStamped", t, header=self.header(t, "world"), pose=self._pose(T))

    def tf(self, t: int, edges: list[tuple[str, str, np.ndarray]], topic: str = "/tf_static") -> None:
        tfs = []
        for parent, child, T in edges:
            tr, q = geometry.split_pose(T)
            tfs.append(self.T["geometry_msgs/msg/TransformStamped"](
                header=self.header(t, parent), child_frame_id=child,
                transform=self.T["geometry_msgs/msg/Transform"](
                    translation=self.T["geometry_msgs/msg/Vector3"](x=tr[0], y=tr[1], z=tr[2]),
                    rotation=self.T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]))))
        self.add(topic, "tf2_msgs/msg/TFMessage", t, transforms=tfs)

    def write(self, path: Path, storage: StoragePlugin = StoragePlugin.MCAP) -> Path:
        conns: dict[str, object] = {}
        writer = Writer1(path) if self.ros1 else Writer2(path, version=9, storage_plugin=storage)
        with writer:
            for t, topic, typename, msg in sorted(self.msgs, key=lambda m: m[0]):
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, typename, typestore=self.ts)
                data = self.ts.serialize_ros1(msg, typename) if self.ros1 else self.ts.serialize_cdr(msg, typename)
                writer.write(conns[topic], t, data)
        return path


def stamp(i: int, hz: float = 30.0) -> int:
    return T0 + int(round(i * 1e9 / hz))


def raw_bag(path: Path, ros1: bool = True, depth_encoding: str = "16UC1", depth=None, tf_topic="/tf_static") -> Path:
    """bgr8 colour + raw depth + CameraInfo (colour and depth) + 50 Hz odometry + a two-link static TF
    (once on /tf_static, or repeated on /tf beside the moving odom->base_link), with an infrared mono8
    stream as a distractor for colour detection."""
    bag = Bag(ros1)
    mount = [("base_link", "camera_link", T_BASE_LINK), ("camera_link", "camera_color_optical_frame", T_LINK_OPTICAL)]
    if tf_topic == "/tf_static":
        bag.tf(T0, mount)
    for i in range(N):
        t = stamp(i)
        if tf_topic == "/tf":
            bag.tf(t, [("odom", "base_link", geometry.pose_matrix(np.array([0.1 * i, 0, 0]), np.array([0, 0, 0, 1.0])))]
                   + mount, "/tf")
        bag.image("/camera/color/image_raw", t, color_image(i)[..., ::-1], "bgr8")
        bag.image("/camera/infra1/image_rect_raw", t, color_image(i)[..., 0], "mono8")
        d = depth_image(i) if depth is None else depth(i)
        bag.image("/camera/aligned_depth_to_color/image_raw", t + 1000, d, depth_encoding)
        bag.camera_info("/camera/color/camera_info", t, K)
        bag.camera_info("/camera/depth/camera_info", t, K_DEPTH)
    for j in range(10):
        bag.odom("/odom", stamp(j, 50.0), 0.01 * j)
    return bag.write(path) if ros1 else bag.write(path, StoragePlugin.SQLITE3)


def compressed_bag(path: Path) -> tuple[Path, list[bytes]]:
    """ROS 2 MCAP: JPEG CompressedImage colour + compressedDepth 16UC1, a mocap ground truth and an AMCL-like pose."""
    bag, jpegs = Bag(False), []
    for i in range(N):
        t = stamp(i)
        jpegs.append(codec.encode_color(color_image(i), "jpeg", 90))
        bag.compressed("/camera/color/image_raw/compressed", t, jpegs[-1], "rgb8; jpeg compressed bgr8")
        png = cv2.imencode(".png", depth_image(i))[1].tobytes()
        bag.compressed("/camera/depth/image_raw/compressedDepth", t, struct.pack("<iff", 0, 0, 0) + png,
                       "16UC1; compressedDepth png")
        bag.camera_info("/camera/color/camera_info", t, K)
        bag.pose("/mocap/pose", t, geometry.pose_matrix(np.array([0.1 * i, 0, 0]), np.array([0, 0, 0, 1.0])))
        bag.pose("/robot/amcl_pose", t, np.eye(4))
    return bag.write(path), jpegs


def run_import(bag: Path, out: Path, **bag_options) -> SessionReader:
    import_dataset(ImportConfig(kind="bag", path=bag, out=out, color_format=bag_options.pop("color_format", "jpeg"),
                                bag_options=bag_options))
    return SessionReader(out)


def image_msgs(reader: SessionReader, topic: str) -> list:
    """Every message of an image topic (SessionReader.decoded() serves only the small topics)."""
    return [codec.deserialize(data, topics.TYPES[topic]) for _, _, data in reader.messages([topic])]


def depth_mm_of(reader: SessionReader) -> list[np.ndarray]:
    msgs = image_msgs(reader, topics.DEPTH)
    return [np.asarray(m.data, np.uint8).view("<u2").reshape(m.height, m.width) for m in msgs]


# --- 1. round trips -------------------------------------------------------------------------------

@pytest.mark.parametrize("tf_topic", ["/tf_static", "/tf"])
def test_ros1_raw_images_odometry_and_static_tf(tmp_path, tf_topic):
    with run_import(raw_bag(tmp_path / "raw.bag", tf_topic=tf_topic), tmp_path / "s.mcap", color_format="png") as r:
        assert r.info.source_kind == "bag" and r.info.robot == "unknown"
        frames = list(r.frames())
        assert len(frames) == N
        for i, f in enumerate(frames):
            np.testing.assert_array_equal(f.color, color_image(i))  # bgr8 -> RGB, lossless PNG
            np.testing.assert_array_equal(f.K, K)  # the colour camera_info, not the depth one
            assert f.stamp_ns == stamp(i) and f.T_odom_base is not None
        for i, mm in enumerate(depth_mm_of(r)):
            np.testing.assert_array_equal(mm, depth_image(i))
        assert r.topic_counts[topics.ODOM] == 10
        odom = list(r.decoded(topics.ODOM))
        assert odom[3][1].pose.pose.position.x == pytest.approx(0.03) and odom[3][1].twist.twist.angular.z == 0.1
        np.testing.assert_allclose(r.static_transform(), T_BASE_LINK @ T_LINK_OPTICAL, atol=1e-9)


@pytest.mark.parametrize("inner_file", [False, True], ids=["bag_folder", "mcap_file"])
def test_ros2_compressed_colour_and_compressed_depth(tmp_path, inner_file):
    folder, jpegs = compressed_bag(tmp_path / "cbag")
    path = next(folder.glob("*.mcap")) if inner_file else folder
    with run_import(path, tmp_path / "s.mcap", ground_truth_topic="/mocap/pose") as r:
        assert r.topic_counts[topics.COLOR] == N and r.topic_counts[topics.GROUND_TRUTH] == N
        assert r.pose_sources() == ["ground_truth", "robot_amcl_pose"]
        assert [bytes(m.data) for m in image_msgs(r, topics.COLOR)] == jpegs  # passed through, not re-encoded
        frames = list(r.frames())
        assert len(frames) == N
        for i, f in enumerate(frames):
            diff = np.abs(f.color.astype(int) - color_image(i)).max()
            psnr = 10 * np.log10(255**2 / np.mean((f.color.astype(float) - color_image(i)) ** 2))
            assert psnr > 35 and diff < 40, (psnr, diff)
            np.testing.assert_array_equal(f.K, K)
            np.testing.assert_allclose(f.T_world_camera[0, 3], 0.1 * i)
        for i, mm in enumerate(depth_mm_of(r)):
            np.testing.assert_array_equal(mm, depth_image(i))
        np.testing.assert_array_equal(r.static_transform(), np.eye(4))  # no TF in the bag: identity


# --- 2. float depth -------------------------------------------------------------------------------

def metres(i: int) -> np.ndarray:
    m = np.full((H, W), 1.25 + 0.5 * i, np.float32)
    m[0, 0], m[0, 1], m[0, 2], m[0, 3], m[0, 4], m[0, 5] = np.nan, np.inf, -1.0, 0.0, 0.0004, 2.0006
    return m


def expected_mm(i: int) -> np.ndarray:
    mm = np.rint(np.nan_to_num(metres(i), nan=0, posinf=0) * 1000)
    return np.where(mm > 0, mm, 0).astype(np.uint16)


def test_32fc1_metres_become_millimetres(tmp_path):
    bag = raw_bag(tmp_path / "f", ros1=False, depth_encoding="32FC1", depth=metres)
    with run_import(bag, tmp_path / "s.mcap") as r:
        got = depth_mm_of(r)
        assert len(got) == N and got[0][0, :6].tolist() == [0, 0, 0, 0, 0, 2001]
        for i, mm in enumerate(got):
            np.testing.assert_array_equal(mm, expected_mm(i))


def test_compressed_depth_32fc1_inverse_quantisation(tmp_path):
    a = 100.0 * 101.0  # image_transport defaults: depth_quantization 100, depth_max 10 m
    b = 1.0 - a / 10.0
    bag = Bag(False)
    for i in range(2):
        t = stamp(i)
        m = metres(i).astype(np.float64)
        valid = np.isfinite(m) & (m > a / (65535 - b)) & (m < 10)  # what fits in uint16
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(valid, a / m + b, 0).astype(np.uint16)
        payload = struct.pack("<iff", 0, a, b) + cv2.imencode(".png", inv)[1].tobytes()
        bag.compressed("/camera/depth/image_raw/compressedDepth", t, payload, "32FC1; compressedDepth png")
        bag.image("/camera/color/image_raw", t, color_image(i), "rgb8")
        bag.camera_info("/camera/color/camera_info", t, K)
    with run_import(bag.write(tmp_path / "q"), tmp_path / "s.mcap") as r:
        for i, mm in enumerate(depth_mm_of(r)):
            want = expected_mm(i).astype(int)
            assert np.all((mm == 0) == (want == 0)) and np.abs(mm.astype(int) - want).max() <= 1


# --- 3. shared real bags --------------------------------------------------------------------------

def test_jackal_odometry_bag(cli, tmp_path):
    bag = shared("bags/jackal_odom.bag")
    code, _, err = cli("import", "bag", bag, "--out", tmp_path / "x.mcap")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "depth" in err and "Traceback" not in err
    assert not (tmp_path / "x.mcap").exists()
    code, out, err = cli("import", "bag", bag, "--odometry-only", "--out", tmp_path / "j.mcap")
    assert code == 0, err
    with SessionReader(tmp_path / "j.mcap") as r:
        assert r.info.robot == "jackal" and r.info.source_kind == "bag"
        assert r.topic_counts == {topics.ODOM: 3060}  # 50 Hz for 61.2 s
        odom = r.odometry()
        assert odom.stamps_ns[0] == 47_584_000_000 and np.all(np.diff(odom.stamps_ns) > 0)
    # an odometry-only session has no camera to map: say that, not "has no poses"
    code, _, err = cli("build-map", tmp_path / "j.mcap", "--out", tmp_path / "j.rnrmap")
    assert code == 2 and "no camera frames" in err and len(err.strip().splitlines()) == 1


def test_nav2_mcap_odometry_and_amcl(cli, tmp_path):
    bag = shared("bags/nav2_turtlebot.mcap")
    code, out, err = cli("import", "bag", bag, "--odometry-only", "--out", tmp_path / "n.mcap")
    assert code == 0, err
    with SessionReader(tmp_path / "n.mcap") as r:
        assert r.topic_counts == {topics.ODOM: 2639, "/poses/amcl_pose": 135}
        assert r.pose_sources() == ["amcl_pose"] and r.info.robot == "unknown"
        assert len(r.trajectory("amcl_pose").stamps_ns) == 135


# --- 4. bad input ---------------------------------------------------------------------------------

def one_line_error(cli, *args) -> str:
    code, _, err = cli("import", "bag", *args)
    assert code == 2 and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err
    return err


def test_missing_bag(cli, tmp_path):
    assert "nope.bag" in one_line_error(cli, tmp_path / "nope.bag", "--out", tmp_path / "o.mcap")


@pytest.mark.parametrize("kind", ["garbage_bag", "truncated_bag", "empty_bag", "garbage_mcap", "truncated_mcap"])
def test_corrupt_bag(cli, tmp_path, kind):
    if kind.endswith("_bag"):
        good = raw_bag(tmp_path / "good.bag")
    else:
        good = next(compressed_bag(tmp_path / "c")[0].glob("*.mcap"))
    data = good.read_bytes()
    content = {"garbage": b"#ROSBAG V2.0\n" + bytes(range(256)) * 20, "truncated": data[: len(data) * 2 // 3],
               "empty": b""}[kind.split("_")[0]]
    bad = tmp_path / f"bad{good.suffix}"
    bad.write_bytes(content)
    err = one_line_error(cli, bad, "--out", tmp_path / "o.mcap")
    assert str(bad) in err
    assert not (tmp_path / "o.mcap").exists() and not (tmp_path / "o.mcap.partial").exists()


def test_unknown_depth_encoding(cli, tmp_path):
    bag = raw_bag(tmp_path / "e.bag", depth_encoding="8UC3", depth=color_image)
    err = one_line_error(cli, bag, "--out", tmp_path / "o.mcap")
    assert "8UC3" in err and "/camera/aligned_depth_to_color/image_raw" in err and "e.bag" in err


def test_unparsable_compressed_depth(cli, tmp_path):
    bag = Bag(False)
    bag.compressed("/camera/depth/image_raw/compressedDepth", T0, b"\0" * 12 + b"not a png", "16UC1; compressedDepth")
    bag.image("/camera/color/image_raw", T0, color_image(0), "rgb8")
    bag.camera_info("/camera/color/camera_info", T0, K)
    err = one_line_error(cli, bag.write(tmp_path / "p"), "--out", tmp_path / "o.mcap")
    assert "16UC1; compressedDepth" in err and "/camera/depth/image_raw/compressedDepth" in err


def test_corrupt_chunk_mid_stream(cli, tmp_path):
    """The index is fine, a compressed chunk is not: found while writing, and no output is left behind."""
    data = bytearray(shared("bags/nav2_turtlebot.mcap").read_bytes())
    data[len(data) // 2: len(data) // 2 + 64] = b"\xff" * 64
    (tmp_path / "bad.mcap").write_bytes(bytes(data))
    err = one_line_error(cli, tmp_path / "bad.mcap", "--odometry-only", "--out", tmp_path / "o.mcap")
    assert "corrupt" in err and not list(tmp_path.glob("o.mcap*"))


def test_depth_topic_not_in_bag(cli, tmp_path):
    bag = raw_bag(tmp_path / "d.bag")
    err = one_line_error(cli, bag, "--depth-topic", "/nope", "--out", tmp_path / "o.mcap")
    assert "/nope" in err and "/camera/color/image_raw" in err  # lists the bag's topics
