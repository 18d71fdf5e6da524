"""The report's figures (matplotlib, drawn off-screen): top-down trajectories over the map's occupancy,
error over time with the 0.5 m success line, error histograms, PSNR beside its baselines, navigation
success, timings. Each figure comes back as PNG bytes with a caption, so the HTML page can embed it and
the Markdown twin can link it."""

from __future__ import annotations

import functools
import io
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display on the machines this runs on; never opens a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from analyses.render_report import VARIANT_LABELS  # noqa: E402
from analyses.run_loading import Run  # noqa: E402

SUCCESS_M = 0.5  # the paper's localization success radius, drawn on every error plot
DPI = 110


@dataclass(frozen=True)
class Figure:
    name: str  # file name under figures/
    caption: str
    png: bytes


def _png(fig: plt.Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text)


@functools.lru_cache(maxsize=16)  # several runs on one map read it once
def _occupancy(map_path: str | None) -> tuple[np.ndarray, tuple[float, float, float, float]] | None:
    """The map's occupancy (0 unknown, 1 free, 2 occupied) and its extent in metres, or None without the map."""
    if not map_path or not Path(map_path).exists():
        return None
    from recorders.errors import UserInputError
    from workbench.rnrmap.mapfile import RNRMap

    try:
        m = RNRMap.load(map_path)
    except UserInputError:
        return None
    occ = m.occupancy.numpy()
    x0, y0 = m.occupancy_origin
    r = m.occupancy_resolution_m
    return occ, (x0, x0 + occ.shape[1] * r, y0, y0 + occ.shape[0] * r)


def _draw_occupancy(ax: plt.Axes, occupancy: tuple[np.ndarray, tuple[float, float, float, float]] | None) -> None:
    if occupancy is None:
        return
    occ, extent = occupancy
    shade = np.choose(np.clip(occ, 0, 2), [0.82, 1.0, 0.25])  # unknown grey, free white, occupied dark
    ax.imshow(shade, origin="lower", extent=extent, cmap="gray", vmin=0, vmax=1, interpolation="nearest")


def trajectory_figure(run: Run) -> Figure | None:
    """Ground truth, odometry alone and the estimate of one localize run, top-down over the map."""
    errors = run.table("errors.csv")
    if errors is None or errors.empty:
        return None
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    occupancy = _occupancy(run.metrics.get("map"))
    _draw_occupancy(ax, occupancy)
    ax.plot(errors["true_x"], errors["true_y"], color="#2a9d3a", lw=2, label="ground truth")
    if "odom_x" in errors:
        ax.plot(errors["odom_x"], errors["odom_y"], color="#888888", lw=1.5, ls="--", label="odometry alone")
    ax.plot(errors["x"], errors["y"], color="#d2691e", lw=1.2, label=f"estimate ({run.method})")
    ax.plot(errors["true_x"].iloc[0], errors["true_y"].iloc[0], "ko", ms=5, label="start")
    pad = 1.0
    xs = np.concatenate([errors["true_x"], errors["x"]])
    ys = np.concatenate([errors["true_y"], errors["y"]])
    ax.set_xlim(xs.min() - pad, xs.max() + pad)
    ax.set_ylim(ys.min() - pad, ys.max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{run.label}: {run.method}" + ("" if occupancy else " (map file not found: no grid)"), fontsize=10)
    ax.legend(fontsize=8, loc="best")
    return Figure(f"trajectory_{run.slug}.png",
                  f"Top-down trajectories of {run.method} on {run.label}: ground truth, odometry alone, estimate "
                  "(grid: the map's occupancy; dark occupied, white free, grey unknown).", _png(fig))


def error_figures(runs: list[Run]) -> list[Figure]:
    """Per session: the position error of every method over the frames (0.5 m line), and its histogram."""
    figures = []
    by_session: dict[str, list[Run]] = {}
    for r in runs:
        by_session.setdefault(r.label, []).append(r)
    for session, group in sorted(by_session.items()):
        tables = [(r, r.table("errors.csv")) for r in sorted(group, key=lambda r: r.method)]
        tables = [(r, t) for r, t in tables if t is not None and not t.empty]
        if not tables:
            continue
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.8))
        odom_drawn = any(r.method == "odometry" for r, _ in tables)
        for r, t in tables:
            style = {"color": "#888888", "ls": "--"} if r.method == "odometry" else {}
            a1.plot(t["frame"], t["error_m"], lw=1.1, label=r.method, **style)
            a2.hist(np.clip(t["error_m"], 0, 5), bins=40, range=(0, 5), histtype="step", lw=1.3, label=r.method, **style)
        if not odom_drawn and "odom_x" in tables[0][1]:
            t = tables[0][1]
            odo = np.hypot(t["odom_x"] - t["true_x"], t["odom_y"] - t["true_y"])
            a1.plot(t["frame"], odo, color="#888888", ls="--", lw=1.1, label="odometry alone")
            a2.hist(np.clip(odo, 0, 5), bins=40, range=(0, 5), histtype="step", color="#888888", ls="--",
                    label="odometry alone")
        a1.axhline(SUCCESS_M, color="k", lw=0.8, ls=":", label="0.5 m")
        a1.set_xlabel("frame")
        a1.set_ylabel("position error (m)")
        a1.set_yscale("symlog", linthresh=0.5)
        a1.set_ylim(0, None)
        a2.axvline(SUCCESS_M, color="k", lw=0.8, ls=":")
        a2.set_xlabel("position error (m), clipped at 5")
        a2.set_ylabel("frames")
        a1.legend(fontsize=7, ncol=2)
        fig.suptitle(f"{session}: localization error", fontsize=10)
        figures.append(Figure(f"errors_{_slug(session)}.png",
                              f"{session}: position error over the frames (the dotted line is the 0.5 m success "
                              "radius) and its histogram, every method and odometry alone.", _png(fig)))
    return figures


