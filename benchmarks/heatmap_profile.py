"""The localizer's heatmap along a line through the map (not a test): for chosen frames of a drive, the best
logit at each point of the line, for the heading along the line and against it.

    .venv/bin/python benchmarks/heatmap_profile.py DRIVE.mcap MAP.rnrmap --line X0 Y0 X1 Y1 --frames 20 100
                                                   [--every 6] [--step 1.0] [--across 0.5] [--localizer CKPT]
                                                   [--json OUT.json]

Why it exists: in a long corridor the filter settles on the corridor turned about. This shows what the heatmap
says there: whether it tells places along the corridor apart at all (a profile flat along the line says it does
not), and which of the corridor's two directions it prefers, beside the truth (docs/results/localization.md,
"Why the corridor fails"). Each point's value is the best logit within +-`across` metres of the line, sideways.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.heatmap_quality import localizer_on  # noqa: E402

SIDEWAYS_STEP_M = 0.25


def profile(H, start: np.ndarray, end: np.ndarray, step_m: float, across_m: float) -> dict[str, list[float]]:
    """Best logit at each point from `start` to `end` (every `step_m`), heading along the line and against it."""
    d = end - start
    length = float(np.hypot(*d))
    u = d / length
    n = np.array([-u[1], u[0]])
    along = math.atan2(u[1], u[0])
    s = np.arange(0.0, length + 1e-9, step_m)
    offsets = np.arange(-across_m, across_m + 1e-9, SIDEWAYS_STEP_M)
    out: dict[str, list[float]] = {"s_m": [round(float(v), 3) for v in s]}
    for name, yaw in (("along", along), ("against", along + math.pi)):
        pts = start + s[:, None, None] * u + offsets[None, :, None] * n  # (S, O, 2)
        poses = np.concatenate([pts.reshape(-1, 2), np.full((pts.shape[0] * pts.shape[1], 1), yaw)], axis=1)
        out[name] = [round(float(v), 2) for v in H.logits_at(poses).reshape(len(s), len(offsets)).max(axis=1)]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("drive", type=Path, help="a drive with ground truth")
    ap.add_argument("map", type=Path, help="a map of its world")
    ap.add_argument("--line", type=float, nargs=4, metavar=("X0", "Y0", "X1", "Y1"), required=True,
                    help="the line through the map's world (m)")
    ap.add_argument("--frames", type=int, nargs="+", required=True,
                    help="indices among the replayed frames (every --every-th), as in a localize run's errors.csv")
    ap.add_argument("--every", type=int, default=6, help="replay every n-th frame, as `rnrnav localize --every`")
    ap.add_argument("--step", type=float, default=1.0, help="metres between points along the line")
    ap.add_argument("--across", type=float, default=0.5, help="metres either side of the line searched")
    ap.add_argument("--localizer", type=Path, help="localizer checkpoint (default: the shipped one of the map's encoder)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    loc, replay, _ = localizer_on(args.drive, args.map, args.localizer, args.every)
    start, end = np.array(args.line[:2]), np.array(args.line[2:])
    frames = []
    for k in args.frames:
        if not 0 <= k < len(replay.observations):
            ap.error(f"frame {k} is not in {args.drive} (it has {len(replay.observations)})")
        obs, truth = replay.observations[k], replay.truth[k]
        H = loc.global_heatmap(loc.encode(obs.rgb, obs.depth, obs.K, obs.T))
        row = {"frame": k, "truth": [round(float(v), 3) for v in truth],
               "truth_logit": round(float(H.logits_at(truth[None])[0]), 2),
               "best": [round(float(v), 3) for v in H.best()], "best_logit": round(H.raw_score(), 2),
               **profile(H, start, end, args.step, args.across)}
        frames.append(row)
        print(f"frame {k}: truth {row['truth']} (logit {row['truth_logit']}), best {row['best']} "
              f"(logit {row['best_logit']})")
        print("  s (m)   " + " ".join(f"{v:5.1f}" for v in row["s_m"]))
        print("  along   " + " ".join(f"{v:5.1f}" for v in row["along"]))
        print("  against " + " ".join(f"{v:5.1f}" for v in row["against"]), flush=True)
    if args.json:
        args.json.write_text(json.dumps({"drive": str(args.drive), "map": str(args.map), "line": args.line,
                                         "localizer": str(args.localizer or "shipped"), "frames": frames}, indent=2) + "\n")


if __name__ == "__main__":
    main()
