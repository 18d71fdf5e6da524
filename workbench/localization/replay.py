"""`rnrnav localize`: replay a recorded session against a map with one method, score it against the
session's pose source, and write metrics.json, trajectory.tum, errors.csv and localize.rrd.

Odometry comes from the session's /odom (through the camera mount), or, as in the paper's protocol,
from ground-truth increments with seeded noise. A kidnapping (--kidnap-at T) cuts from the frame at T to
a frame at least KIDNAP_MIN_M away with no odometry in between: the robot carried off unseen.
"""

from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from recorders.errors import UserInputError
from recorders.progress import progress
from recorders.session import topics
from recorders.session.reader import FrameConfig, SessionReader
from recorders.trajectory import Trajectory
from recorders.sources.text_formats import write_tum_trajectory
from workbench.localization.checkpoint import load_localizer, shipped_localizer
from workbench.localization.localizer import CorrelationLocalizer
from workbench.localization.method_names import DEFAULT_ODOM_NOISE, ENCODER_OF, GLOBAL_START, METHODS
from workbench.localization.methods import (CorrelationArgmax, CorrelationFilter, LocNeRF,
                                            Observation, OdometryOnly, RenderOptimization, free_area_m2)
from workbench.localization.particle_filter import FilterConfig, particle_count
from workbench.localization.query_history import HistoryConfig
from workbench.truth_frame import ground_truth_to_map
from workbench.provenance import checkpoint_identity, machine
from workbench.localization.pose2d import between, compose, planar_pose, wrap_angle
from workbench.rnrmap.camera import standardize
from workbench.rnrmap.checkpoint import load_checkpoint, model_hash, shipped
from workbench.rnrmap.gravity import GravityAlignment
from workbench.rnrmap.mapfile import RNRMap

SUCCESS_M = 0.5  # the paper's robustness rate: position error below this
KIDNAP_MIN_M = 3.0
KIDNAP_FALLBACK_M = 1.5  # when no later frame is KIDNAP_MIN_M away, the farthest one if at least this far
RECOVERED_FRAMES = 5  # recovered = this many consecutive frames within SUCCESS_M


@dataclass(frozen=True)
class LocalizeConfig:
    session: Path
    map: Path
    out: Path
    method: str = "rnrmap++-pf"
    every: int = 1
    localizer: Path | None = None  # None: the shipped localizer of the map's encoder
    encoder: Path | None = None  # None: the shipped checkpoint of the map's variant
    odom_noise: float = DEFAULT_ODOM_NOISE
    seed: int = 0
    start: tuple[float, float, float] | None = None  # x, y (m), yaw (rad) in the map's world
    kidnap_at: float | None = None  # seconds after the session's first frame
    angles: int | None = None
    max_frames: int | None = None
    pose_source: str = "auto"
    rrd: bool = True
    overwrite: bool = False
    progress: bool = False
    rrd_path: Path | None = None  # None: RUN/localize.rrd
    connect: str | None = None  # also stream to the Rerun viewer at this address
    start_from_truth: bool = False  # start at the true first pose (as odometry alone does), not a global search
    recovery: str = "inject"  # the filters' answer to a better match elsewhere (FilterConfig.recovery)
    depth_weight: float = 0.0  # the filters' depth-scan term beside the heatmap (FilterConfig.depth_weight)
    query_frames: int = HistoryConfig.frames  # the filters' query map: this frame and the ones kept before it
    query_precision: str = "auto"  # the query networks' float format (precision.py): bfloat16 where the CPU has it natively


@dataclass
class Replay:
    """The frames a method sees, their true planar poses and the odometry increments between them."""

    observations: list[Observation]
    stamps_ns: list[int]
    truth: np.ndarray  # (F, 3)
    increments: np.ndarray  # (F, 3); increments[0] = 0
    odometry: str
    kidnap: dict[str, Any] | None


