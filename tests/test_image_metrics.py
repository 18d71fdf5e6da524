"""PSNR / SSIM / LPIPS on hand-checkable cases and against slow independent references.

LPIPS is exercised with randomly initialised weights saved under the real file names and keys, since
the pretrained files are not on the build machines (and must never be downloaded)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from hypothesis import given, settings
from hypothesis import strategies as st

from analyses import image_metrics as im
from analyses.image_metrics import ImageMetrics, Lpips, psnr, ssim


def rand_image(seed: int, h: int = 24, w: int = 24) -> np.ndarray:
    return np.random.default_rng(seed).random((h, w, 3))


def noisy(image: np.ndarray, sigma: float, seed: int = 1) -> np.ndarray:
    return np.clip(image + np.random.default_rng(seed).normal(0, sigma, image.shape), 0, 1)


# ---------------------------------------------------------------- PSNR


def test_psnr_constant_offset_is_20_db():
    gt = np.full((8, 9, 3), 0.25)
    assert psnr(gt + 0.1, gt) == pytest.approx(20.0, abs=1e-9)  # MSE 0.01


def test_psnr_known_mse_over_pixels_and_channels():
    gt = np.zeros((2, 2, 3))
    pred = gt.copy()
    pred[0, 0, 0] = 1.0  # MSE = 1 / 12
    assert psnr(pred, gt) == pytest.approx(10 * math.log10(12))


def test_psnr_identical_is_inf_and_uint8_is_scaled():
    x = rand_image(0)
    assert psnr(x, x) == float("inf")
    a = np.zeros((4, 4, 3), np.uint8)
    assert psnr(a + 51, a) == pytest.approx(-10 * math.log10(0.2**2))  # 51 / 255 = 0.2


def test_psnr_rejects_shape_mismatch():
    with pytest.raises(ValueError):
        psnr(np.zeros((4, 4, 3)), np.zeros((4, 5, 3)))


# ---------------------------------------------------------------- SSIM


def ssim_reference(x: np.ndarray, y: np.ndarray) -> float:
    """Gaussian SSIM written from the definition: an explicit loop over every valid 11x11 window."""
    t = np.arange(11) - 5.0
    g = np.exp(-(t**2) / (2 * 1.5**2))
    w2 = np.outer(g, g) / np.outer(g, g).sum()
    c1, c2 = 0.01**2, 0.03**2
    h, w, c = x.shape
    values = []
    for ch in range(c):
        for i in range(h - 10):
            for j in range(w - 10):
                a, b = x[i : i + 11, j : j + 11, ch], y[i : i + 11, j : j + 11, ch]
                ma, mb = (w2 * a).sum(), (w2 * b).sum()
                va = (w2 * (a - ma) ** 2).sum()
                vb = (w2 * (b - mb) ** 2).sum()
                cov = (w2 * (a - ma) * (b - mb)).sum()
                values.append((2 * ma * mb + c1) * (2 * cov + c2) / ((ma**2 + mb**2 + c1) * (va + vb + c2)))
    return float(np.mean(values))


def test_ssim_of_identical_images_is_one():
    x = rand_image(3, 30, 40)
    assert ssim(x, x) == pytest.approx(1.0, abs=1e-12)


def test_ssim_matches_slow_reference():
    x = rand_image(4)
    y = noisy(x, 0.2)
    assert ssim(x, y) == pytest.approx(ssim_reference(x, y), abs=1e-6)
    z = rand_image(5)  # unrelated images: SSIM near 0, the constants matter most
    assert ssim(x, z) == pytest.approx(ssim_reference(x, z), abs=1e-6)


def test_ssim_constant_images_hand_value():
    # No variance: SSIM reduces to the luminance term (2 m1 m2 + C1) / (m1^2 + m2^2 + C1).
    a, b = np.full((16, 16, 3), 0.2), np.full((16, 16, 3), 0.6)
    c1 = 0.01**2
    assert ssim(a, b) == pytest.approx((2 * 0.2 * 0.6 + c1) / (0.2**2 + 0.6**2 + c1))


def test_ssim_decreases_with_noise():
    x = rand_image(6, 32, 32) * 0.5 + 0.25
    scores = [ssim(x, noisy(x, s)) for s in (0.02, 0.05, 0.1, 0.2, 0.4)]
    assert all(a > b for a, b in zip(scores, scores[1:]))


def test_ssim_rejects_images_smaller_than_the_window():
    with pytest.raises(ValueError, match="11"):
        ssim(np.zeros((10, 20, 3)), np.zeros((10, 20, 3)))


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 0.5))
def test_ssim_symmetric_and_at_most_one(seed, sigma):
    x = rand_image(seed, 12, 13)
    y = noisy(x, sigma, seed + 1)
    s = ssim(x, y)
    assert s <= 1.0 + 1e-12
    assert s == pytest.approx(ssim(y, x), abs=1e-12)


# ---------------------------------------------------------------- LPIPS


@pytest.fixture
def no_default_weights(tmp_path, monkeypatch):
    """Hides any weights this machine may hold: empty torch hub cache and home, no lpips package."""
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "torch_home"))
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setattr(im, "lpips_package_weights_dir", lambda: None)

    def no_download(*args, **kwargs):
        raise AssertionError("LPIPS must never download")

    monkeypatch.setattr(torch.hub, "load_state_dict_from_url", no_download)
    monkeypatch.setattr(torch.hub, "download_url_to_file", no_download)


def fake_alexnet_state(seed: int = 0) -> dict[str, torch.Tensor]:
    """Random weights with torchvision's AlexNet keys and shapes (features only, plus one classifier
    key to show the rest of the file is ignored; the real classifier is 230 MB)."""
    g = torch.Generator().manual_seed(seed)
    state = {}
    for idx, (c_out, c_in, k) in {0: (64, 3, 11), 3: (192, 64, 5), 6: (384, 192, 3), 8: (256, 384, 3), 10: (256, 256, 3)}.items():
        state[f"features.{idx}.weight"] = torch.randn(c_out, c_in, k, k, generator=g) * (2.0 / (c_in * k * k)) ** 0.5
        state[f"features.{idx}.bias"] = torch.randn(c_out, generator=g) * 0.01
    state["classifier.6.bias"] = torch.zeros(1000)
    return state


def fake_lin_state(seed: int = 1) -> dict[str, torch.Tensor]:
    """lpips v0.1 alex.pth keys: lin{k}.model.1.weight (1, C_k, 1, 1); trained weights are >= 0."""
    g = torch.Generator().manual_seed(seed)
    chans = (64, 192, 384, 256, 256)
    return {f"lin{k}.model.1.weight": torch.rand(1, c, 1, 1, generator=g) for k, c in enumerate(chans)}


def save_weights(folder: Path, alex: dict | None = None, lin: dict | None = None) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    torch.save(alex if alex is not None else fake_alexnet_state(), folder / "alexnet-owt-7be5be79.pth")
    torch.save(lin if lin is not None else fake_lin_state(), folder / "alex.pth")


def lpips_reference(alex: dict, lin: dict, x: np.ndarray, y: np.ndarray) -> float:
    """LPIPS written out with functional ops, following lpips/pretrained_networks.py + lpips.py."""
    shift = torch.tensor([-0.030, -0.088, -0.188]).view(1, 3, 1, 1)
    scale = torch.tensor([0.458, 0.448, 0.450]).view(1, 3, 1, 1)

    def feats(img: np.ndarray) -> list[torch.Tensor]:
        t = torch.from_numpy(img.transpose(2, 0, 1)).float()[None] * 2 - 1
        h = (t - shift) / scale
        out = []
        h = F.relu(F.conv2d(h, alex["features.0.weight"], alex["features.0.bias"], stride=4, padding=2))
        out.append(h)
        h = F.relu(F.conv2d(F.max_pool2d(h, 3, 2), alex["features.3.weight"], alex["features.3.bias"], padding=2))
        out.append(h)
        h = F.relu(F.conv2d(F.max_pool2d(h, 3, 2), alex["features.6.weight"], alex["features.6.bias"], padding=1))
        out.append(h)
        h = F.relu(F.conv2d(h, alex["features.8.weight"], alex["features.8.bias"], padding=1))
        out.append(h)
        h = F.relu(F.conv2d(h, alex["features.10.weight"], alex["features.10.bias"], padding=1))
        out.append(h)
        return out

    total = 0.0
    for k, (a, b) in enumerate(zip(feats(x), feats(y))):
        na = a / (torch.sqrt((a**2).sum(1, keepdim=True)) + 1e-10)
        nb = b / (torch.sqrt((b**2).sum(1, keepdim=True)) + 1e-10)
        total += float(F.conv2d((na - nb) ** 2, lin[f"lin{k}.model.1.weight"]).mean())
    return total


def test_lpips_without_files_names_what_is_missing(tmp_path, no_default_weights):
    model, reason = Lpips.load(search_dirs=[tmp_path])
    assert model is None
    assert "alexnet-owt-7be5be79.pth" in reason and "alex.pth" in reason
    assert str(tmp_path) in reason


def test_lpips_names_only_the_missing_file(tmp_path, no_default_weights):
    torch.save(fake_lin_state(), tmp_path / "alex.pth")
    model, reason = Lpips.load(search_dirs=[tmp_path])
    assert model is None
    assert "alexnet-owt-7be5be79.pth" in reason
    assert "linear weights" not in reason


def test_lpips_with_saved_weights_is_a_metric(tmp_path, no_default_weights):
    alex, lin = fake_alexnet_state(), fake_lin_state()
    save_weights(tmp_path / "w", alex, lin)
    model, info = Lpips.load(search_dirs=[tmp_path / "w"])
    assert model is not None, info
    x = rand_image(20, 64, 80)
    y = noisy(x, 0.3)
    assert model(x, x) == 0.0
    d = model(x, y)
    assert d > 0.0
    assert d == pytest.approx(lpips_reference(alex, lin, x, y), rel=1e-4)
    assert model((x * 255).round().astype(np.uint8), x) >= 0.0
    batch = model.batch(torch.from_numpy(np.stack([x, y]).transpose(0, 3, 1, 2)).float(),
                        torch.from_numpy(np.stack([y, y]).transpose(0, 3, 1, 2)).float())  # fmt: skip
    assert batch.shape == (2,)
    assert batch[0].item() == pytest.approx(d, rel=1e-5) and batch[1].item() == 0.0


def test_lpips_finds_weights_in_the_torch_hub_cache_and_lpips_package(tmp_path, no_default_weights, monkeypatch):
    torch.save(fake_alexnet_state(), _mkdir(tmp_path / "torch_home" / "hub" / "checkpoints") / "alexnet-owt-7be5be79.pth")
    pkg_weights = _mkdir(tmp_path / "site" / "lpips" / "weights" / "v0.1")
    torch.save(fake_lin_state(), pkg_weights / "alex.pth")
    monkeypatch.setattr(im, "lpips_package_weights_dir", lambda: pkg_weights)
    model, info = Lpips.load()
    assert model is not None, info
    assert str(pkg_weights) in info


def test_lpips_package_dir_is_located_without_import(tmp_path, monkeypatch):
    import importlib
    import sys

    init = _mkdir(tmp_path / "lpips") / "__init__.py"
    init.write_text("raise RuntimeError('must not be imported')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "lpips", raising=False)
    importlib.invalidate_caches()
    assert im.lpips_package_weights_dir() == tmp_path / "lpips" / "weights" / "v0.1"
    assert "lpips" not in sys.modules


def test_lpips_rejects_wrong_shapes(tmp_path, no_default_weights):
    lin = fake_lin_state()
    lin["lin2.model.1.weight"] = torch.rand(1, 256, 1, 1)
    save_weights(tmp_path, lin=lin)
    model, reason = Lpips.load(search_dirs=[tmp_path])
    assert model is None and "lin2.model.1.weight" in reason


def _mkdir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


# ---------------------------------------------------------------- aggregate


def test_image_metrics_summary_without_lpips():
    m = ImageMetrics(lpips_reason="no weights")
    gt = np.full((16, 16, 3), 0.5)
    m.add(gt + 0.1, gt)  # 20 dB
    m.add(gt + 0.01, gt)  # 40 dB
    s = m.summary()
    assert set(s) == {"psnr", "ssim", "lpips", "psnr_std", "ssim_std", "lpips_std", "n", "lpips_reason"}
    assert s["n"] == 2
    assert s["psnr"] == pytest.approx(30.0)  # mean of per-image PSNR, not PSNR of the mean MSE
    assert s["psnr_std"] == pytest.approx(np.std([20.0, 40.0], ddof=1))
    assert s["lpips"] is None and s["lpips_std"] is None and s["lpips_reason"] == "no weights"


def test_image_metrics_with_lpips(tmp_path, no_default_weights):
    save_weights(tmp_path)
    m = ImageMetrics.create(search_dirs=[tmp_path])
    x = rand_image(30, 48, 48)
    m.add(noisy(x, 0.1), x)
    m.add(x, x)
    s = m.summary()
    assert s["lpips"] is not None and s["lpips"] > 0 and s["lpips_reason"] is None
    assert s["psnr"] == float("inf")  # one identical pair makes the mean PSNR inf (null in JSON)


def test_image_metrics_empty_summary():
    s = ImageMetrics().summary()
    assert s["n"] == 0 and s["psnr"] is None and s["ssim"] is None
