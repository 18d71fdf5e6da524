"""`rnrnav export` (TUM trajectory, TUM RGB-D folder, fakenect dump) and `rnrnav slice`, with round trips."""

from __future__ import annotations

import json

import numpy as np

from recorders.session import codec, topics
from recorders.session.reader import FrameConfig, SessionReader
from recorders.sources.text_formats import read_tum_trajectory


def _images(path):
    """Colour bytes and depth (mm) of every message, and the intrinsics, of a session."""
    with SessionReader(path) as r:
        colours = [(t, bytes(codec.deserialize(d, topics.TYPES[topics.COLOR]).data))
                   for _, t, d in r.messages([topics.COLOR])]
        depths = [(f.depth_stamp_ns, np.rint(f.depth_m * 1000).astype(np.uint16))
                  for f in r.frames(FrameConfig(pose_source="none"))]
        K = r.camera_infos()[0].K
        gt = r.trajectory("ground_truth")
    return colours, depths, K, gt


def test_import_tum_export_frames_import_tum_round_trip(sample_session, tmp_path, cli):
    folder = tmp_path / "exported_tum"
    code, text, err = cli("export", sample_session, "--frames", folder)
    assert code == 0, err
    assert "colour images: 36" in text and "note:" not in text  # fr3 intrinsics: recognised on import
    for name in ("rgb.txt", "depth.txt", "associations.txt", "groundtruth.txt"):
        assert (folder / name).is_file()
    assert len((folder / "associations.txt").read_text().splitlines()) == 36
    back = tmp_path / "back.mcap"
    code, _, err = cli("import", "tum", folder, "--out", back)
    assert code == 0, err
    c0, d0, K0, gt0 = _images(sample_session)
    c1, d1, K1, gt1 = _images(back)
    assert c0 == c1  # the same stamps and the very same colour bytes
    assert len(d0) == len(d1) == 36
    assert all(ta == tb and np.array_equal(a, b) for (ta, a), (tb, b) in zip(d0, d1))
    assert np.allclose(K0, K1)
    assert np.array_equal(gt0.stamps_ns, gt1.stamps_ns) and np.allclose(gt0.poses, gt1.poses, atol=1e-8)
    code, _, err = cli("export", sample_session, "--frames", folder)
    assert code == 2 and "not empty" in err and "--force" in err


def test_export_tum_trajectory_of_a_pose_source_and_of_odometry(sample_session, tmp_path, cli):
    from recorders.recorder import RecorderConfig, record
    from recorders.sources.synthetic import SyntheticSource

    out = tmp_path / "gt.txt"
    assert cli("export", sample_session, "--tum", "ground_truth", out)[0] == 0
    with SessionReader(sample_session) as r:
        gt = r.trajectory("ground_truth")
    written = read_tum_trajectory(out)
    assert np.array_equal(written.stamps_ns, gt.stamps_ns) and np.allclose(written.poses, gt.poses, atol=1e-8)
    code, _, err = cli("export", sample_session, "--tum", "orb", tmp_path / "orb.txt")
    assert code == 2 and "no pose source 'orb'" in err and len(err.strip().splitlines()) == 1
    code, _, err = cli("export", sample_session, "--tum", "/odom", tmp_path / "odom.txt")
    assert code == 2 and "has no /odom" in err
    src = SyntheticSource(width=160, height=120, seconds=1.0, realtime=False)
    syn = tmp_path / "syn.mcap"
    record(src.samples(), syn, src.info(), RecorderConfig())
    code, text, _ = cli("export", syn, "--tum", "/odom", tmp_path / "odom.txt", "--json")
    assert code == 0 and json.loads(text)["counts"]["/odom poses"] == 50
    with SessionReader(syn) as r:
        assert np.allclose(read_tum_trajectory(tmp_path / "odom.txt").poses, r.odometry().poses, atol=1e-8)