def load_resources(config: LocalizeConfig) -> tuple[RNRMap, GravityAlignment, Any, dict[str, Any]]:
    """The map, its gravity alignment, the encoder that built it, and a description; refuses mismatches."""
    if config.method not in METHODS:
        raise UserInputError(None, f"unknown method {config.method!r}; expected one of {', '.join(METHODS)}")
    rnrmap = RNRMap.load(config.map)
    if "gravity" not in rnrmap.info:
        raise UserInputError(config.map, "has no gravity alignment (an older map): rebuild it with `rnrnav build-map`")
    gravity = GravityAlignment.from_dict(rnrmap.info["gravity"])
    variant = str(rnrmap.info.get("variant"))
    need = ENCODER_OF.get(config.method)
    if need is not None and variant != need:
        raise UserInputError(config.map, f"was built with the {variant!r} encoder; method {config.method!r} "
                             f"localizes on {need!r} maps (build one with --model {shipped(need)})")
    enc_dir = config.encoder or shipped(variant)
    encoder, manifest = load_checkpoint(enc_dir)
    if model_hash(manifest) != rnrmap.info.get("model_sha256"):
        raise UserInputError(config.map, f"was built by another encoder than {enc_dir} (pass the checkpoint it was "
                             f"built with as --encoder)")
    return rnrmap, gravity, encoder, {"variant": variant, "encoder": str(enc_dir)}


def read_replay(config: LocalizeConfig, gravity: GravityAlignment, rnrmap: RNRMap | None = None) -> Replay:
    """The replayed frames in the map's world. Ground truth is carried there by the fit the map stores when
    it was built from recovered poses; a session replayed on its own map's pose source needs none."""
    with SessionReader(config.session) as reader:
        if not reader.topic_counts.get(topics.DEPTH, 0) or not reader.topic_counts.get(topics.COLOR, 0):
            raise UserInputError(config.session, "has no depth (or no colour) frames: the localizers need RGB-D")
        source = reader.resolve_pose_source(config.pose_source)
        if source is None:
            raise UserInputError(config.session, "has no pose source (ground truth or recovered poses) to score "
                                 "against: recover poses first (`rnrnav poses`)")
        has_odom = reader.odometry() is not None
        mount = reader.static_transform()
        if has_odom and mount is None:
            raise UserInputError(config.session, "has /odom but no camera mount (/tf_static): odometry cannot be "
                                 "moved to the camera (`rnrnav merge --mount`)")
        to_map = gravity.T
        if rnrmap is not None and source == topics.GROUND_TRUTH_SOURCE:
            to_map = ground_truth_to_map(rnrmap.info, config.map)
        obs, stamps, truth, odom = [], [], [], []
        frames = reader.frames(FrameConfig(pose_source=source, require_pose=True, every=config.every))
        for f in progress(frames, None, "read", config.progress):
            rgb, depth, K = standardize(f.color, f.depth_m, f.K)
            T = to_map @ f.T_world_camera
            obs.append(Observation(torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1)))[None].float() / 255.0,
                                   torch.from_numpy(depth)[None], torch.from_numpy(K).float()[None], T))
            stamps.append(int(f.stamp_ns))
            truth.append(planar_pose(T))
            odom.append(planar_pose(f.T_odom_base @ mount) if has_odom and f.T_odom_base is not None else None)
            if config.max_frames is not None and len(obs) >= config.max_frames:
                break
    if len(obs) < 2:
        raise UserInputError(config.session, f"has {len(obs)} posed RGB-D frame(s) with a {source!r} pose: too few to replay")
    truth_a = np.array(truth)
    rng = np.random.default_rng(config.seed + 7)
    if has_odom and all(o is not None for o in odom):
        od = np.array(odom)
        inc = np.vstack([np.zeros(3), between(od[:-1], od[1:])])
        odometry = "/odom"
    else:
        inc = np.vstack([np.zeros(3), between(truth_a[:-1], truth_a[1:])])
        inc = noisy(inc, config.odom_noise, rng)
        odometry = f"ground truth + noise {config.odom_noise}"
    replay = Replay(obs, stamps, truth_a, inc, odometry, None)
    if config.kidnap_at is not None:
        replay = kidnapped(replay, config.kidnap_at)
    return replay


