"""Session format v1: what goes in comes out, standard ROS 2 decoders read it, bad files fail clearly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory

from recorders import geometry
from recorders.errors import UserInputError
from recorders.messages import (
    CameraSample,
    ColorSample,
    DepthSample,
    OdometrySample,
    PoseSample,
    StaticTransformSample,
)
from recorders.session import topics
from recorders.session.info import SessionInfo
from recorders.session.reader import FrameConfig, SessionReader
from recorders.session.writer import SessionWriter

T0 = 1_000_000_000_000
K = np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]])


def _pose(x: float, yaw: float = 0.0) -> np.ndarray:
    return geometry.pose_matrix(np.array([x, 0.5, 1.0]), np.array([0, 0, np.sin(yaw / 2), np.cos(yaw / 2)]))


def write_session(path: Path, n: int = 5, color_format: str = "png", depth_offset_ns: int = 1_000_000,
                  spacing_ns: int = 33_333_333) -> dict:
    rng = np.random.default_rng(0)
    rgbs = [rng.integers(0, 256, (48, 64, 3), dtype=np.uint8) for _ in range(n)]
    depths = [rng.integers(0, 6000, (48, 64), dtype=np.uint16) for _ in range(n)]
    with SessionWriter(path, SessionInfo(source_kind="synthetic"), color_format=color_format) as w:
        w.write(StaticTransformSample(T0, _pose(0.1)))
        for i in range(n):
            t = T0 + i * spacing_ns
            w.write(CameraSample(t, K, 64, 48))
            w.write(ColorSample(t, rgb=rgbs[i]))
            w.write(DepthSample(t + depth_offset_ns, depths[i]))
            w.write(PoseSample(t, "ground_truth", _pose(0.1 * i, 0.05 * i)))
        for j in range(3 * n):
            t = T0 + j * 20_000_000
            w.write(OdometrySample(t, _pose(0.02 * j), np.array([1.0, 0, 0]), np.zeros(3)))
    return {"rgb": rgbs, "depth": depths}


def test_round_trip_png_is_lossless(tmp_path):
    path = tmp_path / "s.mcap"
    data = write_session(path)
    assert not (tmp_path / "s.mcap.partial").exists()
    with SessionReader(path) as r:
        assert r.info.source_kind == "synthetic" and r.info.format_version == 1
        frames = list(r.frames(FrameConfig(require_pose=True)))
        assert len(frames) == 5
        for i, f in enumerate(frames):
            assert np.array_equal(f.color, data["rgb"][i])
            assert f.depth_m.dtype == np.float32
            assert np.allclose(f.depth_m, data["depth"][i] * 1e-3)
            assert np.allclose(f.K, K)
            assert np.allclose(f.T_world_camera, _pose(0.1 * i, 0.05 * i), atol=1e-9)
            assert f.T_odom_base is not None
        # odometry at 50 Hz is interpolated to the frame time: frame 1 at 33.3 ms -> x = 0.0333
        assert np.isclose(frames[1].T_odom_base[0, 3], 0.02 * 33.333333 / 20, atol=1e-6)
        assert np.allclose(r.static_transform(), _pose(0.1))


def test_jpeg_colour_is_close(tmp_path):
    path = tmp_path / "s.mcap"
    rng = np.random.default_rng(3)
    smooth = np.clip(np.cumsum(rng.integers(-3, 4, (48, 64, 3)), axis=1) + 128, 0, 255).astype(np.uint8)
    with SessionWriter(path, SessionInfo(source_kind="synthetic")) as w:
        w.write(CameraSample(T0, K, 64, 48))
        w.write(ColorSample(T0, rgb=smooth))
        w.write(DepthSample(T0, np.ones((48, 64), np.uint16)))
    with SessionReader(path) as r:
        f = next(r.frames())
    mse = np.mean((f.color.astype(float) - smooth) ** 2)
    assert 10 * np.log10(255**2 / mse) > 30


def test_standard_ros2_decoder_reads_every_topic(tmp_path):
    """Foxglove, rerun and ros2 bag decode with the schema text in the file: check with mcap_ros2."""
    path = tmp_path / "s.mcap"
    write_session(path, color_format="jpeg")
    seen = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, msg in reader.iter_decoded_messages():
            seen.setdefault(channel.topic, (schema.name, msg))
    assert set(seen) == {topics.COLOR, topics.DEPTH, topics.CAMERA_INFO, topics.ODOM, topics.TF_STATIC, topics.GROUND_TRUTH}
    for topic, (schema_name, _) in seen.items():
        assert schema_name == topics.TYPES[topic]
    assert seen[topics.DEPTH][1].encoding == "16UC1" and seen[topics.DEPTH][1].header.frame_id == topics.CAMERA_FRAME
    assert seen[topics.COLOR][1].format == "jpeg"
    assert seen[topics.TF_STATIC][1].transforms[0].child_frame_id == topics.CAMERA_FRAME
    assert seen[topics.ODOM][1].child_frame_id == topics.BASE_FRAME
    assert list(seen[topics.CAMERA_INFO][1].k) == list(K.ravel())


def test_association_reports_drops(tmp_path):
    path = tmp_path / "s.mcap"
    write_session(path, depth_offset_ns=25_000_000, spacing_ns=100_000_000)  # 25 ms: outside 0.02 s
    with SessionReader(path) as r:
        a = r.associate(FrameConfig())
        assert len(a.frames) == 0 and a.dropped["color_without_depth"] == 5
        a = r.associate(FrameConfig(tolerance_s=0.03))
        assert len(a.frames) == 5


def _write_raw(path: Path, metadata: dict[str, str] | None) -> None:
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        if metadata is not None:
            w.add_metadata(topics.METADATA_NAME, metadata)
        w.finish()


def test_unknown_version_is_a_clear_error(tmp_path, cli):
    path = tmp_path / "future.mcap"
    meta = SessionInfo(source_kind="tum").to_metadata()
    meta["format_version"] = "7"
    _write_raw(path, meta)
    with pytest.raises(UserInputError, match="version 7 is not supported"):
        SessionReader(path)
    code, _, err = cli("view", path, "--out", tmp_path / "x.rrd")
    assert code == 2 and "version 7" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_invalid_header_field_is_rejected(tmp_path):
    path = tmp_path / "bad.mcap"
    meta = SessionInfo(source_kind="tum").to_metadata()
    meta["depth_units"] = "inches"
    _write_raw(path, meta)
    with pytest.raises(UserInputError, match="depth units"):
        SessionReader(path)


def test_foreign_mcap_is_inspectable_but_not_a_session(tmp_path, cli):
    path = tmp_path / "foreign.mcap"
    _write_raw(path, None)
    with pytest.raises(UserInputError, match="not an rnrnav session"):
        SessionReader(path)
    code, out, _ = cli("inspect", path)
    assert code == 0 and "not an rnrnav session" in out


@pytest.mark.parametrize("content", [b"", b"hello world", b"\x89MCAP0\r\n" + b"\x00" * 40])
def test_garbage_files_exit_2_with_one_line(tmp_path, cli, content):
    path = tmp_path / "junk.mcap"
    path.write_bytes(content)
    code, _, err = cli("inspect", path)
    assert code == 2 and str(path) in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_missing_file_exits_2(cli, tmp_path):
    code, _, err = cli("inspect", tmp_path / "nope.mcap")
    assert code == 2 and "no such session file" in err


def test_writer_refuses_nan_pose_and_wrong_depth_type(tmp_path):
    w = SessionWriter(tmp_path / "s.mcap", SessionInfo(source_kind="synthetic"))
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="not a finite"):
        w.write(PoseSample(T0, "ground_truth", bad))
    with pytest.raises(ValueError, match="uint16"):
        w.write(DepthSample(T0, np.ones((4, 4), np.float32)))
    w.abort(keep_partial=False)
    assert not (tmp_path / "s.mcap").exists() and not (tmp_path / "s.mcap.partial").exists()


def test_pose_topic_names():
    assert topics.pose_topic("ground_truth") == "/ground_truth/pose"
    assert topics.pose_topic("orb") == "/poses/orb"
    assert topics.pose_source_of("/poses/colmap") == "colmap"
    with pytest.raises(ValueError):
        topics.pose_topic("../etc")


def test_repeated_stamps_still_yield_every_frame(tmp_path):
    """Bags can repeat header stamps: frames are paired by message position, not by stamp."""
    path = tmp_path / "dup.mcap"
    rgb = np.zeros((48, 64, 3), np.uint8)
    stamps = [T0, T0 + 40_000_000, T0 + 40_000_000, T0 + 120_000_000]
    with SessionWriter(path, SessionInfo(source_kind="synthetic"), color_format="png") as w:
        w.write(CameraSample(T0, K, 64, 48))
        for n, t in enumerate(stamps):
            w.write(ColorSample(t, rgb=rgb + n))
            w.write(DepthSample(t, np.full((48, 64), n + 1, np.uint16)))
    with SessionReader(path) as r:
        frames = list(r.frames())
    assert len(frames) == 4
    assert sorted(int(f.color[0, 0, 0]) for f in frames) == [0, 1, 2, 3]
    assert all(f.color[0, 0, 0] + 1 == round(f.depth_m[0, 0] * 1000) for f in frames)  # pairs stay together
