"""Writers for the rendering-quality report (the paper's Table I): metrics.json, a Markdown table
and a PNG grid of renders beside ground truth. Used by `rnrnav eval-render --out DIR`.

`variants` is always {variant: {split: {"psnr", "ssim", "lpips", ...}}} with variants from
`VARIANTS` and splits from `SPLITS`; metric values may be None (LPIPS without weights).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import cv2
import numpy as np

from workbench.rnrmap.config import VARIANT_TABLE

# Table I's rows in order: (key, label, uses the weight term, uses positional encoding).
VARIANTS: tuple[tuple[str, str, bool, bool], ...] = tuple((k, *v) for k, v in VARIANT_TABLE.items())
VARIANT_KEYS = tuple(VARIANT_TABLE)
BASELINE_LABELS = {"mean-colour": "Mean colour", "nearest-seen": "Nearest Seen (reprojected)"}


def refined_key(variant: str) -> str:
    """The name of a variant's map refined on its Seen frames (render grid column, report row)."""
    return f"{variant} refined"


REFINED_LABELS = {refined_key(k): f"{v[0]}, map refined" for k, v in VARIANT_TABLE.items()}
VARIANT_LABELS = {**{k: v[0] for k, v in VARIANT_TABLE.items()}, **REFINED_LABELS, **BASELINE_LABELS}
SPLITS = ("seen", "full")
METRICS = ("psnr", "ssim", "lpips")
DECIMALS = {"psnr": 2, "ssim": 3, "lpips": 3}
RESERVED_KEYS = ("variants", "frames")

PAPER_LINE = (
    "Paper (RNR-Nav, Table I, ScanNet test scenes; the paper's figures, not ours): "
    "RNR-Map 16.32 / 0.465 / 0.613 (Seen PSNR / SSIM / LPIPS); +Weight 16.35 and +PE 18.97 (Seen PSNR); "
    "RNR-Map++ 19.11 / 0.571 / 0.533 Seen, 19.11 / 0.571 / 0.532 Full."
)

GRID_PAD = 4  # px between and around cells
GRID_TITLE_H = 24  # px of the title band above the first row
GRID_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _clean(value: Any) -> Any:
    """JSON-safe copy: numpy scalars to Python, NaN / inf to None, tuples to lists."""
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def _metric(scores: Mapping[str, Any] | None, name: str) -> float | None:
    """A metric as a float, or None when absent, null or NaN."""
    if not scores or scores.get(name) is None:
        return None
    value = float(scores[name])
    return None if math.isnan(value) else value


def _check_names(variants: Mapping[str, Mapping[str, Any]]) -> None:
    for name, splits in variants.items():
        if name not in VARIANT_KEYS:
            raise ValueError(f"unknown variant {name!r}; expected one of {', '.join(VARIANT_KEYS)}")
        for split in splits:
            if split not in SPLITS:
                raise ValueError(f"variant {name!r}: unknown split {split!r}; expected one of {', '.join(SPLITS)}")


