"""Recorder core (queue, drops, signals) and salvage of killed, truncated and damaged recordings."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from recorders.errors import UserInputError
from recorders.recorder import RecorderConfig, record
from recorders.session import topics
from recorders.session.recover import RecoverConfig, recover_session
from recorders.session.reader import FrameConfig, SessionReader
from recorders.session.writer import SessionWriter
from recorders.sources.synthetic import SyntheticSource

REPO = Path(__file__).resolve().parents[1]


def small_source(seconds: float = 2.0) -> SyntheticSource:
    return SyntheticSource(width=160, height=120, seconds=seconds, realtime=False)


def test_offline_recording_keeps_everything(tmp_path):
    src = small_source()
    result = record(src.samples(), tmp_path / "s.mcap", src.info(), RecorderConfig(queue_size=4))
    assert result.complete and result.dropped_frames == 0
    assert result.counts[topics.COLOR] == result.counts[topics.DEPTH] == 60
    assert result.counts[topics.ODOM] == 100
    with SessionReader(result.path) as r:
        assert len(list(r.frames(FrameConfig(require_pose=True)))) == 60


def test_live_recorder_drops_whole_frames_when_the_disk_is_slow(tmp_path, monkeypatch):
    original = SessionWriter.write

    def slow_write(self, sample):
        time.sleep(0.004)
        original(self, sample)

    monkeypatch.setattr(SessionWriter, "write", slow_write)
    src = small_source(1.0)
    result = record(src.samples(), tmp_path / "s.mcap", src.info(), RecorderConfig(queue_size=6, live=True))
    assert result.complete and result.dropped_frames > 0
    kept = result.counts[topics.COLOR]
    assert kept + result.dropped_frames == 30
    assert result.counts[topics.DEPTH] == kept == result.counts[topics.CAMERA_INFO]  # frames drop whole
    assert result.counts[topics.ODOM] == 50  # odometry is never dropped
    with SessionReader(result.path) as r:
        assert r.metadata()[topics.RECORDING_METADATA_NAME]["dropped_frames"] == str(result.dropped_frames)


def test_source_error_leaves_no_file_offline_and_a_partial_live(tmp_path):
    def failing():
        yield from list(small_source(0.5).samples())[:20]
        raise UserInputError("x.png", "is not a readable colour image")

    info = small_source().info()
    with pytest.raises(UserInputError):
        record(failing(), tmp_path / "off.mcap", info, RecorderConfig())
    assert not (tmp_path / "off.mcap").exists() and not (tmp_path / "off.mcap.partial").exists()
    with pytest.raises(UserInputError):
        record(failing(), tmp_path / "live.mcap", info, RecorderConfig(live=True))
    assert not (tmp_path / "live.mcap").exists() and (tmp_path / "live.mcap.partial").exists()


def _start_recording(out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "rnrnav", "record", "synthetic", "--out", str(out),
                             "--seconds", "0", "--resolution", "320x240", "--quiet"],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_bytes(path: Path, n: int, timeout: float = 30.0) -> None:
    t0 = time.time()
    while time.time() - t0 < timeout:
        if path.exists() and path.stat().st_size > n:
            return
        time.sleep(0.05)
    raise AssertionError(f"{path} never grew past {n} bytes")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_finishes_the_file_cleanly(tmp_path, sig):
    out = tmp_path / "s.mcap"
    proc = _start_recording(out)
    _wait_for_bytes(out.with_name("s.mcap.partial"), 3_000_000)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 0, stderr
    assert f"stopped by {sig.name}" in stdout
    assert out.exists() and not out.with_name("s.mcap.partial").exists()
    with SessionReader(out) as r:
        n = r.topic_counts[topics.COLOR]
        assert n > 10 and r.topic_counts[topics.DEPTH] == n
        assert r.metadata()[topics.RECORDING_METADATA_NAME]["stopped_by"] == sig.name


def test_sigkill_mid_recording_is_recovered(tmp_path, cli):
    out = tmp_path / "s.mcap"
    partial = out.with_name("s.mcap.partial")
    proc = _start_recording(out)
    _wait_for_bytes(partial, 6_000_000)
    proc.kill()
    proc.wait(timeout=10)
    assert not out.exists() and partial.exists()
    code, _, err = cli("inspect", partial)
    assert code == 2 and "recover" in err
    code, stdout, _ = cli("recover", partial, "--out", tmp_path / "fixed.mcap")
    assert code == 0, stdout
    with SessionReader(tmp_path / "fixed.mcap") as r:
        assert r.info.source_kind == "synthetic"
        frames = list(r.frames(FrameConfig(require_pose=True)))
    assert len(frames) > 20
    assert all(np.isfinite(f.depth_m).all() for f in frames)
    code, out_text, _ = cli("inspect", tmp_path / "fixed.mcap", "--json")
    assert code == 0 and '"rgbd"' in out_text


@pytest.fixture(scope="module")
def small_session(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("s") / "small.mcap"
    src = small_source(1.0)
    record(src.samples(), path, src.info(), RecorderConfig(chunk_bytes=64 * 1024))
    return path


def test_truncation_at_many_offsets(small_session, tmp_path):
    data = small_session.read_bytes()
    with SessionReader(small_session) as r:
        total = sum(r.topic_counts.values())
    offsets = sorted({0, 4, 8, 9, 30, 100, *np.linspace(200, len(data) - 1, 37).astype(int).tolist()})
    kept_prev = -1
    for off in offsets:
        cut = tmp_path / f"cut_{off}.mcap"
        cut.write_bytes(data[:off])
        with pytest.raises(UserInputError):
            SessionReader(cut).close()
        if off < 8:
            with pytest.raises(UserInputError, match="not an MCAP"):
                recover_session(RecoverConfig(cut, tmp_path / f"fixed_{off}.mcap"))
            continue
        result = recover_session(RecoverConfig(cut, tmp_path / f"fixed_{off}.mcap"))
        assert 0 <= result.messages_kept <= total
        assert result.messages_kept >= kept_prev  # a longer prefix never salvages less
        kept_prev = result.messages_kept
        if result.is_session:
            with SessionReader(result.path) as r:  # the salvage is a finished, readable session
                assert sum(r.topic_counts.values()) == result.messages_kept
    assert kept_prev > 0.8 * total  # a cut near the end keeps nearly everything


def test_recover_skips_a_damaged_chunk_and_keeps_the_rest(small_session, tmp_path):
    data = bytearray(small_session.read_bytes())
    with SessionReader(small_session) as r:
        chunk = sorted(r.summary.chunk_indexes, key=lambda c: c.chunk_start_offset)[2]
        total = sum(r.topic_counts.values())
    mid = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[mid : mid + 64] = bytes(64)
    broken = tmp_path / "damaged.mcap"
    broken.write_bytes(bytes(data))
    result = recover_session(RecoverConfig(broken, tmp_path / "fixed.mcap"))
    assert result.chunks_corrupt == 1
    assert result.chunks_kept == len(r.summary.chunk_indexes) - 1
    assert total * 0.5 < result.messages_kept < total


def test_recover_refuses_to_overwrite_its_input(small_session):
    with pytest.raises(UserInputError, match="must differ"):
        recover_session(RecoverConfig(small_session, small_session, overwrite=True))


def _unfinished(path: Path) -> Path:
    """A live recording's .partial as a SIGKILL leaves it: complete chunks, no summary, no footer."""
    src = small_source(0.5)
    writer = SessionWriter(path, src.info(), chunk_bytes=16 * 1024)
    for s in src.samples():
        for one in (s if isinstance(s, tuple) else (s,)):
            writer.write(one)
    writer.flush()
    return writer.abort(keep_partial=True)


