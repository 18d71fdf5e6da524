"""`rnrnav report RUN... --out DIR`: one self-contained HTML page (figures embedded), its Markdown twin
(figures beside it) and report.json, from any mix of eval-render, localize (or localize-table) and
navigate runs: the Table I, II and III analogs over sessions, each run's configuration, checkpoints and
machine. report.json is written last: a directory without it holds no finished report."""

from __future__ import annotations

import base64
import datetime as dt
import html
import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from analyses import report_plots as plots
from analyses import report_tables as tables
from analyses.run_loading import Run, load_runs
from recorders.errors import UserInputError
from workbench.provenance import machine

EPISODE_PICTURES_PER_RUN = 2  # top-down pictures of the first episodes of each navigate run
CONFIG_KEYS = ("method", "variant", "session", "map", "world", "pose_source", "seed", "every", "angles", "start",
               "odometry", "pairs", "max_steps", "goal", "frames", "frames_total", "map_frames", "episodes")


@dataclass(frozen=True)
class ReportConfig:
    runs: tuple[str, ...]
    out: Path
    overwrite: bool = False


@dataclass(frozen=True)
class ReportResult:
    html: Path
    markdown: Path
    json: Path
    runs: int
    kinds: dict[str, int]

    def to_dict(self) -> dict[str, Any]:
        return {"html": str(self.html), "markdown": str(self.markdown), "json": str(self.json), "runs": self.runs,
                "kinds": self.kinds}


def _checkpoints(run: Run) -> list[dict[str, Any]]:
    m = run.metrics
    if run.kind == "eval-render":
        shas = m.get("checkpoint_sha256") or {}
        return [{"path": p, "variant": v, "sha256": shas.get(v)} for v, p in (m.get("checkpoints") or {}).items()]
    found = m.get("checkpoints")
    if isinstance(found, list):
        return found
    return [{"path": m["encoder"], "variant": m.get("variant"), "sha256": None}] if m.get("encoder") else []


def run_rows(runs: list[Run]) -> pd.DataFrame:
    """Provenance, one row per run: what ran, on what, with which weights, on which machine."""
    rows = []
    for r in runs:
        cfg = {k: r.metrics[k] for k in CONFIG_KEYS if r.metrics.get(k) is not None}
        mach = r.metrics.get("machine") or {}
        rows.append({"kind": r.kind, "session": r.label, "method": r.method, "path": str(r.path),
                     "configuration": ", ".join(f"{k}={v}" for k, v in cfg.items() if k not in ("method", "session")),
                     "checkpoints": ", ".join(f"{c.get('variant') or Path(str(c['path'])).name}:"
                                              f"{(c.get('sha256') or 'no hash')[:12]}" for c in _checkpoints(r)),
                     "machine": (f"{mach.get('processor')} {mach.get('cpus')} CPUs, torch {mach.get('torch')}"
                                 + (f", {mach['gpu']}" if mach.get("gpu") else "")) if mach else "not recorded"})
    return pd.DataFrame(rows)


@dataclass
class _Section:
    title: str
    text: list[str]
    frames: list[tuple[str, pd.DataFrame]]
    figures: list[plots.Figure]


