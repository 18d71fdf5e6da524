"""`rnrnav localize`, `localize-table` and `train localizer` end to end on a short simulated Jackal session."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from recorders.sim.source import SimConfig, record_simulation
from tests.conftest import shared
from workbench.localization.methods import METHODS
from workbench.rnrmap.mapfile import RNRMap

METRIC_KEYS = {"method", "session", "map", "frames", "e_dist_m", "e_ori_deg", "rr", "step_ms_median", "step_ms_p95"}


@pytest.fixture(scope="module")
def jackal(tmp_path_factory) -> dict[str, Path]:
    """A 6 s random drive through a training apartment (with /odom, mount and ground truth), mapped by both encoders."""
    from rnrnav.cli import main

    root = tmp_path_factory.mktemp("loc")
    session = root / "drive.mcap"
    record_simulation(SimConfig("apartment:2", "random", 6.0, 0, 160, 120), session)
    maps = {}
    for variant, ckpt in (("rnrmap++", "rnrmappp"), ("rnrmap", "rnrmap")):
        maps[variant] = root / f"{ckpt}.rnrmap"
        assert main(["build-map", str(session), "--out", str(maps[variant]), "--every", "5", "--json",
                     "--model", f"workbench/checkpoints/{ckpt}"]) == 0
    return {"session": session, "root": root, **maps}


def test_localize_runs_every_method_and_writes_its_results(jackal, cli, tmp_path):
    for method in METHODS:
        mp = jackal["rnrmap"] if method in ("rnrmap", "rnrmap-pf") else jackal["rnrmap++"]
        run = tmp_path / method
        code, out, err = cli("localize", jackal["session"], "--map", mp, "--method", method, "--out", run,
                             "--every", "6", "--max-frames", "5", "--json")
        assert code == 0, err
        m = json.loads(out)
        assert METRIC_KEYS <= set(m) and m["method"] == method and m["frames"] == 5 and m["odometry"] == "/odom"
        assert m["query_precision"] in ((None,) if method in ("odometry", "locnerf", "optim") else ("float32", "bfloat16"))
        assert json.loads((run / "metrics.json").read_text()) == m
        assert 0.0 <= m["rr"] <= 1.0 and m["e_dist_m"] >= 0
        if method == "odometry":  # every run carries dead reckoning from the start: the odometry method is exactly that
            assert m["odometry_baseline"] == {k: m[k] for k in ("e_dist_m", "e_ori_deg", "rr")}
        rows = (run / "errors.csv").read_text().splitlines()
        assert len(rows) == 6 and rows[0].startswith("frame,stamp_ns,x,y,yaw_rad")
        assert (run / "localize.rrd").stat().st_size > 0
        # eval-traj reads it (unaligned: five argmax poses can lie on one line, which no alignment can use)
        code, out, err = cli("eval-traj", "--ref", jackal["session"], "--est", run / "trajectory.tum", "--align", "none",
                             "--json")
        assert code == 0, err
    # a second run into the same directory is refused rather than mixed with the first
    code, _, err = cli("localize", jackal["session"], "--map", jackal["rnrmap++"], "--method", "odometry",
                       "--out", tmp_path / "odometry")
    assert code == 2 and "--force" in err


def test_bfloat16_queries_find_the_float32_heatmap_s_best_placements_on_real_frames(jackal):
    """The query's networks (the encoder on the frame, F_q) in bfloat16, the default where the CPU has it, move
    the shipped localizer's logits by hundredths, not its best cell and heading, and leave the caller's networks
    in float32."""
    import torch

    from workbench.localization.checkpoint import load_localizer, shipped_localizer
    from workbench.localization.localizer import CorrelationLocalizer
    from workbench.localization.replay import LocalizeConfig, load_resources, read_replay

    cfg = LocalizeConfig(jackal["session"], jackal["rnrmap++"], jackal["root"] / "unused")
    rnrmap, gravity, encoder, _ = load_resources(cfg)
    replay = read_replay(cfg, gravity)
    net, _ = load_localizer(shipped_localizer("rnrmap++"))
    exact, fast = (CorrelationLocalizer(encoder, net, rnrmap, query_precision=p) for p in ("float32", "bfloat16"))
    assert fast.net.f_q.out.weight.dtype == torch.bfloat16 and net.f_q.out.weight.dtype == torch.float32
    assert fast.query_encoder.net[0].weight.dtype == torch.bfloat16
    assert encoder.encoder.net[0].weight.dtype == torch.float32 and exact.query_encoder.net[0].weight.dtype == torch.float32
    for obs in replay.observations[::40]:
        query, query_fast = (loc.encode(obs.rgb, obs.depth, obs.K, obs.T) for loc in (exact, fast))
        assert query_fast[0].dtype == torch.float32 and not torch.equal(query_fast[0], query[0])  # its own encoder
        H, H_fast = exact.global_heatmap(query).logits, fast.global_heatmap(query_fast).logits
        assert H_fast.dtype == torch.float32
        spread = H.max() - H.median()  # a wrong network errs by about this
        assert spread > 10
        assert (H_fast - H).abs().max() < 0.005 * spread
        # its best placement is float32's, or one float32 scores as well within the same hundredths (a near-tie)
        assert H.flatten()[int(H_fast.argmax())] >= H.max() - 0.005 * spread


def test_the_shipped_filter_finds_the_robot_from_a_global_start_and_tracks_it(jackal, cli, tmp_path):
    """A drive the localizer never saw (its apartment, not this route): no start pose given, RNR-Nav with the
    shipped checkpoints finds the robot on the whole map and stays within 0.5 m; the argmax alone does worse."""
    results = {}
    for method in ("rnrmap++", "rnrmap++-pf"):
        code, out, err = cli("localize", jackal["session"], "--map", jackal["rnrmap++"], "--method", method,
                             "--out", tmp_path / method, "--every", "3", "--no-rrd", "--json")
        assert code == 0, err
        results[method] = json.loads(out)
    pf = results["rnrmap++-pf"]
    assert pf["start"] == "global" and pf["rr"] >= 0.9 and pf["e_dist_m"] < 0.4, pf
    assert pf["e_dist_m"] <= results["rnrmap++"]["e_dist_m"]
    assert pf["recovery"] == "inject" and results["rnrmap++"]["recovery"] is None
    # the other recovery finds and tracks it as well
    code, out, err = cli("localize", jackal["session"], "--map", jackal["rnrmap++"], "--recovery", "rival",
                         "--out", tmp_path / "rival", "--every", "3", "--no-rrd", "--json")
    assert code == 0, err
    rival = json.loads(out)
    assert rival["recovery"] == "rival" and rival["rr"] >= 0.9 and rival["e_dist_m"] < 0.4, rival


def test_the_filters_depth_term_is_recorded_and_a_negative_weight_refused(jackal, cli, tmp_path):
    code, out, err = cli("localize", jackal["session"], "--map", jackal["rnrmap++"], "--depth-weight", "20",
                         "--out", tmp_path / "d", "--every", "3", "--max-frames", "6", "--start-from-truth", "--no-rrd",
                         "--json")
    assert code == 0, err
    m = json.loads(out)
    assert m["depth_weight"] == 20.0 and m["frames"] == 6 and m["e_dist_m"] < 0.3, m
    code, _, err = cli("localize", jackal["session"], "--map", jackal["rnrmap++"], "--depth-weight", "-1",
                       "--out", tmp_path / "neg")
    assert code == 2 and "--depth-weight" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "neg").exists()


def test_localize_table_writes_the_table_ii_analog(jackal, cli, tmp_path):
    code, out, err = cli("localize-table", jackal["session"], "--out", tmp_path / "t", "--every", "10",
                         "--max-frames", "3", "--render-every", "2", "--methods", "odometry", "rnrmap++", "rnrmap-pf",
                         "--tracking", "--json")
    assert code == 0, err
    md = (tmp_path / "t" / "localize_table.md").read_text()
    for name in ("Odometry alone", "RNR-Map++", "RNR-Map w/ PF", "0.156 / 5.8 / 95.7", "RNR-Map w/ PF, from the true start"):
        assert name in md
    runs = {r["name"]: r for r in json.loads((tmp_path / "t" / "localize_table.json").read_text())["runs"]}
    assert set(runs) == {"odometry", "rnrmap++", "rnrmap-pf", "rnrmap-pf-from-truth"}
    assert runs["rnrmap-pf"]["start"] == "global" and runs["rnrmap-pf-from-truth"]["start"] == "ground truth"
    # the report keeps the tracked filter apart from the globally started one, beside odometry alone
    code, out, err = cli("report", tmp_path / "t", "--out", tmp_path / "rep", "--json")
    assert code == 0, err
    t2 = {r["Method"] for r in json.loads(Path(json.loads(out)["json"]).read_text())["tables"]["table_ii"]}
    assert {"RNR-Map w/ PF", "RNR-Map w/ PF, from the true start", "Odometry alone (baseline)"} <= t2


def _one_line_error(cli, *args) -> str:
    code, out, err = cli(*args)
    assert code == 2, (out, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    return err


def test_localize_refuses_bad_input_in_one_line(jackal, cli, tmp_path):
    s, mpp, mp = jackal["session"], jackal["rnrmap++"], jackal["rnrmap"]
    err = _one_line_error(cli, "localize", s, "--map", mp, "--method", "rnrmap++-pf", "--out", tmp_path / "a")
    assert "'rnrmap' encoder" in err and str(mp) in err
    err = _one_line_error(cli, "localize", s, "--map", mpp, "--method", "rnrmap++-pf", "--out", tmp_path / "b",
                          "--localizer", "workbench/checkpoints/localizer/rnrmap")
    assert "another encoder" in err
    err = _one_line_error(cli, "localize", s, "--map", mpp, "--encoder", "workbench/checkpoints/rnrmap",
                          "--method", "odometry", "--out", tmp_path / "c")
    assert "another encoder" in err
    m = RNRMap.load(mpp)
    del m.info["gravity"]
    m.save(tmp_path / "old.rnrmap")
    err = _one_line_error(cli, "localize", s, "--map", tmp_path / "old.rnrmap", "--out", tmp_path / "d")
    assert "gravity" in err
    (tmp_path / "junk.rnrmap").write_bytes(b"not a map")
    _one_line_error(cli, "localize", s, "--map", tmp_path / "junk.rnrmap", "--out", tmp_path / "e")
    err = _one_line_error(cli, "localize", s, "--map", mpp, "--out", tmp_path / "g", "--start", "0", "0", "0",
                          "--start-from-truth")
    assert "exclude each other" in err
    err = _one_line_error(cli, "localize", s, "--map", mpp, "--out", tmp_path / "f", "--kidnap-at", "100")
    assert "outside" in err
    assert not (tmp_path / "f" / "metrics.json").exists()


def test_localize_refuses_a_session_without_depth(jackal, cli, tmp_path):
    bag = shared("bags/jackal_odom.bag")
    code, _, err = cli("import", "bag", bag, "--odometry-only", "--out", tmp_path / "j.mcap")
    assert code == 0, err
    err = _one_line_error(cli, "localize", tmp_path / "j.mcap", "--map", jackal["rnrmap++"], "--out", tmp_path / "r")
    assert "no depth" in err


def test_train_localizer_resumes_and_refuses_evaluation_sessions(jackal, cli, tmp_path):
    out = tmp_path / "loc"
    args = ("train", "localizer", "--encoder", "workbench/checkpoints/rnrmappp", "--sessions", jackal["session"],
            "--out", out, "--batch", "1", "--angles", "8", "--json")
    code, o, err = cli(*args, "--steps", "2")
    assert code == 0, err
    code, o, err = cli(*args, "--steps", "3")
    assert code == 0, err
    assert json.loads(o)["resumed_from"] == 2
    lines = (out / "loss.csv").read_text().splitlines()
    assert [ln.split(",")[0] for ln in lines[1:]] == ["1", "2", "3"]
    code, o, err = cli(*args, "--steps", "3")  # a finished run asked again: its checkpoint keeps the logged figures
    assert code == 0, err
    assert json.loads(o)["resumed_from"] == 3 and math.isfinite(json.loads(o)["final"]["loss"])
    from workbench.localization.checkpoint import load_localizer

    net, manifest = load_localizer(out)
    assert manifest["encoder"]["variant"] == "rnrmap++" and net.config.angles == 8
    # fine-tuning on whole maps from that checkpoint; a localizer of another shape is refused
    base = ("train", "localizer", "--encoder", "workbench/checkpoints/rnrmappp", "--sessions", jackal["session"],
            "--batch", "1", "--angles", "8", "--steps", "1")
    code, _, err = cli(*base, "--out", tmp_path / "ft", "--init", out, "--crop", "999", "--json")
    assert code == 0, err
    err = _one_line_error(cli, *base, "--out", tmp_path / "ft2", "--init", "workbench/checkpoints/localizer/rnrmappp")
    assert "another shape" in err
    (out / "localizer.safetensors").write_bytes(b"x" + (out / "localizer.safetensors").read_bytes()[1:])
    err = _one_line_error(cli, "localize", jackal["session"], "--map", jackal["rnrmap++"], "--out", tmp_path / "x",
                          "--localizer", out)
    assert "sha256" in err
    lab = tmp_path / "lab.mcap"
    record_simulation(SimConfig("lab", "survey", 1.0, 0, 160, 120), lab)
    err = _one_line_error(cli, "train", "localizer", "--encoder", "workbench/checkpoints/rnrmappp", "--sessions", lab,
                          "--out", tmp_path / "l", "--steps", "1")
    assert "evaluation session" in err
    assert np.isfinite(json.loads(o)["final"]["loss"])


def test_train_localizer_on_a_survey_and_another_drive_of_the_same_world(jackal, cli, tmp_path):
    """KEYS+QUERIES: the key map from a survey, the queries from another drive (the robot's case); the
    queries are the other drive's frames; a pair across worlds, or with an evaluation session in either
    half, is refused."""
    import torch

    from workbench.localization.training import prepare_scene
    from workbench.rnrmap.checkpoint import load_checkpoint

    survey = tmp_path / "survey.mcap"
    record_simulation(SimConfig("apartment:2", "survey", 6.0, 0, 160, 120), survey)
    pair = f"{survey}+{jackal['session']}"
    encoder, _ = load_checkpoint(Path("workbench/checkpoints/rnrmappp"))
    scene = prepare_scene(encoder, Path(pair), 3, 1000, np.random.default_rng(0))
    alone = prepare_scene(encoder, survey, 3, 1000, np.random.default_rng(0))
    assert scene.name == "survey+drive" and torch.equal(scene.N, alone.N)  # the survey's own key map
    # the queries are the drive's frames, and most of them are places the survey's frames were not
    from workbench.rnrmap.dataset import load_scene

    drive = load_scene(jackal["session"], every=3)
    drive_cells = scene.frame.cell_coords(drive.T[:, :2, 3]).numpy()
    survey_cells = alone.truth_cells.numpy()
    for c in scene.truth_cells.numpy():
        assert np.abs(drive_cells - c).max(1).min() < 1e-4
    apart = [np.abs(survey_cells - c).max(1).min() > 0.5 for c in scene.truth_cells.numpy()]
    assert np.mean(apart) > 0.5
    # the same pair in a world turned about the vertical: the drive's places and headings, turned
    from workbench.localization.pose2d import planar_pose

    yaw = 0.6
    turned = prepare_scene(encoder, Path(pair), 3, 1000, np.random.default_rng(0), turn=yaw)
    assert turned.name == "survey+drive@34deg" and len(turned.truth_cells) > 10
    c, s = math.cos(yaw), math.sin(yaw)
    drive_xy = drive.T[:, :2, 3].double() @ torch.tensor([[c, s], [-s, c]], dtype=torch.float64)
    drive_turned = turned.frame.cell_coords(drive_xy).numpy()
    drive_yaw = np.array([planar_pose(T.double().numpy())[2] for T in drive.T]) + yaw
    for cell, heading in zip(turned.truth_cells.numpy(), turned.truth_yaw.numpy()):
        k = int(np.abs(drive_turned - cell).max(1).argmin())
        assert np.abs(drive_turned[k] - cell).max() < 1e-3
        assert abs(math.remainder(float(heading) - drive_yaw[k], 2 * math.pi)) < 1e-3
    assert abs(float(turned.N.sum() / scene.N.sum()) - 1) < 0.05  # the survey's evidence, binned at another angle
    code, o, err = cli("train", "localizer", "--encoder", "workbench/checkpoints/rnrmappp", "--sessions", pair,
                       jackal["session"], "--out", tmp_path / "p", "--batch", "1", "--angles", "8", "--steps", "1",
                       "--rotations", "1", "--json")
    assert code == 0, err
    names = json.loads((tmp_path / "p" / "localizer.json").read_text())["meta"]["sessions"]
    assert len(names) == 4 and sum("deg" in n for n in names) == 2
    other = tmp_path / "other.mcap"
    record_simulation(SimConfig("apartment:3", "random", 1.0, 0, 160, 120), other)
    err = _one_line_error(cli, "train", "localizer", "--encoder", "workbench/checkpoints/rnrmappp", "--sessions",
                          f"{survey}+{other}", "--out", tmp_path / "q", "--steps", "1")
    assert "share a world frame" in err
    lab = tmp_path / "lab.mcap"
    record_simulation(SimConfig("lab", "random", 1.0, 0, 160, 120), lab)
    err = _one_line_error(cli, "train", "localizer", "--encoder", "workbench/checkpoints/rnrmappp", "--sessions",
                          f"{survey}+{lab}", "--out", tmp_path / "r", "--steps", "1")
    assert "evaluation session" in err


def test_a_map_from_recovered_poses_scores_replays_in_its_own_world(jackal, cli, tmp_path):
    """The map of recovered poses lives in their frame: the replay's ground truth is carried there by the fit
    build-map stored, so the true trajectory lies where the map has it (not where the simulator had it)."""
    from recorders.messages import PoseSample
    from recorders.session.reader import SessionReader
    from recorders.session.rewrite import copy_with_poses

    c, s = np.cos(0.7), np.sin(0.7)
    move = np.array([[c, -s, 0, 1.5], [s, c, 0, -2.0], [0, 0, 1, 0.0], [0, 0, 0, 1]])
    with SessionReader(jackal["session"]) as reader:
        truth = reader.trajectory("ground_truth")
    moved = tmp_path / "moved.mcap"
    copy_with_poses(jackal["session"], moved, [PoseSample(int(t), "orb", move @ T) for t, T in zip(truth.stamps_ns, truth.poses)])
    mp = tmp_path / "orb.rnrmap"
    assert cli("build-map", moved, "--pose-source", "orb", "--every", "5", "--out", mp)[0] == 0
    rows = {}
    for name, m in (("truth", jackal["rnrmap++"]), ("orb", mp)):
        code, _, err = cli("localize", moved, "--map", m, "--method", "odometry", "--pose-source", "ground_truth",
                           "--out", tmp_path / name, "--every", "10", "--no-rrd")
        assert code == 0, err
        rows[name] = np.loadtxt(tmp_path / name / "errors.csv", delimiter=",", skiprows=1, usecols=(5, 6))
    expect = rows["truth"] @ move[:2, :2].T + move[:2, 3]
    assert np.allclose(rows["orb"], expect, atol=0.03)
