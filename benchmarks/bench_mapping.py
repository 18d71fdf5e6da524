"""F_reg speed: encoder + registration per frame at 113 x 152 on this machine's cores (not a test).

    .venv/bin/python benchmarks/bench_mapping.py [--frames 50] [--json OUT.json]

Goal: at most 33 ms per frame (30 Hz on a CPU; the paper reports 12.1 ms on an RTX 2070 Super).
Also the registration step alone (binning D-dim codes into the U x V grid) against a naive loop over
the grid's cells, as a ratio measured in the same run on the same inputs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from workbench.rnrmap.checkpoint import load_checkpoint, shipped  # noqa: E402
from workbench.rnrmap.config import ModelConfig  # noqa: E402
from workbench.rnrmap.model import RNRMapModel  # noqa: E402
from workbench.rnrmap.registration import MapFrame, register  # noqa: E402

H, W = 113, 152
GOAL_MS = 33.0


def inputs(n: int, seed: int = 0) -> list[tuple[torch.Tensor, ...]]:
    g = torch.Generator().manual_seed(seed)
    K = torch.tensor([[[128.0, 0, (W - 1) / 2], [0, 128.0, (H - 1) / 2], [0, 0, 1]]])
    out = []
    for i in range(n):
        T = torch.eye(4)[None]
        T[0, :3, :3] = torch.tensor([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])
        T[0, :2, 3] = torch.tensor([0.1 * i, 0.0])
        T[0, 2, 3] = 0.5
        out.append((torch.rand(1, 3, H, W, generator=g), 0.5 + 4 * torch.rand(1, H, W, generator=g), K, T))
    return out


def naive_register(latents: torch.Tensor, beta: torch.Tensor, points: torch.Tensor, valid: torch.Tensor, frame: MapFrame):
    """For each cell of the grid (within the rows and columns that pixels reach): its pixels, their weighted sum."""
    U, V, s = frame.grid.size_u, frame.grid.size_v, frame.grid.cell_m
    uv = torch.floor((points[0, ..., :2] - torch.tensor([frame.origin_x, frame.origin_y])) / s).long()
    S = torch.zeros(latents.shape[1], U, V)
    N = torch.zeros(U, V)
    ok = valid[0] & (uv[..., 0] >= 0) & (uv[..., 0] < U) & (uv[..., 1] >= 0) & (uv[..., 1] < V)
    us, vs = uv[..., 0][ok], uv[..., 1][ok]
    codes, w = latents[0].permute(1, 2, 0)[ok], beta[0][ok]
    for u in range(int(us.min()), int(us.max()) + 1):
        for v in range(int(vs.min()), int(vs.max()) + 1):
            sel = (us == u) & (vs == v)
            if sel.any():
                S[:, u, v] = (codes[sel] * w[sel, None]).sum(0)
                N[u, v] = w[sel].sum()
    return S, N


@torch.no_grad()
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    try:
        model, _ = load_checkpoint(shipped("rnrmap++"))
        which = "shipped rnrmap++ checkpoint"
    except Exception:  # noqa: BLE001 - timing needs only the architecture
        model, which = RNRMapModel(ModelConfig.for_variant("rnrmap++")).eval(), "untrained rnrmap++ (no checkpoint found)"
    frame = MapFrame.centred_on(0.0, 0.0, model.config.grid)
    data = inputs(args.frames)
    for x in data[:3]:
        model.local_maps(*x, frame)  # warm-up
    t_enc = t_reg = 0.0
    encoded = []
    for x in data:
        t0 = time.perf_counter()
        lat, beta, pts, valid = model.encoder(*x)
        t1 = time.perf_counter()
        register(lat, beta, pts, valid, frame)
        t2 = time.perf_counter()
        t_enc += t1 - t0
        t_reg += t2 - t1
        encoded.append((lat, beta, pts, valid))
    n_naive = min(5, len(encoded))
    t0 = time.perf_counter()
    for e in encoded[:n_naive]:
        S_n, N_n = naive_register(*e, frame)
    t_naive = (time.perf_counter() - t0) / n_naive
    S_v, N_v = register(*encoded[n_naive - 1], frame)
    agree = bool(torch.allclose(S_v[0], S_n, atol=1e-4) and torch.allclose(N_v[0], N_n, atol=1e-5))
    per_frame = 1000 * (t_enc + t_reg) / len(data)
    reg_ms = 1000 * t_reg / len(data)
    fig = {"threads": torch.get_num_threads(), "input": f"{W}x{H}", "model": which, "frames": len(data),
           "f_reg_ms": per_frame, "encoder_ms": 1000 * t_enc / len(data), "registration_ms": reg_ms,
           "naive_registration_ms": 1000 * t_naive, "speedup_vs_naive": 1000 * t_naive / reg_ms,
           "naive_agrees": agree, "goal_ms": GOAL_MS}
    print(f"torch threads {fig['threads']}, input {W}x{H}, {which}")
    print(f"F_reg per frame   {per_frame:7.2f} ms  (encoder {fig['encoder_ms']:.2f} + registration {reg_ms:.2f})  "
          f"goal <= {GOAL_MS:g} ms {'PASS' if per_frame <= GOAL_MS else 'BELOW'}")
    print(f"registration      vectorised {reg_ms:.3f} ms vs naive per-cell loop {1000 * t_naive:.1f} ms: "
          f"{fig['speedup_vs_naive']:.0f}x faster (same result: {agree})")
    if args.json:
        args.json.write_text(json.dumps(fig, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