def _sections(runs: list[Run]) -> tuple[list[_Section], dict[str, Any]]:
    by_kind = {k: [r for r in runs if r.kind == k] for k in ("eval-render", "localize", "navigate")}
    data: dict[str, Any] = {}
    sections = []
    if by_kind["eval-render"]:
        df = tables.render_rows(by_kind["eval-render"])
        t1 = tables.table_i(df)
        per = df[df["metric"] == "psnr"].pivot_table(index=["session", "split"], columns="method", values="value")
        per = per[[m for m in plots.VARIANT_LABELS if m in per.columns]].round(2).reset_index()
        per.columns.name = None  # the pivot's "method" label is not a column
        figs = [f for f in [plots.psnr_figure(df)] if f]
        for r in by_kind["eval-render"]:
            f = plots.existing_image(r.path / "renders.png", f"renders_{r.slug}.png",
                                     f"{r.label}: ground truth beside each variant and the baselines (eval-render's grid).")
            if f:
                figs.append(f)
        sections.append(_Section("Rendering quality (Table I analog)",
                                 ["Mean ± standard deviation over sessions (one figure where one session). The baselines "
                                  "were measured in the same runs on the same frames."],
                                 [("Table I analog", t1), ("PSNR per session and split", per)], figs))
        data["table_i"] = t1.to_dict(orient="records")
        data["rendering_rows"] = df.to_dict(orient="records")
    if by_kind["localize"]:
        df = tables.localize_rows(by_kind["localize"])
        t2 = tables.table_ii(df)
        per = df[["session", "method", "frames", "e_dist_m", "e_ori_deg", "rr", "step_ms_median"]]
        figs = [f for r in by_kind["localize"] if r.method != "odometry" for f in [plots.trajectory_figure(r)] if f]
        figs += plots.error_figures(by_kind["localize"])
        sections.append(_Section("Localization (Table II analog)",
                                 ["E_dist and E_ori are mean errors over the frames; RR is the share of frames within "
                                  "0.5 m. Odometry alone is dead reckoning from the true start, replayed on the same "
                                  "frames of the same run."],
                                 [("Table II analog", t2), ("Per session", per)], figs))
        data["table_ii"] = t2.to_dict(orient="records")
        data["localization_rows"] = per.to_dict(orient="records")
    if by_kind["navigate"]:
        df = tables.navigate_rows(by_kind["navigate"])
        t3 = tables.table_iii(df)
        figs = [f for f in [plots.navigation_figure(df)] if f]
        episodes = []
        for r in by_kind["navigate"]:
            ep = r.table("episodes.csv")
            if ep is not None:
                episodes.append(ep.assign(world=r.label, method=r.method)[
                    ["world", "method", "episode", "start", "goal", "success", "final_error_m", "goal_error_m", "spl",
                     "steps", "cause"]])
            for k in range(EPISODE_PICTURES_PER_RUN):
                f = plots.existing_image(r.path / "episodes" / f"{k:02d}.png", f"episode_{r.slug}_{k:02d}.png",
                                         f"{r.label}, {r.method}, episode {k}: top-down (inflated grid, planned path, "
                                         "true and estimated trajectories, goal).")
                if f:
                    figs.append(f)
        ep_df = pd.concat(episodes, ignore_index=True) if episodes else pd.DataFrame()
        sections.append(_Section("Navigation (Table III analog)",
                                 ["Success: stopped by itself within 0.5 m of the true goal, no collision. SPL weighs "
                                  "success by shortest / driven path length. Over worlds: mean ± std."],
                                 [("Table III analog", t3), ("Episodes", ep_df)], figs))
        data["table_iii"] = t3.to_dict(orient="records")
        data["episode_rows"] = ep_df.to_dict(orient="records")
    timing = plots.timing_figure(runs)
    if timing:
        sections.append(_Section("Timings", [], [], [timing]))
    return sections, data


