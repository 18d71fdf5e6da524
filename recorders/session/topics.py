"""Topic names, frame ids and message types of session format v1. Change them only with a new version."""

COLOR = "/camera/color/image_raw/compressed"
DEPTH = "/camera/depth/image_raw"
CAMERA_INFO = "/camera/color/camera_info"
ODOM = "/odom"
TF_STATIC = "/tf_static"
GROUND_TRUTH = "/ground_truth/pose"
POSES_PREFIX = "/poses/"

GROUND_TRUTH_SOURCE = "ground_truth"

WORLD_FRAME = "world"
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
CAMERA_FRAME = "camera_color_optical_frame"

METADATA_NAME = "rnrnav.session"
RECORDING_METADATA_NAME = "rnrnav.recording"

TYPES = {
    COLOR: "sensor_msgs/msg/CompressedImage",
    DEPTH: "sensor_msgs/msg/Image",
    CAMERA_INFO: "sensor_msgs/msg/CameraInfo",
    ODOM: "nav_msgs/msg/Odometry",
    TF_STATIC: "tf2_msgs/msg/TFMessage",
    GROUND_TRUTH: "geometry_msgs/msg/PoseStamped",
}
POSE_TYPE = "geometry_msgs/msg/PoseStamped"


def pose_topic(source: str) -> str:
    """Topic of a pose source: the ground truth has its own, every other source lives under /poses/."""
    if source == GROUND_TRUTH_SOURCE:
        return GROUND_TRUTH
    if not source or "/" in source or not source.replace("_", "").replace("-", "").isalnum():
        raise ValueError(f"invalid pose source name {source!r} (letters, digits, '_' and '-' only)")
    return POSES_PREFIX + source


def pose_source_of(topic: str) -> str | None:
    """Inverse of pose_topic: the source name of a pose topic, None for any other topic."""
    if topic == GROUND_TRUTH:
        return GROUND_TRUTH_SOURCE
    if topic.startswith(POSES_PREFIX) and len(topic) > len(POSES_PREFIX):
        return topic[len(POSES_PREFIX):]
    return None
