"""`rnrnav train autoencoder`: photometric (+ depth) training of encoder and decoder, resumable, optionally
data-parallel under torchrun (gloo on CPU, NCCL on GPUs).

Cost choices for 2 CPU cores (documented in docs/rnrmap.md): maps from 4 context frames, 2 target crops
of 64 x 64 standardised pixels rendered from 32 x 32 rays, 16 samples per ray of which 8 lie within
0.3 m of the observed depth (depth-guided sampling), the rest stratified over [0.1, 6] m.
"""

from __future__ import annotations

import csv
import math
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
import torch.nn.functional as F

from recorders.errors import UserInputError
from recorders.progress import progress
from workbench.rnrmap.camera import ray_depth
from workbench.rnrmap.checkpoint import save_checkpoint
from workbench.rnrmap.config import ModelConfig
from workbench.rnrmap.leakage import refuse_evaluation_sessions
from workbench.rnrmap.dataset import Scene, WindowConfig, load_scene, sample_example
from workbench.rnrmap.model import RNRMapModel
from workbench.rnrmap.registration import MapFrame

STATE_FILE = "train_state.pt"
FREE_SPACE_MARGIN_M = 0.25  # samples this far in front of the observed depth should be empty


@dataclass(frozen=True)
class TrainConfig:
    sessions: tuple[Path, ...]
    out: Path
    variant: str = "rnrmap++"
    steps: int = 1500
    lr: float = 1e-3
    depth_weight: float = 0.1
    free_space_weight: float = 0.0  # penalty on rendering weight in front of the observed surface
    gravity: str = "auto"  # as build-map: "keep" when the sessions' poses are z-up with the floor at 0
    every: int = 3  # frame subsampling of the sessions
    seed: int = 0
    device: str = "cpu"
    checkpoint_every: int = 100
    log_every: int = 25
    threads: int = 0  # torch intra-op threads; 0 = torch's default
    window: WindowConfig = field(default_factory=WindowConfig)
    model_overrides: dict[str, Any] = field(default_factory=dict)
    rerun: bool = True
    progress: bool = False
    init: Path | None = None  # a checkpoint to start from (widened function-preservingly when the run is wider)


@dataclass
class TrainResult:
    out: Path
    steps: int
    final_loss: float
    wall_s: float
    resumed_from: int

    def to_dict(self) -> dict[str, Any]:
        return {"out": str(self.out), "steps": self.steps, "final_loss": self.final_loss, "wall_s": self.wall_s,
                "resumed_from": self.resumed_from}


def _distributed(device: str) -> tuple[int, int, torch.device]:
    """(rank, world size, this process's device). Under torchrun each rank takes cuda:LOCAL_RANK; the
    backend follows --device (NCCL for cuda, gloo for cpu), not whatever the machine happens to have."""
    dev = torch.device(device)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise UserInputError(None, "--device cuda was asked for but this machine has no CUDA device")
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if dev.type == "cuda" and dev.index is None:
        local = int(os.environ.get("LOCAL_RANK", "0"))
        if local >= torch.cuda.device_count():
            raise UserInputError(None, f"LOCAL_RANK {local} but only {torch.cuda.device_count()} CUDA device(s)")
        dev = torch.device("cuda", local)
        torch.cuda.set_device(dev)
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if dev.type == "cuda" else "gloo")
    if dist.is_initialized():
        return dist.get_rank(), dist.get_world_size(), dev
    return 0, 1, dev


def example_loss(model: torch.nn.Module, batch: dict[str, torch.Tensor], cfg: ModelConfig,
                 depth_weight: float, free_space_weight: float = 0.0
                 ) -> tuple[torch.Tensor, dict[str, float], dict[str, torch.Tensor]]:
    """Build the map from the context frames, render the target crops, compare."""
    centre = batch["ctx_T"][:, :2, 3].mean(dim=0)
    frame = MapFrame.centred_on(float(centre[0]), float(centre[1]), cfg.grid)
    h, w = batch["tgt_rgb"].shape[-2:]
    out = model(batch["ctx_rgb"], batch["ctx_depth"], batch["ctx_K"], batch["ctx_T"], batch["tgt_K"], batch["tgt_T"],
                h, w, frame, batch["tgt_depth"])
    loss, stats = render_loss(out, batch["tgt_rgb"], batch["tgt_depth"], cfg, depth_weight, free_space_weight)
    return loss, stats, out


