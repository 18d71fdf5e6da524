"""Localization speed on this machine's cores (not a test).

    .venv/bin/python benchmarks/bench_localize.py [--frames 30] [--json OUT.json]

Input: the shipped 36-frame fr3_teddy sample, imported and mapped (shipped rnrmap++ encoder and localizer)
at run time. Timed, all in this process on the same frames:
- the tracking step of rnrmap++-pf (encode the frame, bin it with the two kept before it, rotations, F_q,
  correlation in a window around the cloud, filter update); goal at most 34 ms median (the paper's GPU
  figure); in turn with it, the same step with the query's networks (F_q, the encoder on the frame) in float32
  (`--query-precision float32`; `auto` picks bfloat16 where the CPU has it, since 2026-12-21) and with the networks' weights in the default
  layout instead of channels-last, in float32 (the code before commit 3c3223c); beside it the same step on a single-frame query map
  (`--query-frames 1`, the paper's), and the query map alone: one frame, three, and three each encoded again (what each step did before 2026-12-21); the
  step and the global search with the networks as trained (not averaged over quarter turns);
- the same step with the correlation done directly (a grouped conv2d of every heading over the whole map):
  goal ours at least 5x faster;
- a locnerf step (the paper: 69x slower than RNR-Nav);
- the tracking and the global (FFT) step on maps of 64, 128 and 256 cells a side (tracking should not grow;
  the three sizes' tracking steps timed in turn);
  the global step in overlap-save tiles (KeySpectrum) and F_E a few headings at a time, against one transform
  over the whole map, and against that with F_E on every heading at once (the code before 2026-12-21, but
  for its channels summed through an R x C stack of spectra, which cost more still).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from rnrnav.cli import main as rnrnav  # noqa: E402
from workbench.localization.checkpoint import load_localizer, shipped_localizer  # noqa: E402
from workbench.localization import network  # noqa: E402
from workbench.localization.correlation import KeySpectrum, correlate_direct  # noqa: E402
from workbench.localization.heatmap import Heatmap  # noqa: E402
from workbench.localization.localizer import CorrelationLocalizer  # noqa: E402
from workbench.localization.methods import CorrelationFilter, LocNeRF  # noqa: E402
from workbench.localization.particle_filter import FilterConfig  # noqa: E402
from workbench.localization.query_history import HistoryConfig  # noqa: E402
from workbench.localization.query import rotated_queries  # noqa: E402
from workbench.localization.replay import LocalizeConfig, load_resources, read_replay  # noqa: E402
from workbench.rnrmap.config import GridConfig  # noqa: E402
from workbench.rnrmap.mapfile import RNRMap  # noqa: E402
from workbench.rnrmap.registration import MapFrame  # noqa: E402

GOAL_MS = 34.0
SAMPLE = REPO / "samples" / "tum_fr3_teddy_36"


class DirectLocalizer(CorrelationLocalizer):
    """The reference: every heading correlated over the whole map by a grouped conv2d, every frame."""

    def window_heatmap(self, query, lo_xy, hi_xy, centre_yaw, half_width_yaw):
        qf = self.net.query_features(*rotated_queries(*query, self.angles))
        return Heatmap(self.net.logits(correlate_direct(self.key, qf)) + self.penalty, 0, 0, 0, self.R, self.frame)


def resized(m: RNRMap, cells: int) -> RNRMap:
    """The map's centre cut out or zero-padded to cells x cells (same cell size and world placement)."""
    U = m.frame.grid.size_u
    off = (U - cells) // 2
    M = torch.zeros(m.M.shape[0], cells, cells)
    N = torch.zeros(cells, cells)
    src = slice(max(off, 0), max(off, 0) + min(U, cells))
    dst = slice(max(-off, 0), max(-off, 0) + min(U, cells))
    M[:, dst, dst], N[dst, dst] = m.M[:, src, src], m.N[src, src]
    s = m.frame.grid.cell_m
    frame = MapFrame(m.frame.origin_x + off * s, m.frame.origin_y + off * s, GridConfig(cells, cells, s))
    return RNRMap(M, N, frame, m.occupancy, m.occupancy_origin, m.occupancy_resolution_m, m.info)


def time_steps(method, replay, frames: int) -> list[float]:
    method.start(replay.observations[0], replay.truth[0])
    out = []
    for k in range(1, min(frames, len(replay.observations))):
        t0 = time.perf_counter()
        method.step(replay.observations[k], replay.increments[k])
        out.append(1000 * (time.perf_counter() - t0))
    return out[2:] or out  # the first steps warm caches


def timed_global(loc: CorrelationLocalizer, query) -> float:
    """ms of one global heatmap."""
    t0 = time.perf_counter()
    loc.global_heatmap(query)
    return 1000 * (time.perf_counter() - t0)


