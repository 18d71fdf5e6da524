"""TUM import on the real fr3_teddy recording and on the shipped sample; bad TUM input."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from recorders.session.reader import FrameConfig, SessionReader
from recorders.sources.text_formats import read_tum_list, read_tum_trajectory
from tests.conftest import SAMPLE
from tests.helpers.tiny_tum import write_synthetic_tum


@pytest.fixture(scope="module")
def teddy_session(tmp_path_factory) -> Path:
    from tests.conftest import shared
    from rnrnav.cli import main

    out = tmp_path_factory.mktemp("teddy") / "s.mcap"
    assert main(["import", "tum", str(shared("tum_fr3_teddy_200")), "--out", str(out)]) == 0
    return out


def test_teddy_inspect_reports_ground_truth_frames(teddy_session, cli):
    code, out, _ = cli("inspect", teddy_session, "--json")
    assert code == 0
    report = json.loads(out)
    frames = report["frames"]
    assert frames["color"] == 200 and frames["depth"] == 200
    assert frames["color_with_ground_truth"] == 196  # the first four colour frames precede the mocap
    # 7 colour frames of this recording have no depth frame within 0.02 s (the depth stream skipped them)
    assert frames["rgbd"] == 193 and frames["dropped"]["color_without_depth"] == 7
    assert frames["rgbd_with_ground_truth"] == 189
    assert report["session"]["source_kind"] == "tum" and report["session"]["camera_model"] == "kinect_v1_tum_fr3"
    assert abs(report["topics"]["/camera/color/image_raw/compressed"]["rate_hz"] - 30) < 1.5
    assert report["sync"]["color_depth"]["median_dt_ms"] < 1.0


def test_teddy_frames_match_the_original_files(teddy_session, teddy_dir):
    colors = dict(read_tum_list(teddy_dir / "rgb.txt"))
    depths = dict(read_tum_list(teddy_dir / "depth.txt"))
    gt = read_tum_trajectory(teddy_dir / "groundtruth.txt")
    with SessionReader(teddy_session) as r:
        frames = list(r.frames(FrameConfig(require_pose=True, every=20)))
    assert len(frames) == 10
    for f in frames:
        original = cv2.cvtColor(cv2.imread(str(teddy_dir / colors[f.stamp_ns])), cv2.COLOR_BGR2RGB)
        mse = np.mean((f.color.astype(float) - original) ** 2)
        assert 10 * np.log10(255**2 / mse) > 33  # JPEG q95
        raw = cv2.imread(str(teddy_dir / depths[f.depth_stamp_ns]), cv2.IMREAD_UNCHANGED)
        assert np.abs(f.depth_m - raw / 5000.0).max() <= 0.0005 + 1e-6  # stored in whole millimetres
        assert np.array_equal(f.depth_m == 0, raw == 0)
        assert np.allclose(f.K, [[535.4, 0, 320.1], [0, 539.2, 247.6], [0, 0, 1]])
        nearest = np.argmin(np.abs(gt.stamps_ns - f.stamp_ns))
        assert np.abs(f.T_world_camera[:3, 3] - gt.poses[nearest][:3, 3]).max() < 0.01


def test_png_import_is_lossless(tmp_path, cli):
    folder = write_synthetic_tum(tmp_path / "seq")
    out = tmp_path / "s.mcap"
    assert cli("import", "tum", folder, "--out", out, "--color-format", "png")[0] == 0
    with SessionReader(out) as r:
        f = next(r.frames())
    original = cv2.cvtColor(cv2.imread(str(folder / "rgb" / "1000.000000.png")), cv2.COLOR_BGR2RGB)
    assert np.array_equal(f.color, original)
    assert f.depth_m[0, 0] == 0 and np.isclose(f.depth_m[0, 1], (7500 + 10) / 5000, atol=1e-4)


def test_shipped_sample_imports_without_shared_data(tmp_path, cli):
    out = tmp_path / "sample.mcap"
    assert cli("import", "tum", SAMPLE, "--out", out)[0] == 0
    code, text, _ = cli("inspect", out, "--json")
    frames = json.loads(text)["frames"]
    assert frames["rgbd"] == 36 and frames["rgbd_with_ground_truth"] == 36
    assert sum(p.stat().st_size for p in SAMPLE.rglob("*") if p.is_file()) < 5_000_000


@pytest.mark.parametrize("damage, expect", [
    (lambda d: (d / "groundtruth.txt").write_text("1000.0 0 0 nan 0 0 0 1\n"), "not finite"),
    (lambda d: (d / "groundtruth.txt").write_text("1000.0 0 0 0 0 0 0\n"), "expected 8 values"),
    (lambda d: (d / "rgb.txt").write_text("abc rgb/x.png\n"), "not a timestamp"),
    (lambda d: (d / "rgb" / "1000.000000.png").write_bytes(b"not an image"), "not a readable colour image"),
    (lambda d: (d / "depth" / "1000.033333.png").unlink(), "no such depth image"),
    (lambda d: cv2.imwrite(str(d / "depth" / "1000.000000.png"), np.zeros((48, 64), np.uint8)), "16-bit"),
    (lambda d: (d / "depth.txt").unlink(), "no depth.txt"),
])
def test_bad_tum_input_is_one_line_and_no_output(tmp_path, cli, damage, expect):
    folder = write_synthetic_tum(tmp_path / "seq")
    damage(folder)
    out = tmp_path / "s.mcap"
    code, _, err = cli("import", "tum", folder, "--out", out)
    assert code == 2, err
    assert expect in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not out.with_name("s.mcap.partial").exists()


def test_existing_output_is_never_overwritten_silently(tmp_path, cli):
    folder = write_synthetic_tum(tmp_path / "seq")
    out = tmp_path / "s.mcap"
    out.write_bytes(b"precious")
    code, _, err = cli("import", "tum", folder, "--out", out)
    assert code == 2 and "already exists" in err and out.read_bytes() == b"precious"
