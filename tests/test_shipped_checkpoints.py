"""The four shipped checkpoints: present, small, verified, the right variants, and usable end to end."""

from __future__ import annotations

import json

import pytest

from pathlib import Path

from workbench.rnrmap.checkpoint import load_checkpoint, shipped
from workbench.rnrmap.leakage import EVALUATION_DATASETS
from workbench.rnrmap.config import VARIANTS


@pytest.mark.parametrize("variant", VARIANTS)
def test_shipped_checkpoint_loads_and_is_small(variant):
    d = shipped(variant)
    assert (d / "model.safetensors").stat().st_size < 10 * 1024 * 1024
    model, manifest = load_checkpoint(d, expect_variant=variant)
    assert model.config.weighted == (variant in ("weight", "rnrmap++"))
    assert model.config.positional_encoding == (variant in ("pe", "rnrmap++"))
    # trained on apartments and fr1_rpy only: the evaluation data never (whole names, as the guard matches them)
    sessions = [half for s in manifest["meta"]["sessions"] for half in s.split("+")]  # pairs: survey+drive
    assert sessions and all(s.startswith(("apt_", "hh_", "rpy", "survey_")) for s in sessions), sessions
    assert not any(EVALUATION_DATASETS.match(Path(s).stem) for s in sessions)


def test_build_map_and_eval_render_with_the_shipped_models(sample_session, tmp_path, cli):
    code, text, err = cli("build-map", sample_session, "--every", "3", "--out", tmp_path / "s.rnrmap", "--json")
    assert code == 0, err
    assert json.loads(text)["frames"] == 12
    code, _, err = cli("eval-render", sample_session, "--out", tmp_path / "eval", "--max-frames", "3")
    assert code == 0, err
    metrics = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    for variant in VARIANTS:
        full = metrics["variants"][variant]["full"]
        assert 8.0 < full["psnr"] < 40.0 and 0.0 < full["ssim"] < 1.0


@pytest.mark.parametrize("variant", ("rnrmap", "rnrmap++"))
def test_shipped_localizer_reads_the_shipped_encoder_and_is_small(variant):
    from workbench.localization.checkpoint import WEIGHTS, load_localizer, shipped_localizer
    from workbench.rnrmap.checkpoint import model_hash

    d = shipped_localizer(variant)
    assert (d / WEIGHTS).stat().st_size < 10 * 1024 * 1024
    net, manifest = load_localizer(d)
    _, encoder = load_checkpoint(shipped(variant), expect_variant=variant)
    assert manifest["encoder"] == {"variant": variant, "model_sha256": model_hash(encoder)}
    sessions = [half for s in manifest["meta"]["sessions"] for half in s.split("+")]  # pairs: survey+drive
    assert sessions and all(s.startswith(("apt_", "hh_", "rpy", "survey_")) for s in sessions), sessions
    assert not any(EVALUATION_DATASETS.match(Path(s).stem) for s in sessions)