def render_loss(out: dict[str, torch.Tensor], tgt_rgb: torch.Tensor, tgt_depth: torch.Tensor, cfg: ModelConfig,
                depth_weight: float, free_space_weight: float = 0.0) -> tuple[torch.Tensor, dict[str, float]]:
    """L1 colour + depth_weight x L1 depth (/ far) + free_space_weight x rendering weight in front of the
    observed surface: what training and per-map refinement both minimise."""
    rgb_loss = F.l1_loss(out["rgb"], tgt_rgb)
    d_obs = ray_depth(tgt_depth, out["depth"].shape[1], out["depth"].shape[2])
    valid = d_obs > 0
    d_loss = (out["depth"] - d_obs).abs()[valid].mean() / cfg.far_m if valid.any() else rgb_loss * 0
    loss = rgb_loss + depth_weight * d_loss
    if free_space_weight > 0 and valid.any():  # the depth sensor saw through this: no matter there
        in_front = out["t"] < (d_obs - FREE_SPACE_MARGIN_M)[..., None]
        loss = loss + free_space_weight * (out["weights"] * in_front).sum(-1)[valid].mean()
    with torch.no_grad():
        psnr = -10 * math.log10(max(1e-10, F.mse_loss(out["rgb"], tgt_rgb).item()))
    return loss, {"loss": loss.item(), "rgb_l1": rgb_loss.item(), "depth_l1": float(d_loss.detach()), "psnr": psnr}


def train_autoencoder(config: TrainConfig) -> TrainResult:
    """Train (or resume) one autoencoder; under torchrun the process group this opens is closed here too:
    a gloo group left to the interpreter's teardown can abort a rank after the work is done."""
    owns_group = not (dist.is_available() and dist.is_initialized())
    try:
        return _train_autoencoder(config)
    finally:
        if owns_group and dist.is_available() and dist.is_initialized():
            dist.destroy_process_group()


def _train_autoencoder(config: TrainConfig) -> TrainResult:
    rank, world, device = _distributed(config.device)
    if config.threads:
        torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed + 1000 * rank)
    out = Path(config.out)
    mcfg = _run_config(config)
    refuse_evaluation_sessions(config.sessions)
    scenes: list[Scene] = []
    loaded: dict[Path, Scene] = {}  # a session named k times is sampled k times as often, loaded once
    for path in config.sessions:
        key = Path(path).resolve()
        if key not in loaded:
            try:
                loaded[key] = load_scene(path, every=config.every, gravity=config.gravity)
            except ValueError as exc:
                raise UserInputError(path, str(exc).split(": ", 1)[-1]) from None
        scenes.append(loaded[key])
    model = _initial_model(mcfg, config.init).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=config.lr)
    start = 0
    state_path = out / STATE_FILE
    if state_path.exists():
        state = torch.load(state_path, map_location=device, weights_only=False)
        if state["variant"] != config.variant:
            raise UserInputError(state_path, f"holds a {state['variant']!r} run; this run trains {config.variant!r}")
        try:
            model.load_state_dict(state["model"])
            opt.load_state_dict(state["opt"])
        except (RuntimeError, ValueError) as exc:
            raise UserInputError(state_path, f"holds a run of another model than this one "
                                 f"({str(exc).splitlines()[0][:120]}); use a new --out") from None
        start = int(state["step"])
        rng = np.random.default_rng(config.seed + 1000 * rank + start)
    ddp = (torch.nn.parallel.DistributedDataParallel(model, device_ids=[device] if device.type == "cuda" else None)
           if world > 1 else model)
    sched = lambda s: config.lr * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, s / max(1, config.steps)))))  # noqa: E731
    log = _TrainLog(out, mcfg, rerun=config.rerun, resume_step=start) if rank == 0 else None
    t0 = time.perf_counter()
    last = {"loss": float("nan")}
    bar = progress(range(start, config.steps), config.steps - start, f"train {config.variant}", config.progress and rank == 0)
    for step in bar:
        for g in opt.param_groups:
            g["lr"] = sched(step)
        batch = {k: v.to(device) for k, v in sample_example(scenes, rng, config.window).items()}
        loss, stats, rendered = example_loss(ddp, batch, mcfg, config.depth_weight, config.free_space_weight)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        last = stats
        if log is not None:
            log.step(step + 1, stats, sched(step), rendered if (step + 1) % (config.log_every * 4) == 0 else None, batch)
        if rank == 0 and ((step + 1) % config.checkpoint_every == 0 or step + 1 == config.steps):
            _save_state(state_path, model, opt, step + 1, config.variant)
    checksums = _replica_checksums(model, world)
    if rank == 0:
        save_checkpoint(model, out, {"steps": config.steps, "variant": config.variant, "final_loss": last["loss"],
                                     "sessions": [Path(p).name for p in config.sessions], "world_size": world,
                                     "init": str(config.init) if config.init else None,
                                     "replica_checksums": checksums,
                                     "train_config": {k: str(v) for k, v in asdict(config).items() if k != "sessions"}})
        if log is not None:
            log.close()
    if world > 1:
        dist.barrier()
    return TrainResult(out, config.steps, float(last["loss"]), time.perf_counter() - t0, start)


