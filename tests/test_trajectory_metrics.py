"""Trajectory metrics: hand-checkable cases, exact recovery on synthetic data, and evo as the reference.

evo is a test-only dependency (the `dev` extra). Its numbers for the two shared trajectory pairs, with
max_diff 0.01 s, SE(3) Umeyama alignment, APE translation_part (evo 1.38.1), for when it is missing:
  freiburg1_xyz gt vs rgbdslam: 785 pairs; rmse 0.013470 mean 0.012024 median 0.011183 std 0.006071
                                min 0.000955 max 0.034760
  fr2_desk gt vs ORB:           2174 pairs; rmse 0.008119 mean 0.007492 median 0.007415 std 0.003129
                                min 0.000350 max 0.024300
"""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from analyses import trajectory_metrics as tm
from recorders import geometry
from recorders.messages import PoseSample
from recorders.session.info import SessionInfo
from recorders.session.writer import SessionWriter
from recorders.sources.text_formats import parse_stamp_ns, read_tum_trajectory
from recorders.trajectory import Trajectory
from tests.conftest import shared

MS = 1_000_000
STATS = ("rmse", "mean", "median", "std", "min", "max")


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q


def traj(positions: np.ndarray, stamps_ms: np.ndarray | None = None, rotations: np.ndarray | None = None) -> Trajectory:
    positions = np.asarray(positions, dtype=np.float64)
    n = len(positions)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, 3] = positions
    if rotations is not None:
        poses[:, :3, :3] = rotations
    stamps = np.arange(n) * 100 if stamps_ms is None else np.asarray(stamps_ms)
    return Trajectory(np.asarray(stamps, dtype=np.int64) * MS, poses)


def transformed(t: Trajectory, R: np.ndarray, shift: np.ndarray, scale: float = 1.0) -> Trajectory:
    poses = t.poses.copy()
    poses[:, :3, :3] = R @ t.poses[:, :3, :3]
    poses[:, :3, 3] = scale * t.poses[:, :3, 3] @ R.T + shift
    return Trajectory(t.stamps_ns.copy(), poses)


def wiggly(n: int = 60, seed: int = 0) -> Trajectory:
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 2 * np.pi, n)
    pos = np.stack([np.cos(s) * 2, np.sin(2 * s), 0.3 * s], axis=1) + rng.normal(scale=0.01, size=(n, 3))
    return traj(pos, rotations=np.stack([random_rotation(rng) for _ in range(n)]))


# --- Umeyama ------------------------------------------------------------------------------------

@pytest.mark.parametrize("with_scale", [False, True])
def test_umeyama_recovers_a_known_transform_exactly(with_scale):
    rng = np.random.default_rng(1)
    for _ in range(5):
        src = rng.normal(size=(40, 3))
        R, t, s = random_rotation(rng), rng.normal(size=3) * 5, (rng.uniform(0.2, 5) if with_scale else 1.0)
        dst = s * src @ R.T + t
        R_hat, t_hat, s_hat = tm.umeyama(src, dst, with_scale=with_scale)
        np.testing.assert_allclose(R_hat, R, atol=1e-10)
        np.testing.assert_allclose(t_hat, t, atol=1e-9)
        assert s_hat == pytest.approx(s, abs=1e-10)
        assert np.linalg.det(R_hat) == pytest.approx(1.0)


def test_umeyama_returns_a_rotation_not_a_reflection_and_refuses_collinear_points():
    src = np.random.default_rng(2).normal(size=(30, 3))
    R, _, _ = tm.umeyama(src, src * np.array([1, 1, -1]))  # the best orthogonal map is a mirror
    assert np.linalg.det(R) == pytest.approx(1.0)
    line = np.outer(np.arange(10.0), [1, 0, 0])  # evo's test: fewer than 2 singular values above eps
    with pytest.raises(tm.DegenerateAlignmentError):
        tm.umeyama(line, line + 1)


# --- ATE ----------------------------------------------------------------------------------------

