"""The report's tables as pandas frames: every run flattened to long rows (one figure per row), then the
Table I, II and III analogs as mean and standard deviation over sessions (worlds for navigation), each
beside its trivial baseline measured in the same runs."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from analyses.localize_table import PAPER_TABLE_II
from analyses.navigate_table import PAPER_TABLE_III, row_name
from analyses.render_report import VARIANT_LABELS, refined_key
from analyses.run_loading import Run
from workbench.localization.method_names import FROM_TRUTH



def render_rows(runs: list[Run]) -> pd.DataFrame:
    """eval-render runs: session, method (a variant or a baseline), baseline?, split, metric, value."""
    rows: list[dict[str, Any]] = []
    for run in runs:
        for group, is_base in (("variants", False), ("refined", False), ("baselines", True)):
            for method, splits in run.metrics.get(group, {}).items():
                method = refined_key(method) if group == "refined" else method
                if all(v is None for figures in splits.values() for v in figures.values()):
                    continue  # a variant the run did not evaluate (eval-render keeps every key, null)
                for split, figures in splits.items():
                    for metric in ("psnr", "ssim", "lpips"):
                        v = figures.get(metric)
                        rows.append({"session": run.label, "method": method, "baseline": is_base, "split": split,
                                     "metric": metric, "value": np.nan if v is None else float(v)})
    return pd.DataFrame(rows, columns=["session", "method", "baseline", "split", "metric", "value"])


def localize_rows(runs: list[Run]) -> pd.DataFrame:
    """localize runs: one row per run, and one per run for its odometry-alone baseline where it carries one."""
    rows: list[dict[str, Any]] = []
    for run in runs:
        m = run.metrics
        common = {"session": run.label, "frames": m.get("frames"), "run": str(run.path)}
        rows.append({**common, "method": run.method, "e_dist_m": m["e_dist_m"], "e_ori_deg": m["e_ori_deg"],
                     "rr": m["rr"], "step_ms_median": m.get("step_ms_median"), "baseline": m["method"] == "odometry"})
        base = m.get("odometry_baseline")
        if base and m["method"] != "odometry" and not m.get("kidnap"):  # a kidnapped replay's dead reckoning is not the baseline
            rows.append({**common, "method": "odometry", **{k: base[k] for k in ("e_dist_m", "e_ori_deg", "rr")},
                         "step_ms_median": np.nan, "baseline": True})
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    # the odometry baseline of every run of a session is the same replay (and the odometry method's): once each
    return df.drop_duplicates(subset=["session", "method", "frames", "e_dist_m", "e_ori_deg", "rr"]).reset_index(drop=True)


def navigate_rows(runs: list[Run]) -> pd.DataFrame:
    rows = []
    for run in runs:
        m = run.metrics
        rows.append({"world": m["world"], "method": run.method, "episodes": m["episodes"],
                     "success_rate": m["success_rate"], "success_rate_1m": m["success_rate_1m"], "spl": m["spl"],
                     "collisions": m["collisions"], "loc_ms_median": m.get("loc_ms_median"),
                     "steps_median": m.get("steps_median"), "run": str(run.path)})
    return pd.DataFrame(rows)


def _mean_std(values: pd.Series, decimals: int, scale: float = 1.0) -> str:
    v = values.dropna().astype(float) * scale
    if v.empty:
        return "n/a"
    if len(v) == 1:
        return f"{v.iloc[0]:.{decimals}f}"
    return f"{v.mean():.{decimals}f} ± {v.std(ddof=1):.{decimals}f}"


def table_i(df: pd.DataFrame) -> pd.DataFrame:
    """Rows in the paper's order then the baselines; columns Seen/Full PSNR, SSIM, LPIPS (mean ± std)."""
    if df.empty:
        return pd.DataFrame()
    order = [m for m in VARIANT_LABELS if m in set(df["method"])]
    out = []
    for method in order:
        sub = df[df["method"] == method]
        row = {"Method": VARIANT_LABELS[method] + (" (baseline)" if sub["baseline"].any() else ""),
               "Sessions": sub["session"].nunique()}
        for split in ("seen", "full"):
            for metric, dec in (("psnr", 2), ("ssim", 3), ("lpips", 3)):
                s = sub[(sub["split"] == split) & (sub["metric"] == metric)]["value"]
                row[f"{split.title()} {metric.upper()}"] = _mean_std(s, dec)
        out.append(row)
    return pd.DataFrame(out)