def test_inspect_names_an_unfinished_recording_and_recover(tmp_path, cli):
    """The complaint: `inspect FILE.partial` printed MCAP internals instead of saying what to do."""
    partial = _unfinished(tmp_path / "s.mcap")
    code, out, err = cli("inspect", partial)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "unfinished recording" in err and f"rnrnav recover {partial} --out {tmp_path / 's.mcap'}" in err
    assert "opcode" not in err and "length" not in err  # no MCAP internals


def test_inspect_shows_a_recovered_file_and_what_was_lost(tmp_path, cli):
    partial = _unfinished(tmp_path / "s.mcap")
    code, text, _ = cli("recover", partial, "--out", tmp_path / "fixed.mcap")
    assert code == 0 and "0 trailing bytes" not in text and "no partial record was discarded" in text
    code, text, _ = cli("inspect", tmp_path / "fixed.mcap")
    assert code == 0 and f"recovered by `rnrnav recover` from {partial}" in text
    code, text, _ = cli("inspect", tmp_path / "fixed.mcap", "--json")
    import json

    rec = json.loads(text)["recovered"]
    assert rec["from"] == str(partial) and rec["bytes_discarded"] == 0 and rec["had_footer"] is False
    assert rec["chunks_kept"] > 1 and rec["messages_kept"] > 0
    cut = tmp_path / "cut.mcap.partial"
    cut.write_bytes(partial.read_bytes()[:-100])  # the kill came in the middle of a chunk
    code, text, _ = cli("recover", cut, "--out", tmp_path / "fixed_cut.mcap")
    assert code == 0 and "cut inside a record" in text
    code, text, _ = cli("inspect", tmp_path / "fixed_cut.mcap", "--json")
    assert json.loads(text)["recovered"]["bytes_discarded"] > 0
    assert any("salvaged" in w for w in json.loads(text)["warnings"])


def test_progress_into_a_log_prints_a_line_every_few_seconds():
    """The complaint: with stdout/stderr redirected the progress was silent until the end."""
    import io
    from types import SimpleNamespace

    from recorders.live import ProgressLine

    now = [0.0]
    log = io.StringIO()
    progress = ProgressLine(log, clock=lambda: now[0])
    recorder = SimpleNamespace(accepted={"ColorSample": 0}, dropped_frames=0, bytes_written=0, queue_depth=0)
    for step in range(1, 121):  # 12 s, a callback every 0.1 s
        now[0] = step / 10
        recorder.accepted["ColorSample"] = step
        progress(recorder)
    progress.done()
    lines = log.getvalue().splitlines()
    assert len(lines) == 2 and "\r" not in log.getvalue() and lines[0].split()[0] == "5"
