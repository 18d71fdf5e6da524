"""`rnrnav record kinect`: the Kinect v1 recorder, exercised through libfreenect's own fakenect replay.

The dump is made from real TUM fr3_teddy frames (colour as is, depth taken back to raw IR
disparity), replayed by fakenect through our ctypes binding of libfreenect_sync, and the frames
in the session are compared with the originals.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from recorders.errors import UserInputError
from recorders.kinect import usb
from recorders.kinect.calibration import (
    KinectCalibration,
    disparity_to_m,
    m_to_disparity,
    register_disparity,
    unregister_depth,
)
from recorders.kinect.device_clock import DeviceClock
from recorders.kinect.fakenect_dump import read_index, write_dump
from recorders.kinect.freenect_sync import find_fakenect_library
from recorders.session import topics
from recorders.session.reader import SessionReader
from recorders.kinect.frames import downscale_depth, mount_transform
from tests.conftest import shared
from recorders.sources.kinect import STALL_TIMEOUT_S
from tests.helpers.fake_kinect import FakeKinect
from tests.helpers.fakenect_teddy import write_teddy_dump

REPO = Path(__file__).resolve().parents[1]


def needs_fakenect() -> None:
    if find_fakenect_library() is None:
        if os.environ.get("CI") == "true":
            pytest.fail("libfreenect0.5 (fakenect) must be installed under CI: .ci/run installs it")
        pytest.skip("libfreenect0.5 is not installed")


def rnrnav(*args: object, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    """One rnrnav process per recording: libfreenect binds one backend per process."""
    return subprocess.run([sys.executable, "-m", "rnrnav.cli", *map(str, args)], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, **(env or {})})


@pytest.fixture(scope="module")
def teddy_dump(tmp_path_factory):
    tum = shared("tum_fr3_teddy_200")
    return write_teddy_dump(tum, tmp_path_factory.mktemp("fakenect") / "dump", n=45)


def depth_agreement(got_mm: np.ndarray, want_mm: np.ndarray) -> tuple[float, float]:
    """(fraction of the original's readings that came back, median relative error where both read)."""
    both = (got_mm > 0) & (want_mm > 0)
    covered = both.sum() / max(1, (want_mm > 0).sum())
    rel = np.abs(got_mm[both].astype(float) - want_mm[both]) / want_mm[both]
    return float(covered), float(np.median(rel))


def check_against_originals(session: Path, colors, depths, min_frames: int) -> dict:
    originals_c = dict(colors)
    originals_d = dict(depths)
    with SessionReader(session) as reader:
        assert reader.info.source_kind == "kinect" and reader.info.camera_model == "kinect_v1"
        infos = reader.camera_infos()
        assert np.allclose(infos[0].K, KinectCalibration().K_color) and (infos[0].width, infos[0].height) == (640, 480)
        mount = reader.static_transform()
        assert mount is not None and np.allclose(mount[:3, 3], [0.1, 0.0, 0.5])
        frames = list(reader.frames())
    coverage, errors = [], []
    for f in frames:
        assert f.stamp_ns in originals_c, "a colour frame with a stamp the dump does not have"
        assert np.array_equal(f.color, originals_c[f.stamp_ns]), "colour changed on the way"
        assert f.depth_stamp_ns in originals_d
        cov, err = depth_agreement(np.round(f.depth_m * 1000).astype(np.uint16), originals_d[f.depth_stamp_ns])
        coverage.append(cov)
        errors.append(err)
    assert len(frames) >= min_frames
    return {"frames": len(frames), "coverage": min(coverage), "median_rel_error": max(errors)}


def test_fakenect_replay_records_the_original_frames(teddy_dump, tmp_path):
    needs_fakenect()
    dump, colors, depths = teddy_dump
    out = tmp_path / "kinect.mcap"
    run = rnrnav("record", "kinect", "--replay", dump, "--out", out, "--color-format", "png", "--json")
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert result["complete"] and out.exists() and not Path(str(out) + ".partial").exists()
    # fakenect replays in real time and stops 0.15 s before its end; a slow loop misses frames
    stats = check_against_originals(out, colors, depths, min_frames=int(0.4 * len(colors)))
    assert stats["coverage"] > 0.9 and stats["median_rel_error"] < 0.01, stats
    replay = result["replay"]
    print("replay", stats, replay)
    assert_every_frame_accounted(result, 2 * len(colors))
    inspect = rnrnav("inspect", out, "--json")
    recording = json.loads(inspect.stdout)["recording"]
    assert recording["driver_missed_frames"] == replay["driver_missed"] and recording["dropped_frames"] == 0


def assert_every_frame_accounted(result: dict, in_dump: int) -> None:
    replay = result["replay"]
    assert replay["in_dump"] == in_dump
    assert replay["recorded"] == result["counts"][topics.COLOR] + result["counts"][topics.DEPTH]
    assert replay["recorded"] + replay["driver_missed"] + replay["tail_not_replayed"] == in_dump
    assert result["driver_missed_frames"] == replay["driver_missed"]


def test_import_fakenect_dump_keeps_every_frame(teddy_dump, tmp_path, cli):
    dump, colors, depths = teddy_dump
    out = tmp_path / "imported.mcap"
    code, text, err = cli("import", "fakenect", dump, "--out", out, "--color-format", "png", "--json")
    assert code == 0, err
    counts = json.loads(text)["counts"]
    assert counts[topics.COLOR] == len(colors) and counts[topics.DEPTH] == len(depths)
    stats = check_against_originals(out, colors, depths, min_frames=len(colors) - 2)
    print("import", stats)
    assert stats["coverage"] > 0.9 and stats["median_rel_error"] < 0.01, stats


@pytest.fixture(scope="module")
def long_dump(tmp_path_factory):
    return write_teddy_dump(shared("tum_fr3_teddy_200"), tmp_path_factory.mktemp("fakenect") / "long", n=120)[0]


def start_recording(dump: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "rnrnav.cli", "record", "kinect", "--replay", str(dump),
                             "--out", str(out), "--json"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def test_sigint_finishes_a_kinect_recording_cleanly(long_dump, tmp_path):
    needs_fakenect()
    out = tmp_path / "k.mcap"
    proc = start_recording(long_dump, out)  # 4 s of replay
    time.sleep(2.5)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    result = json.loads(stdout)
    assert result["stopped_by"] == "SIGINT" and result["complete"] and 5 < result["counts"][topics.COLOR] < 120
    assert_every_frame_accounted(result, 240)
    assert result["replay"]["tail_not_replayed"] > 0  # stopped well before the end
    with SessionReader(out) as reader:
        assert len(reader.stamps(topics.COLOR)) == result["counts"][topics.COLOR]


def killed_mid_recording(dump: Path, out: Path) -> Path:
    """SIGKILL a replay recording after 3 s; returns the `.partial` it left."""
    proc = start_recording(dump, out)
    time.sleep(3.0)
    proc.kill()
    proc.communicate(timeout=30)
    return Path(str(out) + ".partial")


def test_sigkill_leaves_a_recoverable_partial(long_dump, tmp_path, cli):
    needs_fakenect()
    out = tmp_path / "k.mcap"
    partial = killed_mid_recording(long_dump, out)
    assert not out.exists() and partial.exists()
    code, _, err = cli("recover", partial, "--out", tmp_path / "recovered.mcap")
    assert code == 0, err
    with SessionReader(tmp_path / "recovered.mcap") as reader:
        assert reader.info.source_kind == "kinect" and len(reader.stamps(topics.COLOR)) >= 10


def test_missing_device_library_and_bad_dump_are_one_line_exit_2(tmp_path, teddy_dump):
    out = tmp_path / "x.mcap"
    run = rnrnav("record", "kinect", "--out", out)  # no Kinect on this machine
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and "Kinect" in run.stderr, run.stderr
    assert run.stdout == "" and not out.exists() and not Path(str(out) + ".partial").exists()
    cases = [
        ({"RNRNAV_FREENECT_SYNC": str(tmp_path / "libfreenect_sync.so")}, [], "libfreenect is not installed"),
        ({"RNRNAV_FAKENECT_LIBRARY": str(tmp_path / "none.so")}, ["--replay", teddy_dump[0]],
         "fakenect replay library not found"),
        ({}, ["--replay", tmp_path], "no INDEX.txt"),
        ({}, ["--resolution", "1280x1024"], "640x480"),
        ({}, ["--seconds", "nan"], "--seconds"),
        ({}, ["--index", "-1"], "--index"),
        ({}, ["--intrinsics", "0,0,320,240"], "--intrinsics"),
        ({}, ["--replay", teddy_dump[0], "--depth-mode", "registered"], "raw disparity only"),
    ]
    for env, extra, expected in cases:
        run = rnrnav("record", "kinect", "--out", out, *extra, env=env)
        assert run.returncode == 2 and expected in run.stderr, (extra, run.stderr)
        assert len(run.stderr.strip().splitlines()) == 1 and "Traceback" not in run.stderr, run.stderr
        assert not out.exists() and not Path(str(out) + ".partial").exists()


def test_outputs_that_would_lose_data_are_refused(tmp_path, teddy_dump, cli):
    (tmp_path / "dir.mcap").mkdir()
    code, _, err = cli("record", "kinect", "--replay", teddy_dump[0], "--out", tmp_path / "dir.mcap", "--force")
    assert code == 2 and "is a directory" in err
    crashed = tmp_path / "lab.mcap.partial"
    crashed.write_bytes(b"what a crashed recording left")
    code, _, err = cli("record", "kinect", "--replay", teddy_dump[0], "--out", tmp_path / "lab.mcap", "--force")
    assert code == 2 and "rnrnav recover" in err and str(crashed) in err
    code, _, err = cli("import", "fakenect", teddy_dump[0], "--out", tmp_path / "lab.mcap", "--force")
    assert code == 2 and "unfinished live recording" in err
    assert crashed.read_bytes() == b"what a crashed recording left"


def test_replay_of_a_dump_with_a_late_last_frame_does_not_crash(tmp_path):
    """fakenect frees its buffers at the end of the index: a last frame long after the others must not
    be waited for (it would be delivered just as the buffers go)."""
    needs_fakenect()
    rgb = np.zeros((480, 640, 3), np.uint8)
    raw = np.full((480, 640), 700, np.uint16)
    t0, frames = 1_700_000_000 * 10**9, []
    for i in range(30):
        t = t0 + i * 33_333_333
        frames += [("r", t, 1000 + 2 * i, rgb), ("d", t + 1_000_000, 1001 + 2 * i, raw)]
    frames.append(("r", t0 + 30 * 33_333_333 + 500_000_000, 5000, rgb))
    dump = write_dump(tmp_path / "gap", frames)
    for attempt in range(2):
        out = tmp_path / f"g{attempt}.mcap"
        run = rnrnav("record", "kinect", "--replay", dump, "--out", out, "--json")
        assert run.returncode == 0, run.stderr
        result = json.loads(run.stdout)
        assert_every_frame_accounted(result, 61)
        assert result["replay"]["tail_not_replayed"] >= 1


def test_truncated_dump_frame_is_named(tmp_path):
    rgb = np.zeros((480, 640, 3), np.uint8)
    raw = np.full((480, 640), 700, np.uint16)
    dump = write_dump(tmp_path / "d", [("r", 10**9, 10, rgb), ("d", 10**9 + 10**7, 11, raw)])
    depth_file = next(dump.glob("d-*.pgm"))
    depth_file.write_bytes(depth_file.read_bytes()[:-100])
    with pytest.raises(UserInputError, match="truncated") as info:
        read_index(dump)
    assert depth_file.name in str(info.value)


def test_usb_check_names_missing_device_and_permission(tmp_path, monkeypatch):
    sysfs, devfs = tmp_path / "sys", tmp_path / "dev"
    sysfs.mkdir()
    with pytest.raises(UserInputError, match="no Kinect v1 on USB"):
        usb.check_kinect(0, sysfs, devfs)
    dev = sysfs / "1-1.2"
    dev.mkdir()
    for name, value in {"idVendor": "045e", "idProduct": "02ae", "busnum": "1", "devnum": "7"}.items():
        (dev / name).write_text(value + "\n")
    node = devfs / "001" / "007"
    node.parent.mkdir(parents=True)
    node.write_bytes(b"")
    assert usb.check_kinect(0, sysfs, devfs).node == node
    with pytest.raises(UserInputError, match="only 1 found"):
        usb.check_kinect(1, sysfs, devfs)
    monkeypatch.setattr(usb.os, "access", lambda path, mode: Path(path) != node)
    with pytest.raises(UserInputError, match="no permission") as info:
        usb.check_kinect(0, sysfs, devfs)
    assert str(node) in str(info.value) and "udev" in str(info.value)


def test_disparity_conversion_round_trips_within_one_step():
    z = np.linspace(0.5, 4.5, 2000)
    back = disparity_to_m(m_to_disparity(z))
    step = z ** 2 * abs(-0.0030711016)  # dz per disparity unit
    assert np.all(np.abs(back - z) <= 0.51 * step)  # half a disparity step (the fit is slightly nonlinear)
    assert disparity_to_m(np.array([2047, 1200]))[0] == 0 and disparity_to_m(np.array([1200]))[0] == 0


def test_registration_shifts_by_the_baseline_parallax():
    cal = KinectCalibration()
    depth_mm = np.zeros((480, 640), np.uint16)
    depth_mm[200:280, 300:340] = 1000  # a 1 m patch in front of a 3 m wall
    depth_mm[depth_mm == 0] = 3000
    raw = unregister_depth(depth_mm, cal)
    back = register_disparity(raw, cal)
    assert abs(int(back[240, 320]) - 1000) < 10 and abs(int(back[100, 100]) - 3000) < 40
    # the patch moved in the IR image by the parallax of a 2.5 cm baseline: fx b / z pixels at 1 m vs 3 m
    ir_depth = disparity_to_m(raw)
    cols = np.nonzero(np.abs(ir_depth[240] - 1.0) < 0.02)[0]
    expected_left = cal.ir_cx + (300 - cal.color_cx) / cal.color_fx * cal.ir_fx + cal.ir_fx * 0.025 / 1.0
    assert abs(cols.min() - expected_left) <= 1.5


def test_device_clock_recovers_frame_times_through_latency_and_wrap():
    rng = np.random.default_rng(0)
    clock = DeviceClock()
    tick_hz = 60e6
    t_true = np.arange(0, 20, 1 / 30.0)  # 20 s of 30 Hz frames
    ts = ((2**32 - 200_000_000) + (t_true * tick_hz).astype(np.int64)) % 2**32  # wraps after ~3.3 s
    receipt = t_true + 0.002 + rng.exponential(0.012, len(t_true))  # 2 ms minimum, jittery buffering
    unwrapped = [clock.observe(int(a), int(r * 1e9)) for a, r in zip(ts, receipt)]
    assert clock.ready
    stamps = np.array([clock.stamp_ns(u) for u in unwrapped]) / 1e9
    err = stamps - (t_true + 0.002)
    assert np.abs(err).max() < 0.002, np.abs(err).max()  # vs up to 60 ms of receipt jitter


def test_downscaled_depth_takes_block_medians_not_zeros():
    d = np.array([[1000, 1010, 0, 0, 900, 0], [1020, 0, 0, 2000, 950, 0]], np.uint16)
    assert downscale_depth(d, 2).tolist() == [[1010, 0, 0]]  # 3 of 4 read; 1 of 4; exactly half: no reading


def test_mount_looks_forward_and_pitches_down():
    T = mount_transform(0.1, 0.02, 0.5, np.radians(10))
    z_axis = T[:3, 2]
    assert z_axis[0] > 0.98 and z_axis[2] < -0.17  # optical z forward and down
    assert np.allclose(T[:3, 0], [0, -1, 0])  # optical x to the robot's right
    assert T[2, 1] < -0.98  # optical y (image down) points down
    assert np.allclose(T[:3, 3], [0.1, 0.02, 0.5]) and np.isclose(np.linalg.det(T[:3, :3]), 1.0)


# -- the live path, with a stand-in for libfreenect_sync ----------------------------------------

def record_fake(tmp_path: Path, fake, seconds: float = 0.0):
    from recorders.live import LiveRecordConfig, record_live
    from recorders.sources.kinect import RECORDER_QUEUE_SAMPLES, KinectConfig, KinectSource

    source = KinectSource(KinectConfig(seconds=seconds), device_factory=lambda: fake).open()
    result = record_live(source, LiveRecordConfig(tmp_path / "live.mcap", queue_size=RECORDER_QUEUE_SAMPLES,
                                                  progress=False))
    source.close()
    return source, result


def test_live_stamps_follow_the_device_clock_and_count_driver_skips(tmp_path):
    fake = FakeKinect(skip_every=20, jitter_s=0.015)
    source, result = record_fake(tmp_path, fake, seconds=1.5)
    assert result.complete and fake.closed
    with SessionReader(result.path) as reader:
        color, depth = reader.stamps(topics.COLOR), reader.stamps(topics.DEPTH)
    # colour frames are stamped at their capture time (plus the fitted minimum latency of 2 ms)
    # although each fetch returned 0-15 ms late: the stamps beat the receipt times
    captured = np.array(sorted((t, r) for _, t, r in fake.captured["r"]))
    k = np.clip(np.searchsorted(captured[:, 0], color / 1e9 - 0.002), 1, len(captured) - 1)
    k = np.where(np.abs(captured[k - 1, 0] - (color / 1e9 - 0.002)) < np.abs(captured[k, 0] - (color / 1e9 - 0.002)),
                 k - 1, k)
    err_ms = (color / 1e9 - captured[k, 0]) * 1e3
    receipt_ms = (captured[k, 1] - captured[k, 0]) * 1e3
    jitter_ms = np.abs(err_ms - np.median(err_ms))
    print("live clock: latency ms", np.median(err_ms), "jitter max", jitter_ms.max(), "receipt latency median",
          np.median(receipt_ms), "max", receipt_ms.max())
    # about the least-delayed receipt's latency, far below the typical one, and little scatter around it
    assert 0 < np.median(err_ms) <= receipt_ms.min() + 3.0 and jitter_ms.max() < 5.0, err_ms
    assert np.median(err_ms) < 0.5 * np.median(receipt_ms)
    assert result.dropped_frames == 0  # the held-back first second is handed over without drops
    assert 1.4 < (color[-1] - color[0]) / 1e9 < 1.55 and len(color) >= 40 and len(depth) >= 40
    assert np.all(np.diff(color) > 0) and np.median(np.diff(depth)) / 1e9 == pytest.approx(1 / 30, rel=0.02)
    # colour and depth are 11 ms apart in the fake: association pairs them
    nearest_depth = np.min(np.abs(depth[None, :] - color[:, None]), axis=1)
    assert np.median(nearest_depth) / 1e6 == pytest.approx(11, abs=1.5)
    assert source.driver_missed >= fake.skipped - 1 and source.driver_missed > 0


def test_a_kinect_that_goes_silent_finishes_the_session(tmp_path, capfd):
    fake = FakeKinect(stall_after=40)
    t = time.monotonic()
    source, result = record_fake(tmp_path, fake)
    assert time.monotonic() - t < 1.33 + STALL_TIMEOUT_S + 2.0  # not stuck in the blocked call
    assert result.complete
    with SessionReader(result.path) as reader:
        assert len(reader.stamps(topics.COLOR)) >= 35
    assert "stopped delivering frames" in capfd.readouterr().err


def test_timestamps_that_never_advance_are_refused_before_any_file(tmp_path, monkeypatch):
    import recorders.sources.kinect as kinect_source

    monkeypatch.setattr(kinect_source, "CLOCK_FIT_TIMEOUT_S", 0.8)
    with pytest.raises(UserInputError, match="do not advance"):
        record_fake(tmp_path, FakeKinect(constant_ts=True))
    assert list(tmp_path.iterdir()) == []


def test_device_clock_keeps_refitting_through_thinning_and_a_host_clock_slew():
    rng = np.random.default_rng(1)
    clock = DeviceClock(max_points=1500)  # thinning starts after ~25 s of 60 frames/s
    t = np.arange(0, 300, 1 / 60.0)  # 5 minutes of colour + depth
    host = t + np.where(t > 150, (t - 150) * 20e-6, 0.0)  # the host clock runs 20 ppm fast after 150 s
    worst = 0.0
    for k, (ti, hi) in enumerate(zip(t, host)):
        u = clock.observe(int(ti * 60e6) % 2**32, int((hi + 0.002 + rng.exponential(0.008)) * 1e9))
        if k > 600 and k % 97 == 0:
            worst = max(worst, abs(clock.stamp_ns(u) / 1e9 - hi - 0.002))
    assert worst < 0.004, worst  # 20 ppm over 150 s is 3 ms: followed, not left to build up


def test_a_kinect_that_never_sends_a_frame_is_one_error_and_leaves_stdout_alone(tmp_path, monkeypatch):
    import recorders.sources.kinect as kinect_source

    monkeypatch.setattr(kinect_source, "FIRST_FRAME_TIMEOUT_S", 0.5)
    before = os.fstat(1)
    with pytest.raises(UserInputError, match="no frame came in"):
        record_fake(tmp_path, FakeKinect(stall_after=0))
    after = os.fstat(1)
    assert (before.st_ino, before.st_dev) == (after.st_ino, after.st_dev)
    assert list(tmp_path.iterdir()) == []


def test_recover_a_partial_into_the_name_it_was_recording_to(long_dump, tmp_path, cli):
    needs_fakenect()
    out = tmp_path / "lab.mcap"
    partial = killed_mid_recording(long_dump, out)
    size = partial.stat().st_size
    code, _, err = cli("recover", partial, "--out", out)  # the documented command
    assert code == 0, err
    assert partial.stat().st_size == size  # the input is never touched
    with SessionReader(out) as reader:
        assert len(reader.stamps(topics.COLOR)) >= 10
    code, _, err = cli("record", "kinect", "--replay", long_dump, "--out", out, "--force")
    assert code == 2 and "unfinished live recording" in err  # until the .partial is moved away


def test_an_unfinished_import_is_simply_replaced(tmp_path, cli):
    from recorders.session.info import SessionInfo
    from recorders.session.writer import SessionWriter

    out = tmp_path / "s.mcap"
    w = SessionWriter(out, SessionInfo(source_kind="tum"))
    w.abort(keep_partial=True)  # as a killed import leaves it
    assert Path(str(out) + ".partial").exists()
    code, _, err = cli("import", "tum", REPO / "samples" / "tum_fr3_teddy_36", "--out", out)
    assert code == 0, err
    assert out.exists() and not Path(str(out) + ".partial").exists()