def metrics_document(
    variants: Mapping[str, Mapping[str, Mapping[str, Any]]],
    frames: Mapping[str, int],
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The metrics.json content: {"variants", "frames", **extra}. Every variant and split appears
    with exactly psnr/ssim/lpips (null where not evaluated), so readers never have to probe; other
    fields of the per-split summaries are dropped here (pass `summary_details(variants)` in extra)."""
    _check_names(variants)
    if set(frames) != set(SPLITS):
        raise ValueError(f"frames must give exactly {', '.join(SPLITS)}, got {sorted(frames)}")
    extra = dict(extra or {})
    clash = [k for k in RESERVED_KEYS if k in extra]
    if clash:
        raise ValueError(f"extra may not redefine {', '.join(clash)}")
    table = {
        name: {split: {m: _metric(variants.get(name, {}).get(split), m) for m in METRICS} for split in SPLITS}
        for name in VARIANT_KEYS
    }
    doc: dict[str, Any] = {"variants": table, "frames": {s: int(frames[s]) for s in SPLITS}}
    doc.update(extra)
    return _clean(doc)


def summary_details(variants: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> dict[str, Any]:
    """What the per-split summaries carry besides the three metrics (psnr_std, n, lpips_reason, ...),
    as {variant: {split: {...}}}: the usual `extra["details"]` of metrics.json."""
    return {
        name: {split: {k: v for k, v in scores.items() if k not in METRICS} for split, scores in splits.items()}
        for name, splits in variants.items()
    }


def write_metrics_json(
    path: str | Path,
    variants: Mapping[str, Mapping[str, Mapping[str, Any]]],
    frames: Mapping[str, int],
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Writes `metrics_document(...)` to `path` (whole or not at all: written beside, then renamed)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(metrics_document(variants, frames, extra), indent=2, allow_nan=False)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def _fmt(value: float | None, name: str) -> str:
    if value is None or math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.{DECIMALS[name]}f}"


def table_markdown(
    variants: Mapping[str, Mapping[str, Mapping[str, Any]]],
    frames: Mapping[str, int],
    paper: bool = True,
    baselines: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None,
    refined: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None,
) -> str:
    """Table I as Markdown: one row per variant in the paper's order, Weight / PE check marks, then
    PSNR / SSIM / LPIPS for Seen and Full ('n/a' where null); the refined maps' rows (if any) and the
    baselines' below them; optionally the paper's figures."""
    _check_names(variants)
    arrows = {"psnr": "PSNR ↑", "ssim": "SSIM ↑", "lpips": "LPIPS ↓"}
    header = ["Method", "Weight", "PE"] + [f"{s.capitalize()} {arrows[m]}" for s in SPLITS for m in METRICS]
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "|".join([":---", ":---:", ":---:"] + ["---:"] * (len(header) - 3)) + "|",
    ]
    for key, label, weight, pe in VARIANTS:
        splits = variants.get(key, {})
        cells = [label, "✓" if weight else "", "✓" if pe else ""]
        cells += [_fmt(_metric(splits.get(s), m), m) for s in SPLITS for m in METRICS]
        lines.append("| " + " | ".join(cells) + " |")
    for key, label, weight, pe in VARIANTS:
        if key in (refined or {}):
            cells = [REFINED_LABELS[refined_key(key)], "✓" if weight else "", "✓" if pe else ""]
            cells += [_fmt(_metric(refined[key].get(s), m), m) for s in SPLITS for m in METRICS]
            lines.append("| " + " | ".join(cells) + " |")
    for key, splits in (baselines or {}).items():
        cells = [f"*{BASELINE_LABELS.get(key, key)}* (baseline)", "", ""]
        cells += [_fmt(_metric(splits.get(s), m), m) for s in SPLITS for m in METRICS]
        lines.append("| " + " | ".join(cells) + " |")
    counts = ", ".join(f"{s.capitalize()} = {int(frames[s])} frames" for s in SPLITS if s in frames)
    lines += ["", f"Ours: {counts}." if counts else "Ours."]
    if paper:
        lines += ["", PAPER_LINE]
    return "\n".join(lines) + "\n"


def _to_uint8_rgb(image: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8, or float in [0, 1] (clipped), or (H, W) grey -> (H, W, 3) uint8."""
    image = np.asarray(image)
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3 or image.shape[2] not in (1, 3):
        raise ValueError(f"expected an (H, W, 3) image, got shape {image.shape}")
    if image.shape[2] == 1:
        image = np.repeat(image, 3, axis=2)
    if image.dtype != np.uint8:
        image = np.round(np.clip(image.astype(np.float64), 0.0, 1.0) * 255.0).astype(np.uint8)
    return image


def _resize_to_height(image: np.ndarray, height: int) -> np.ndarray:
    h, w = image.shape[:2]
    if h == height:
        return image
    width = max(1, round(w * height / h))
    interp = cv2.INTER_AREA if height < h else cv2.INTER_LINEAR
    return cv2.resize(image, (width, height), interpolation=interp)


def _put_title(canvas: np.ndarray, text: str, x0: int, width: int) -> None:
    """Centres `text` in the title band over a column, shrinking the font for narrow columns."""
    scale, thickness = 0.5, 1
    (tw, th), _ = cv2.getTextSize(text, GRID_FONT, scale, thickness)
    if tw > width:
        scale *= width / tw
        (tw, th), _ = cv2.getTextSize(text, GRID_FONT, scale, thickness)
    x = x0 + max(0, (width - tw) // 2)
    y = GRID_PAD + (GRID_TITLE_H + th) // 2
    cv2.putText(canvas, text, (x, y), GRID_FONT, scale, (0, 0, 0), thickness, cv2.LINE_AA)


def grid_image(
    gt_images: Sequence[np.ndarray],
    renders: Mapping[str, Sequence[np.ndarray]],
    labels: Mapping[str, str] | Sequence[str] | None = None,
    row_height: int | None = None,
) -> np.ndarray:
    """(H, W, 3) uint8 RGB grid: one row per frame, columns ground truth then each variant.

    Every cell is resized to `row_height` (default: the tallest ground truth) keeping its aspect;
    a column is as wide as its widest cell. Size: width = sum(column widths) + GRID_PAD * (columns + 1),
    height = GRID_TITLE_H + rows * row_height + GRID_PAD * (rows + 2)."""
    if not gt_images:
        raise ValueError("no frames to show")
    for name, images in renders.items():
        if len(images) != len(gt_images):
            raise ValueError(f"{name}: {len(images)} renders for {len(gt_images)} ground-truth frames")
    if labels is None:
        titles = [VARIANT_LABELS.get(k, k) for k in renders]
    elif isinstance(labels, Mapping):
        titles = [labels.get(k, VARIANT_LABELS.get(k, k)) for k in renders]
    else:
        titles = list(labels)
        if len(titles) != len(renders):
            raise ValueError(f"{len(titles)} labels for {len(renders)} render columns")
    titles = ["Ground truth"] + titles
    columns = [list(gt_images)] + [list(v) for v in renders.values()]
    height = row_height or max(np.asarray(g).shape[0] for g in gt_images)
    cells = [[_resize_to_height(_to_uint8_rgb(img), height) for img in col] for col in columns]
    col_w = [max(c.shape[1] for c in col) for col in cells]
    rows = len(gt_images)
    width = sum(col_w) + GRID_PAD * (len(col_w) + 1)
    total_h = GRID_TITLE_H + rows * height + GRID_PAD * (rows + 2)
    canvas = np.full((total_h, width, 3), 255, dtype=np.uint8)
    x = GRID_PAD
    for title, col, w in zip(titles, cells, col_w):
        _put_title(canvas, title, x, w)
        y = 2 * GRID_PAD + GRID_TITLE_H
        for cell in col:
            canvas[y : y + height, x : x + cell.shape[1]] = cell
            y += height + GRID_PAD
        x += w + GRID_PAD
    return canvas


def write_grid_png(
    path: str | Path,
    gt_images: Sequence[np.ndarray],
    renders: Mapping[str, Sequence[np.ndarray]],
    labels: Mapping[str, str] | Sequence[str] | None = None,
    row_height: int | None = None,
) -> np.ndarray:
    """Writes `grid_image(...)` (RGB images in, RGB PNG out) to `path`; returns the grid (H, W, 3) RGB."""
    grid = grid_image(gt_images, renders, labels, row_height)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    return grid
