"""How good the localizer's heatmap is on its own, with no particle filter (not a test): for every n-th
frame of a drive, the global heatmap on a map of the same world, scored at the frame's true pose.

    .venv/bin/python benchmarks/heatmap_quality.py DRIVE.mcap:MAP.rnrmap ... [--localizer CKPT] [--every 30]
                                                   [--depth-weight W] [--query-frames N] [--json OUT.json]

A filter's run is chaotic (one frame's look-alike can send it elsewhere for good, and the same run differs
with the seed or the torch thread count), so two localizers compared by their filters' RR need many runs;
these figures are deterministic. With --depth-weight W, the heatmap's 5,000 best placements are first
re-scored with the frame's depth scan on the map's occupancy, as the filter's weights combine them
(FilterConfig.depth_weight): log softmax(H) + W x the scan's mean log-likelihood per point (the
log-probabilities are then not reported: the rest of the heatmap is not scored). With --query-frames N the query
map holds each frame and up to N - 1 kept before it, placed by the drive's odometry, as the filter builds it
(query_history.py; the frames kept are those of the replay, every n-th). Reported per drive and in all:
- the argmax within 0.5 m of the truth, and one of the 5 best distinct places (0.5 m apart) within 0.5 m;
- the mean log-probability of the true pose under softmax(H / T) for T = 0.5, 1, 2: what the filter's
  weights read (higher is better; a uniform heatmap scores -log(U V R)). T = 1 best means the heatmap is
  neither over- nor under-confident frame by frame.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from workbench.localization.depth_scan import SIGMA_M, DepthScan  # noqa: E402
from workbench.localization.checkpoint import load_localizer, shipped_localizer  # noqa: E402
from workbench.localization.localizer import CorrelationLocalizer  # noqa: E402
from workbench.localization.query_history import HistoryConfig, QueryHistory  # noqa: E402
from workbench.localization.replay import LocalizeConfig, load_resources, read_replay  # noqa: E402

TEMPERATURES = (0.5, 1.0, 2.0)
NEAR_M = 0.5
DEPTH_TOP = 5000  # with --depth-weight: the heatmap's best placements the depth scan re-scores


def with_depth(H, scan: DepthScan, obs, weight: float, top: int = DEPTH_TOP):
    """H with logits log softmax(H) + weight x the depth scan's mean log-likelihood at the heatmap's `top` best
    placements, and -inf elsewhere (the scan of every placement would cost seconds a frame)."""
    import torch

    lp = H.log_probs()
    flat = lp.reshape(-1)
    idx = np.argpartition(-flat, top - 1)[:top]
    a, rest = np.divmod(idx, lp.shape[1] * lp.shape[2])
    i, j = np.divmod(rest, lp.shape[2])
    combined = np.full(flat.shape, -np.inf, np.float32)
    combined[idx] = flat[idx] + weight * scan.log_likelihood(scan.points(obs), H.pose_of(i, j, a))
    return dataclasses.replace(H, logits=torch.from_numpy(combined.reshape(lp.shape)))


def localizer_on(drive: Path, map_path: Path, localizer: Path | None, every: int):
    """(CorrelationLocalizer on the map, the drive's replay of every n-th frame, the map), as `localize` loads them."""
    cfg = LocalizeConfig(drive, map_path, Path("unused"), every=every)
    rnrmap, gravity, encoder, described = load_resources(cfg)
    replay = read_replay(cfg, gravity, rnrmap)
    net, _ = load_localizer(localizer or shipped_localizer(described["variant"]))
    return CorrelationLocalizer(encoder, net, rnrmap), replay, rnrmap


def score_drive(drive: Path, map_path: Path, localizer: Path | None, every: int,
                depth_weight: float = 0.0, unseen_m: float | None = SIGMA_M,
                history: HistoryConfig = HistoryConfig(frames=1)) -> list[dict[str, float]]:
    loc, replay, rnrmap = localizer_on(drive, map_path, localizer, every)
    scan = DepthScan(rnrmap, unseen_m=unseen_m) if depth_weight > 0 else None
    kept = QueryHistory(history)
    rows = []
    for k, (obs, truth) in enumerate(zip(replay.observations, replay.truth)):
        own = loc.codes(obs.rgb, obs.depth, obs.K, obs.T)
        H = loc.global_heatmap(loc.combine(*kept.frames(own, replay.increments[k] if k else None)))
        if scan is not None:
            H = with_depth(H, scan, obs, depth_weight)
        row = {"uniform": -float(np.log(H.logits.numel())),
               "argmax_m": float(np.hypot(*(H.best()[:2] - truth[:2])))}
        places = H.distinct_best(5, NEAR_M)
        row["top5_m"] = float(np.hypot(places[:, 0] - truth[0], places[:, 1] - truth[1]).min())
        for t in TEMPERATURES if scan is None else ():
            row[f"log_prob_T{t}"] = float(dataclasses.replace(H, logits=H.logits / t).log_prob_at(truth[None])[0])
        rows.append(row)
    return rows


def summary(rows: list[dict[str, float]]) -> dict[str, float]:
    out = {"frames": len(rows),
           "argmax_within_0.5m": round(float(np.mean([r["argmax_m"] < NEAR_M for r in rows])), 3),
           "one_of_5_within_0.5m": round(float(np.mean([r["top5_m"] < NEAR_M for r in rows])), 3),
           "median_argmax_error_m": round(float(np.median([r["argmax_m"] for r in rows])), 3),
           "uniform_log_prob": round(float(np.mean([r["uniform"] for r in rows])), 3)}
    for t in TEMPERATURES if f"log_prob_T{TEMPERATURES[0]}" in rows[0] else ():
        out[f"mean_log_prob_T{t}"] = round(float(np.mean([r[f"log_prob_T{t}"] for r in rows])), 3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pairs", nargs="+", help="DRIVE.mcap:MAP.rnrmap (a drive with ground truth, a map of its world)")
    ap.add_argument("--localizer", type=Path, help="localizer checkpoint (default: the shipped one of the map's encoder)")
    ap.add_argument("--every", type=int, default=30, help="score every n-th frame")
    ap.add_argument("--depth-weight", type=float, default=0.0, help="combine with the depth scan (0: the heatmap alone)")
    ap.add_argument("--unseen-m", type=float, default=SIGMA_M,
                    help="a point in a cell the survey never saw scores as one this far from a wall; negative: by its "
                    "distance, as in a seen cell")
    ap.add_argument("--query-frames", type=int, default=1,
                    help="the query map of each frame and up to N - 1 kept before it (1: the single frame)")
    ap.add_argument("--spacing-m", type=float, default=HistoryConfig.spacing_m,
                    help="with --query-frames: a frame is kept this far from the last kept one (or turned 10 deg)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    history = HistoryConfig(frames=args.query_frames, spacing_m=args.spacing_m)
    per_drive, every_row = {}, []
    for pair in args.pairs:
        drive, _, map_path = pair.rpartition(":")
        rows = score_drive(Path(drive), Path(map_path), args.localizer, args.every, args.depth_weight,
                           None if args.unseen_m < 0 else args.unseen_m, history)
        per_drive[pair] = summary(rows)
        every_row += rows
        print(pair, json.dumps(per_drive[pair]), flush=True)
    result = {"localizer": str(args.localizer or "shipped"), "every": args.every, "depth_weight": args.depth_weight,
              "query_frames": args.query_frames, "spacing_m": args.spacing_m,
              "unseen_m": args.unseen_m,
              "all": summary(every_row),
              "drives": per_drive}
    print(json.dumps(result["all"], indent=2))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
