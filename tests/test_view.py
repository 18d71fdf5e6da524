"""Rerun: `rnrnav view` writes a loadable .rrd; sessions open in Rerun's own MCAP importer; --serve is local."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections import Counter
from pathlib import Path

from recorders import rerun_bridge
from recorders.recorder import RecorderConfig, record
from recorders.sources.synthetic import SyntheticSource
from recorders.view import rerun_executable

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "RERUN_ANALYTICS": "0"}


def _entity_rows(rrd: Path) -> tuple[Counter, dict[str, set[str]]]:
    import rerun.chunk as rrc

    rows: Counter = Counter()
    columns: dict[str, set[str]] = {}
    for chunk in rrc.RrdReader(str(rrd)).stream():
        rows[chunk.entity_path] += chunk.num_rows
        columns.setdefault(chunk.entity_path, set()).update(chunk.to_record_batch().schema.names)
    return rows, columns


def test_view_writes_camera_images_depth_and_trajectory(sample_session, tmp_path, cli):
    rrd = tmp_path / "s.rrd"
    code, out, err = cli("view", sample_session, "--out", rrd)
    assert code == 0, err
    rows, columns = _entity_rows(rrd)
    assert rows["/" + rerun_bridge.RGB] == 36 and "EncodedImage:blob" in columns["/" + rerun_bridge.RGB]
    assert rows["/" + rerun_bridge.DEPTH] == 36 and "DepthImage:meter" in columns["/" + rerun_bridge.DEPTH]
    assert rows["/" + rerun_bridge.CAMERA] == 36 and "Transform3D:translation" in columns["/" + rerun_bridge.CAMERA]
    assert "Pinhole:image_from_camera" in columns["/" + rerun_bridge.IMAGE]
    assert "LineStrips3D:strips" in columns["/world/trajectory/ground_truth"]
    verify = subprocess.run([rerun_executable(), "rrd", "verify", str(rrd)], capture_output=True, text=True, env=ENV)
    assert verify.returncode == 0, verify.stderr


def test_view_shows_odometry_aligned_to_the_world(tmp_path, cli):
    src = SyntheticSource(width=160, height=120, seconds=2.0, realtime=False)
    session = tmp_path / "syn.mcap"
    record(src.samples(), session, src.info(), RecorderConfig())
    rrd = tmp_path / "syn.rrd"
    assert cli("view", session, "--out", rrd, "--every", "5")[0] == 0
    rows, columns = _entity_rows(rrd)
    assert "LineStrips3D:strips" in columns["/world/trajectory/odometry"]
    assert rows["/" + rerun_bridge.RGB] == 12


def test_session_opens_in_rerun_mcap_importer(sample_session, tmp_path):
    """`rerun s.mcap` uses this importer: it must decode colour, depth and poses without errors."""
    rrd = tmp_path / "converted.rrd"
    proc = subprocess.run([rerun_executable(), "mcap", "convert", str(sample_session), "-o", str(rrd),
                           "--application-id", "rnrnav"], capture_output=True, text=True, env=ENV, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "ERROR" not in proc.stderr and "WARN" not in proc.stderr, proc.stderr
    rows, columns = _entity_rows(rrd)
    assert "DepthImage:buffer" in columns["/camera/depth/image_raw"]
    assert "EncodedImage:blob" in columns["/camera/color/image_raw/compressed"]
    assert rows["/camera/color/image_raw/compressed"] >= 36
    check = subprocess.run([rerun_executable(), "mcap", "check", str(sample_session)], capture_output=True,
                           text=True, env=ENV, timeout=120)
    assert check.returncode == 0 and "error" not in check.stdout.lower()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listeners(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp) listening on `port`."""
    out = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            addr, state = fields[1], fields[3]
            if state == "0A" and int(addr.rsplit(":", 1)[1], 16) == port:
                out.add(addr.rsplit(":", 1)[0])
    return out


def test_serve_binds_to_localhost_only(sample_session, tmp_path, cli):
    rrd = tmp_path / "s.rrd"
    assert cli("view", sample_session, "--out", rrd)[0] == 0
    web, grpc = _free_port(), _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "rnrnav", "view", str(sample_session), "--out", str(rrd),
                             "--force", "--serve", "--web-port", str(web), "--grpc-port", str(grpc)],
                            cwd=REPO, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not (_listeners(web) and _listeners(grpc)):
            time.sleep(0.2)
        assert _listeners(web) == {"0100007F"} and _listeners(grpc) == {"0100007F"}  # 127.0.0.1 only
        with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as resp:
            assert resp.status == 200
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    deadline = time.time() + 10
    while time.time() < deadline and (_listeners(web) or _listeners(grpc)):
        time.sleep(0.2)
    assert not _listeners(web) and not _listeners(grpc)  # the wrapper and its viewer child are gone


def _strip(rrd: Path, entity: str):
    import numpy as np
    import rerun.chunk as rrc

    for chunk in rrc.RrdReader(str(rrd)).stream():
        if chunk.entity_path == entity:
            return np.array(chunk.to_record_batch().column("LineStrips3D:strips").to_pylist()[0][0])
    return None


def _gt_positions():
    from recorders.sources.text_formats import read_tum_trajectory
    from tests.conftest import SAMPLE

    return read_tum_trajectory(SAMPLE / "groundtruth.txt").positions


def test_recovered_trajectory_is_drawn_aligned_to_the_ground_truth(sample_session, tmp_path, cli):
    """The complaint: `poses --rrd` and `view posed.mcap` drew orb (starting at the identity) and the ground
    truth in one frame without alignment (154 degrees and 2.75 m apart on teddy)."""
    import numpy as np

    posed, rrd = tmp_path / "posed.mcap", tmp_path / "poses.rrd"
    assert cli("poses", sample_session, "--out", posed, "--rrd", rrd)[0] == 0
    gt = _gt_positions()
    name = "/world/trajectory/" + rerun_bridge.aligned_name("orb", "ground_truth")
    for path in (rrd, tmp_path / "view.rrd"):
        if path.name == "view.rrd":
            assert cli("view", posed, "--out", path, "--pose-source", "orb")[0] == 0
        orb = _strip(path, name)
        assert orb is not None and _strip(path, "/world/trajectory/orb") is None
        nearest = np.min(np.linalg.norm(orb[:, None, :] - gt[None, :, :], axis=2), axis=1)
        assert np.median(nearest) < 0.05  # on top of the ground truth, not 2 m away
    import rerun.chunk as rrc

    camera = np.array([t for chunk in rrc.RrdReader(str(tmp_path / "view.rrd")).stream()
                       if chunk.entity_path == "/" + rerun_bridge.CAMERA
                       for t in chunk.to_record_batch().column("Transform3D:translation").to_pylist()]).reshape(-1, 3)
    assert len(camera) >= 34  # the camera, posed by orb, is drawn aligned too
    assert np.median(np.min(np.linalg.norm(camera[:, None, :] - gt[None, :, :], axis=2), axis=1)) < 0.05


def test_serve_prints_the_whole_viewer_url_and_the_ports_to_forward():
    """The complaint: `view --serve` printed http://127.0.0.1:9090 alone (an empty viewer) and no ports."""
    from urllib.parse import parse_qs, urlparse

    from recorders.view import serve_instructions

    text = serve_instructions(Path("s.rrd"), 9090, 9876)
    url = next(w for w in text.split() if w.startswith("http://"))
    assert parse_qs(urlparse(url).query)["url"] == ["rerun+http://127.0.0.1:9876/proxy"]
    assert "-L 9090:127.0.0.1:9090" in text and "-L 9876:127.0.0.1:9876" in text
