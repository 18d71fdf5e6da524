"""`rnrnav train localizer`: F_k, F_q and F_E by cross-entropy against the true cell and heading bin,
the encoder frozen (section III-B). Resumable like the autoencoder's training.

Each session gives one key map (every 4th loaded frame, about 8 % of the session) and query maps of the
other frames. A pair KEYS+QUERIES takes the key map from one drive (a survey) and the queries from another
drive through the same world: the robot's case, where a place is met again from other viewpoints than
the survey's (queries from the key map's own session lie a frame or two from a key frame). An example
crops a window of the key map around the query's true position (the crop's heatmap is what the loss
normalises over), so a step costs the same on any map size.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from recorders.errors import UserInputError
from recorders.progress import progress
from recorders.sim.jackal import planar_matrix
from workbench.localization.checkpoint import save_localizer
from workbench.localization.correlation import KeySpectrum
from workbench.localization.network import LocalizerConfig, LocalizerNet
from workbench.localization.pose2d import planar_pose
from workbench.localization.query import headings, query_map, rotated_queries
from workbench.rnrmap.checkpoint import load_checkpoint, model_hash
from workbench.rnrmap.dataset import load_scene
from workbench.rnrmap.leakage import refuse_evaluation_sessions, simulated_world
from workbench.rnrmap.model import RNRMapModel
from workbench.rnrmap.training import drop_rows_after
from workbench.rnrmap.registration import MapFrame, normalized, observed

STATE_FILE = "train_state.pt"
KEY_EVERY = 4  # of the loaded frames: these build the key map, the others are queries
CROP = 48  # key window side in cells (12 m)
MARGIN = 8  # the true position lies at least this far inside the crop
SEEN_WITHIN_CELLS = 4  # a query trains only where the key map saw something within 1 m (as localize penalises)
PAIR_SEPARATOR = "+"


def split_pair(spec: Path | str) -> tuple[Path, Path | None]:
    """'KEYS.mcap+QUERIES.mcap' -> (keys, queries); a plain session -> (it, None)."""
    text = str(spec)
    if PAIR_SEPARATOR in text and not Path(text).exists():
        keys, queries = text.split(PAIR_SEPARATOR, 1)
        return Path(keys), Path(queries)
    return Path(text), None


def session_paths(specs: "tuple[Path, ...] | list[Path]") -> list[Path]:
    """Every session file the specs name (both halves of a pair)."""
    return [p for spec in specs for p in split_pair(spec) if p is not None]


def refuse_unpaired_worlds(specs: "tuple[Path, ...] | list[Path]") -> None:
    """A pair's two drives must share a world frame: simulated drives of two different worlds do not."""
    from recorders.session.reader import SessionReader

    for spec in specs:
        keys, queries = split_pair(spec)
        if queries is None:
            continue
        worlds = []
        for path in (keys, queries):
            with SessionReader(path) as reader:
                worlds.append(simulated_world(reader.info))
        if None not in worlds and worlds[0] != worlds[1]:
            raise UserInputError(queries, f"was driven in world {worlds[1]!r}, its key session {keys} in {worlds[0]!r}: "
                                 "a pair must share a world frame")


@dataclass(frozen=True)
class LocalizerTrainConfig:
    sessions: tuple[Path, ...]
    encoder: Path
    out: Path
    steps: int = 2000
    lr: float = 1e-3
    batch: int = 4
    every: int = 3
    max_queries: int = 150
    angles: int = 36
    seed: int = 0
    threads: int = 0
    checkpoint_every: int = 100
    device: str = "cpu"
    progress: bool = False
    crop: int = CROP  # key window side in cells; the map's size or more trains on whole maps, as localize runs
    init: Path | None = None  # a localizer checkpoint to start from (fine-tuning)
    # Every simulated apartment is built on the grid's axes, a map from recovered poses lies at whatever angle
    # the survey started (docs/poses.md: 7 deg off in the lab): each session is also trained as this many
    # copies turned about the vertical by random angles, so the walls meet the grid at every angle.
    rotations: int = 0


@dataclass
class TrainingScene:
    """A session as the localizer trains on it: key map, query maps and their true planar poses."""

    name: str
    M: torch.Tensor  # (D, U, V)
    N: torch.Tensor  # (U, V)
    frame: MapFrame
    M_q: torch.Tensor  # (Q, D, q, q)
    N_q: torch.Tensor  # (Q, q, q)
    truth_cells: torch.Tensor  # (Q, 2) continuous key cell coordinates of the camera
    truth_yaw: torch.Tensor  # (Q,)


def turned(T: torch.Tensor, yaw: float) -> torch.Tensor:
    """Poses (..., 4, 4) with their world turned by `yaw` about the vertical through its origin."""
    return torch.from_numpy(planar_matrix(0.0, 0.0, yaw)).to(T.dtype) @ T


