"""Table I writers: metrics.json structure, the Markdown table, the PNG grid."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from analyses import render_report as rr
from analyses.render_report import summary_details, table_markdown, write_grid_png, write_metrics_json

FRAMES = {"seen": 12, "full": 120}


def scores(psnr, ssim, lpips, **more) -> dict:
    return {"psnr": psnr, "ssim": ssim, "lpips": lpips, **more}


def sample_variants() -> dict:
    return {
        "rnrmap": {"seen": scores(16.3245, 0.46512, None, psnr_std=1.5, n=12), "full": scores(15.0, 0.4, None)},
        "weight": {"seen": scores(16.35, 0.47, 0.61), "full": scores(float("nan"), 0.41, 0.6)},
        "pe": {"seen": scores(18.97, 0.55, 0.55), "full": scores(18.0, 0.5, 0.56)},
        "rnrmap++": {"seen": scores(19.11, 0.571, 0.533), "full": scores(float("inf"), np.float32(0.571), 0.532)},
    }


def test_metrics_json_has_exactly_the_required_structure(tmp_path):
    variants = sample_variants()
    extra = {"session": "scene0000", "checkpoints": {"rnrmap": "a.pt"}, "details": summary_details(variants)}
    path = write_metrics_json(tmp_path / "out" / "metrics.json", variants, FRAMES, extra)
    doc = json.loads(path.read_text())
    assert set(doc) == {"variants", "frames", "session", "checkpoints", "details"}
    assert list(doc["variants"]) == ["rnrmap", "weight", "pe", "rnrmap++"]
    for splits in doc["variants"].values():
        assert list(splits) == ["seen", "full"]
        for metrics in splits.values():
            assert list(metrics) == ["psnr", "ssim", "lpips"]
    assert doc["frames"] == {"seen": 12, "full": 120}
    assert doc["variants"]["rnrmap"]["seen"] == {"psnr": 16.3245, "ssim": 0.46512, "lpips": None}
    assert doc["variants"]["weight"]["full"]["psnr"] is None  # NaN
    assert doc["variants"]["rnrmap++"]["full"]["psnr"] is None  # inf
    assert doc["variants"]["rnrmap++"]["full"]["ssim"] == pytest.approx(0.571)
    assert doc["details"]["rnrmap"]["seen"] == {"psnr_std": 1.5, "n": 12}
    assert "NaN" not in path.read_text() and "Infinity" not in path.read_text()


def test_metrics_json_fills_missing_variants_with_nulls(tmp_path):
    doc = json.loads(write_metrics_json(tmp_path / "m.json", {"rnrmap++": {"seen": scores(19.0, 0.5, None)}}, FRAMES, {}).read_text())
    assert set(doc) == {"variants", "frames"}
    assert doc["variants"]["rnrmap"] == {s: {"psnr": None, "ssim": None, "lpips": None} for s in ("seen", "full")}
    assert doc["variants"]["rnrmap++"]["full"] == {"psnr": None, "ssim": None, "lpips": None}


def test_metrics_json_rejects_unknown_names_and_clashing_extra(tmp_path):
    with pytest.raises(ValueError, match="unknown variant"):
        write_metrics_json(tmp_path / "m.json", {"nerf": {}}, FRAMES, {})
    with pytest.raises(ValueError, match="unknown split"):
        write_metrics_json(tmp_path / "m.json", {"pe": {"test": {}}}, FRAMES, {})
    with pytest.raises(ValueError, match="frames"):
        write_metrics_json(tmp_path / "m.json", {}, {"seen": 1}, {})
    with pytest.raises(ValueError, match="variants"):
        write_metrics_json(tmp_path / "m.json", {}, FRAMES, {"variants": 1})
    assert not (tmp_path / "m.json").exists()


def test_table_markdown_rows_columns_and_paper_line():
    text = table_markdown(sample_variants(), FRAMES)
    rows = [line for line in text.splitlines() if line.startswith("|")]
    header, rule, data = rows[0], rows[1], rows[2:]
    assert "Seen PSNR ↑" in header and "Full LPIPS ↓" in header and set(rule) <= set("|:-")
    assert len(data) == 4
    cells = [[c.strip() for c in row.strip("|").split("|")] for row in data]
    assert [c[0] for c in cells] == ["RNR-Map", "+Weight", "+PE", "RNR-Map++"]
    assert [(c[1], c[2]) for c in cells] == [("", ""), ("✓", ""), ("", "✓"), ("✓", "✓")]
    assert cells[0][3:] == ["16.32", "0.465", "n/a", "15.00", "0.400", "n/a"]
    assert cells[1][6] == "n/a"  # NaN PSNR
    assert cells[3][3:6] == ["19.11", "0.571", "0.533"]
    assert "Seen = 12 frames" in text and "Full = 120 frames" in text
    paper = [line for line in text.splitlines() if "Paper" in line]
    assert len(paper) == 1 and "not ours" in paper[0]
    for figure in ("16.32", "0.465", "0.613", "19.11", "0.571", "0.533", "0.532"):
        assert figure in paper[0]
    assert "Paper" not in table_markdown(sample_variants(), FRAMES, paper=False)


def test_table_markdown_missing_variant_is_na():
    text = table_markdown({"pe": {"seen": scores(18.0, 0.5, 0.5)}}, FRAMES, paper=False)
    data = [line for line in text.splitlines() if line.startswith("|")][2:]
    assert len(data) == 4 and data[0].count("n/a") == 6 and data[2].count("n/a") == 3


def test_grid_png_size_and_content(tmp_path):
    rng = np.random.default_rng(0)
    gt = [rng.random((60, 80, 3)), (rng.random((30, 40, 3)) * 255).astype(np.uint8)]
    renders = {
        "rnrmap": [np.zeros((30, 40, 3)), np.zeros((30, 40, 3))],  # half resolution: scaled up
        "rnrmap++": [np.ones((60, 80, 3)), np.full((60, 80, 3), 255, np.uint8)],
    }
    path = tmp_path / "grid" / "renders.png"
    grid = write_grid_png(path, gt, renders, labels={"rnrmap": "RNR-Map"})
    pad, title = rr.GRID_PAD, rr.GRID_TITLE_H
    expected = (title + 2 * 60 + pad * 4, 3 * 80 + pad * 4, 3)
    assert grid.shape == expected
    png = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert png.shape == expected
    assert np.array_equal(png[:, :, ::-1], grid)  # written as RGB, not swapped
    top = 2 * pad + title
    x_rnr = pad + 80 + pad
    assert (grid[top : top + 60, x_rnr : x_rnr + 80] == 0).all()  # the black render
    assert (grid[:title, :] < 128).any()  # titles were drawn


def test_grid_png_row_height_and_label_checks(tmp_path):
    gt = [np.zeros((50, 100, 3))]
    grid = write_grid_png(tmp_path / "g.png", gt, {"pe": [np.zeros((25, 50, 3))]}, ["+PE"], row_height=20)
    assert grid.shape == (rr.GRID_TITLE_H + 20 + 3 * rr.GRID_PAD, 2 * 40 + 3 * rr.GRID_PAD, 3)
    with pytest.raises(ValueError, match="renders"):
        write_grid_png(tmp_path / "g.png", gt, {"pe": []}, None)
    with pytest.raises(ValueError, match="labels"):
        write_grid_png(tmp_path / "g.png", gt, {"pe": gt}, ["a", "b"])