def timed_turns(encoder, net, rnrmap: RNRMap, replay, reps: int = 11) -> dict[str, float]:
    """ms of the global search on this map, interleaved: the networks averaged over quarter turns, and as trained."""
    locs = {"quarter_turns": CorrelationLocalizer(encoder, net, rnrmap),
            "as_trained": CorrelationLocalizer(encoder, net, rnrmap, turns=1)}
    o = replay.observations[1]
    query = locs["as_trained"].encode(o.rgb, o.depth, o.K, o.T)
    times: dict[str, list[float]] = {k: [] for k in locs}
    for _ in range(reps):
        for name, loc in locs.items():
            times[name].append(timed_global(loc, query))
    return {k: round(float(np.median(v)), 2) for k, v in times.items()}


def timed_query_maps(loc: CorrelationLocalizer, replay, reps: int = 11) -> dict[str, float]:
    """ms of a step's query map, interleaved: one frame; three as the filter builds them (this frame
    encoded, the two kept before it binned again where the odometry puts them); three each encoded again
    (the cost of the code before 2026-12-21, which encoded every kept frame at every step)."""
    obs = replay.observations[1:4]
    placed = np.array([[0.0, 0.0, 0.0], [-0.1, 0.02, -0.17], [-0.2, 0.05, -0.35]])
    kept = [loc.codes(o.rgb, o.depth, o.K, o.T) for o in obs[1:]]
    times: dict[str, list[float]] = {"one_frame": [], "three_frames": [], "three_frames_each_encoded": []}
    for _ in range(reps):
        t0 = time.perf_counter()
        loc.encode(obs[0].rgb, obs[0].depth, obs[0].K, obs[0].T)
        t1 = time.perf_counter()
        loc.combine([loc.codes(obs[0].rgb, obs[0].depth, obs[0].K, obs[0].T)] + kept, placed)
        t2 = time.perf_counter()
        loc.combine([loc.codes(o.rgb, o.depth, o.K, o.T) for o in obs], placed)
        t3 = time.perf_counter()
        for name, ms in zip(times, (t1 - t0, t2 - t1, t3 - t2)):
            times[name].append(1000 * ms)
    return {k: round(float(np.median(v)), 2) for k, v in times.items()}


