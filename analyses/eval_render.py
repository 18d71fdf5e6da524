"""`rnrnav eval-render SESSION --out DIR`: the paper's rendering protocol (section V-B-1) per variant.

The map is built from a uniform 10 % of the frames; *Seen* renders those frames, *Full* all frames
(uniformly subsampled to at most `max_frames` each, to bound the time on a CPU; the counts used are
reported). Metrics at the standardised resolution (fx = fy = 128): PSNR, SSIM, LPIPS (null without
AlexNet weights on the machine). Beside the variants, in the same run, the baselines of
`render_baselines` (mean-colour, nearest-seen). Poses are gravity-aligned as build-map aligns them.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from analyses import render_baselines as baselines
from analyses.batch import BatchConfig
from analyses.image_metrics import ImageMetrics
from analyses.render_report import refined_key, summary_details, table_markdown, write_grid_png, write_metrics_json
from recorders.errors import UserInputError
from recorders.session.reader import SessionReader
from workbench.mapping import aligned, map_from_frames, posed_frames, to_tensors
from workbench.rnrmap.gravity import session_alignment
from recorders.progress import progress
from workbench.provenance import checkpoint_identity, machine
from workbench.rnrmap.checkpoint import load_checkpoint, shipped
from workbench.rnrmap.config import VARIANTS
from workbench.rnrmap.refinement import RefineConfig, refine_map
from workbench.rnrmap.registration import MapFrame, normalized


@dataclass(frozen=True)
class EvalRenderConfig:
    session: Path
    out: Path
    variants: tuple[str, ...] = VARIANTS
    checkpoints: dict[str, Path] = field(default_factory=dict)  # default: the shipped ones
    seen_every: int = 10  # a uniform 10 % of the frames build the map
    max_frames: int = 100  # per split
    pose_source: str = "auto"
    grid_rows: int = 4
    gravity: str = "auto"
    progress: bool = False
    refine_steps: int = 0  # > 0: also each variant's map refined on its Seen frames (workbench.rnrmap.refinement)


@dataclass
class EvalRenderResult:
    out: Path
    metrics: dict[str, Any]
    wall_s: float


def _uniform(indices: list[int], n: int) -> list[int]:
    if len(indices) <= n:
        return list(indices)
    return [indices[int(i)] for i in np.linspace(0, len(indices) - 1, n).round().astype(int)]


@torch.no_grad()
def eval_render(config: EvalRenderConfig) -> EvalRenderResult:
    t0 = time.perf_counter()
    unknown = [v for v in config.variants if v not in VARIANTS]
    if unknown:
        raise UserInputError(None, f"unknown variant(s) {', '.join(unknown)}; expected {', '.join(VARIANTS)}")
    if config.refine_steps < 0:
        raise UserInputError(None, "--refine must be 0 (off) or a number of steps")
    models = {v: load_checkpoint(config.checkpoints.get(v, shipped(v)), expect_variant=v) for v in config.variants}
    with SessionReader(config.session) as reader:
        source = reader.resolve_pose_source(config.pose_source)
        if source is None:
            raise UserInputError(config.session, "has no poses to evaluate against")
        frames = [(rgb, depth, K, T) for rgb, depth, K, T, _ in
                  progress(posed_frames(reader, source, 1), None, "read", config.progress)]
    if len(frames) < config.seen_every:
        raise UserInputError(config.session, f"has only {len(frames)} posed frames; need at least {config.seen_every}")
    alignment = session_alignment(frames, config.gravity, config.session)
    frames = aligned(frames, alignment)
    seen = list(range(0, len(frames), config.seen_every))
    splits = {"seen": _uniform(seen, config.max_frames), "full": _uniform(list(range(len(frames))), config.max_frames)}
    centre = np.mean([frames[i][3][:3, 3] for i in seen], axis=0)
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict[str, dict]] = {}
    grid_idx = _uniform(splits["full"], config.grid_rows)
    renders: dict[str, list[np.ndarray]] = {}
    timings: dict[str, float] = {}
    lpips_reason = None
    n_renders = sum(len(v) for v in splits.values())
    refined: dict[str, dict[str, dict]] = {}
    refinement: dict[str, dict] = {}
    for variant, (model, manifest) in models.items():
        frame = MapFrame.centred_on(float(centre[0]), float(centre[1]), model.config.grid)
        seen_frames = [frames[i] for i in seen]
        S, N, _ = map_from_frames(model, seen_frames, frame)
        t_r = time.perf_counter()
        results[variant] = _render_splits(model, S, N, frame, frames, splits, grid_idx, renders, variant, config.progress)
        timings[variant] = (time.perf_counter() - t_r) / n_renders
        if config.refine_steps > 0:
            rcfg = RefineConfig(steps=config.refine_steps)
            fit = refine_map(model, normalized(S, N), N, frame, seen_frames, rcfg, config.progress)
            refinement[variant] = fit.to_dict(rcfg)
            refined[variant] = _render_splits(model, fit.M * N[None], N, frame, frames, splits, grid_idx, renders,
                                              refined_key(variant), config.progress)
        lpips_reason = results[variant]["full"].get("lpips_reason")
    base_results = _baselines(frames, seen, splits, grid_idx, renders)
    frames_count = {k: len(v) for k, v in splits.items()}
    extra = {"session": str(config.session), "pose_source": source, "frames_total": len(frames),
             "baselines": base_results, "gravity": {k: v for k, v in alignment.to_dict().items() if k != "T"},
             "map_frames": len(seen), "lpips_reason": lpips_reason, "details": summary_details(results),
             "checkpoints": {v: str(config.checkpoints.get(v, shipped(v))) for v in config.variants},
             "render_s_per_frame": timings, "machine": machine(),
             "checkpoint_sha256": {v: checkpoint_identity(config.checkpoints.get(v, shipped(v)))["sha256"]
                                   for v in config.variants}}
    if refined:
        extra["refined"] = {v: {split: {k: m.get(k) for k in ("psnr", "ssim", "lpips")} for split, m in r.items()}
                            for v, r in refined.items()}
        extra["refinement"] = refinement
    (out / "table.md").write_text(table_markdown(results, frames_count, baselines=base_results, refined=refined) + "\n")
    write_grid_png(out / "renders.png", [frames[i][0] for i in grid_idx], renders)
    write_metrics_json(out / "metrics.json", results, frames_count, extra)  # last: the run is finished
    return EvalRenderResult(out, json.loads((out / "metrics.json").read_text()), time.perf_counter() - t0)


def _render_splits(model, S: torch.Tensor, N: torch.Tensor, frame: MapFrame, frames: list[tuple],
                   splits: dict[str, list[int]], grid_idx: list[int], renders: dict[str, list[np.ndarray]],
                   column: str, show_progress: bool) -> dict[str, dict]:
    """Render the map (S, N) at every frame of each split; metric summaries per split, grid frames into `renders`."""
    jobs = [(split, i) for split, idx in splits.items() for i in idx]
    metrics = {split: ImageMetrics.create() for split in splits}
    for split, i in progress(jobs, len(jobs), column, show_progress):
        rgb, depth, K, T = frames[i]
        _, _, Kt, Tt = to_tensors(rgb, depth, K, T)
        pred = model.render(S[None], N[None], frame, Kt, Tt, rgb.shape[0], rgb.shape[1])["rgb"][0]
        pred = pred.permute(1, 2, 0).numpy()
        metrics[split].add(pred, rgb.astype(np.float32) / 255.0)
        if split == "full" and i in grid_idx:
            renders.setdefault(column, []).append((pred * 255 + 0.5).astype(np.uint8))
    return {split: metrics[split].summary() for split in splits}


def _baselines(frames: list[tuple], seen: list[int], splits: dict[str, list[int]], grid_idx: list[int],
               renders: dict[str, list[np.ndarray]]) -> dict[str, dict[str, dict]]:
    """Metrics of render_baselines.BASELINES on the same splits; their grid renders go into `renders`."""
    colour = baselines.mean_colour([frames[i][0] for i in seen])
    seen_poses = [(i, frames[i][3]) for i in seen]
    out: dict[str, dict[str, dict]] = {name: {} for name in baselines.BASELINES}
    for split, idx in splits.items():
        scores = {name: ImageMetrics.create() for name in baselines.BASELINES}
        for i in idx:
            rgb, depth, K, T = frames[i]
            h, w = rgb.shape[:2]
            gt = rgb.astype(np.float32) / 255.0
            src = baselines.nearest(T, seen_poses, exclude=i)
            flat = baselines.constant_image(colour, h, w)
            if src is None:  # a single Seen frame: nothing else to warp from
                warped = flat
            else:
                s_rgb, s_depth, s_K, s_T = frames[src]
                warped = baselines.reproject(s_rgb, s_depth, s_K, s_T, K, T, h, w, colour)
            preds = {"mean-colour": flat, "nearest-seen": warped}
            for name, pred in preds.items():
                scores[name].add(pred, gt)
                if split == "full" and i in grid_idx:
                    renders.setdefault(name, []).append((pred * 255 + 0.5).astype(np.uint8))
        for name in baselines.BASELINES:
            summary = scores[name].summary()
            out[name][split] = {k: summary.get(k) for k in ("psnr", "ssim", "lpips")}
    return out


def eval_render_sessions(config: EvalRenderConfig, sessions: list[Path], batch: BatchConfig) -> dict[str, Any]:
    """eval-render of each session into OUT/<session>/ (one task each, on the batch engine), then the Table I
    analog over them (mean ± std) in OUT/table.md and OUT/eval_render.json; a failed session is listed by
    name and the others finish."""
    from dataclasses import replace

    from analyses.batch import Task, run_tasks
    from analyses.report_tables import markdown, render_rows, table_i
    from analyses.run_loading import Run

    stems = [Path(s).stem for s in sessions]
    if len(set(stems)) != len(stems):
        raise UserInputError(None, "two sessions share a file name; each gets OUT/<name>/: rename one")
    out = Path(config.out)
    tasks = [Task(stem, "analyses.eval_render:eval_render",
                  {"config": replace(config, session=Path(s), out=out / stem, progress=False)})
             for s, stem in zip(sessions, stems)]
    out.mkdir(parents=True, exist_ok=True)
    outcomes = run_tasks(tasks, batch)
    runs = [Run("eval-render", o.value.out, o.value.metrics) for o in outcomes if o.ok]
    failed = [f"{o.name}: {o.error}" for o in outcomes if not o.ok]
    table = table_i(render_rows(runs))
    lines = ["# Table I analog over sessions", "", f"{len(runs)} session(s): {', '.join(r.label for r in runs) or 'none'}."
             " Mean ± standard deviation over sessions; the baselines measured in the same runs.", "", markdown(table)]
    lines += ["", "## Failed sessions", ""] + [f"- {f}" for f in failed] if failed else []
    (out / "table.md").write_text("\n".join(lines) + "\n")
    summary = {"sessions": [str(s) for s in sessions], "finished": [str(r.path) for r in runs], "failed": failed,
               "table_i": table.to_dict(orient="records")}
    (out / "eval_render.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
