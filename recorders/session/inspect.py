"""`rnrnav inspect`: what a session holds and how well its streams line up, without decoding images."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from recorders.session import topics
from recorders.session.associate import TUM_TOLERANCE_S, associate
from recorders.session.reader import SessionReader
from recorders.session.recover import RECOVERED_METADATA_NAME, describe_loss

GAP_FACTOR = 2.5  # an interval longer than this many median periods is a gap


@dataclass(frozen=True)
class InspectConfig:
    path: Path
    tolerance_s: float = TUM_TOLERANCE_S


@dataclass
class InspectReport:
    """The JSON of `rnrnav inspect --json`; keys are stable."""

    data: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return self.data

    def write_metrics(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.data, indent=2) + "\n")

    def to_text(self) -> str:
        d = self.data
        s = d["session"] or {}
        lines = [f"{d['file']}  ({d['size_bytes'] / 1e6:.1f} MB, {d['duration_s']:.2f} s)"]
        if s:
            lines.append(f"session v{s['format_version']}: source {s['source_kind']}, robot {s['robot']}, "
                         f"camera {s['camera_model']}, created {s['created_at']}, rnrnav {s['tool_version']}")
        else:
            lines.append("not an rnrnav session (no rnrnav.session metadata): topics only")
        lines.append(f"{'topic':42s} {'type':34s} {'count':>7s} {'rate Hz':>8s} {'max gap s':>10s} {'gaps':>5s}")
        for name, t in d["topics"].items():
            lines.append(f"{name:42s} {t['type']:34s} {t['count']:7d} {t['rate_hz']:8.2f} {t['max_gap_s']:10.3f} {t['gaps']:5d}")
        f = d["frames"]
        if f:
            lines.append(f"frames: {f['rgbd']} RGB-D pairs of {f['color']} colour / {f['depth']} depth "
                         f"(tolerance {d['tolerance_s']} s); with ground truth: {f['rgbd_with_ground_truth']} RGB-D, "
                         f"{f['color_with_ground_truth']} colour")
        for name, v in d["sync"].items():
            lines.append(f"sync {name}: {v['matched']} matched, median |dt| {v['median_dt_ms']:.2f} ms, "
                         f"max {v['max_dt_ms']:.2f} ms")
        for name, v in d["pose_sources"].items():
            q = v.get("quality")
            lines.append(f"pose source {name}: {v['count']} poses, covers {v['color_frames_covered']} colour frames"
                         + (f" ({q['tracked']} tracked by vision"
                            + (f", {q['tracked_dense']} of them by dense RGB-D alignment alone" if q.get("tracked_dense") else "")
                            + f", {q['odometry_only']} by the wheels alone)" if q else ""))
        rec = d.get("recording")
        if rec:
            missed = (f", {rec['driver_missed_frames']} missed by the device driver"
                      if rec.get("driver_missed_frames") is not None else "")
            lines.append(f"recording: {rec.get('dropped_frames', '?')} dropped frames{missed}, "
                         f"stopped by {rec.get('stopped_by') or 'end of input'}")
        rec = d.get("recovered")
        if rec:
            lines.append(f"recovered by `rnrnav recover` from {rec['from']}: {rec['chunks_kept']} chunks kept; "
                         f"{describe_loss(rec['had_footer'], rec['chunks_corrupt'], rec['bytes_discarded'])}")
        lines += [f"warning: {w}" for w in d["warnings"]]
        return "\n".join(lines)


def _topic_stats(stamps: np.ndarray) -> dict[str, Any]:
    n = len(stamps)
    if n < 2:
        return {"count": n, "rate_hz": 0.0, "first_s": float(stamps[0] * 1e-9) if n else None,
                "last_s": float(stamps[-1] * 1e-9) if n else None, "max_gap_s": 0.0, "gaps": 0}
    dt = np.diff(stamps) * 1e-9
    med = float(np.median(dt))
    span = float((stamps[-1] - stamps[0]) * 1e-9)
    return {"count": n, "rate_hz": (n - 1) / span if span > 0 else 0.0, "first_s": float(stamps[0] * 1e-9),
            "last_s": float(stamps[-1] * 1e-9), "max_gap_s": float(dt.max()),
            "gaps": int((dt > GAP_FACTOR * med).sum()) if med > 0 else 0}


def _nearest_dt_ms(a: np.ndarray, b: np.ndarray, tolerance_ns: int) -> dict[str, Any]:
    """For each stamp of `a`, |dt| to the nearest stamp of `b`."""
    if len(a) == 0 or len(b) == 0:
        return {"matched": 0, "median_dt_ms": float("nan"), "max_dt_ms": float("nan")}
    hi = np.searchsorted(b, a).clip(0, len(b) - 1)
    lo = (hi - 1).clip(0, len(b) - 1)
    dt = np.minimum(np.abs(a - b[lo]), np.abs(b[hi] - a))
    return {"matched": int((dt <= tolerance_ns).sum()), "median_dt_ms": float(np.median(dt) * 1e-6),
            "max_dt_ms": float(dt.max() * 1e-6)}


def _int(text: str | None) -> int:
    return int(text) if text and text.isdigit() else 0


def _recovered(meta: dict[str, str]) -> dict[str, Any]:
    """The `rnrnav.recording.recovered` record, typed (older salvages lack had_footer: they were cut)."""
    return {"from": meta.get("from", "?"), "chunks_kept": _int(meta.get("chunks_kept")),
            "chunks_corrupt": _int(meta.get("chunks_corrupt")), "bytes_discarded": _int(meta.get("bytes_discarded")),
            "had_footer": meta.get("had_footer") == "true", "messages_kept": _int(meta.get("messages_kept")) or None,
            "stopped_because": meta.get("stopped_because") or None}


def inspect_session(config: InspectConfig) -> InspectReport:
    """Counts, rates, gaps, sync quality and pose coverage of a session (or any finished MCAP)."""
    tol = int(round(config.tolerance_s * 1e9))
    with SessionReader(config.path, require_session=False) as reader:
        stamps = {t: reader.stamps(t) for t in reader.topic_types}
        metadata = reader.metadata()
        recording = metadata.get(topics.RECORDING_METADATA_NAME)
        recovered = metadata.get(RECOVERED_METADATA_NAME)
        info = reader.info
        pose_sources = reader.pose_sources()
    all_t = [s for s in stamps.values() if len(s)]
    start = min(int(s[0]) for s in all_t) if all_t else 0
    end = max(int(s[-1]) for s in all_t) if all_t else 0
    data: dict[str, Any] = {
        "file": str(config.path), "size_bytes": Path(config.path).stat().st_size,
        "session": info.to_metadata() if info else None,
        "duration_s": (end - start) * 1e-9, "start_s": start * 1e-9, "end_s": end * 1e-9,
        "tolerance_s": config.tolerance_s,
        "topics": {t: {"type": reader.topic_types[t], **_topic_stats(stamps[t])} for t in sorted(stamps)},
        "sync": {}, "pose_sources": {}, "frames": {}, "warnings": [],
    }
    if info is not None:
        data["session"]["format_version"] = info.format_version
    c = stamps.get(topics.COLOR, np.zeros(0, dtype=np.int64))
    d = stamps.get(topics.DEPTH, np.zeros(0, dtype=np.int64))
    pairs = associate(c, d, tol)
    rgbd = c[[i for i, _ in pairs]] if pairs else np.zeros(0, dtype=np.int64)
    if len(c) or len(d):
        data["sync"]["color_depth"] = {
            "matched": len(pairs),
            "median_dt_ms": float(np.median([abs(c[i] - d[j]) for i, j in pairs]) * 1e-6) if pairs else float("nan"),
            "max_dt_ms": float(max(abs(c[i] - d[j]) for i, j in pairs) * 1e-6) if pairs else float("nan"),
        }
    if topics.ODOM in stamps and len(c):
        data["sync"]["color_odom"] = _nearest_dt_ms(c, stamps[topics.ODOM], tol)
    for source in pose_sources:
        s = stamps[topics.pose_topic(source)]
        data["pose_sources"][source] = {"count": int(len(s)),
                                        "color_frames_covered": _nearest_dt_ms(c, s, tol)["matched"] if len(c) else 0,
                                        "rgbd_frames_covered": _nearest_dt_ms(rgbd, s, tol)["matched"] if len(rgbd) else 0}
        quality = (metadata.get(f"rnrnav.poses.{source}") or {}).get("quality")
        if quality:  # written by `rnrnav poses`: one letter per posed frame
            data["pose_sources"][source]["quality"] = {"tracked": quality.count("t") + quality.count("d"),
                                                       "tracked_dense": quality.count("d"),
                                                       "odometry_only": quality.count("o")}
    gt = data["pose_sources"].get(topics.GROUND_TRUTH_SOURCE, {})
    if len(c) or len(d):
        data["frames"] = {"color": int(len(c)), "depth": int(len(d)), "rgbd": len(pairs),
                          "color_with_ground_truth": gt.get("color_frames_covered", 0),
                          "rgbd_with_ground_truth": gt.get("rgbd_frames_covered", 0),
                          "dropped": {"color_without_depth": int(len(c) - len(pairs)),
                                      "depth_without_color": int(len(d) - len(pairs))}}
    if recording:
        data["recording"] = {"dropped_frames": int(recording.get("dropped_frames", 0) or 0),
                             "stopped_by": recording.get("stopped_by") or None}
        if recording.get("driver_missed_frames", "").isdigit():
            data["recording"]["driver_missed_frames"] = int(recording["driver_missed_frames"])
    w = data["warnings"]
    if recovered:
        data["recovered"] = _recovered(recovered)
        if not data["recovered"]["had_footer"]:
            w.append("salvaged from an unfinished recording: the end of the recording is missing, and so is "
                     "its summary (dropped frames unknown)")
    if info is not None:
        for needed in (topics.COLOR, topics.DEPTH, topics.CAMERA_INFO):
            if needed not in stamps:
                w.append(f"no {needed} topic")
        if not pose_sources:
            w.append("no pose source (ground truth or recovered poses): recover them with `rnrnav poses`")
    for t, st in data["topics"].items():
        if st["gaps"]:
            w.append(f"{t}: {st['gaps']} gaps longer than {GAP_FACTOR} periods (longest {st['max_gap_s']:.3f} s)")
    if data["frames"] and data["frames"]["dropped"]["color_without_depth"]:
        w.append(f"{data['frames']['dropped']['color_without_depth']} colour frames have no depth within {config.tolerance_s} s")
    return InspectReport(data)
