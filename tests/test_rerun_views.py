"""Rerun across commands: one entity layout (recorders/rerun_layout.py), one blueprint per command, read
back from the written .rrd with Rerun's own reader; --connect streams the same data to a running viewer."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from recorders import rerun_layout as L
from recorders.view import rerun_executable

ENV = {**os.environ, "RERUN_ANALYTICS": "0"}


def entities(rrd: Path) -> dict[str, int]:
    import rerun.chunk as rrc

    rows: dict[str, int] = {}
    for chunk in rrc.RrdReader(str(rrd)).stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    return rows


def views(rrd: Path) -> set[tuple[str, str]]:
    """(view kind, origin) of every view in the recording's blueprint."""
    import rerun.chunk as rrc

    reader = rrc.RrdReader(str(rrd))
    found: dict[str, dict[str, str]] = {}
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            for col, key in (("ViewBlueprint:class_identifier", "kind"), ("ViewBlueprint:space_origin", "origin")):
                if col in batch.schema.names:
                    found.setdefault(chunk.entity_path, {})[key] = str(batch.column(col).to_pylist()[0][0])
    return {(v.get("kind", ""), v.get("origin", "")) for v in found.values()}


def test_build_map_and_localize_log_their_layout_with_their_own_blueprints(sample_session, cli, tmp_path):
    mp, map_rrd = tmp_path / "m.rnrmap", tmp_path / "m.rrd"
    assert cli("build-map", sample_session, "--out", mp, "--every", "6", "--rrd", map_rrd)[0] == 0
    got = entities(map_rrd)
    for name in ("cells", "latent_pca", "weights", "occupancy"):
        assert got.get(f"/{L.MAP}/{name}", 0) == 1
    assert f"/{L.TRAJECTORY}/ground_truth" in got
    assert {("3D", L.WORLD), ("2D", f"{L.MAP}/latent_pca"), ("2D", f"{L.MAP}/occupancy")} <= views(map_rrd)

    run, loc_rrd = tmp_path / "loc", tmp_path / "elsewhere.rrd"
    code, _, err = cli("localize", sample_session, "--map", mp, "--out", run, "--every", "6", "--max-frames", "4",
                       "--rrd", loc_rrd)
    assert code == 0, err
    assert not (run / "localize.rrd").exists()  # --rrd put it where it was asked
    got = entities(loc_rrd)
    for path in (f"{L.LOCALIZATION}/estimate", f"{L.LOCALIZATION}/ground_truth", f"{L.LOCALIZATION}/particles",
                 f"{L.LOCALIZATION_PLOTS}/heatmap", f"{L.LOCALIZATION_PLOTS}/error_m"):
        assert got.get("/" + path) == 4, path
    assert {("2D", f"{L.LOCALIZATION_PLOTS}/heatmap"), ("TimeSeries", L.LOCALIZATION_PLOTS)} <= views(loc_rrd)
    assert ("2D", f"{L.MAP}/latent_pca") not in views(loc_rrd)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_connect_streams_the_recording_to_a_running_viewer(sample_session, cli, tmp_path):
    """A viewer listening on 127.0.0.1 (here one that saves what it receives) gets what the .rrd gets."""
    port, received = _free_port(), tmp_path / "received.rrd"
    server = subprocess.Popen([rerun_executable(), "--bind", "127.0.0.1", "--port", str(port), "--save", str(received)],
                              env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 30
        while time.time() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.2)
        code, _, err = cli("build-map", sample_session, "--out", tmp_path / "m.rnrmap", "--every", "6",
                           "--connect", f"rerun+http://127.0.0.1:{port}/proxy")
        assert code == 0, err
        deadline, size = time.time() + 20, -1
        while time.time() < deadline:  # until the listener has written all it received
            time.sleep(1.0)
            now = received.stat().st_size if received.exists() else 0
            if now and now == size:
                break
            size = now
    finally:
        os.killpg(server.pid, signal.SIGINT)
        server.wait(timeout=20)
    written = entities(tmp_path / "m.rrd")  # --connect alone still writes the recording beside the map
    assert f"/{L.MAP}/cells" in written and entities(received).keys() >= written.keys()


def test_the_served_web_viewer_shows_the_session_in_headless_chromium(sample_session, tmp_path):
    """`rnrnav view --serve` to Debian's chromium: the screenshot shows the viewer with the session's images,
    not the loading page or an empty viewer."""
    import cv2
    import numpy as np
    import pytest

    from tests.helpers.browser import chromium, screenshot

    if chromium() is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium is missing: make test installs it (scripts/install-system-packages.sh)")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    web, grpc = _free_port(), _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "rnrnav", "view", str(sample_session),
                             "--out", str(tmp_path / "s.rrd"), "--serve", "--web-port", str(web), "--grpc-port", str(grpc)],
                            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, start_new_session=True)
    try:
        url = None
        deadline = time.time() + 60
        while url is None and time.time() < deadline:
            line = proc.stdout.readline()
            if "open http://127.0.0.1" in line:
                url = line.split("open ", 1)[1].strip()
        assert url is not None
        shot = cv2.imread(str(screenshot(url, tmp_path / "viewer.png", wait_s=15, timeout_s=120,
                                         until=lambda png: _shows_data(cv2.imdecode(np.frombuffer(png, np.uint8), 1)))))
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=20)
    assert _shows_data(shot), "the viewer never showed the session (loading page or an empty viewer)"


def _shows_data(shot) -> bool:
    """Many colours, and a textured colour panel (the session blueprint's top right): the session's images."""
    import numpy as np

    colours = len(np.unique((shot // 16).reshape(-1, 3), axis=0))
    right = shot[60: shot.shape[0] // 2, shot.shape[1] * 2 // 3:]
    return colours > 300 and float(right.std()) > 30


def test_connect_takes_a_rerun_url_or_says_what_it_expects(sample_session, cli, tmp_path):
    code, _, err = cli("build-map", sample_session, "--out", tmp_path / "m.rnrmap", "--connect", "localhost:9876")
    assert code == 2 and "rerun+http://" in err and len(err.strip().splitlines()) == 1