def noisy(inc: np.ndarray, share: float, rng: np.random.Generator) -> np.ndarray:
    """Increments with Gaussian errors: std share * |translation| in x, y and share * (|rotation| + 0.1 rad/m
    * |translation|) in yaw (so dead reckoning drifts as wheel odometry does)."""
    t = np.hypot(inc[:, 0], inc[:, 1])
    out = inc.copy()
    out[:, 0] += rng.normal(0, 1, len(inc)) * share * t
    out[:, 1] += rng.normal(0, 1, len(inc)) * share * t
    out[:, 2] += rng.normal(0, 1, len(inc)) * share * (np.abs(inc[:, 2]) + 0.1 * t)
    return out


def kidnapped(r: Replay, at_s: float) -> Replay:
    """Cut from the first frame at or after `at_s` to the first later frame KIDNAP_MIN_M away (else the farthest
    later one); no odometry across the cut."""
    t = (np.array(r.stamps_ns) - r.stamps_ns[0]) * 1e-9
    k0 = int(np.searchsorted(t, at_s))
    if not 0 < k0 < len(t) - 1:
        raise UserInputError(None, f"--kidnap-at {at_s} s lies outside the replayed frames (0 .. {t[-1]:.1f} s)")
    dist = np.hypot(*(r.truth[k0:, :2] - r.truth[k0 - 1, :2]).T)
    far = np.nonzero(dist >= KIDNAP_MIN_M)[0]
    if len(far) == 0:  # a small place: the farthest later frame, if it is far enough to be lost
        far = np.array([int(np.argmax(dist))])
        if dist[far[0]] < KIDNAP_FALLBACK_M:
            raise UserInputError(None, f"no frame after {at_s} s lies {KIDNAP_FALLBACK_M} m from the robot: "
                                 "nowhere to kidnap it to")
    j = k0 + int(far[0])
    keep = list(range(k0)) + list(range(j, len(t)))
    inc = r.increments.copy()
    inc[j] = 0.0  # carried off: the wheels did not turn
    return Replay([r.observations[i] for i in keep], [r.stamps_ns[i] for i in keep], r.truth[keep], inc[keep],
                  r.odometry, {"at_frame": k0, "from_source_frame": k0 - 1, "to_source_frame": j,
                               "distance_m": round(float(dist[far[0]]), 3)})


def query_precision_of(method: Any) -> str | None:
    """The float format the method's F_q runs in (None: no correlation localizer)."""
    loc = getattr(method, "loc", None)
    return loc.query_precision if isinstance(loc, CorrelationLocalizer) else None


def make_method(config: LocalizeConfig, rnrmap: RNRMap, encoder: Any, rng: np.random.Generator):
    n = particle_count(free_area_m2(rnrmap))
    m = config.method
    if m == "odometry":
        return OdometryOnly()
    if m == "locnerf":
        return LocNeRF(encoder, rnrmap, n, rng)
    if m == "optim":
        return RenderOptimization(encoder, rnrmap, rng)
    loc_dir = config.localizer or shipped_localizer(ENCODER_OF[m])
    net, manifest = load_localizer(loc_dir)
    if manifest.get("encoder", {}).get("model_sha256") != rnrmap.info.get("model_sha256"):
        raise UserInputError(loc_dir, f"reads the codes of another encoder than the one that built {config.map}")
    loc = CorrelationLocalizer(encoder, net, rnrmap, config.angles, query_precision=config.query_precision)
    if not m.endswith("-pf"):
        return CorrelationArgmax(loc)
    return CorrelationFilter(loc, n, rng, FilterConfig(recovery=config.recovery, depth_weight=config.depth_weight,
                                                       history=HistoryConfig(frames=config.query_frames)))


def used_checkpoints(config: LocalizeConfig, described: dict[str, Any]) -> list[str]:
    """The encoder, and the localizer where the method has one."""
    if config.method in ("odometry", "locnerf", "optim"):
        return [described["encoder"]]
    return [described["encoder"], str(config.localizer or shipped_localizer(ENCODER_OF[config.method]))]


