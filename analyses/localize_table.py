"""`rnrnav localize-table`: every localization method on every session, and the Markdown analog of the
paper's Table II with the paper's ScanNet figures beside ours.

Protocol 'paper': the maps from a uniform 10 % of each session's frames (every 10th), the session's
frames localized with ground-truth increments plus seeded noise (or its /odom). Protocol 'robot':
SURVEY:ROUTE pairs, the maps from the survey session, the route session localized with its own /odom.
Renderer-in-the-loop methods (locnerf, optim) cost seconds per frame, so they see every
`render_every`-th of the frames the others see (said in the table).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from analyses.batch import BatchConfig, Task, run_tasks
from recorders.errors import UserInputError, require_file
from workbench.localization.method_names import ENCODER_OF, FROM_TRUTH, METHODS
from workbench.localization.replay import LocalizeConfig
from workbench.mapping import BuildMapConfig
from workbench.rnrmap.checkpoint import shipped

MAP_EVERY = 10  # a uniform 10 % of the frames, as in the paper's protocol
RENDER_METHODS = ("locnerf", "optim")
# Table II of the paper (ScanNet): e_dist m, e_ori deg, RR %
PAPER_TABLE_II = {
    "locnerf": ("Loc-NeRF", 1.472, 44.7, 44.3),
    "rnrmap": ("RNR-Map", 0.375, 14.7, 90.1),
    "rnrmap-pf": ("RNR-Map w/ PF", 0.156, 5.8, 95.7),
    "rnrmap++": ("RNR-Map++", 0.293, 10.6, 94.5),
    "rnrmap++-pf": ("RNR-Map++ w/ PF (RNR-Nav)", 0.119, 4.1, 97.1),
    "optim": ("RNR-Map w/ optimisation", None, None, None),
    "odometry": ("Odometry alone (baseline)", None, None, None),
}


@dataclass(frozen=True)
class TableConfig:
    sessions: tuple[str, ...]
    out: Path
    protocol: str = "paper"
    methods: tuple[str, ...] = METHODS
    every: int = 1
    render_every: int = 5
    max_frames: int | None = None
    seed: int = 0
    force: bool = False
    kidnap_at: float | None = None
    progress: bool = False
    batch: BatchConfig = field(default_factory=BatchConfig)  # serial, local workers or Ray
    tracking: bool = False  # also the filters from the true first pose (rows "<method>-from-truth")
    query_precision: str = "auto"  # the query networks' float format (workbench/localization/precision.py)


def _pairs(config: TableConfig) -> list[tuple[str, Path, Path]]:
    """(label, map session, localized session) per entry."""
    pairs = []
    for s in config.sessions:
        if config.protocol == "robot":
            if ":" not in s:
                raise UserInputError(None, f"protocol robot takes SURVEY:ROUTE pairs, got {s!r}")
            survey, route = (Path(p) for p in s.split(":", 1))
            pairs.append((route.stem, require_file(survey, "session"), require_file(route, "session")))
        else:
            p = require_file(Path(s), "session")
            pairs.append((p.stem, p, p))
    return pairs


def localize_table(config: TableConfig) -> dict[str, Any]:
    """Maps first (one task per session and encoder), then one localize task per session and method, on the
    batch engine; a session whose map or run fails is listed by name with its error and the rest finish."""
    unknown = set(config.methods) - set(METHODS)
    if unknown:
        raise UserInputError(None, f"unknown methods {', '.join(sorted(unknown))}")
    out = Path(config.out)
    (out / "maps").mkdir(parents=True, exist_ok=True)
    pairs = _pairs(config)
    map_tasks, map_paths = [], {}
    for label, map_session, _ in pairs:
        for variant in ("rnrmap", "rnrmap++"):
            path = out / "maps" / f"{map_session.stem}_{variant.replace('+', 'p')}.rnrmap"
            map_paths[(label, variant)] = path
            if any(t.kwargs["config"].out == path for t in map_tasks):
                continue  # one survey mapped once, however many routes it serves
            if not path.exists() or config.force:
                map_tasks.append(Task(f"{label} {variant} map", "workbench.mapping:build_map", {"config": BuildMapConfig(
                    map_session, path, shipped(variant), every=MAP_EVERY, overwrite=True)}))
    failed_maps = {t.kwargs["config"].out: o.error for t, o in zip(map_tasks, run_tasks(map_tasks, config.batch))
                   if not o.ok}
    jobs: list[tuple[str, str, Task | None, dict[str, Any] | None]] = []  # label, name, task or finished metrics
    for label, _, session in pairs:
        runs_of = [(m, m, None, False) for m in config.methods]
        if config.tracking:
            runs_of += [(m, m + FROM_TRUTH, None, True) for m in ("rnrmap-pf", "rnrmap++-pf") if m in config.methods]
        if config.kidnap_at is not None:
            runs_of.append(("rnrmap++-pf", "rnrmap++-pf-kidnap", config.kidnap_at, False))
        for method, name, kidnap, from_truth in runs_of:
            run_dir = out / "runs" / label / name
            map_path = map_paths[(label, ENCODER_OF.get(method, "rnrmap++"))]
            if map_path in failed_maps:
                jobs.append((label, name, None, {"error": f"its map failed: {failed_maps[map_path]}"}))
            elif (run_dir / "metrics.json").exists() and not config.force:
                jobs.append((label, name, None, json.loads((run_dir / "metrics.json").read_text())))
            else:
                every = config.every * (config.render_every if method in RENDER_METHODS else 1)
                max_frames = None if config.max_frames is None else max(2, config.max_frames // (every // config.every))
                cfg = LocalizeConfig(session, map_path, run_dir, method,
                                     every, seed=config.seed, max_frames=max_frames, kidnap_at=kidnap, overwrite=True,
                                     start_from_truth=from_truth, query_precision=config.query_precision,
                                     progress=config.progress and config.batch.workers == 1 and config.batch.ray is None)
                jobs.append((label, name, Task(f"{label} {name}", "workbench.localization.replay:localize",
                                               {"config": cfg}), None))
    outcomes = iter(run_tasks([t for _, _, t, _ in jobs if t is not None], config.batch))
    runs: list[dict[str, Any]] = []
    for label, name, task, done in jobs:
        if task is not None:
            o = next(outcomes)
            done = o.value if o.ok else {"error": o.error}
        runs.append({"label": label, "name": name, **done})
    md = out / "localize_table.md"
    md.write_text(markdown(runs, config))
    (out / "localize_table.json").write_text(json.dumps({"protocol": config.protocol, "runs": runs}, indent=2) + "\n")
    return {"markdown": str(md), "failed": [f"{r['label']} {r['name']}: {r['error']}" for r in runs if "error" in r],
            "runs": [{k: r.get(k) for k in ("label", "name", "e_dist_m", "e_ori_deg", "rr", "error") if k in r}
                     for r in runs]}


def markdown(runs: list[dict[str, Any]], config: TableConfig) -> str:
    lines = [f"# Table II analog (protocol {config.protocol})", "",
             "e_dist: mean position error; e_ori: mean absolute heading error; RR: share of frames with position "
             "error below 0.5 m. Paper: ScanNet, R = 18. Odometry alone is the trivial baseline (dead reckoning "
             "from the true first pose).", ""]
    for label in dict.fromkeys(r["label"] for r in runs):
        rows = [r for r in runs if r["label"] == label]
        odometry = next((r["odometry"] for r in rows if "odometry" in r), "n/a")
        lines += [f"## {label}", "", f"odometry: {odometry}", "",
                  "| method | frames | e_dist (m) | e_ori (deg) | RR (%) | step ms (median / p95) | start | paper e_dist / e_ori / RR |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in rows:
            if "error" in r:
                lines.append(f"| {r['name']} | **failed**: {r['error']} | | | | | | |")
                continue
            name, *paper = PAPER_TABLE_II[r["method"]]
            paper_txt = "—" if paper[0] is None else f"{paper[0]:.3f} / {paper[1]:.1f} / {paper[2]:.1f}"
            if r["name"].endswith(FROM_TRUTH):
                name += ", from the true start"
            if r["name"].endswith("-kidnap"):
                k = r.get("kidnap", {})
                rec = k.get("frames_to_recover")
                name += f", kidnapped at frame {k.get('at_frame')} ({k.get('distance_m')} m): " + (
                    f"recovered in {rec} frames" if rec is not None else "not recovered")
            lines.append(f"| {name} | {r['frames']} (every {r['every']}) | {r['e_dist_m']:.3f} | {r['e_ori_deg']:.1f} | "
                         f"{100 * r['rr']:.1f} | {r['step_ms_median']:.0f} / {r['step_ms_p95']:.0f} | {r['start']} | {paper_txt} |")
        lines.append("")
    return "\n".join(lines) + "\n"
