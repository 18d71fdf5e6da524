"""`rnrnav navigate-table RUN...`: the Markdown analog of the paper's Table III from navigate runs, the
paper's real-Jackal figures beside ours, and the failure causes of the failed episodes."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from recorders.errors import UserInputError, require_file

# Table III of the paper (real Jackal): success rate (%) lab, corridor, total; localization ms per step
PAPER_TABLE_III = {
    "rnrnav": ("RNR-Nav", 95.0, 66.7, 84.4, 39.4),
    "rnrmap-optim": ("RNR-Map w/ Optim", 20.0, 8.3, 15.6, 248.0),
    "odometry": ("Odometry alone (baseline)", None, None, None, None),
}
WORLDS = ("lab", "corridor")
ORACLE = "+oracle-goal"
DEPTH_CHECK = "+depth-check"
CONFIRM = "+goal-confirmed"
KEYFRAMES = "+goal-from-keyframes"
DEPTH_FILTER = "+depth-scan"  # rnrnav's filter also weighing the depth scan (navigate --depth-weight)
SINGLE_FRAME = "+single-frame"  # rnrnav's filter on single-frame query maps (navigate --query-frames 1, the paper's)
START_VIEWS = "+start-from-keyframes"  # the tracker started where the first image is found among the keyframes
GOAL_VARIANTS = {ORACLE: "oracle goal", DEPTH_CHECK: "goal re-ranked by its depth", CONFIRM: "goal confirmed on arrival",
                 KEYFRAMES: "goal found among the map's keyframes"}


def row_key(metrics: dict[str, Any]) -> str:
    """One table row per method, and another for each of its variants: the filter weighing the depth scan,
    and the goal's (oracle goal, depth check, confirmed on arrival, found among the map's keyframes)."""
    goal = str(metrics.get("goal", ""))
    variant = (ORACLE if goal.startswith("oracle") else DEPTH_CHECK if "depth check" in goal
               else CONFIRM if "confirmed on arrival" in goal else KEYFRAMES if "keyframes" in goal else "")
    start = START_VIEWS if "keyframes" in str(metrics.get("start", "")) else ""
    single = SINGLE_FRAME if metrics.get("query_frames") == 1 else ""
    return metrics["method"] + single + (DEPTH_FILTER if metrics.get("depth_weight") else "") + start + variant


def row_name(key: str) -> tuple[str, list[float | None]]:
    """The row's label and the paper's figures beside it (none for a variant)."""
    suffix = next((v for v in GOAL_VARIANTS if key.endswith(v)), "")
    base = key[: len(key) - len(suffix)]
    start = base.endswith(START_VIEWS)
    base = base[: len(base) - len(START_VIEWS)] if start else base
    depth = base.endswith(DEPTH_FILTER)
    base = base[: len(base) - len(DEPTH_FILTER)] if depth else base
    single = base.endswith(SINGLE_FRAME)
    base = base[: len(base) - len(SINGLE_FRAME)] if single else base
    name, *paper = PAPER_TABLE_III.get(base, (base, None, None, None, None))
    parts = (["single-frame query maps"] if single else []) + (["filter weighing the depth scan"] if depth else []) + (
        ["started from the map's keyframes"] if start else []) + ([GOAL_VARIANTS[suffix]] if suffix else [])
    if not parts:
        return name, paper
    if parts == ["single-frame query maps"]:
        return f"{name}, single-frame query maps (the paper's)", paper
    beside = depth or start or suffix not in ("", ORACLE)
    tag = "; ".join((["ablation"] if suffix == ORACLE else []) + (["beside the protocol"] if beside else []))
    return f"{', '.join([name, *parts])} ({tag})", [None] * 4


def read_run(run: Path) -> tuple[dict[str, Any], list[dict[str, str]]]:
    metrics_path = require_file(Path(run) / "metrics.json", "navigate run's metrics.json")
    try:
        metrics = json.loads(metrics_path.read_text())
    except json.JSONDecodeError:
        raise UserInputError(metrics_path, "is not valid JSON") from None
    for key in ("method", "world", "episodes", "success_rate"):
        if key not in metrics:
            raise UserInputError(metrics_path, f"lacks {key!r}: not the metrics of `rnrnav navigate`")
    episodes = Path(run) / "episodes.csv"
    rows = list(csv.DictReader(open(episodes))) if episodes.is_file() else []
    missing = {"episode", "start", "goal", "success", "cause", "final_error_m", "goal_error_m", "steps"} - set(
        rows[0] if rows else {})
    if rows and missing:
        raise UserInputError(episodes, f"lacks the columns {', '.join(sorted(missing))}: not written by `rnrnav navigate`")
    return metrics, rows


def _pct(v: float | None) -> str:
    return "—" if v is None else f"{100 * v:.1f}"


def navigate_table(runs: list[Path], out: Path) -> dict[str, Any]:
    """Write OUT (Markdown) and OUT with .json; one row per method, one column per world."""
    data = [read_run(r) for r in runs]
    by: dict[tuple[str, str], tuple[dict[str, Any], list[dict[str, str]], Path]] = {}
    for (m, rows), run in zip(data, runs):
        key = (row_key(m), m["world"])
        if key in by:
            raise UserInputError(run, f"is a second {key[0]} run in {key[1]} (the first: {by[key][2]}): one per table")
        by[key] = (m, rows, run)
    methods = list(dict.fromkeys(row_key(m) for m, _ in data))
    lines = ["# Table III analog (simulated Jackal)", "",
             "Success: stopped by itself within 0.5 m of the true goal without a collision; 1 m: Habitat's ImageNav "
             "threshold; SPL with the shortest path on the true free space. Paper: real Jackal, 20 lab and 12 "
             "corridor episodes. Odometry alone is the trivial baseline (dead reckoning from the true start, the goal "
             "localized as RNR-Nav does). Oracle-goal rows are an ablation outside the protocol: the robot is given "
             "the goal's true pose, which separates goal localization from tracking and planning. Rows beside the "
             "protocol change how the goal image is placed (re-ranked by its depth, confirmed on arrival by matching "
             "the robot's view against it, or found among the map's keyframes by its features), start the tracker "
             "where the first image is found among the keyframes, or make the filter also weigh the depth scan.", "",
             "| method | lab SR (%) | corridor SR (%) | total SR (%) | SR 1 m (%) | SPL | collisions | loc ms / step "
             "(median) | steps (median) | paper lab / corridor / total / ms |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    summary = []
    for method in methods:
        cells, n_tot, s_tot, s1_tot, spl_tot, coll, ms, steps = {}, 0, 0.0, 0.0, 0.0, 0, [], []
        for w in WORLDS:
            if (method, w) in by:
                m = by[(method, w)][0]
                cells[w] = _pct(m["success_rate"])
                n = m["episodes"]
                n_tot += n
                s_tot += m["success_rate"] * n
                s1_tot += m.get("success_rate_1m", 0.0) * n
                spl_tot += m.get("spl", 0.0) * n
                coll += m.get("collisions", 0)
                ms.append(f"{m['loc_ms_median']:.0f}" if m.get("loc_ms_median") is not None else "—")
                steps.append(f"{m['steps_median']:.0f}" if m.get("steps_median") is not None else "—")
        name, paper = row_name(method)
        paper_txt = "—" if paper[0] is None else f"{paper[0]:.1f} / {paper[1]:.1f} / {paper[2]:.1f} / {paper[3]:.1f}"
        total = s_tot / n_tot if n_tot else None
        lines.append(f"| {name} | {cells.get('lab', '—')} | {cells.get('corridor', '—')} | {_pct(total)} | "
                     f"{_pct(s1_tot / n_tot if n_tot else None)} | {spl_tot / max(n_tot, 1):.3f} | {coll} | "
                     f"{' / '.join(ms)} | {' / '.join(steps)} | {paper_txt} |")
        summary.append({"method": method, "success_rate": {w: by[(method, w)][0]["success_rate"] for w in WORLDS
                                                            if (method, w) in by}, "total": total})
    lines += ["", "ms and steps: lab / corridor where both ran.", "", "## Failed episodes", ""]
    for (method, w), (m, rows, run) in by.items():
        failed = [r for r in rows if r.get("success") != "True"]
        lines += [f"### {method}, {w} ({len(failed)} of {m['episodes']} failed; {run})", ""]
        if failed:
            lines += ["| episode | start -> goal | cause | final error (m) | goal error (m) | steps |", "|---|---|---|---|---|---|"]
            lines += [f"| {r['episode']} | {r['start']} -> {r['goal']} | {r['cause']} | {r['final_error_m']} | "
                      f"{r['goal_error_m']} | {r['steps']} |" for r in failed]
        lines.append("")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    out.with_suffix(".json").write_text(json.dumps({"rows": summary, "runs": [str(r) for r in runs]}, indent=2) + "\n")
    return {"markdown": str(out), "rows": summary}