def psnr_figure(df: pd.DataFrame) -> Figure | None:
    """Full PSNR of each variant beside the mean-colour and nearest-seen baselines, per session."""
    full = df[(df["split"] == "full") & (df["metric"] == "psnr")]
    if full.empty:
        return None
    pivot = full.pivot_table(index="session", columns="method", values="value")
    cols = [m for m in VARIANT_LABELS if m in pivot.columns]
    fig, ax = plt.subplots(figsize=(max(5.5, 1.6 * len(pivot) + 3), 3.8))
    width = 0.8 / len(cols)
    for i, m in enumerate(cols):
        hatch = "//" if m in ("mean-colour", "nearest-seen") else None
        ax.bar(np.arange(len(pivot)) + i * width, pivot[m], width, label=VARIANT_LABELS[m], hatch=hatch)
    ax.set_xticks(np.arange(len(pivot)) + 0.4 - width / 2, pivot.index)
    ax.set_ylabel("Full PSNR (dB)")
    ax.set_ylim(max(0, np.nanmin(pivot[cols].values) - 3), np.nanmax(pivot[cols].values) + 1)
    ax.legend(fontsize=7, ncol=3)
    return Figure("psnr.png", "Full-split PSNR of every variant beside the baselines (hatched) measured in the same "
                  "eval-render run.", _png(fig))


def navigation_figure(df: pd.DataFrame) -> Figure | None:
    if df.empty:
        return None
    pivot = df.pivot_table(index="world", columns="method", values="success_rate") * 100
    fig, ax = plt.subplots(figsize=(6, 3.6))
    width = 0.8 / max(1, len(pivot.columns))
    for i, m in enumerate(pivot.columns):
        ax.bar(np.arange(len(pivot)) + i * width, pivot[m], width, label=m)
    ax.set_xticks(np.arange(len(pivot)) + 0.4 - width / 2, pivot.index)
    ax.set_ylabel("success within 0.5 m (%)")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=7)
    return Figure("navigation_success.png", "Navigation success rate per world and method.", _png(fig))


def timing_figure(runs: list[Run]) -> Figure | None:
    """Where the time goes: median localization step per method, render time per variant, navigation step."""
    bars: list[tuple[str, float]] = []
    for r in runs:
        m = r.metrics
        if r.kind == "localize" and m.get("step_ms_median") is not None:
            bars.append((f"localize {m['method']} ({r.label})", float(m["step_ms_median"])))
        elif r.kind == "eval-render":
            for v, s in (m.get("render_s_per_frame") or {}).items():
                bars.append((f"render {v} ({r.label})", 1000.0 * float(s)))
        elif r.kind == "navigate" and m.get("loc_ms_median") is not None:
            bars.append((f"navigate {m['method']} loc ({r.label})", float(m["loc_ms_median"])))
    if not bars:
        return None
    fig, ax = plt.subplots(figsize=(7, 0.28 * len(bars) + 1.2))
    ax.barh([b[0] for b in bars], [b[1] for b in bars], color="#4a7ab5")
    ax.set_xscale("log")
    ax.set_xlabel("ms (median step or per rendered frame), log scale")
    ax.tick_params(axis="y", labelsize=7)
    ax.invert_yaxis()
    return Figure("timings.png", "Timings: median localization step, render time per frame, navigation localization "
                  "step (each as measured by its run, on the run's machine).", _png(fig))


def existing_image(path: Path, name: str, caption: str) -> Figure | None:
    """A PNG a run already wrote (eval-render's render grid, a navigation episode), taken as it is."""
    return Figure(name, caption, path.read_bytes()) if path.exists() else None