def _html_page(title: str, intro: list[str], provenance: pd.DataFrame, sections: list[_Section]) -> str:
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>"
             "body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1200px;color:#222}"
             "table{border-collapse:collapse;margin:0.6em 0 1.4em;font-size:0.85em}"
             "th,td{border:1px solid #ccc;padding:3px 7px;text-align:right}th{background:#f0f0f0}"
             "td:first-child,th:first-child{text-align:left}figure{margin:1em 0}"
             "img{max-width:100%;border:1px solid #ddd}figcaption{font-size:0.85em;color:#555}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>"]
    parts += [f"<p>{html.escape(t)}</p>" for t in intro]
    for s in sections:
        parts.append(f"<h2>{html.escape(s.title)}</h2>")
        parts += [f"<p>{html.escape(t)}</p>" for t in s.text]
        for name, df in s.frames:
            parts.append(f"<h3>{html.escape(name)}</h3>")
            parts.append(df.to_html(index=False, escape=True, na_rep="n/a") if not df.empty else "<p><em>none</em></p>")
        for f in s.figures:
            b64 = base64.b64encode(f.png).decode("ascii")
            parts.append(f"<figure><img alt='{html.escape(f.name)}' src='data:image/png;base64,{b64}'>"
                         f"<figcaption>{html.escape(f.caption)}</figcaption></figure>")
    parts.append("<h2>Runs</h2>" + provenance.to_html(index=False, escape=True))
    parts.append("</body></html>")
    return "\n".join(parts)


def _markdown_page(title: str, intro: list[str], provenance: pd.DataFrame, sections: list[_Section]) -> str:
    lines = [f"# {title}", "", *intro, ""]
    for s in sections:
        lines += [f"## {s.title}", "", *s.text, ""]
        for name, df in s.frames:
            lines += [f"### {name}", "", tables.markdown(df.astype(object).where(df.notna(), "n/a")), ""]
        for f in s.figures:
            lines += [f"![{f.caption}](figures/{f.name})", "", f"*{f.caption}*", ""]
    lines += ["## Runs", "", tables.markdown(provenance), ""]
    return "\n".join(lines)


def write_report(config: ReportConfig) -> ReportResult:
    if not config.runs:
        raise UserInputError(None, "name at least one run directory")
    runs = load_runs(list(config.runs))
    out = Path(config.out)
    if out.exists() and not out.is_dir():
        raise UserInputError(out, "is a file, not a report directory")
    if (out / "report.json").exists() and not config.overwrite:
        raise UserInputError(out, "already holds a report (pass --force to overwrite it)")
    sections, data = _sections(runs)
    provenance = run_rows(runs)
    here = machine()
    generated = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    kinds = {k: sum(r.kind == k for r in runs) for k in ("eval-render", "localize", "navigate") if any(r.kind == k for r in runs)}
    title = "RNR-Nav workbench report"
    intro = [f"Generated {generated} from {len(runs)} run(s) ({', '.join(f'{v} {k}' for k, v in kinds.items())}) on "
             f"{here['processor']} with {here['cpus']} CPUs{', ' + here['gpu'] if here['gpu'] else ''}; each run's own "
             "machine, configuration and checkpoint hashes are in the Runs table at the end."]
    (out / "report.json").unlink(missing_ok=True)  # until the new one is written, DIR holds no finished report
    shutil.rmtree(out / "figures", ignore_errors=True)  # figures of the report being replaced
    (out / "figures").mkdir(parents=True, exist_ok=True)
    for s in sections:
        for f in s.figures:
            _replace(out / "figures" / f.name, f.png)
    _replace(out / "report.html", _html_page(title, intro, provenance, sections).encode())
    _replace(out / "report.md", _markdown_page(title, intro, provenance, sections).encode())
    report = {"generated": generated, "machine": here, "kinds": kinds,
              "runs": [{"kind": r.kind, "label": r.label, "method": r.method, "path": str(r.path), "metrics": r.metrics}
                       for r in runs],
              "tables": data, "figures": [f.name for s in sections for f in s.figures]}
    _replace(out / "report.json", (json.dumps(_clean(report), indent=2, allow_nan=False) + "\n").encode())  # last
    return ReportResult(out / "report.html", out / "report.md", out / "report.json", len(runs), kinds)


def _replace(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".partial")
    tmp.write_bytes(data)
    tmp.replace(path)


def _clean(value: Any) -> Any:
    """numpy and pandas scalars as JSON values, NaN as null (JSON has no NaN)."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and value != value:
        return None
    return value if isinstance(value, (int, float, str, bool)) or value is None else str(value)
