"""`rnrnav eval-traj`: ATE and RPE of an estimated trajectory against a reference, evo's way.

Each side is a TUM trajectory file or a session (.mcap) with a pose source chosen from it. The maths
lives in analyses/trajectory_metrics.py; this module loads, checks, reports and plots.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from analyses import trajectory_metrics as tm
from recorders.errors import UserInputError, require_file
from recorders.session import topics
from recorders.session.reader import MCAP_MAGIC, SessionReader
from recorders.sources.text_formats import read_tum_trajectory
from recorders.trajectory import Trajectory


@dataclass(frozen=True)
class EvalTrajConfig:
    ref: Path
    """reference: a TUM trajectory file or a session .mcap"""
    est: Path
    """estimate: a TUM trajectory file or a session .mcap"""
    ref_source: str = topics.GROUND_TRUTH_SOURCE
    """pose source of a session reference ('auto': ground truth, else the first); ignored for TUM files"""
    est_source: str = "auto"
    """pose source of a session estimate ('auto': the first source that is not the ground truth)"""
    max_diff_s: float = 0.01
    """largest time difference of an associated pose pair (evo's default)"""
    align: str = "se3"
    """alignment of the estimate to the reference: se3, sim3 (with scale, e.g. monocular) or none"""
    ground_plane: bool = False
    """project both onto z = 0 and align by yaw only (planar robots; both must be in z-up frames)"""
    rpe_delta: float = 1
    """RPE pair spacing, in `rpe_delta_unit`"""
    rpe_delta_unit: str = "frames"
    """'frames' (associated poses) or 'm' (travelled distance)"""
    plot: Path | None = None
    """write a top-down PNG of the reference and the aligned estimate here"""


@dataclass
class EvalTrajResult:
    config: EvalTrajConfig
    ref_source: str | None  # None for a TUM file
    est_source: str | None
    ref_poses: int
    est_poses: int
    ate: tm.ErrorStats
    rpe: tm.ErrorStats
    pair: tm.AlignedPair

    @property
    def associated(self) -> int:
        return len(self.pair)

    @property
    def path_length_m(self) -> float:
        return self.pair.path_length_m()

    @property
    def ate_rmse_percent_of_path(self) -> float | None:
        length = self.path_length_m
        return 100.0 * self.ate.rmse / length if length > 0 else None

    def to_dict(self) -> dict[str, Any]:
        c = self.config
        return {
            "ate": self.ate.to_dict(),
            "rpe": {**self.rpe.to_dict(), "delta": c.rpe_delta, "delta_unit": c.rpe_delta_unit},
            "associated": self.associated,
            "ref": str(c.ref),
            "est": str(c.est),
            "ref_source": self.ref_source,
            "est_source": self.est_source,
            "ref_poses": self.ref_poses,
            "est_poses": self.est_poses,
            "max_diff_s": c.max_diff_s,
            "align": c.align,
            "ground_plane": c.ground_plane,
            "alignment": self.pair.alignment_dict(),
            "path_length_m": self.path_length_m,
            "ate_rmse_percent_of_path": self.ate_rmse_percent_of_path,
            "plot": None if c.plot is None else str(c.plot),
        }

    def write_metrics(self, path: str | Path) -> Path:
        p = Path(path)
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(json.dumps(self.to_dict(), indent=2) + "\n")
        except OSError as exc:
            raise UserInputError(p, f"cannot write metrics: {exc.strerror or exc}") from None
        return p

    def to_text(self) -> str:
        c = self.config
        def name(path: Path, source: str | None, n: int) -> str:
            return f"{path}" + (f" [{source}]" if source else "") + f" ({n} poses)"
        rpe_label = f"RPE {c.rpe_delta:g} {'frame' if c.rpe_delta_unit == 'frames' else 'm'}"
        rows = [("ATE", self.ate), (rpe_label, self.rpe)]
        lines = [f"ref  {name(c.ref, self.ref_source, self.ref_poses)}",
                 f"est  {name(c.est, self.est_source, self.est_poses)}",
                 f"{self.associated} associated poses (max diff {c.max_diff_s:g} s), alignment {c.align}"
                 + (f" (scale {self.pair.scale:.4f})" if c.align == "sim3" else "")
                 + (", ground plane" if c.ground_plane else ""),
                 "",
                 f"{'[m]':<12}" + "".join(f"{h:>9}" for h in ("rmse", "mean", "median", "std", "min", "max", "n"))]
        for label, s in rows:
            lines.append(f"{label:<12}" + "".join(f"{v:>9.4f}" for v in (s.rmse, s.mean, s.median, s.std, s.min, s.max))
                         + f"{s.n:>9d}")
        pct = self.ate_rmse_percent_of_path
        lines.append("")
        lines.append(f"reference path {self.path_length_m:.3f} m" +
                     (f", ATE rmse {pct:.2f} % of it" if pct is not None else ""))
        return "\n".join(lines)


# --- loading ------------------------------------------------------------------------------------

def _is_session(path: Path) -> bool:
    if path.suffix == ".mcap":
        return True
    with path.open("rb") as f:
        return f.read(len(MCAP_MAGIC)) == MCAP_MAGIC


def _pick_source(reader: SessionReader, requested: str, role: str) -> str:
    sources = reader.pose_sources()
    listing = ", ".join(sources) or "none"
    if requested == "auto":
        if role == "est":
            candidates = [s for s in sources if s != topics.GROUND_TRUTH_SOURCE]
            if not candidates:
                raise UserInputError(reader.path, f"has no estimated pose source (has: {listing}); "
                                     "name one with --est-source")
            return candidates[0]
        if not sources:
            raise UserInputError(reader.path, "has no pose source")
        return sources[0]
    if requested not in sources:
        raise UserInputError(reader.path, f"no pose source {requested!r} (has: {listing})")
    return requested


def load_trajectory(path: str | Path, source: str, role: str) -> tuple[Trajectory, str | None]:
    """A TUM file (source ignored, returned as None) or a session's pose source `source`."""
    p = require_file(path, f"{role} trajectory")
    if not _is_session(p):
        return read_tum_trajectory(p), None
    with SessionReader(p) as reader:
        name = _pick_source(reader, source, role)
        traj = reader.trajectory(name)
    if len(traj) == 0:
        raise UserInputError(p, f"pose source {name!r} holds no poses")
    return traj, name


def _check(config: EvalTrajConfig) -> None:
    if config.align not in tm.ALIGNMENTS:
        raise UserInputError(None, f"alignment must be one of {', '.join(tm.ALIGNMENTS)}, got {config.align!r}")
    if not config.max_diff_s >= 0:
        raise UserInputError(None, f"max diff must be >= 0 s, got {config.max_diff_s}")
    if config.rpe_delta_unit not in tm.DELTA_UNITS:
        raise UserInputError(None, f"RPE delta unit must be one of {', '.join(tm.DELTA_UNITS)}, got {config.rpe_delta_unit!r}")
    if config.rpe_delta_unit == "frames" and (config.rpe_delta < 1 or int(config.rpe_delta) != config.rpe_delta):
        raise UserInputError(None, f"RPE delta in frames must be a positive integer, got {config.rpe_delta:g}")
    if not config.rpe_delta > 0:
        raise UserInputError(None, f"RPE delta must be positive, got {config.rpe_delta:g}")


def _span(traj: Trajectory) -> str:
    return f"{traj.stamps_ns[0] * 1e-9:.3f}..{traj.stamps_ns[-1] * 1e-9:.3f} s"


def eval_traj(config: EvalTrajConfig) -> EvalTrajResult:
    _check(config)
    ref, ref_source = load_trajectory(config.ref, config.ref_source, "ref")
    est, est_source = load_trajectory(config.est, config.est_source, "est")
    try:
        pair = tm.align_pair(ref, est, config.align, config.ground_plane, config.max_diff_s)
    except tm.NoAssociationError:
        raise UserInputError(config.est, f"no pose within {config.max_diff_s:g} s of a reference pose "
                             f"(est {_span(est)}, ref {_span(ref)}); wrong files, or a clock offset?") from None
    except tm.DegenerateAlignmentError as exc:
        raise UserInputError(config.est, f"{exc}; try --align none") from None
    delta = int(config.rpe_delta) if config.rpe_delta_unit == "frames" else float(config.rpe_delta)
    try:
        rpe_errors = tm.rpe_errors(pair, delta, config.rpe_delta_unit)
    except ValueError as exc:
        raise UserInputError(config.est, str(exc)) from None
    result = EvalTrajResult(config, ref_source, est_source, len(ref), len(est),
                            tm.ErrorStats.of(tm.ate_errors(pair)), tm.ErrorStats.of(rpe_errors), pair)
    if config.plot is not None:
        title = (f"ATE rmse {result.ate.rmse:.4f} m ({config.align}{', ground plane' if config.ground_plane else ''}), "
                 f"{result.associated} poses")
        write_topdown_png(config.plot, pair.ref_poses[:, :2, 3], pair.est_poses[:, :2, 3],
                          (f"reference {ref_source or Path(config.ref).name}",
                           f"estimate {est_source or Path(config.est).name}"
                           + ("" if config.align == "none" else f", {config.align}-aligned")), title)
    return result


# --- plot ---------------------------------------------------------------------------------------

REF_BGR = (40, 40, 40)
EST_BGR = (200, 100, 20)


def _nice_length(span_m: float) -> float:
    """The largest 1, 2 or 5 x 10^k no longer than a quarter of the span."""
    target = span_m / 4
    k = np.floor(np.log10(target))
    for f in (5, 2, 1):
        if f * 10**k <= target:
            return float(f * 10**k)
    return float(10**k)


def write_topdown_png(path: str | Path, ref_xy: np.ndarray, est_xy: np.ndarray, labels: tuple[str, str],
                      title: str, size_px: int = 800) -> Path:
    """x-y of the reference (M, 2) and the aligned estimate (M, 2), y up, equal axes, on white,
    with a scale bar and a legend."""
    import cv2  # heavy import where it is used

    margin, top = 50, 40
    img = np.full((size_px, size_px, 3), 255, np.uint8)
    pts = np.concatenate([ref_xy, est_xy])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-3))
    px_per_m = (size_px - 2 * margin - top) / span
    centre = (lo + hi) / 2

    def to_px(xy: np.ndarray) -> np.ndarray:
        u = size_px / 2 + (xy[:, 0] - centre[0]) * px_per_m
        v = (size_px + top) / 2 - (xy[:, 1] - centre[1]) * px_per_m
        return np.round(np.stack([u, v], axis=1) * 16).astype(np.int32)  # 4 fractional bits

    font = cv2.FONT_HERSHEY_SIMPLEX
    for xy, colour in ((ref_xy, REF_BGR), (est_xy, EST_BGR)):
        p = to_px(xy)
        cv2.polylines(img, [p.reshape(-1, 1, 2)], False, colour, 2, cv2.LINE_AA, shift=4)
        cv2.circle(img, tuple(int(c) for c in p[0]), 5 * 16, colour, 2, cv2.LINE_AA, shift=4)  # start
    cv2.putText(img, title, (margin, 28), font, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
    # legend, top left under the title
    x0, y0 = margin, top + 10
    labels = tuple(t if len(t) <= 70 else t[:67] + "..." for t in labels)
    width = 48 + max(cv2.getTextSize(t, font, 0.45, 1)[0][0] for t in labels)
    cv2.rectangle(img, (x0 - 8, y0 - 8), (x0 + width, y0 + 46), (255, 255, 255), -1)
    cv2.rectangle(img, (x0 - 8, y0 - 8), (x0 + width, y0 + 46), (180, 180, 180), 1)
    for k, (label, colour) in enumerate(zip(labels, (REF_BGR, EST_BGR))):
        y = y0 + 8 + 22 * k
        cv2.line(img, (x0, y), (x0 + 30, y), colour, 2, cv2.LINE_AA)
        cv2.putText(img, label, (x0 + 40, y + 5), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    # scale bar, bottom left
    length_m = _nice_length(span)
    bar_px = int(round(length_m * px_per_m))
    y = size_px - 20
    cv2.line(img, (margin, y), (margin + bar_px, y), (0, 0, 0), 2)
    for x in (margin, margin + bar_px):
        cv2.line(img, (x, y - 5), (x, y + 5), (0, 0, 0), 2)
    cv2.putText(img, f"{length_m:g} m", (margin + bar_px + 8, y + 5), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "x right, y up", (size_px - margin - 110, y + 5), font, 0.45, (120, 120, 120), 1, cv2.LINE_AA)
    ok, png = cv2.imencode(".png", img)
    p = Path(path)
    if not ok:
        raise UserInputError(p, "could not encode the plot as PNG")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(png.tobytes())
    except OSError as exc:
        raise UserInputError(p, f"cannot write plot: {exc.strerror or exc}") from None
    return p
