"""Finished runs read back from disk: what `report` and `compare` take. A run is a directory that holds
`metrics.json` (written last, so a run without it did not finish); its kind follows from the keys each
command writes. A `localize-table` directory stands for the localize runs under it."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from recorders.errors import UserInputError
from workbench.localization.method_names import FROM_TRUTH, GLOBAL_START

KINDS = ("eval-render", "localize", "navigate")


@dataclass(frozen=True)
class Run:
    kind: str  # one of KINDS
    path: Path
    metrics: dict[str, Any]

    @property
    def label(self) -> str:
        """The session (or world) the run scored: the unit the report's mean and deviation run over."""
        if self.kind == "navigate":
            return str(self.metrics["world"])
        return Path(str(self.metrics.get("session", self.path.name))).stem

    @property
    def method(self) -> str:
        """The row the run belongs to: its method, and a kidnapped replay or a goal variant apart from it."""
        if self.kind == "eval-render":
            return "variants"
        if self.kind == "navigate":
            from analyses.navigate_table import row_key

            return row_key(self.metrics)
        method = str(self.metrics.get("method", ""))
        tracked = method in GLOBAL_START and self.metrics.get("start") == "ground truth"
        return method + (FROM_TRUTH if tracked else "") + ("-kidnap" if self.metrics.get("kidnap") else "")

    @property
    def slug(self) -> str:
        """A file-name-safe name unique to this run (two runs of one method and session get two figures)."""
        import hashlib

        tag = hashlib.sha1(str(self.path.resolve()).encode()).hexdigest()[:6]
        return "".join(c if c.isalnum() or c in "-_" else "_" for c in f"{self.label}_{self.method}_{tag}")

    def table(self, name: str) -> pd.DataFrame | None:
        """A CSV the run wrote beside its metrics (errors.csv, episodes.csv), or None."""
        p = self.path / name
        if not p.exists():
            return None
        try:
            return pd.read_csv(p)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise UserInputError(p, f"is not a readable CSV table ({exc})") from None


def kind_of(metrics: dict[str, Any]) -> str | None:
    if "variants" in metrics and "baselines" in metrics:
        return "eval-render"
    if "spl" in metrics and "world" in metrics:
        return "navigate"
    if "rr" in metrics and "method" in metrics:
        return "localize"
    return None


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise UserInputError(path, f"is not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserInputError(path, f"cannot be read ({exc})") from None
    if not isinstance(data, dict):
        raise UserInputError(path, "does not hold a JSON object")
    return data


def load_run(path: str | Path) -> list[Run]:
    """One run directory (or a localize-table directory: its runs), refused in one line when it is none."""
    p = Path(path)
    if not p.exists():
        raise UserInputError(p, "no such run directory")
    if p.is_file():
        p = p.parent if p.name == "metrics.json" else p
        if p.is_file():
            raise UserInputError(p, "is a file; pass the run's directory (the one holding metrics.json)")
    metrics_path = p / "metrics.json"
    if metrics_path.exists():
        metrics = _read_json(metrics_path)
        kind = kind_of(metrics)
        if kind is None:
            raise UserInputError(metrics_path, "is not the metrics of an eval-render, localize or navigate run")
        return [Run(kind, p, metrics)]
    if (p / "localize_table.json").exists():
        runs = [Run("localize", m.parent, _read_json(m)) for m in sorted(p.glob("runs/*/*/metrics.json"))]
        if not runs:
            raise UserInputError(p, "is a localize-table directory without a finished run under runs/")
        return runs
    partial = list(p.glob("*.partial"))
    why = "an unfinished run (only .partial files)" if partial else "no metrics.json"
    raise UserInputError(p, f"holds no finished run ({why})")


def load_runs(paths: list[str | Path]) -> list[Run]:
    """Every run named, each once (a directory named twice, or inside a table named too, counts once)."""
    seen: dict[Path, Run] = {}
    for path in paths:
        for run in load_run(path):
            seen.setdefault(run.path.resolve(), run)
    return list(seen.values())
