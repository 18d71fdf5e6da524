"""Training: it learns, it never sees the evaluation sessions, and its mistakes are one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from recorders.errors import UserInputError
from recorders.sim.source import SimConfig, record_simulation
from tests.helpers.tiny_model import TINY
from workbench.rnrmap.config import ModelConfig
from workbench.rnrmap.dataset import WindowConfig, load_scene, sample_example
from workbench.rnrmap.leakage import EVALUATION_DATASETS
from workbench.rnrmap.model import RNRMapModel
from workbench.rnrmap.training import TrainConfig, example_loss, train_autoencoder
from workbench.rnrmap.widen import widen


@pytest.fixture(scope="module")
def apartment(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("apt") / "apt.mcap"
    record_simulation(SimConfig("apartment:4", "random", 2.0, 0, 160, 120), path)
    return path


def test_training_lowers_the_loss_on_a_small_problem(apartment):
    torch.manual_seed(0)
    cfg = ModelConfig.for_variant("rnrmap++", **TINY)
    model = RNRMapModel(cfg)
    scene = load_scene(apartment, every=2)
    batch = sample_example([scene], np.random.default_rng(0), WindowConfig(window=6, context=3, targets=2, crop=32))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(40):
        torch.manual_seed(1)  # the same ray samples every step: the loss of one example
        loss, _, _ = example_loss(model, batch, cfg, 0.1)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert np.mean(losses[-5:]) < 0.7 * np.mean(losses[:5]), losses


@pytest.mark.parametrize("name", ["tum_fr3_teddy_200", "tum_fr3_teddy_36", "tum_fr3_teddy", "rgbd_dataset_freiburg3_teddy"])
def test_the_leakage_guard_knows_every_teddy_cut(name):
    assert EVALUATION_DATASETS.match(name)


def test_the_leakage_guard_matches_whole_names():
    for name in ("tum_fr1_rpy_347", "my_tum_fr3_teddy_copy_notes", "teddy"):
        assert not EVALUATION_DATASETS.match(name)


def test_training_refuses_the_evaluation_sessions(sample_session, tmp_path):
    """The shipped sample is cut from tum_fr3_teddy: an evaluation session, whatever its file is called."""
    with pytest.raises(UserInputError, match="evaluation session 'tum_fr3_teddy_36'"):
        train_autoencoder(TrainConfig((sample_session,), tmp_path / "x", steps=1, rerun=False, model_overrides=TINY))
    lab = tmp_path / "renamed.mcap"
    record_simulation(SimConfig("lab", "survey", 0.5, 0, 160, 120), lab)
    with pytest.raises(UserInputError, match="evaluation session 'lab'"):
        train_autoencoder(TrainConfig((lab,), tmp_path / "y", steps=1, rerun=False, model_overrides=TINY))
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_cuda_without_a_gpu_is_one_clear_error(apartment, tmp_path):
    if torch.cuda.is_available():
        pytest.skip("this machine has a GPU")
    with pytest.raises(UserInputError, match="no CUDA device"):
        train_autoencoder(TrainConfig((apartment,), tmp_path / "c", steps=1, rerun=False, device="cuda",
                                      model_overrides=TINY))


def test_resuming_a_run_of_another_model_is_refused(apartment, tmp_path):
    train_autoencoder(TrainConfig((apartment,), tmp_path / "run", steps=1, every=2, rerun=False, model_overrides=TINY))
    wider = {**TINY, "mlp_width": 32}
    with pytest.raises(UserInputError, match="train_state.pt"):
        train_autoencoder(TrainConfig((apartment,), tmp_path / "run", steps=2, every=2, rerun=False, model_overrides=wider))


def test_widening_keeps_what_the_model_renders(apartment):
    torch.manual_seed(0)
    cfg = ModelConfig.for_variant("pe", **TINY)
    model = RNRMapModel(cfg).eval()
    wide = widen(model, 32, 64).eval()  # TINY: mlp 16 -> 32, 2-D net 48 -> 64
    batch = sample_example([load_scene(apartment, every=2)], np.random.default_rng(1), WindowConfig(crop=32))
    torch.manual_seed(2)
    a = example_loss(model, batch, cfg, 0.1)[2]["rgb"]
    torch.manual_seed(2)
    b = example_loss(wide, batch, wide.config, 0.1)[2]["rgb"]
    assert wide.config.mlp_width == 32 and torch.allclose(a, b, atol=1e-6)
