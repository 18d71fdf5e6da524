"""`rnrnav merge`: the real Jackal's wheel odometry (ROS 1 bag) added to a session."""

from __future__ import annotations

import json
import re

import numpy as np

from recorders import geometry
from recorders.session import topics
from recorders.session.reader import FrameConfig, SessionReader
from tests.conftest import shared

# A Kinect 0.5 m up on the robot, optical axes (z forward, x right, y down) under base_link (x forward, z up).
MOUNT = ("0.1", "0", "0.5", "-0.5", "0.5", "-0.5", "0.5")


def _recording_counts(path) -> dict[str, int]:
    with SessionReader(path) as reader:
        return json.loads(reader.metadata()[topics.RECORDING_METADATA_NAME]["counts"])


def test_merge_jackal_odometry_with_a_clock_offset(sample_session, tmp_path, cli):
    bag = shared("bags/jackal_odom.bag")
    session = sample_session
    out = tmp_path / "merged.mcap"
    code, _, err = cli("merge", session, "--odom", bag, "--mount", *MOUNT, "--out", out)
    assert code == 2 and "does not overlap" in err and "--clock-offset" in err  # 47 s robot clock vs Unix time
    assert not out.exists()
    code, text, err = cli("merge", session, "--odom", bag, "--clock-offset", "1341841826", "--mount", *MOUNT,
                          "--out", out, "--json")
    assert code == 0, err
    r = json.loads(text)
    assert r["odometry_messages"] == 3060 and r["overlap_s"] > 5.0 and r["mount"] == "--mount"
    code, text, _ = cli("inspect", out, "--json")
    report = json.loads(text)
    assert report["topics"][topics.ODOM]["count"] == 3060 and abs(report["topics"][topics.ODOM]["rate_hz"] - 50) < 1
    assert report["frames"]["rgbd"] == 36 and report["sync"]["color_odom"]["matched"] >= 30
    with SessionReader(out) as reader:
        frames = list(reader.frames(FrameConfig()))
        assert reader.metadata()["rnrnav.merge"]["clock_offset_s"].startswith("1341841826")
        assert np.allclose(reader.static_transform(), geometry.pose_matrix(np.array([0.1, 0, 0.5]),
                                                                           np.array([-0.5, 0.5, -0.5, 0.5])))
        assert reader.topic_counts[topics.TF_STATIC] == 1
    assert sum(f.T_odom_base is not None for f in frames) >= 30
    assert all(np.isfinite(f.T_odom_base).all() for f in frames if f.T_odom_base is not None)


def test_merge_refuses_a_handheld_session_without_a_mount(sample_session, tmp_path, cli):
    """The complaint: the Jackal's odometry merged into handheld teddy was accepted and became a wrong prior."""
    bag = shared("bags/jackal_odom.bag")
    out = tmp_path / "merged.mcap"
    code, _, err = cli("merge", sample_session, "--odom", bag, "--clock-offset", "1341841826", "--out", out)
    assert code == 2 and "no camera mount" in err and "--mount" in err and "--mount-from" in err
    assert str(sample_session) in err and len(err.strip().splitlines()) == 1 and not out.exists()
    code, _, err = cli("merge", sample_session, "--odom", bag, "--mount", "0", "0", "0", "0", "0", "0", "1",
                       "--out", out)
    assert code == 2 and "identity" in err  # an identity mount is what handheld data has
    code, _, err = cli("merge", sample_session, "--odom", bag, "--mount", "0", "0", "0", "0", "0", "0", "0",
                       "--out", out)
    assert code == 2 and "quaternion" in err
    code, _, err = cli("merge", sample_session, "--odom", bag, "--mount-from", bag, "--out", out)
    assert code == 2 and "jackal_odom.bag" in err and "mount" in err  # an odometry bag has no camera


def test_merge_takes_the_mount_from_another_session(sample_session, tmp_path, cli):
    bag = shared("bags/jackal_odom.bag")
    first = tmp_path / "first.mcap"
    assert cli("merge", sample_session, "--odom", bag, "--clock-offset", "1341841826", "--mount", *MOUNT,
               "--out", first)[0] == 0
    second = tmp_path / "second.mcap"
    code, text, err = cli("merge", first, "--odom", bag, "--clock-offset", "1341841826", "--mount-from", first,
                          "--out", second, "--json")
    assert code == 0, err
    assert json.loads(text)["mount"] == str(first)
    with SessionReader(first) as a, SessionReader(second) as b:
        assert np.allclose(a.static_transform(), b.static_transform())


def test_merge_header_says_merged_and_counts_odom(sample_session, tmp_path, cli):
    bag = shared("bags/jackal_odom.bag")
    out = tmp_path / "merged.mcap"
    assert cli("merge", sample_session, "--odom", bag, "--clock-offset", "1341841826", "--mount", *MOUNT,
               "--out", out)[0] == 0
    with SessionReader(out) as reader:
        assert reader.info.source_kind == "merged" and reader.info.robot == "jackal"
        first_record = next(iter(reader.metadata()))
    assert first_record == topics.METADATA_NAME  # the header stays first (a salvage keeps it)
    counts = _recording_counts(out)
    assert counts[topics.ODOM] == 3060 and counts[topics.COLOR] == 36
    code, text, _ = cli("inspect", out)
    assert code == 0 and "source merged" in text
    # merging again replaces the session's own /odom: said, not silent
    again = tmp_path / "again.mcap"
    code, _, err = cli("merge", out, "--odom", bag, "--clock-offset", "1341841826", "--out", again)
    assert code == 0 and "3060 /odom messages were replaced" in err


def test_merge_clock_offset_hint_is_the_offset_to_pass(sample_session, tmp_path, cli):
    """Following the hint must work whatever offset was given first (it used to be a correction to add)."""
    bag = shared("bags/jackal_odom.bag")
    out = tmp_path / "merged.mcap"
    hints = []
    for given in ("0", "1000", "-5"):
        code, _, err = cli("merge", sample_session, "--odom", bag, "--clock-offset", given, "--mount", *MOUNT,
                           "--out", out)
        assert code == 2
        hints.append(re.search(r"--clock-offset (-?[0-9.]+) \(", err).group(1))
    assert len(set(hints)) == 1  # the same absolute offset each time
    code, _, err = cli("merge", sample_session, "--odom", bag, "--clock-offset", hints[0], "--mount", *MOUNT,
                       "--out", out)
    assert code == 0, err


def test_merge_refuses_a_bag_without_odometry(sample_session, tmp_path, cli):
    session = sample_session
    code, _, err = cli("merge", session, "--odom", tmp_path / "missing.bag", "--mount", *MOUNT,
                       "--out", tmp_path / "m.mcap")
    assert code == 2 and "missing.bag" in err
