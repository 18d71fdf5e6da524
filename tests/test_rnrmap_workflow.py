"""Training (resume, data-parallel), checkpoints, build-map, render and eval-render, end to end on tiny models."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from recorders.errors import UserInputError
from recorders.sim.source import SimConfig, record_simulation
from tests.helpers.tiny_model import TINY
from workbench.rnrmap.checkpoint import load_checkpoint
from workbench.rnrmap.mapfile import OCC_FREE, OCC_OCCUPIED, RNRMap
from workbench.rnrmap.training import TrainConfig, train_autoencoder

REPO = Path(__file__).resolve().parents[1]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("rnr") / "syn.mcap"
    record_simulation(SimConfig("apartment:2", "random", 3.0, 0, 160, 120), path)  # lab is an evaluation world
    return path


def _train(session: Path, out: Path, variant: str = "rnrmap++", steps: int = 2):
    return train_autoencoder(TrainConfig((session,), out, variant, steps=steps, every=2, rerun=False,
                                         model_overrides=TINY, checkpoint_every=1))


@pytest.fixture(scope="module")
def checkpoints(session, tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("ckpt")
    return {v: _train(session, root / v.replace("+", "p"), v).out for v in ("rnrmap", "weight", "pe", "rnrmap++")}


def test_training_resumes_where_it_stopped(session, tmp_path):
    first = _train(session, tmp_path / "run", steps=2)
    assert first.resumed_from == 0
    second = _train(session, tmp_path / "run", steps=4)
    assert second.resumed_from == 2
    rows = (tmp_path / "run" / "loss.csv").read_text().strip().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["1", "2", "3", "4"]
    model, manifest = load_checkpoint(tmp_path / "run", expect_variant="rnrmap++")
    assert manifest["meta"]["steps"] == 4 and np.isfinite(manifest["meta"]["final_loss"])


def test_checkpoint_errors_are_clear(checkpoints, tmp_path, cli, session):
    with pytest.raises(UserInputError, match="variant 'rnrmap', expected 'pe'"):
        load_checkpoint(checkpoints["rnrmap"], expect_variant="pe")
    bad = tmp_path / "bad"
    bad.mkdir()
    for name in ("checkpoint.json", "model.safetensors"):
        (bad / name).write_bytes((checkpoints["pe"] / name).read_bytes())
    data = bytearray((bad / "model.safetensors").read_bytes())
    data[-5] ^= 0xFF
    (bad / "model.safetensors").write_bytes(bytes(data))
    code, _, err = cli("build-map", session, "--model", bad, "--out", tmp_path / "m.rnrmap")
    assert code == 2 and "sha256" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "m.rnrmap").exists()
    code, _, err = cli("build-map", session, "--model", tmp_path / "nothing", "--out", tmp_path / "m.rnrmap")
    assert code == 2 and "no such checkpoint" in err


def test_build_map_then_render(checkpoints, session, tmp_path, cli):
    out = tmp_path / "syn.rnrmap"
    code, text, err = cli("build-map", session, "--model", checkpoints["rnrmap++"], "--every", "5", "--out", out,
                          "--rrd", tmp_path / "map.rrd", "--json")
    assert code == 0, err
    result = json.loads(text)
    assert result["frames"] == 19 and result["cells_observed"] > 20  # 91 frames, every 5th
    assert result["gravity"]["method"] == "level" and 0 <= result["points_outside_share"] < 0.01
    mode = 0o666 & ~_umask()
    assert out.stat().st_mode & 0o777 == mode  # colleagues on a shared machine can read maps and checkpoints
    assert (checkpoints["rnrmap++"] / "model.safetensors").stat().st_mode & 0o777 == mode
    rnr = RNRMap.load(out)
    assert rnr.M.shape == (8, 128, 128) and rnr.info["pose_source"] == "ground_truth" and rnr.info["variant"] == "rnrmap++"
    assert (rnr.occupancy == OCC_OCCUPIED).any() and (rnr.occupancy == OCC_FREE).any()
    assert (tmp_path / "map.rrd").stat().st_size > 0
    img = tmp_path / "view.png"
    pose = ["5.0", "4.0", "0.5", "-0.5", "0.5", "-0.5", "0.5"]  # optical z along world +x
    code, _, err = cli("render", out, "--pose", *pose, "--model", checkpoints["rnrmap++"], "--size", "160x120",
                       "--intrinsics", "131,131,79.5,59.5", "--out", img)
    assert code == 0, err
    assert cv2.imread(str(img)).shape == (120, 160, 3)
    code, _, err = cli("render", out, "--pose", *pose, "--model", checkpoints["pe"], "--out", tmp_path / "other.png")
    assert code == 2 and "did not build the map" in err  # a map from another model
    code, _, err = cli("render", out, "--pose", *pose, "--model", checkpoints["rnrmap++"], "--out", img)
    assert code == 2 and "already exists" in err  # like every other command: no silent overwrite


def test_render_defaults_to_the_session_camera_and_renders_session_frames(checkpoints, session, tmp_path, cli):
    out = tmp_path / "syn.rnrmap"
    assert cli("build-map", session, "--model", checkpoints["rnrmap++"], "--every", "5", "--out", out)[0] == 0
    big, small = tmp_path / "big.png", tmp_path / "small.png"
    ckpt = ["--model", checkpoints["rnrmap++"]]
    assert cli("render", out, "--frame", "10", *ckpt, "--out", big)[0] == 0
    assert cli("render", out, "--frame", "10", *ckpt, "--size", "80x60", "--out", small)[0] == 0
    a, b = cv2.imread(str(big)), cv2.imread(str(small))
    assert a.shape == (120, 160, 3) and b.shape == (60, 80, 3)  # the session's own 160x120 camera by default
    # the same view, smaller (not a zoomed quarter): the big render shrunk matches the small one
    diff = np.abs(cv2.resize(a, (80, 60), interpolation=cv2.INTER_AREA).astype(float) - b.astype(float)).mean()
    assert diff < 12, diff
    code, _, err = cli("render", out, "--frame", "100000", *ckpt, "--out", tmp_path / "x.png")
    assert code == 2 and "posed RGB-D frames" in err


@pytest.mark.parametrize("args, message", [
    (["--size", "0x0"], "8 to 4096"), (["--size", "640"], "WIDTHxHEIGHT"), (["--size", "8000x6000"], "8 to 4096"),
    (["--size", "4000x3000", "--intrinsics", "525,525,2000,1500"], "rays"),
    (["--intrinsics", "1,2,3"], "FX,FY,CX,CY")])
def test_render_refuses_bad_cameras_in_one_line(checkpoints, session, tmp_path, cli, args, message):
    out = tmp_path / "syn.rnrmap"
    assert cli("build-map", session, "--model", checkpoints["rnrmap++"], "--every", "9", "--out", out)[0] == 0
    code, _, err = cli("render", out, "--frame", "0", "--model", checkpoints["rnrmap++"], *args, "--out", tmp_path / "v.png")
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "v.png").exists()


def test_render_refuses_a_zero_quaternion_and_warns_far_from_the_map(checkpoints, session, tmp_path, cli):
    out = tmp_path / "syn.rnrmap"
    assert cli("build-map", session, "--model", checkpoints["rnrmap++"], "--every", "9", "--out", out)[0] == 0
    ckpt = ["--model", checkpoints["rnrmap++"]]
    code, _, err = cli("render", out, "--pose", "1", "1", "0.5", "0", "0", "0", "0", *ckpt, "--out", tmp_path / "z.png")
    assert code == 2 and "zero quaternion" in err and len(err.strip().splitlines()) == 1
    code, _, err = cli("render", out, "--pose", "500", "0", "0.5", "-0.5", "0.5", "-0.5", "0.5", *ckpt,
                       "--out", tmp_path / "far.png")
    assert code == 0 and "from the nearest mapped cell" in err


def test_eval_render_writes_the_table(checkpoints, session, tmp_path, cli):
    args = [f"--checkpoint={v}={p}" for v, p in checkpoints.items()]
    code, out, err = cli("eval-render", session, "--out", tmp_path / "eval", "--max-frames", "3", *args)
    assert code == 0, err
    metrics = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert list(metrics["variants"]) == ["rnrmap", "weight", "pe", "rnrmap++"]
    for v in metrics["variants"].values():
        assert set(v) == {"seen", "full"}
        for split in v.values():
            assert set(split) == {"psnr", "ssim", "lpips"} and 0 < split["psnr"] < 60 and 0 < split["ssim"] <= 1
    assert metrics["frames"] == {"seen": 3, "full": 3}
    for name in ("mean-colour", "nearest-seen"):  # the baselines, measured in the same run
        for split in ("seen", "full"):
            assert set(metrics["baselines"][name][split]) == {"psnr", "ssim", "lpips"}
    assert metrics["baselines"]["nearest-seen"]["full"]["psnr"] > metrics["baselines"]["mean-colour"]["full"]["psnr"]
    table = (tmp_path / "eval" / "table.md").read_text()
    assert "RNR-Map++" in table and "Mean colour" in table and "Nearest Seen" in table
    assert (tmp_path / "eval" / "renders.png").exists()


def test_data_parallel_replicas_hold_identical_weights(session, tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MASTER_ADDR": "127.0.0.1"}
    torchrun = Path(sys.executable).with_name("torchrun")
    with socket.socket() as probe:  # a port nobody holds, not a fixed one another run may still have
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    proc = subprocess.run([str(torchrun), "--nproc_per_node=2", "--master_addr=127.0.0.1", f"--master_port={port}",
                           str(REPO / "tests" / "helpers" / "ddp_train.py"), str(tmp_path / "ddp"), str(session)],
                          capture_output=True, text=True, env=env, cwd=REPO, timeout=300)
    ranks_said = [ln for ln in proc.stderr.splitlines() if "elastic" not in ln and ln.strip()]
    assert proc.returncode == 0, "\n".join(ranks_said[:40])
    meta = json.loads((tmp_path / "ddp" / "checkpoint.json").read_text())["meta"]
    assert meta["world_size"] == 2
    a, b = meta["replica_checksums"]
    assert a == b
    _, manifest = load_checkpoint(tmp_path / "ddp")
    assert torch.isfinite(torch.tensor(manifest["meta"]["final_loss"]))
