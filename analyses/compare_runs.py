"""`rnrnav compare RUN_A RUN_B`: two runs of the same kind side by side, every figure with B - A. The
figures are the headline keys each command writes (stable names), flattened to dotted paths."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from analyses.run_loading import Run, load_run
from recorders.errors import UserInputError

# Which direction is better, per figure (True: higher is better); anything else is shown without a verdict.
HIGHER_IS_BETTER = {"psnr": True, "ssim": True, "lpips": False, "rr": True, "e_dist_m": False, "e_ori_deg": False,
                    "success_rate": True, "success_rate_1m": True, "spl": True, "collisions": False,
                    "step_ms_median": False, "step_ms_p95": False, "loc_ms_median": False, "steps_median": None}
HEADLINE = {"localize": ("e_dist_m", "e_ori_deg", "rr", "step_ms_median", "step_ms_p95", "frames"),
            "navigate": ("episodes", "success_rate", "success_rate_1m", "spl", "collisions", "loc_ms_median",
                         "steps_median", "goal_error_m_median")}


@dataclass(frozen=True)
class Comparison:
    kind: str
    a: Path
    b: Path
    rows: list[dict[str, Any]]  # figure, a, b, b_minus_a, better ("a", "b", "=", or None)
    differences_in_setup: dict[str, tuple[Any, Any]]

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "a": str(self.a), "b": str(self.b), "figures": self.rows,
                "setup_differences": {k: list(v) for k, v in self.differences_in_setup.items()}}

    def to_text(self) -> str:
        w = max([len(r["figure"]) for r in self.rows] + [6])
        lines = [f"{self.kind}: A = {self.a}", f"{' ' * len(self.kind)}  B = {self.b}",
                 f"{'figure':<{w}}  {'A':>10}  {'B':>10}  {'B - A':>10}  better"]
        for r in self.rows:
            lines.append(f"{r['figure']:<{w}}  {_fmt(r['a']):>10}  {_fmt(r['b']):>10}  {_fmt(r['b_minus_a']):>10}  "
                         f"{r['better'] or ''}")
        for k, (va, vb) in self.differences_in_setup.items():
            lines.append(f"setup differs: {k}: A {va!r}, B {vb!r}")
        return "\n".join(lines)


def _fmt(v: Any) -> str:
    if v is None:
        return "n/a"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def figures_of(run: Run) -> dict[str, float | None]:
    m = run.metrics
    if run.kind == "eval-render":
        out: dict[str, float | None] = {}
        for group in ("variants", "baselines"):
            for name, splits in m.get(group, {}).items():
                for split, figs in splits.items():
                    for metric in ("psnr", "ssim", "lpips"):
                        out[f"{name}.{split}.{metric}"] = figs.get(metric)
        return out
    out = {k: m.get(k) for k in HEADLINE[run.kind]}
    if run.kind == "localize" and m.get("odometry_baseline"):
        out |= {f"odometry_baseline.{k}": v for k, v in m["odometry_baseline"].items()}
    return out


def _better(figure: str, a: Any, b: Any) -> str | None:
    direction = HIGHER_IS_BETTER.get(figure.rsplit(".", 1)[-1])
    if direction is None or a is None or b is None:
        return None
    if a == b:
        return "="
    return "b" if (b > a) == direction else "a"


SETUP_KEYS = ("method", "variant", "session", "map", "world", "seed", "every", "angles", "start", "pose_source",
              "pairs", "max_steps", "goal", "frames", "map_frames")


def compare_runs(a_path: str | Path, b_path: str | Path) -> Comparison:
    runs = []
    for p in (a_path, b_path):
        if not (Path(p) / "metrics.json").exists() and (Path(p) / "localize_table.json").exists():
            raise UserInputError(p, "is a localize-table; name one run directory under its runs/")
        found = load_run(p)
        runs.append(found[0])
    a, b = runs
    if a.kind != b.kind:
        raise UserInputError(b.path, f"is of kind {b.kind}, {a.path} of kind {a.kind}: compare runs of one kind")
    fa, fb = figures_of(a), figures_of(b)
    rows = []
    for key in list(fa) + [k for k in fb if k not in fa]:
        va, vb = fa.get(key), fb.get(key)
        diff = (vb - va) if isinstance(va, (int, float)) and isinstance(vb, (int, float)) else None
        rows.append({"figure": key, "a": va, "b": vb, "b_minus_a": round(diff, 6) if diff is not None else None,
                     "better": _better(key, va, vb)})
    setup = {k: (a.metrics.get(k), b.metrics.get(k)) for k in SETUP_KEYS
             if a.metrics.get(k) != b.metrics.get(k)}
    return Comparison(a.kind, a.path, b.path, rows, setup)