def errors_of(est: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.hypot(est[:, 0] - truth[:, 0], est[:, 1] - truth[:, 1]), np.degrees(np.abs(wrap_angle(est[:, 2] - truth[:, 2])))


def frames_to_recover(err_m: np.ndarray, at: int) -> int | None:
    """Frames after the kidnapping until RECOVERED_FRAMES consecutive ones lie within SUCCESS_M."""
    run = 0
    for k in range(at, len(err_m)):
        run = run + 1 if err_m[k] < SUCCESS_M else 0
        if run == RECOVERED_FRAMES:
            return k - RECOVERED_FRAMES + 1 - at
    return None


def localize(config: LocalizeConfig) -> dict[str, Any]:
    """Replay the session with one method; returns metrics.json's content (also written to config.out)."""
    with torch.set_grad_enabled(config.method == "optim"):  # only the pose refinement needs gradients
        return _localize(config)


def _localize(config: LocalizeConfig) -> dict[str, Any]:
    out = Path(config.out)
    if (out / "metrics.json").exists() and not config.overwrite:
        raise UserInputError(out, "already holds a run (pass --force to overwrite it)")
    if config.every < 1:
        raise UserInputError(None, "--every must be at least 1")
    if not config.depth_weight >= 0:  # also refuses NaN
        raise UserInputError(None, "--depth-weight must be 0 or more")
    if config.query_frames < 1:
        raise UserInputError(None, "--query-frames must be at least 1")
    rnrmap, gravity, encoder, described = load_resources(config)
    replay = read_replay(config, gravity, rnrmap)
    rng = np.random.default_rng(config.seed)
    torch.manual_seed(config.seed)
    method = make_method(config, rnrmap, encoder, rng)
    if config.start is not None and config.start_from_truth:
        raise UserInputError(None, "--start and --start-from-truth exclude each other")
    global_start = config.method in GLOBAL_START and not config.start_from_truth
    prior = np.array(config.start) if config.start is not None else (None if global_start else replay.truth[0])
    out.mkdir(parents=True, exist_ok=True)
    rec = None
    rrd = Path(config.rrd_path) if config.rrd_path else out / "localize.rrd"
    if config.rrd:
        from recorders import rerun_bridge
        from workbench import rerun_views

        rec = rerun_bridge.open_recording(rrd.with_name(rrd.name + ".partial"),
                                          f"localize {config.method} {Path(config.session).name}",
                                          rerun_views.localization_blueprint(), config.connect)
        from workbench.mapping import pca_rgb

        f = rnrmap.frame
        rerun_views.log_map(rec, pca_rgb(rnrmap.M, rnrmap.N), rnrmap.N.numpy(), rnrmap.occupancy.numpy(), f.grid.cell_m,
                            (f.origin_x, f.origin_y), rnrmap.occupancy_resolution_m)  # what the replay is localized on
        rerun_bridge.log_trajectory(rec, "ground_truth", np.column_stack([replay.truth[:, :2], np.zeros(len(replay.truth))]))
    estimates, step_ms, infos = [], [], []
    for k in progress(range(len(replay.observations)), len(replay.observations), f"localize {config.method}", config.progress):
        t0 = time.perf_counter()
        res = method.start(replay.observations[0], prior) if k == 0 else method.step(replay.observations[k], replay.increments[k])
        step_ms.append(1000 * (time.perf_counter() - t0))
        estimates.append(res.estimate)
        infos.append(res.info)
        if rec is not None:
            e_m, e_d = errors_of(res.estimate[None], replay.truth[k][None])
            heat = None
            if res.heatmap is not None:
                g = rnrmap.frame.grid
                full = np.zeros((g.size_v, g.size_u), np.float32)
                img = res.heatmap.image()
                full[res.heatmap.v0:res.heatmap.v0 + img.shape[0], res.heatmap.u0:res.heatmap.u0 + img.shape[1]] = img
                heat = full
            rerun_views.log_localization_step(rec, replay.stamps_ns[k], k, res.estimate, replay.truth[k], float(e_m[0]),
                                               float(e_d[0]), res.particles, res.weights, heat)
    est = np.array(estimates)
    err_m, err_deg = errors_of(est, replay.truth)
    dead = dead_reckoning(replay)
    dead_m, dead_deg = errors_of(dead, replay.truth)
    tracking = step_ms[1:] or step_ms
    metrics: dict[str, Any] = {
        "method": config.method, "session": str(config.session), "map": str(config.map), "frames": len(est),
        "e_dist_m": round(float(err_m.mean()), 4), "e_ori_deg": round(float(err_deg.mean()), 3),
        "rr": round(float((err_m < SUCCESS_M).mean()), 4),
        "step_ms_median": round(float(np.median(tracking)), 2), "step_ms_p95": round(float(np.percentile(tracking, 95)), 2),
        "odometry": replay.odometry, "every": config.every, "seed": config.seed, "angles": config.angles or None,
        "start": "given" if config.start is not None else ("global" if global_start else "ground truth"),
        "recovery": config.recovery if config.method.endswith("-pf") else None,
        "depth_weight": config.depth_weight if config.method.endswith("-pf") else None,
        "query_frames": config.query_frames if config.method.endswith("-pf") else None,
        "query_precision": query_precision_of(method),
        "encoder": described["encoder"], "variant": described["variant"],
        "checkpoints": [checkpoint_identity(d) for d in used_checkpoints(config, described)], "machine": machine(),
        "odometry_baseline": {"e_dist_m": round(float(dead_m.mean()), 4), "e_ori_deg": round(float(dead_deg.mean()), 3),
                              "rr": round(float((dead_m < SUCCESS_M).mean()), 4)},
    }
    if rnrmap.info.get("refinement") and config.method in ENCODER_OF:
        metrics["warnings"] = [f"{config.map} was refined (build-map --refine); the localizers were trained on "
                               "maps as the encoder builds them: localize against one built without --refine"]
    if replay.kidnap is not None:
        at = replay.kidnap["at_frame"]
        metrics["kidnap"] = {**replay.kidnap, "frames_to_recover": frames_to_recover(err_m, at)}
    _write_outputs(out, replay, est, dead, err_m, err_deg, step_ms, infos)
    if rec is not None:
        rerun_bridge.close(rec)
        rrd.with_name(rrd.name + ".partial").replace(rrd)
    tmp = out / "metrics.json.partial"
    tmp.write_text(json.dumps(metrics, indent=2) + "\n")
    tmp.replace(out / "metrics.json")  # last: a run without metrics.json did not finish
    return metrics


def dead_reckoning(replay: Replay) -> np.ndarray:
    """Odometry alone from the true first pose: the baseline every run is scored beside, in the same run."""
    poses = [replay.truth[0].astype(float)]
    for d in replay.increments[1:]:
        poses.append(compose(poses[-1], d))
    return np.array(poses)


def _write_outputs(out: Path, replay: Replay, est: np.ndarray, dead: np.ndarray, err_m: np.ndarray,
                   err_deg: np.ndarray, step_ms: list[float], infos: list[dict[str, Any]]) -> None:
    poses = []
    for x, y, yaw in est:
        T = np.eye(4)
        c, s = math.cos(yaw), math.sin(yaw)
        T[:2, :2] = [[c, -s], [s, c]]
        T[0, 3], T[1, 3] = x, y
        poses.append(T)
    write_tum_trajectory(out / "trajectory.tum", Trajectory(np.array(replay.stamps_ns, np.int64), np.array(poses)),
                         "planar estimate in the map's world: z = 0, rotation = heading about z (x along the optical axis)")
    with open(out / "errors.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame", "stamp_ns", "x", "y", "yaw_rad", "true_x", "true_y", "true_yaw_rad", "error_m", "error_deg",
                    "step_ms", "search", "injected", "rival_evidence", "odom_x", "odom_y", "odom_yaw_rad"])
        for k in range(len(est)):
            w.writerow([k, replay.stamps_ns[k], *(f"{v:.4f}" for v in est[k]), *(f"{v:.4f}" for v in replay.truth[k]),
                        f"{err_m[k]:.4f}", f"{err_deg[k]:.3f}", f"{step_ms[k]:.2f}", infos[k].get("search", ""),
                        infos[k].get("injected", ""), _fmt(infos[k].get("rival_evidence")),
                        *(f"{v:.4f}" for v in dead[k])])


def _fmt(v: float | None) -> str:
    return "" if v is None else f"{v:.2f}"