def test_export_fakenect_is_read_by_import_fakenect(sample_session, tmp_path, cli):
    dump = tmp_path / "dump"
    code, text, err = cli("export", sample_session, "--fakenect", dump)
    assert code == 0, err
    assert "--intrinsics 535.4,539.2,320.1,247.6" in text and "not lossless" in text
    back = tmp_path / "back.mcap"
    code, _, err = cli("import", "fakenect", dump, "--intrinsics", "535.4,539.2,320.1,247.6", "--out", back)
    assert code == 0, err
    c0, d0, _, _ = _images(sample_session)
    with SessionReader(back) as r:
        assert r.topic_counts[topics.COLOR] == 36
        depths = [f.depth_m for f in r.frames(FrameConfig(pose_source="none"))]
    assert len(depths) == 36
    original = d0[10][1].astype(np.float64)
    valid = (original > 0) & (depths[10] > 0)
    assert valid.mean() > 0.5
    assert np.median(np.abs(depths[10][valid] * 1000 - original[valid])) < 20  # mm, through 11-bit disparity


def test_export_fakenect_refuses_other_sizes(tmp_path, cli):
    from recorders.recorder import RecorderConfig, record
    from recorders.sources.synthetic import SyntheticSource

    src = SyntheticSource(width=160, height=120, seconds=0.5, realtime=False)
    syn = tmp_path / "syn.mcap"
    record(src.samples(), syn, src.info(), RecorderConfig())
    code, _, err = cli("export", syn, "--fakenect", tmp_path / "d")
    assert code == 2 and "160x120" in err and "640x480" in err


def test_slice_keeps_every_topic_in_the_range(sample_session, tmp_path, cli):
    out = tmp_path / "part.mcap"
    code, text, err = cli("slice", sample_session, "--from", "1", "--to", "3", "--out", out, "--json")
    assert code == 0, err
    with SessionReader(sample_session) as r:
        start = int(r.summary.statistics.message_start_time)
        colour = r.stamps(topics.COLOR)
        mount = r.static_transform()
    inside = colour[(colour >= start + 1_000_000_000) & (colour <= start + 3_000_000_000)]
    with SessionReader(out) as r:
        assert np.array_equal(r.stamps(topics.COLOR), inside) and len(inside) > 5
        assert set(r.topic_types) == {topics.COLOR, topics.DEPTH, topics.CAMERA_INFO, topics.GROUND_TRUTH, topics.TF_STATIC}
        assert np.allclose(r.static_transform(), mount)
        meta = r.metadata()
        assert meta["rnrnav.slice"]["session"] == str(sample_session) and meta["rnrnav.slice"]["from_s"].startswith("1.0")
        assert r.info.source_kind == "tum" and "1-3 s of" in r.info.description
        counts = json.loads(meta[topics.RECORDING_METADATA_NAME]["counts"])
        assert counts[topics.COLOR] == len(inside) and counts == {t: n for t, n in r.topic_counts.items()}
    code, text, _ = cli("inspect", out, "--json")
    assert json.loads(text)["duration_s"] <= 2.0 + 1e-9
    for bad in (("--from", "3", "--to", "1"), ("--from", "-1"), ("--from", "100")):
        code, _, err = cli("slice", sample_session, *bad, "--out", tmp_path / "bad.mcap")
        assert code == 2 and len(err.strip().splitlines()) == 1 and not (tmp_path / "bad.mcap").exists()


def test_files_are_created_with_the_umask(sample_session, tmp_path, cli):
    """The complaint: files created 0600, unreadable by colleagues. Everything recorders/ writes follows the umask
    (.rnrmap and model.safetensors are written by safetensors in workbench/, not covered here)."""
    import os

    old = os.umask(0o022)
    try:
        assert cli("slice", sample_session, "--to", "2", "--out", tmp_path / "part.mcap")[0] == 0
        assert cli("export", tmp_path / "part.mcap", "--tum", "ground_truth", tmp_path / "gt.txt",
                   "--frames", tmp_path / "frames")[0] == 0
        assert cli("poses", tmp_path / "part.mcap", "--out", tmp_path / "posed.mcap", "--rrd", tmp_path / "p.rrd")[0] == 0
        assert cli("view", tmp_path / "part.mcap", "--out", tmp_path / "v.rrd")[0] == 0
    finally:
        os.umask(old)
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert len(files) > 10
    assert {oct(p.stat().st_mode & 0o777) for p in files} == {oct(0o644)}