@torch.no_grad()
def prepare_scene(model: RNRMapModel, spec: Path, every: int, max_queries: int, rng: np.random.Generator,
                  turn: float = 0.0) -> TrainingScene:
    """`turn` (rad) turns the world of both drives (the key map's and the queries') about the vertical."""
    path, query_path = split_pair(spec)
    scene = load_scene(path, every=every)
    scene.T = turned(scene.T, turn)
    n = scene.rgb.shape[0]
    rgb = scene.rgb.float() / 255.0
    keys = np.arange(0, n, KEY_EVERY)
    centre = scene.T[keys, :2, 3].mean(0)
    frame = MapFrame.centred_on(float(centre[0]), float(centre[1]), model.config.grid)
    S = torch.zeros(model.config.latent_dim, frame.grid.size_u, frame.grid.size_v)
    N = torch.zeros(frame.grid.size_u, frame.grid.size_v)
    for k in keys:
        s, m = model.local_maps(rgb[k:k + 1], scene.depth[k:k + 1], scene.K[k:k + 1], scene.T[k:k + 1], frame)
        S, N = S + s[0], N + m[0]
    if query_path is None:
        queries, candidates = scene, np.setdiff1d(np.arange(n), keys)
    else:
        queries = load_scene(query_path, every=every)
        queries.T = turned(queries.T, turn)
        candidates = np.arange(queries.rgb.shape[0])
    q_rgb = queries.rgb.float() / 255.0
    w = SEEN_WITHIN_CELLS
    near_seen = F.max_pool2d(observed(N).float()[None, None], 2 * w + 1, stride=1, padding=w)[0, 0] > 0
    picked = np.sort(rng.choice(candidates, min(max_queries, len(candidates)), replace=False))
    Mq, Nq, cells, yaws = [], [], [], []
    for k in picked:
        T = queries.T[k].double().numpy()
        x, y, yaw = planar_pose(T)
        c = frame.cell_coords(torch.tensor([x, y]))
        if not (MARGIN <= c[0] < frame.grid.size_u - MARGIN and MARGIN <= c[1] < frame.grid.size_v - MARGIN):
            continue
        if not near_seen[int(c[0]), int(c[1])]:
            continue
        m, wq = query_map(model, q_rgb[k:k + 1], queries.depth[k:k + 1], queries.K[k:k + 1], T)
        Mq.append(m), Nq.append(wq), cells.append(c), yaws.append(yaw)
    if not Mq:
        raise UserInputError(query_path or path, "no query frame lies inside its key map, within 1 m of what the "
                             "key map saw (do the two drives cover the same place?)")
    name = Path(path).stem if query_path is None else f"{Path(path).stem}+{Path(query_path).stem}"
    name += f"@{math.degrees(turn):.0f}deg" if turn else ""
    return TrainingScene(name, normalized(S, N), N, frame, torch.stack(Mq), torch.stack(Nq),
                         torch.stack(cells).float(), torch.tensor(yaws, dtype=torch.float32))


def example_loss(net: LocalizerNet, scene: TrainingScene, q: int, rng: np.random.Generator,
                 angles: torch.Tensor, crop: int = CROP) -> tuple[torch.Tensor, dict[str, float]]:
    """Cross-entropy of one query over the U x V x R heatmap of a key window around its true pose
    (the whole map when `crop` is at least its size)."""
    R = angles.shape[0]
    cu, cv = scene.truth_cells[q].tolist()
    iu, iv = int(round(cu)), int(round(cv))
    U = scene.N.shape[0]
    if crop >= U:
        side, u0, v0 = U, 0, 0
    else:
        side = crop
        u0 = iu - int(rng.integers(MARGIN, side - MARGIN))
        v0 = iv - int(rng.integers(MARGIN, side - MARGIN))
    M, N = _crop(scene.M, scene.N, u0, v0, side)
    key = net.key_features(M, N)
    M_r, N_r = rotated_queries(scene.M_q[q], scene.N_q[q], angles)
    qf = net.query_features(M_r, N_r)
    logits = net.logits(KeySpectrum(key, qf.shape[-1]).correlate(qf))  # (R, side, side)
    r = int(round(float(scene.truth_yaw[q]) / (2 * math.pi / R))) % R
    target = torch.tensor([(r * side + (iu - u0)) * side + (iv - v0)])
    loss = F.cross_entropy(logits.reshape(1, -1), target)
    with torch.no_grad():
        best = int(logits.reshape(-1).argmax())
        br, rest = divmod(best, side * side)
        bu, bv = divmod(rest, side)
        err_m = math.hypot(bu - (iu - u0), bv - (iv - v0)) * scene.frame.grid.cell_m
        err_deg = abs(((br - r) * 360 / R + 180) % 360 - 180)
    return loss, {"loss": loss.item(), "err_m": err_m, "err_deg": err_deg}