def test_ate_of_a_rigidly_moved_copy_is_zero_after_se3_alignment_only():
    ref = wiggly()
    rng = np.random.default_rng(3)
    est = transformed(ref, random_rotation(rng), np.array([3.0, -1.0, 0.5]))
    assert tm.ate(ref, est, align="se3").rmse < 1e-10
    assert tm.ate(ref, est, align="sim3").rmse < 1e-10
    assert tm.ate(ref, est, align="none").rmse > 1.0
    scaled = transformed(ref, random_rotation(rng), np.array([1.0, 2.0, 3.0]), scale=0.37)
    assert tm.ate(ref, scaled, align="sim3").rmse < 1e-10
    assert tm.ate(ref, scaled, align="se3").rmse > 0.1


def test_ate_hand_case_one_pose_off_by_10_cm():
    n = 10
    ref = traj(np.stack([np.arange(n, dtype=float), np.zeros(n), np.zeros(n)], axis=1))
    pos = ref.positions.copy()
    pos[4, 0] += 0.1
    stats = tm.ate(ref, traj(pos), align="none")
    assert stats.n == n
    assert stats.rmse == pytest.approx(0.1 / np.sqrt(n))  # sqrt(0.1^2 / 10) = 0.0316 m
    assert stats.mean == pytest.approx(0.01)
    assert (stats.max, stats.min, stats.median) == pytest.approx((0.1, 0.0, 0.0))
    assert stats.std == pytest.approx(np.sqrt(0.01 / n - 0.01**2))
    assert set(stats.to_dict()) == set(STATS) | {"n"}


def test_ground_plane_ignores_height_and_aligns_by_yaw():
    rng = np.random.default_rng(4)
    s = np.linspace(0, 6, 80)
    ref = traj(np.stack([s, np.sin(s), np.zeros_like(s)], axis=1))
    yaw = 0.7
    Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    est = transformed(ref, Rz, np.array([1.0, 2.0, 0.0]))
    est.poses[:, 2, 3] += rng.normal(scale=0.05, size=len(s))  # a bouncing camera
    assert tm.ate(ref, est, ground_plane=True).rmse < 1e-10
    assert tm.ate(ref, est).rmse > 0.02
    pair = tm.align_pair(ref, est, ground_plane=True)
    assert np.allclose(pair.est_poses[:, 2, 3], 0) and np.allclose(pair.rotation, Rz.T)


# --- RPE ----------------------------------------------------------------------------------------

