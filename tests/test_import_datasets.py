"""7-Scenes and ScanNet import through the CLI, on tiny fake data sets built in tmp_path.

Checks what the readers of a session rely on (frame count, metres, K, poses equal to the files, a
lost ScanNet pose skipped) and that bad input is one line, exit 2, and leaves no output behind.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from recorders.session.reader import FrameConfig, SessionReader
from recorders.sources.scannet import ScanNetSource

SCANNET_DEPTH_K = np.array([[57.759, 0.0, 31.89], [0.0, 57.873, 24.27], [0.0, 0.0, 1.0]])  # ScanNet's, scaled 0.1
SCANNET_COLOR_K = np.array([[117.0, 0.0, 64.8], [0.0, 117.0, 48.4], [0.0, 0.0, 1.0]])


def _pose(i: int) -> np.ndarray:
    """A rigid pose that differs per frame (rotation about z and y, translation)."""
    a, b = 0.1 * i, -0.05 * i
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    T = np.eye(4)
    T[:3, :3] = rz @ ry
    T[:3, 3] = [0.2 * i, -0.1 * i, 1.0 + 0.05 * i]
    return T


def _write_matrix(path: Path, m: np.ndarray) -> None:
    path.write_text("\n".join(" ".join(f"{v:.17g}" for v in row) for row in m) + "\n")


def _color(w: int, h: int, i: int) -> np.ndarray:
    """Smooth RGB gradient (JPEG-friendly), different per frame."""
    img = np.zeros((h, w, 3), np.uint8)
    img[..., 0] = np.linspace(0, 255, w, dtype=np.uint8)[None, :]
    img[..., 1] = 40 + 30 * i
    img[..., 2] = np.linspace(0, 255, h, dtype=np.uint8)[:, None]
    return img


def _depth(w: int, h: int, i: int) -> np.ndarray:
    return (1500 + 100 * i + np.arange(w)[None, :] * 3 + np.zeros((h, 1))).astype(np.uint16)


def write_sevenscenes(root: Path, n: int = 3, size: tuple[int, int] = (32, 24), color_ext: str = "png") -> Path:
    """seq-01 with `n` frames; depth pixel (0, 0) is 65535 (the data set's invalid)."""
    root.mkdir(parents=True)
    w, h = size
    for i in range(n):
        depth = _depth(w, h, i)
        depth[0, 0] = 65535
        cv2.imwrite(str(root / f"frame-{i:06d}.color.{color_ext}"), _color(w, h, i)[..., ::-1])
        cv2.imwrite(str(root / f"frame-{i:06d}.depth.png"), depth)
        _write_matrix(root / f"frame-{i:06d}.pose.txt", _pose(i))
    return root


def write_scannet(root: Path, n: int = 4, lost: int | None = 2, color_size: tuple[int, int] = (130, 97),
                  depth_size: tuple[int, int] = (64, 48)) -> Path:
    """A SensReader export with `n` frames; frame `lost` has ScanNet's -inf pose."""
    for sub in ("color", "depth", "pose", "intrinsic"):
        (root / sub).mkdir(parents=True)
    for i in range(n):
        cv2.imwrite(str(root / "color" / f"{i}.jpg"), _color(*color_size, i)[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 98])
        cv2.imwrite(str(root / "depth" / f"{i}.png"), _depth(*depth_size, i))
        if i == lost:
            (root / "pose" / f"{i}.txt").write_text("\n".join(["-inf -inf -inf -inf"] * 4) + "\n")
        else:
            _write_matrix(root / "pose" / f"{i}.txt", _pose(i))
    for name, K in (("intrinsic_depth.txt", SCANNET_DEPTH_K), ("intrinsic_color.txt", SCANNET_COLOR_K)):
        m = np.eye(4)
        m[:3, :3] = K
        _write_matrix(root / "intrinsic" / name, m)
    return root


def _frames(path: Path) -> list:
    with SessionReader(path) as reader:
        return list(reader.frames(FrameConfig(require_pose=True)))


def test_sevenscenes_import(cli, tmp_path: Path) -> None:
    seq = write_sevenscenes(tmp_path / "chess" / "seq-01")
    out = tmp_path / "s.mcap"
    code, _, err = cli("import", "7scenes", seq, "--out", out, "--color-format", "png")
    assert code == 0, err
    with SessionReader(out) as reader:
        assert reader.info.source_kind == "7scenes" and reader.info.camera_model == "kinect_v1_7scenes"
        assert reader.info.robot == "handheld"
        np.testing.assert_array_equal(reader.static_transform(), np.eye(4))
    frames = _frames(out)
    assert len(frames) == 3
    for i, f in enumerate(frames):
        expected = _depth(32, 24, i).astype(np.float32) / 1000
        expected[0, 0] = 0.0  # 65535 = invalid -> 0
        np.testing.assert_allclose(f.depth_m, expected, atol=1e-6)
        np.testing.assert_array_equal(f.color, _color(32, 24, i))  # png: lossless
        np.testing.assert_allclose(f.K, [[585, 0, 320], [0, 585, 240], [0, 0, 1]])
        np.testing.assert_allclose(f.T_world_camera, _pose(i), atol=1e-9)
    assert frames[1].stamp_ns - frames[0].stamp_ns == round(1e9 / 30)


def test_sevenscenes_with_jpeg_colour_imports(cli, tmp_path: Path) -> None:
    """Derived 7-Scenes distributions re-encode colour as frame-NNNNNN.color.jpg."""
    seq = write_sevenscenes(tmp_path / "seq-03", n=3, color_ext="jpg")
    out = tmp_path / "s.mcap"
    code, _, err = cli("import", "7scenes", seq, "--out", out)
    assert code == 0, err
    assert len(_frames(out)) == 3


def test_sevenscenes_intrinsics_and_rate(cli, tmp_path: Path) -> None:
    seq = write_sevenscenes(tmp_path / "seq-02", n=2)
    out = tmp_path / "s.mcap"
    code, _, err = cli("import", "7scenes", seq, "--out", out, "--intrinsics", "30,31,16,12", "--rate", "10")
    assert code == 0, err
    frames = _frames(out)
    np.testing.assert_allclose(frames[0].K, [[30, 0, 16], [0, 31, 12], [0, 0, 1]])
    assert frames[1].stamp_ns - frames[0].stamp_ns == 100_000_000


def test_scannet_import(cli, tmp_path: Path) -> None:
    scene = write_scannet(tmp_path / "scene0000_00")
    out = tmp_path / "s.mcap"
    code, _, err = cli("import", "scannet", scene, "--out", out)
    assert code == 0, err
    assert ScanNetSource(scene).lost_poses == 1
    with SessionReader(out) as reader:
        assert reader.info.source_kind == "scannet" and reader.info.camera_model == "structure_sensor_scannet"
        assert "1 lost poses" in reader.info.description
        assert len(reader.trajectory("ground_truth")) == 3  # one fewer pose: the -inf one is skipped
        assert reader.topic_counts["/camera/color/image_raw/compressed"] == 4  # its frame is kept
    frames = _frames(out)
    assert len(frames) == 3  # require_pose drops the frame whose pose was lost
    for f, i in zip(frames, (0, 1, 3)):
        assert f.color.shape == (48, 64, 3) and f.depth_m.shape == (48, 64)  # colour resized to depth size
        src = cv2.cvtColor(cv2.imread(str(scene / "color" / f"{i}.jpg")), cv2.COLOR_BGR2RGB)
        resized = cv2.resize(src, (64, 48), interpolation=cv2.INTER_AREA)
        assert np.abs(f.color.astype(int) - resized).mean() < 3  # one more JPEG round
        np.testing.assert_allclose(f.depth_m, _depth(64, 48, i).astype(np.float32) / 1000, atol=1e-6)
        np.testing.assert_allclose(f.K, SCANNET_DEPTH_K)
        np.testing.assert_allclose(f.T_world_camera, _pose(i), atol=1e-9)


def _scannet(tmp_path: Path) -> Path:
    return write_scannet(tmp_path / "scene")


def _sevenscenes(tmp_path: Path) -> Path:
    return write_sevenscenes(tmp_path / "seq-01")


def _replace(path: Path, content: str | None) -> None:
    if content is None:
        path.unlink()
    else:
        path.write_text(content)


# (kind, builder, file to break relative to the folder (None: the folder itself), new content or None to delete)
BAD_INPUTS = {
    "7scenes-missing-folder": ("7scenes", None, None, None),
    "scannet-missing-folder": ("scannet", None, None, None),
    "7scenes-nan-pose": ("7scenes", _sevenscenes, "frame-000001.pose.txt", "1 0 0 0\n0 1 0 nan\n0 0 1 0\n0 0 0 1\n"),
    "7scenes-missing-depth": ("7scenes", _sevenscenes, "frame-000002.depth.png", None),
    "7scenes-missing-pose": ("7scenes", _sevenscenes, "frame-000001.pose.txt", None),
    "7scenes-colour-not-image": ("7scenes", _sevenscenes, "frame-000002.color.png", "this is not a PNG\n"),
    "scannet-nan-pose": ("scannet", _scannet, "pose/1.txt", "1 0 0 0\n0 1 0 0\n0 0 1 NaN\n0 0 0 1\n"),
    "scannet-3x4-pose": ("scannet", _scannet, "pose/3.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n"),
    "scannet-intrinsic-not-number": ("scannet", _scannet, "intrinsic/intrinsic_depth.txt",
                                     "57.7 0 31.8 0\n0 fy 24.2 0\n0 0 1 0\n0 0 0 1\n"),
    "scannet-colour-intrinsic-not-number": ("scannet", _scannet, "intrinsic/intrinsic_color.txt", "117 0 64 x\n"),
    "scannet-colour-not-image": ("scannet", _scannet, "color/3.jpg", "GIF89a nope"),
    "scannet-missing-depth": ("scannet", _scannet, "depth/1.png", None),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_input_is_one_line_and_no_output(cli, tmp_path: Path, case: str) -> None:
    kind, build, rel, content = BAD_INPUTS[case]
    folder = build(tmp_path) if build else tmp_path / "does-not-exist"
    named = folder
    if rel is not None:
        named = folder / rel
        _replace(named, content)
    out = tmp_path / "out" / "s.mcap"
    code, stdout, err = cli("import", kind, folder, "--out", out)
    assert code == 2, (stdout, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(named) in lines[0] and "Traceback" not in err
    assert not out.exists()
    assert not out.with_name(out.name + ".partial").exists()
    assert not any(p.suffix == ".partial" for p in tmp_path.rglob("*"))


@pytest.mark.parametrize("content", [
    pytest.param(b"this is not a JPEG\n", id="text"),
    pytest.param(b"GIF89a nope", id="gif-header"),  # a known signature that fails to decode: OpenCV logs
])
def test_real_stderr_is_one_line(tmp_path: Path, content: bytes) -> None:
    """The CLI in a subprocess, so that output written below Python (OpenCV, libjpeg) is seen too."""
    scene = write_scannet(tmp_path / "scene")
    (scene / "color" / "3.jpg").write_bytes(content)
    env = {k: v for k, v in os.environ.items() if k != "OPENCV_LOG_LEVEL"}
    r = subprocess.run([sys.executable, "-m", "rnrnav", "import", "scannet", str(scene), "--out", str(tmp_path / "s.mcap")],
                       capture_output=True, text=True, timeout=60, env=env, cwd=Path(__file__).resolve().parent.parent)
    assert r.returncode == 2 and "3.jpg" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