@torch.no_grad()
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        session, mp = Path(tmp) / "sample.mcap", Path(tmp) / "sample.rnrmap"
        assert rnrnav(["import", "tum", str(SAMPLE), "--out", str(session), "--json"]) == 0
        assert rnrnav(["build-map", str(session), "--out", str(mp), "--every", "3", "--json"]) == 0
        cfg = LocalizeConfig(session, mp, Path(tmp) / "run")
        rnrmap, gravity, encoder, _ = load_resources(cfg)
        replay = read_replay(cfg, gravity)
    net, _ = load_localizer(shipped_localizer("rnrmap++"))
    rng = np.random.default_rng(0)
    n_p = 300
    results: dict = {"threads": torch.get_num_threads(), "particles": n_p, "frames": args.frames,
                     "query_precision": CorrelationLocalizer(encoder, net, rnrmap).query_precision}
    # ours, F_q in float32, and the weights in the default (contiguous) layout in float32 (the code before
    # commit 3c3223c), in turn so that the machine's drift falls on all three alike
    ours, float32, contiguous = [], [], []
    for _ in range(2):
        ours += time_steps(CorrelationFilter(CorrelationLocalizer(encoder, net, rnrmap), n_p, rng), replay, args.frames)
        float32 += time_steps(CorrelationFilter(CorrelationLocalizer(encoder, net, rnrmap, query_precision="float32"),
                                                n_p, rng), replay, args.frames)
        contiguous += time_steps(CorrelationFilter(CorrelationLocalizer(encoder, net, rnrmap, channels_last=False,
                                                                        query_precision="float32"),
                                                   n_p, rng), replay, args.frames)
    single = time_steps(CorrelationFilter(CorrelationLocalizer(encoder, net, rnrmap), n_p, rng,
                                          FilterConfig(history=HistoryConfig(frames=1))), replay, args.frames)
    as_trained = time_steps(CorrelationFilter(CorrelationLocalizer(encoder, net, rnrmap, turns=1), n_p, rng),
                            replay, args.frames)
    direct = time_steps(CorrelationFilter(DirectLocalizer(encoder, net, rnrmap), n_p, rng), replay, args.frames)
    locnerf = time_steps(LocNeRF(encoder, rnrmap, n_p, rng), replay, min(args.frames, 12))
    med = float(np.median(ours))
    results.update({"step_ms_median": round(med, 2), "step_ms_p95": round(float(np.percentile(ours, 95)), 2),
                    "single_frame_step_ms_median": round(float(np.median(single)), 2),
                    "as_trained_step_ms_median": round(float(np.median(as_trained)), 2),
                    "float32_step_ms_median": round(float(np.median(float32)), 2),
                    "speedup_vs_float32": round(float(np.median(float32)) / med, 2),
                    "contiguous_step_ms_median": round(float(np.median(contiguous)), 2),
                    "speedup_vs_contiguous": round(float(np.median(contiguous)) / med, 2),
                    "direct_step_ms_median": round(float(np.median(direct)), 2),
                    "locnerf_step_ms_median": round(float(np.median(locnerf)), 2),
                    "speedup_vs_direct": round(float(np.median(direct)) / med, 2),
                    "speedup_vs_locnerf": round(float(np.median(locnerf)) / med, 2)})
    results["query_map_ms_median"] = timed_query_maps(CorrelationLocalizer(encoder, net, rnrmap), replay)
    results["global_ms_median"] = timed_turns(encoder, net, rnrmap, replay)
    sizes = {}
    fe_cells = network.F_E_CELLS
    size_locs = {cells: CorrelationLocalizer(encoder, net, resized(rnrmap, cells)) for cells in (64, 128, 256)}
    # the tracking steps of the three sizes in turn, three rounds: run one size after another, the machine's
    # drift over the minutes between them read as growth with the map (37 / 42 / 46 ms in session 22, against
    # 31 / 30 / 30 interleaved on the same code)
    tracks: dict[int, list[float]] = {cells: [] for cells in size_locs}
    for _ in range(3):
        for cells, loc in size_locs.items():
            tracks[cells] += time_steps(CorrelationFilter(loc, n_p, rng), replay, args.frames)
    for cells, loc in size_locs.items():
        track = tracks[cells]
        query = loc.encode(replay.observations[1].rgb, replay.observations[1].depth, replay.observations[1].K,
                           replay.observations[1].T)
        # the baselines, timed in turn with ours so that the machine's drift falls on all three alike: one
        # transform over the whole map (the FFT before the tiles), and that with F_E on every heading at once
        # (the code before 2026-12-21, except that its channels were summed through an R x C stack of spectra)
        tiled, whole = loc.spectrum, KeySpectrum(loc.key, loc.q, tile=cells)
        glob, one, before = [], [], []
        for _ in range(11):
            loc.spectrum = tiled
            glob.append(timed_global(loc, query))
            loc.spectrum = whole
            one.append(timed_global(loc, query))
            network.F_E_CELLS = 1 << 40
            before.append(timed_global(loc, query))
            network.F_E_CELLS = fe_cells
        loc.spectrum = tiled
        g = float(np.median(glob))
        sizes[str(cells)] = {"tracking_ms_median": round(float(np.median(track)), 2),
                             "global_fft_ms_median": round(g, 2),
                             "global_one_transform_ms_median": round(float(np.median(one)), 2),
                             "global_one_transform_fe_at_once_ms_median": round(float(np.median(before)), 2),
                             "global_speedup_tiled": round(float(np.median(one)) / g, 2),
                             "global_speedup_vs_both_before": round(float(np.median(before)) / g, 2)}
    results["map_sizes"] = sizes
    print(f"threads {results['threads']}, {n_p} particles, frames of the shipped teddy sample")
    print(f"rnrmap++-pf tracking step: {med:.1f} ms median, {results['step_ms_p95']:.1f} ms p95 "
          f"(goal <= {GOAL_MS:.0f} ms: {'PASS' if med <= GOAL_MS else 'BELOW'}); on single-frame query maps "
          f"{results['single_frame_step_ms_median']:.1f} ms")
    print(f"query networks in {results['query_precision']}: tracking step {med:.1f} ms against {results['float32_step_ms_median']:.1f} "
          f"ms in float32 ({results['speedup_vs_float32']:.2f}x); against {results['contiguous_step_ms_median']:.1f} ms "
          f"in float32 with the weights in the default layout ({results['speedup_vs_contiguous']:.2f}x)")
    g = results["global_ms_median"]
    print(f"networks averaged over quarter turns: tracking step {med:.1f} ms against {results['as_trained_step_ms_median']:.1f} "
          f"ms as trained; global search {g['quarter_turns']:.1f} against {g['as_trained']:.1f} ms")
    q = results["query_map_ms_median"]
    print(f"query map: one frame {q['one_frame']:.1f} ms, three frames {q['three_frames']:.1f} ms (two of them kept "
          f"from earlier steps), three each encoded again {q['three_frames_each_encoded']:.1f} ms")
    print(f"direct conv2d correlation step: {results['direct_step_ms_median']:.1f} ms -> ours {results['speedup_vs_direct']:.1f}x "
          f"faster (goal >= 5x: {'PASS' if results['speedup_vs_direct'] >= 5 else 'BELOW'})")
    print(f"locnerf step: {results['locnerf_step_ms_median']:.1f} ms -> ours {results['speedup_vs_locnerf']:.1f}x faster "
          f"(paper: 69x)")
    for cells, v in sizes.items():
        print(f"map {cells} x {cells} cells: tracking {v['tracking_ms_median']:.1f} ms, global search (FFT) "
              f"{v['global_fft_ms_median']:.1f} ms in tiles, {v['global_one_transform_ms_median']:.1f} ms in one "
              f"transform ({v['global_speedup_tiled']:.1f}x), {v['global_one_transform_fe_at_once_ms_median']:.1f} ms "
              f"with F_E on all headings at once too ({v['global_speedup_vs_both_before']:.1f}x)")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