def test_rpe_hand_cases():
    ref = traj([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    pos = ref.positions.copy()
    pos[2, 0] += 0.1
    stats = tm.rpe(ref, traj(pos))  # pairs (0,1) (1,2) (2,3): errors 0, 0.1, 0.1
    assert stats.n == 3
    assert stats.rmse == pytest.approx(np.sqrt(0.02 / 3))
    assert stats.max == pytest.approx(0.1) and stats.min == pytest.approx(0.0)
    assert tm.rpe(ref, traj(pos), delta=2).rmse == pytest.approx(np.sqrt(0.01 / 2))  # (0,2) 0.1, (1,3) 0
    only = tm.rpe(ref, traj(pos), delta=2, all_pairs=False)  # evo's default: (0,2) alone
    assert only.n == 1 and only.rmse == pytest.approx(0.1)
    # est turned 90 degrees about z at pose 1: it sees the step to pose 2 as (0,-1,0), not (1,0,0)
    rot = np.tile(np.eye(3), (4, 1, 1))
    rot[1] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    errors = tm.rpe_errors(tm.align_pair(ref, traj(ref.positions, rotations=rot), align="none"))
    np.testing.assert_allclose(errors, [0, np.sqrt(2), 0], atol=1e-12)


def test_rpe_pairs_in_metres():
    poses = traj(np.outer(np.arange(5) * 0.5, [1, 0, 0])).poses
    assert tm.rpe_pairs(poses, 1.0, "m").tolist() == [[0, 2], [1, 3], [2, 4]]  # i=3 has only 0.5 m ahead
    assert tm.rpe_pairs(poses, 1.0, "m", all_pairs=False).tolist() == [[0, 2], [2, 4]]
    with pytest.raises(ValueError):
        tm.rpe_pairs(poses, 1.5, "frames")


# --- association --------------------------------------------------------------------------------

TICK_NS = 1_953_125  # 1/512 s: stamps and differences in ticks are exact in float seconds


def ticks(values: list[int]) -> Trajectory:
    return Trajectory(np.asarray(values, dtype=np.int64) * TICK_NS, np.tile(np.eye(4), (len(values), 1, 1)))


def test_association_hand_case():
    ref, est = ticks([0, 10, 20, 30, 40, 60]), ticks([5, 11, 12, 50, 71])
    tol = 10 / 512
    ref_idx, est_idx = tm.associate_poses(ref, est, max_diff_s=tol)
    # 5 ties between 0 and 10 -> the earlier; 11 and 12 both take 10 (evo does not make matches
    # unique); 50 ties 40/60 at exactly max_diff -> 40; 71 is 11 ticks from 60 -> none
    assert est_idx.tolist() == [0, 1, 2, 3]
    assert ref_idx.tolist() == [0, 1, 1, 4]
    r, e = tm.associate_poses(ref, est, max_diff_s=tol, offset_s=-1 / 512)  # est 71 -> 70: 10 ticks off
    assert e.tolist() == [0, 1, 2, 3, 4] and r.tolist() == [0, 1, 1, 4, 5]
    # the shorter trajectory drives: here the reference
    r, e = tm.associate_poses(ticks([10, 30]), ref, max_diff_s=5 / 512)
    assert r.tolist() == [0, 1] and e.tolist() == [1, 3]
    with pytest.raises(tm.NoAssociationError):
        tm.align_pair(ref, ticks([500, 600, 700]))


def _evo_matching_loop(s1: list[float], s2: list[float], max_diff: float) -> tuple[list[int], list[int]]:
    """evo.core.sync.matching_time_indices, sorted branch, transcribed literally."""
    out1, out2 = [], []
    for i1, t in enumerate(s1):
        if t < s2[0] - max_diff or t > s2[-1] + max_diff:
            continue
        i2 = int(np.searchsorted(s2, t, side="right"))
        i2 = min(i2, len(s2) - 1)
        ub = s2[i2] - t
        lb = t - s2[i2 - 1] if i2 > 0 else float("inf")
        if ub <= max_diff and ub < lb:
            best = i2
        elif lb <= max_diff and lb <= ub:
            best = i2 - 1
        else:
            continue
        out1.append(i1)
        out2.append(best)
    return out1, out2


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 300), min_size=1, max_size=40), st.lists(st.integers(0, 300), min_size=1, max_size=40),
       st.integers(0, 30))
def test_association_equals_evos_loop(a, b, max_diff):
    ref_ms, est_ms = sorted(a), sorted(b)  # repeated stamps allowed, as evo allows them
    ref, est = traj(np.zeros((len(ref_ms), 3)), ref_ms), traj(np.zeros((len(est_ms), 3)), est_ms)
    ref_s, est_s, tol = [t / 1000 for t in ref_ms], [t / 1000 for t in est_ms], max_diff * 1e-3
    ref_idx, est_idx = tm.associate_poses(ref, est, max_diff_s=tol)
    if len(est_ms) > len(ref_ms):
        want_ref, want_est = _evo_matching_loop(ref_s, est_s, tol)
    else:
        want_est, want_ref = _evo_matching_loop(est_s, ref_s, tol)
    assert ref_idx.tolist() == want_ref and est_idx.tolist() == want_est


# --- evo as the reference -------------------------------------------------------------------------

PAIRS = [("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt", 785),
         ("fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt", 2174)]