def table_ii(df: pd.DataFrame) -> pd.DataFrame:
    """Per method: E_dist (m), E_ori (deg), RR (%) and the median step, mean ± std over sessions."""
    if df.empty:
        return pd.DataFrame()
    per_session = df.groupby(["method", "session"], as_index=False)[
        ["e_dist_m", "e_ori_deg", "rr", "step_ms_median"]].mean()  # a session replayed twice counts once
    order = [k for k in PAPER_TABLE_II if k in set(df["method"]) and k != "odometry"]
    order += sorted(set(df["method"]) - set(order) - {"odometry"}) + (["odometry"] if "odometry" in set(df["method"]) else [])
    out = []
    for method in order:
        sub = per_session[per_session["method"] == method]
        name, *paper = PAPER_TABLE_II.get(method, (method, None, None, None))
        base, notes = method, []
        for suffix, note in (("-kidnap", "kidnapped"), (FROM_TRUTH, "from the true start")):
            if base.endswith(suffix):
                base, notes = base[: -len(suffix)], [note] + notes
        if notes:
            name = ", ".join([PAPER_TABLE_II.get(base, (base,))[0]] + notes)
            paper = [None] * 3
        out.append({"Method": name, "Sessions": sub["session"].nunique(),
                    "E_dist (m)": _mean_std(sub["e_dist_m"], 3), "E_ori (deg)": _mean_std(sub["e_ori_deg"], 1),
                    "RR (%)": _mean_std(sub["rr"], 1, 100.0), "step ms (median)": _mean_std(sub["step_ms_median"], 1),
                    "Paper (ScanNet)": " / ".join("—" if p is None else f"{p:g}" for p in paper)})
    return pd.DataFrame(out)


def table_iii(df: pd.DataFrame) -> pd.DataFrame:
    """Per method: success (%) per world and over worlds (mean ± std), success within 1 m, SPL, loc ms."""
    if df.empty:
        return pd.DataFrame()
    def base_of(m: str) -> str:  # the method without its variants (navigate_table.row_key's suffixes)
        return m.split("+", 1)[0]

    out = []
    for method in sorted(set(df["method"]), key=lambda m: (list(PAPER_TABLE_III).index(base_of(m))
                                                            if base_of(m) in PAPER_TABLE_III else 99, m)):
        sub = df[df["method"] == method]
        name, paper = row_name(method)
        row = {"Method": name}
        for world in sorted(set(df["world"])):
            w = sub[sub["world"] == world]
            row[f"{world} SR (%)"] = _mean_std(w["success_rate"], 1, 100.0)
        row |= {"SR (%) over worlds": _mean_std(sub["success_rate"], 1, 100.0),
                "SR 1 m (%)": _mean_std(sub["success_rate_1m"], 1, 100.0), "SPL": _mean_std(sub["spl"], 3),
                "Episodes": int(sub["episodes"].sum()), "loc ms (median)": _mean_std(sub["loc_ms_median"], 1),
                "Paper lab / corridor / total SR, ms": " / ".join("—" if p is None else f"{p:g}" for p in paper)}
        out.append(row)
    return pd.DataFrame(out)


def markdown(df: pd.DataFrame) -> str:
    """A GitHub Markdown table (pandas' own needs tabulate, which this project does not otherwise use)."""
    if df.empty:
        return "_no runs of this kind_"
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join(":---" if i == 0 else "---:" for i in range(len(cols))) + "|"]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(str(v) for v in r.tolist()) + " |")
    return "\n".join(lines)
