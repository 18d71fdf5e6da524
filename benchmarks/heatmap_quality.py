"""How good the localizer's heatmap is on its own, with no particle filter (not a test): for every n-th
frame of a drive, the global heatmap on a map of the same world, scored at the frame's true pose.

    .venv/bin/python benchmarks/heatmap_quality.py DRIVE.mcap:MAP.rnrmap ... [--localizer CKPT] [--every 30]
                                                   [--json OUT.json]

A filter's run is chaotic (one frame's look-alike can send it elsewhere for good, and the same run differs
with the seed or the torch thread count), so two localizers compared by their filters' RR need many runs;
these figures are deterministic. Reported per drive and in all:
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

from workbench.localization.checkpoint import load_localizer, shipped_localizer  # noqa: E402
from workbench.localization.localizer import CorrelationLocalizer  # noqa: E402
from workbench.localization.replay import LocalizeConfig, load_resources, read_replay  # noqa: E402

TEMPERATURES = (0.5, 1.0, 2.0)
NEAR_M = 0.5


def score_drive(drive: Path, map_path: Path, localizer: Path | None, every: int) -> list[dict[str, float]]:
    cfg = LocalizeConfig(drive, map_path, Path("unused"), every=every)
    rnrmap, gravity, encoder, described = load_resources(cfg)
    replay = read_replay(cfg, gravity, rnrmap)
    net, _ = load_localizer(localizer or shipped_localizer(described["variant"]))
    loc = CorrelationLocalizer(encoder, net, rnrmap)
    rows = []
    for obs, truth in zip(replay.observations, replay.truth):
        H = loc.global_heatmap(loc.encode(obs.rgb, obs.depth, obs.K, obs.T))
        row = {"uniform": -float(np.log(H.logits.numel())),
               "argmax_m": float(np.hypot(*(H.best()[:2] - truth[:2])))}
        places = H.distinct_best(5, NEAR_M)
        row["top5_m"] = float(np.hypot(places[:, 0] - truth[0], places[:, 1] - truth[1]).min())
        for t in TEMPERATURES:
            row[f"log_prob_T{t}"] = float(dataclasses.replace(H, logits=H.logits / t).log_prob_at(truth[None])[0])
        rows.append(row)
    return rows


def summary(rows: list[dict[str, float]]) -> dict[str, float]:
    out = {"frames": len(rows),
           "argmax_within_0.5m": round(float(np.mean([r["argmax_m"] < NEAR_M for r in rows])), 3),
           "one_of_5_within_0.5m": round(float(np.mean([r["top5_m"] < NEAR_M for r in rows])), 3),
           "median_argmax_error_m": round(float(np.median([r["argmax_m"] for r in rows])), 3),
           "uniform_log_prob": round(float(np.mean([r["uniform"] for r in rows])), 3)}
    for t in TEMPERATURES:
        out[f"mean_log_prob_T{t}"] = round(float(np.mean([r[f"log_prob_T{t}"] for r in rows])), 3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pairs", nargs="+", help="DRIVE.mcap:MAP.rnrmap (a drive with ground truth, a map of its world)")
    ap.add_argument("--localizer", type=Path, help="localizer checkpoint (default: the shipped one of the map's encoder)")
    ap.add_argument("--every", type=int, default=30, help="score every n-th frame")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    per_drive, every_row = {}, []
    for pair in args.pairs:
        drive, _, map_path = pair.rpartition(":")
        rows = score_drive(Path(drive), Path(map_path), args.localizer, args.every)
        per_drive[pair] = summary(rows)
        every_row += rows
        print(pair, json.dumps(per_drive[pair]), flush=True)
    result = {"localizer": str(args.localizer or "shipped"), "every": args.every, "all": summary(every_row),
              "drives": per_drive}
    print(json.dumps(result["all"], indent=2))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
