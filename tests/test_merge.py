"""`rnrnav merge`: the real Jackal's wheel odometry (ROS 1 bag) added to a session."""

from __future__ import annotations

import json

import numpy as np

from recorders.session import topics
from recorders.session.reader import FrameConfig, SessionReader
from tests.conftest import shared


def test_merge_jackal_odometry_with_a_clock_offset(sample_session, tmp_path, cli):
    bag = shared("bags/jackal_odom.bag")
    session = sample_session
    out = tmp_path / "merged.mcap"
    code, _, err = cli("merge", session, "--odom", bag, "--out", out)
    assert code == 2 and "does not overlap" in err and "--clock-offset" in err  # 47 s robot clock vs Unix time
    assert not out.exists()
    code, text, err = cli("merge", session, "--odom", bag, "--clock-offset", "1341841826", "--out", out, "--json")
    assert code == 0, err
    r = json.loads(text)
    assert r["odometry_messages"] == 3060 and r["overlap_s"] > 5.0
    code, text, _ = cli("inspect", out, "--json")
    report = json.loads(text)
    assert report["topics"][topics.ODOM]["count"] == 3060 and abs(report["topics"][topics.ODOM]["rate_hz"] - 50) < 1
    assert report["frames"]["rgbd"] == 36 and report["sync"]["color_odom"]["matched"] >= 30
    with SessionReader(out) as reader:
        frames = list(reader.frames(FrameConfig()))
        assert reader.metadata()["rnrnav.merge"]["clock_offset_s"].startswith("1341841826")
    assert sum(f.T_odom_base is not None for f in frames) >= 30
    assert all(np.isfinite(f.T_odom_base).all() for f in frames if f.T_odom_base is not None)


def test_merge_refuses_a_bag_without_odometry(sample_session, tmp_path, cli):
    session = sample_session
    code, _, err = cli("merge", session, "--odom", tmp_path / "missing.bag", "--out", tmp_path / "m.mcap")
    assert code == 2 and "missing.bag" in err
