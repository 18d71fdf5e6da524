"""Per-map refinement: the shipped decoder, frozen, renders the map's frames better after its codes are fitted."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from analyses.image_metrics import psnr
from recorders.session.reader import SessionReader
from recorders.sim.source import SimConfig, record_simulation
from workbench.mapping import aligned, map_from_frames, posed_frames, to_tensors
from workbench.rnrmap.checkpoint import load_checkpoint, shipped
from workbench.rnrmap.gravity import session_alignment
from workbench.rnrmap.mapfile import RNRMap
from workbench.rnrmap.refinement import RefineConfig, refine_map
from workbench.rnrmap.registration import MapFrame, normalized


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("refine") / "apt.mcap"
    record_simulation(SimConfig("apartment:3", "random", 3.0, 0, 160, 120), path)  # lab is an evaluation world
    return path


@pytest.fixture(scope="module")
def built(session):
    model, _ = load_checkpoint(shipped("rnrmap++"))
    with SessionReader(session) as reader:
        frames = [(rgb, depth, K, T) for rgb, depth, K, T, _ in posed_frames(reader, "ground_truth", 10)]
    frames = aligned(frames, session_alignment(frames, "auto", session))
    centre = np.mean([T[:3, 3] for *_, T in frames], axis=0)
    frame = MapFrame.centred_on(float(centre[0]), float(centre[1]), model.config.grid)
    S, N, _ = map_from_frames(model, frames, frame)
    return model, frames, frame, normalized(S, N), N


def _mean_psnr(model, M, N, frame, frames) -> float:
    scores = []
    with torch.no_grad():
        for rgb, depth, K, T in frames:
            _, _, Kt, Tt = to_tensors(rgb, depth, K, T)
            pred = model.render(M[None] * N[None, None], N[None], frame, Kt, Tt, rgb.shape[0], rgb.shape[1])["rgb"][0]
            scores.append(psnr(pred.permute(1, 2, 0).numpy(), rgb.astype(np.float32) / 255.0))
    return float(np.mean(scores))


def test_refinement_renders_the_maps_frames_better_and_leaves_the_model_alone(built):
    model, frames, frame, M, N = built
    before_weights = {k: v.clone() for k, v in model.state_dict().items()}
    before = _mean_psnr(model, M, N, frame, frames)
    fit = refine_map(model, M, N, frame, frames, RefineConfig(steps=60, lr=0.02))
    after = _mean_psnr(model, fit.M, N, frame, frames)
    print(f"PSNR at the map's frames: {before:.2f} -> {after:.2f} dB")
    assert after > before + 0.5, (before, after)  # whole images at the map's own frames, not the training crops
    assert len(fit.psnr_curve) == 10 and fit.wall_s > 0  # (crop PSNR per tenth: noisy over 60 steps)
    assert torch.all(fit.M[:, N == 0] == 0)  # a cell the map never saw stays empty
    assert not torch.equal(fit.M, M)
    for k, v in model.state_dict().items():  # the decoder is shared by every map: untouched
        assert torch.equal(v, before_weights[k]), k
    assert all(p.requires_grad for p in model.decoder.parameters())


def test_build_map_refine_stores_the_fit_and_eval_render_scores_it_apart(session, tmp_path, cli):
    out = tmp_path / "apt.rnrmap"
    code, text, err = cli("build-map", session, "--every", "15", "--refine", "4", "--out", out, "--json")
    assert code == 0, err
    result = json.loads(text)
    assert result["refinement"]["steps"] == 4
    rnr = RNRMap.load(out)
    assert rnr.info["refinement"]["steps"] == 4 and rnr.info["refinement"]["wall_s"] > 0
    code, _, err = cli("localize", session, "--map", out, "--every", "30", "--max-frames", "2", "--no-rrd",
                       "--out", tmp_path / "loc")
    assert code == 0 and "was refined" in err  # the localizers read encoder maps: said, not hidden
    code, _, err = cli("build-map", session, "--refine", "-1", "--out", tmp_path / "x.rnrmap")
    assert code == 2 and "--refine" in err and len(err.strip().splitlines()) == 1
    code, _, err = cli("eval-render", session, "--refine", "-1", "--out", tmp_path / "bad")
    assert code == 2 and "--refine" in err and len(err.strip().splitlines()) == 1
    code, _, err = cli("eval-render", session, "--out", tmp_path / "eval", "--max-frames", "2", "--variants", "rnrmap++",
                       "--refine", "3")
    assert code == 0, err
    metrics = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert set(metrics["refined"]) == {"rnrmap++"} and metrics["refinement"]["rnrmap++"]["steps"] == 3
    assert set(metrics["refined"]["rnrmap++"]["full"]) == {"psnr", "ssim", "lpips"}
    assert metrics["variants"]["rnrmap++"]["full"]["psnr"] is not None  # the encoder's map keeps its own row
    assert "RNR-Map++, map refined" in (tmp_path / "eval" / "table.md").read_text()