def _crop(M: torch.Tensor, N: torch.Tensor, u0: int, v0: int, size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """M[:, u0:u0+size, v0:v0+size] with zeros (unobserved) beyond the map."""
    U, V = N.shape
    pad = (max(0, -v0), max(0, v0 + size - V), max(0, -u0), max(0, u0 + size - U))
    sl = (slice(max(u0, 0), min(u0 + size, U)), slice(max(v0, 0), min(v0 + size, V)))
    return F.pad(M[:, sl[0], sl[1]], pad), F.pad(N[sl[0], sl[1]], pad)


def train_localizer(config: LocalizerTrainConfig) -> dict[str, Any]:
    if config.threads:
        torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    refuse_evaluation_sessions(session_paths(config.sessions))
    refuse_unpaired_worlds(config.sessions)
    encoder, manifest = load_checkpoint(config.encoder)
    for p in encoder.parameters():
        p.requires_grad_(False)
    if config.rotations < 0:
        raise UserInputError(None, "--rotations must be 0 or more")
    specs = [(Path(s), 0.0) for s in config.sessions]
    specs += [(Path(s), float(rng.uniform(0, 2 * math.pi))) for _ in range(config.rotations) for s in config.sessions]
    scenes = [prepare_scene(encoder, s, config.every, config.max_queries, rng, turn)
              for s, turn in progress(specs, len(specs), "encode sessions", config.progress)]
    lcfg = LocalizerConfig(latent_dim=encoder.config.latent_dim, angles=config.angles)
    net = LocalizerNet(lcfg)
    if config.init is not None:
        from workbench.localization.checkpoint import load_localizer

        init, init_manifest = load_localizer(config.init)
        if init_manifest.get("encoder", {}).get("model_sha256") != model_hash(manifest) or init.config != lcfg:
            raise UserInputError(config.init, "is a localizer for another encoder or of another shape")
        net.load_state_dict(init.state_dict())
    # channels-last weights: the CPU's convolutions, forward and backward, run about 1.4x faster on them
    # (the run-time localizer does the same; checkpoints are written contiguous, so nothing else changes)
    net = net.to(memory_format=torch.channels_last)
    opt = torch.optim.Adam(net.parameters(), lr=config.lr)
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    state_path = out / STATE_FILE
    start = 0
    enc = {"variant": encoder.config.variant, "model_sha256": model_hash(manifest)}
    if state_path.exists():
        state = torch.load(state_path, weights_only=False)
        if state.get("encoder") != enc:
            raise UserInputError(state_path, "holds a run for another encoder; use a new --out")
        net.load_state_dict(state["net"])
        opt.load_state_dict(state["opt"])
        start = int(state["step"])
        rng = np.random.default_rng(config.seed + start)
    angles = headings(config.angles)
    log = _CsvLog(out / "loss.csv", start)
    t0 = time.perf_counter()
    window: list[dict[str, float]] = []
    for step in progress(range(start, config.steps), config.steps - start, "train localizer", config.progress):
        lr = config.lr * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * step / max(1, config.steps))))
        for g in opt.param_groups:
            g["lr"] = lr
        opt.zero_grad(set_to_none=True)
        stats = []
        for _ in range(config.batch):
            scene = scenes[int(rng.integers(len(scenes)))]
            loss, st = example_loss(net, scene, int(rng.integers(scene.M_q.shape[0])), rng, angles, config.crop)
            (loss / config.batch).backward()
            stats.append(st)
        opt.step()
        mean = {k: float(np.mean([s[k] for s in stats])) for k in stats[0]}
        window.append(mean)
        log.writerow([step + 1, f"{mean['loss']:.4f}", f"{mean['err_m']:.3f}", f"{mean['err_deg']:.1f}", f"{lr:.6f}",
                      f"{time.perf_counter() - t0:.1f}"])
        if (step + 1) % config.checkpoint_every == 0 or step + 1 == config.steps:
            tmp = state_path.with_suffix(".partial")
            torch.save({"net": net.state_dict(), "opt": opt.state_dict(), "step": step + 1, "encoder": enc}, tmp)
            tmp.replace(state_path)
            log.flush()
    log.close()
    tail = window[-50:] or logged_tail(out / "loss.csv", 50)  # a finished run resumed: what its log says
    final = {k: round(float(np.mean([w[k] for w in tail])), 4) for k in tail[0]}
    save_localizer(net, out, enc, {"steps": config.steps, "sessions": [scene.name for scene in scenes],
                                   "final": final, "crop_cells": config.crop, "every": config.every,
                                   "init": str(config.init) if config.init else None,
                                   "rotations": config.rotations})
    return {"out": str(out), "steps": config.steps, "resumed_from": start, "final": final,
            "wall_s": round(time.perf_counter() - t0, 1)}


def logged_tail(path: Path, n: int) -> list[dict[str, float]]:
    """The last n steps of loss.csv as training's per-step stats (NaN when there are none)."""
    rows = list(csv.DictReader(path.open())) if path.exists() else []
    return [{"loss": float(r["loss"]), "err_m": float(r["argmax_err_m"]), "err_deg": float(r["argmax_err_deg"])}
            for r in rows[-n:]] or [{"loss": float("nan"), "err_m": float("nan"), "err_deg": float("nan")}]


class _CsvLog:
    def __init__(self, path: Path, resume_step: int) -> None:
        drop_rows_after(path, resume_step)
        new = not path.exists()
        self._f = open(path, "a", newline="")
        self._w = csv.writer(self._f)
        if new:
            self._w.writerow(["step", "loss", "argmax_err_m", "argmax_err_deg", "lr", "wall_s"])

    def writerow(self, row: list[Any]) -> None:
        self._w.writerow(row)

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        self._f.close()