def _run_config(config: TrainConfig) -> ModelConfig:
    """The variant's defaults, or --init's config, with the run's overrides on top."""
    if config.init is None:
        return ModelConfig.for_variant(config.variant, **config.model_overrides)
    from workbench.rnrmap.checkpoint import read_manifest

    base = ModelConfig.from_dict(read_manifest(config.init)["config"])
    if base.variant != config.variant:
        raise UserInputError(config.init, f"checkpoint is variant {base.variant!r}, this run trains {config.variant!r}")
    return replace(base, **config.model_overrides)


def _initial_model(mcfg: ModelConfig, init: Path | None) -> RNRMapModel:
    """A fresh model, or the weights of `init` (same variant), widened to the run's widths if narrower."""
    if init is None:
        return RNRMapModel(mcfg)
    from workbench.rnrmap.checkpoint import load_checkpoint
    from workbench.rnrmap.widen import widen

    base, _ = load_checkpoint(init, expect_variant=mcfg.variant)
    try:
        model = widen(base, mcfg.mlp_width, mcfg.render_width)
    except ValueError as exc:
        raise UserInputError(init, f"cannot start this run from it ({exc})") from None
    if model.config != mcfg:
        raise UserInputError(init, "its model config differs from this run's in more than the decoder widths")
    model.train()
    return model


def _replica_checksums(model: torch.nn.Module, world: int) -> list[str]:
    """A fingerprint of every replica's weights (all equal when data-parallel training worked)."""
    flat = torch.cat([p.detach().double().flatten() for p in model.parameters()])
    idx = torch.arange(1, flat.numel() + 1, dtype=torch.float64, device=flat.device)
    local = torch.stack([flat.sum(), (flat * idx).sum(), (flat * flat).sum()])
    if world > 1:
        gathered = [torch.zeros_like(local) for _ in range(world)]
        dist.all_gather(gathered, local)
    else:
        gathered = [local]
    return [",".join(f"{v:.12e}" for v in g.tolist()) for g in gathered]


def _save_state(path: Path, model: torch.nn.Module, opt: torch.optim.Optimizer, step: int, variant: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".partial")
    torch.save({"model": model.state_dict(), "opt": opt.state_dict(), "step": step, "variant": variant}, tmp)
    tmp.replace(path)


def drop_rows_after(path: Path, step: int) -> None:
    """A resumed run's loss.csv: rows logged after the state it resumes from are dropped (they will be redone)."""
    if path.exists():
        lines = path.read_text().splitlines()
        kept = [lines[0]] + [ln for ln in lines[1:] if ln.split(",")[0].isdigit() and int(ln.split(",")[0]) <= step]
        path.write_text("\n".join(kept) + "\n")


class _TrainLog:
    """Loss curves to CSV (appending on resume) and to Rerun, with sample renders now and then."""

    def __init__(self, out: Path, cfg: ModelConfig, rerun: bool, resume_step: int = 0) -> None:
        out.mkdir(parents=True, exist_ok=True)
        path = out / "loss.csv"
        drop_rows_after(path, resume_step)
        new = not path.exists()
        self._file = open(path, "a", newline="")
        self._csv = csv.writer(self._file)
        if new:
            self._csv.writerow(["step", "loss", "rgb_l1", "depth_l1", "psnr", "lr", "wall_s"])
        self._t0 = time.perf_counter()
        self._rec = None
        if rerun:
            from workbench import rerun_views

            self._bridge = rerun_views
            self._rec = rerun_views.open_training_log(out / f"train_from_{resume_step}.rrd", f"train {cfg.variant}")

    def step(self, step: int, stats: dict[str, float], lr: float, rendered: dict[str, torch.Tensor] | None,
             batch: dict[str, torch.Tensor]) -> None:
        self._csv.writerow([step, f"{stats['loss']:.5f}", f"{stats['rgb_l1']:.5f}", f"{stats['depth_l1']:.5f}",
                            f"{stats['psnr']:.3f}", f"{lr:.6f}", f"{time.perf_counter() - self._t0:.1f}"])
        if step % 25 == 0:
            self._file.flush()
        if self._rec is not None:
            self._bridge.log_training_step(self._rec, step, stats)
            if rendered is not None:
                pred = (rendered["rgb"][0].detach().permute(1, 2, 0).cpu().numpy() * 255).astype(np.uint8)
                gt = (batch["tgt_rgb"][0].permute(1, 2, 0).cpu().numpy() * 255).astype(np.uint8)
                self._bridge.log_training_sample(self._rec, step, gt, pred)

    def close(self) -> None:
        self._file.close()
        if self._rec is not None:
            self._bridge.close(self._rec)