def tum_for_comparison(path: Path) -> Trajectory:
    """Our reader, except that fr2_desk's ground truth repeats one stamp (1311868229.5760, lines
    10862-10863), which read_tum_trajectory refuses and evo keeps: parse it the same way, keeping both."""
    try:
        return read_tum_trajectory(path)
    except Exception:  # noqa: BLE001 - only the repeated stamp is expected here; checked below
        rows = [ln.split() for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
        stamps = np.array([parse_stamp_ns(r[0]) for r in rows], dtype=np.int64)
        assert np.all(np.diff(stamps) >= 0)
        values = np.array([[float(v) for v in r[1:]] for r in rows])
        return Trajectory(stamps, geometry.pose_matrix(values[:, :3], values[:, 3:]))


@pytest.mark.parametrize("gt_name,est_name,n_pairs", PAIRS)
def test_metrics_agree_with_evo(gt_name, est_name, n_pairs):
    if os.environ.get("CI") == "true":  # the dev extra installs it there: the cross-check must run
        import evo  # noqa: F401
    pytest.importorskip("evo", reason="evo is the reference implementation: pip install -e '.[dev]'")
    from evo.core import metrics, sync
    from evo.core.trajectory import Plane
    from evo.tools import file_interface

    gt_path, est_path = shared(f"trajectories/{gt_name}"), shared(f"trajectories/{est_name}")
    evo_ref, evo_est = sync.associate_trajectories(file_interface.read_tum_trajectory_file(str(gt_path)),
                                                   file_interface.read_tum_trajectory_file(str(est_path)),
                                                   max_diff=0.01)
    ref, est = tum_for_comparison(gt_path), tum_for_comparison(est_path)
    ref_idx, est_idx = tm.associate_poses(ref, est, max_diff_s=0.01)
    assert len(ref_idx) == evo_ref.num_poses == n_pairs
    # the same poses, bit for bit (fr2_desk has two exact ties that only float rounding decides)
    assert np.array_equal(tm.stamps_s(ref.stamps_ns[ref_idx]), evo_ref.timestamps)
    assert np.array_equal(tm.stamps_s(est.stamps_ns[est_idx]), evo_est.timestamps)

    def compare(ours: tm.ErrorStats, metric, n: int) -> None:
        theirs = metric.get_all_statistics()
        assert ours.n == len(metric.error) == n
        for k in STATS:
            assert ours.to_dict()[k] == pytest.approx(theirs[k], abs=1e-4), k

    for align, correct_scale in (("se3", False), ("sim3", True)):
        aligned = copy.deepcopy(evo_est)
        aligned.align(evo_ref, correct_scale=correct_scale)
        ape = metrics.APE(metrics.PoseRelation.translation_part)
        ape.process_data((evo_ref, aligned))
        compare(tm.ate(ref, est, align=align), ape, n_pairs)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((evo_ref, evo_est))
    compare(tm.ate(ref, est, align="none"), ape, n_pairs)

    for delta, unit, evo_unit in ((1, "frames", metrics.Unit.frames), (10, "frames", metrics.Unit.frames),
                                  (0.2, "m", metrics.Unit.meters)):
        for all_pairs in (True, False):
            rpe = metrics.RPE(metrics.PoseRelation.translation_part, delta=delta, delta_unit=evo_unit,
                              all_pairs=all_pairs)
            rpe.process_data((evo_ref, evo_est))
            compare(tm.rpe(ref, est, delta=delta, delta_unit=unit, all_pairs=all_pairs), rpe, len(rpe.error))

    if gt_name.startswith("freiburg1"):
        # Projected first, then aligned (ours in 2-D, evo in 3-D on z = 0: the same unless evo's fit
        # is a mirror, as it is on fr2_desk, whose ORB estimate is not in a z-up frame).
        p_ref, p_est = copy.deepcopy(evo_ref), copy.deepcopy(evo_est)
        p_ref.project(Plane.XY)
        p_est.project(Plane.XY)
        rpe = metrics.RPE(metrics.PoseRelation.translation_part, delta=1, all_pairs=True)
        rpe.process_data((p_ref, p_est))
        compare(tm.rpe(ref, est, ground_plane=True), rpe, n_pairs - 1)
        p_est.align(p_ref)
        ape = metrics.APE(metrics.PoseRelation.translation_part)
        ape.process_data((p_ref, p_est))
        compare(tm.ate(ref, est, ground_plane=True), ape, n_pairs)


# --- the command ----------------------------------------------------------------------------------

def test_cli_tum_vs_tum_json(cli, tmp_path):
    gt, est = shared("trajectories/freiburg1_xyz-groundtruth.txt"), shared("trajectories/freiburg1_xyz-rgbdslam.txt")
    code, out, err = cli("eval-traj", "--ref", gt, "--est", est, "--json", "--metrics", tmp_path / "m.json")
    assert code == 0, err
    d = json.loads(out)
    assert d["associated"] == 785 and d["ate"]["n"] == 785 and d["rpe"]["n"] == 784
    assert d["ate"]["rmse"] == pytest.approx(0.013470, abs=1e-5)  # evo's number, see the module docstring
    assert d["ref_source"] is None and d["align"] == "se3"
    assert d["ate_rmse_percent_of_path"] == pytest.approx(100 * d["ate"]["rmse"] / d["path_length_m"])
    assert json.loads((tmp_path / "m.json").read_text()) == d
    code, out, _ = cli("eval-traj", "--ref", gt, "--est", est)
    assert code == 0 and "ATE" in out and "RPE 1 frame" in out and "785 associated" in out


def write_pose_session(path: Path, sources: dict[str, Trajectory]) -> Path:
    with SessionWriter(path, SessionInfo(source_kind="synthetic")) as w:
        for name, t in sources.items():
            for stamp, pose in zip(t.stamps_ns.tolist(), t.poses):
                w.write(PoseSample(stamp, name, pose))
    return path


def test_cli_session_vs_session_and_plot(cli, tmp_path):
    rng = np.random.default_rng(5)
    gt = wiggly(50)
    gt = Trajectory(gt.stamps_ns + 10**12, gt.poses)
    orb = transformed(gt, random_rotation(rng), np.array([0.5, 0.2, -0.1]))
    orb.poses[:, :3, 3] += rng.normal(scale=0.01, size=(len(gt), 3))
    orb = Trajectory(orb.stamps_ns + 3 * MS, orb.poses)  # within the 10 ms tolerance
    session = write_pose_session(tmp_path / "s.mcap", {"ground_truth": gt, "orb": orb})
    plot = tmp_path / "plots" / "top.png"
    code, out, err = cli("eval-traj", "--ref", session, "--est", session, "--json", "--plot", plot)
    assert code == 0, err
    d = json.loads(out)
    assert d["ref_source"] == "ground_truth" and d["est_source"] == "orb" and d["associated"] == 50
    expected = tm.ate(gt, orb)
    assert d["ate"]["rmse"] == pytest.approx(expected.rmse) and 0.005 < expected.rmse < 0.03
    import cv2

    img = cv2.imread(str(plot))
    assert img is not None and img.shape == (800, 800, 3)
    assert (img == 255).all(axis=2).mean() > 0.8  # a white canvas
    est_blue = (img[..., 0] > 150) & (img[..., 2] < 80)
    assert est_blue.sum() > 200  # the estimate is drawn


def test_cli_bad_inputs_are_one_line_errors(cli, tmp_path):
    good = tmp_path / "good.txt"
    good.write_text("".join(f"{100 + 0.1 * i:.4f} {i} 0 0 0 0 0 1\n" for i in range(5)))
    malformed = tmp_path / "bad.txt"
    malformed.write_text("100.0 0 0 0 0 0 0 1\n100.1 0 0 0 0 0 1\n")
    late = tmp_path / "late.txt"
    late.write_text("".join(f"{900 + 0.1 * i:.4f} {i} 0 0 0 0 0 1\n" for i in range(5)))
    only_gt = write_pose_session(tmp_path / "gt_only.mcap", {"ground_truth": traj(np.zeros((3, 3)))})
    cases = [
        ((good, tmp_path / "missing.txt"), "missing.txt: no such est trajectory"),
        ((good, malformed), "bad.txt: line 2: expected 8 values"),
        ((good, late), "late.txt: no pose within 0.01 s of a reference pose"),
        ((good, only_gt), "has no estimated pose source (has: ground_truth)"),
    ]
    for (ref, est), message in cases:
        code, out, err = cli("eval-traj", "--ref", ref, "--est", est)
        assert code == 2, (message, err)
        assert err.count("\n") == 1 and err.startswith("rnrnav: error: ") and message in err, err
        assert out == ""
    code, _, err = cli("eval-traj", "--ref", good, "--est", good, "--rpe-delta", "1.5")
    assert code == 2 and "positive integer" in err
