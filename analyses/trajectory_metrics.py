"""Trajectory error metrics with evo's semantics: association, Umeyama alignment, ATE and RPE.

numpy only (and the Trajectory type). Every function reproduces what evo (github.com/MichaelGrupp/evo, 1.38) computes, so
numbers are comparable with the literature; tests/test_trajectory_metrics.py checks it against evo
itself. Where we depart from evo it is said at the function, and why.

Shapes: positions (N, 3), poses (N, 4, 4) camera-to-world; stamps int64 nanoseconds; errors in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from recorders.alignment import DegenerateAlignmentError, umeyama  # noqa: F401 - part of this API
from recorders.trajectory import Trajectory

ALIGNMENTS = ("se3", "sim3", "none")
DELTA_UNITS = ("frames", "m")
_EULER_EPS = np.finfo(float).eps * 4.0  # evo's transformations._EPS, for the gimbal-lock branch


class NoAssociationError(ValueError):
    """No pose of one trajectory has a partner in the other within the time tolerance."""


@dataclass(frozen=True)
class ErrorStats:
    """Summary of per-pose (ATE) or per-pair (RPE) errors in metres; `n` is how many errors.
    `std` is the population standard deviation (numpy's and evo's default)."""

    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float
    n: int

    @classmethod
    def of(cls, errors: np.ndarray) -> "ErrorStats":
        e = np.asarray(errors, dtype=np.float64)
        if e.size == 0:
            raise ValueError("no errors to summarise")
        return cls(rmse=float(np.sqrt(np.mean(e**2))), mean=float(np.mean(e)), median=float(np.median(e)),
                   std=float(np.std(e)), min=float(np.min(e)), max=float(np.max(e)), n=int(e.size))

    def to_dict(self) -> dict[str, Any]:
        return {"rmse": self.rmse, "mean": self.mean, "median": self.median, "std": self.std,
                "min": self.min, "max": self.max, "n": self.n}


# --- association --------------------------------------------------------------------------------

def _match_nearest(stamps_1: np.ndarray, stamps_2: np.ndarray, max_diff: float) -> tuple[np.ndarray, np.ndarray]:
    """evo.core.sync.matching_time_indices (its sorted branch), vectorised, on float seconds: every
    stamp of 1 takes the nearest stamp of 2 within max_diff (inclusive; a tie goes to the earlier stamp).
    A stamp of 2 can be taken more than once: evo does not make the matches unique."""
    if len(stamps_1) == 0 or len(stamps_2) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    upper = np.searchsorted(stamps_2, stamps_1, side="right").clip(max=len(stamps_2) - 1)
    diff_ub = stamps_2[upper] - stamps_1
    diff_lb = np.where(upper > 0, stamps_1 - stamps_2[np.maximum(upper - 1, 0)], np.inf)
    # The range check matters: past the last stamp the clamped diff_ub is negative and would pass.
    in_range = (stamps_1 >= stamps_2[0] - max_diff) & (stamps_1 <= stamps_2[-1] + max_diff)
    take_ub = (diff_ub <= max_diff) & (diff_ub < diff_lb)
    take_lb = ~take_ub & (diff_lb <= max_diff) & (diff_lb <= diff_ub)
    keep = in_range & (take_ub | take_lb)
    idx_2 = np.where(take_ub, upper, upper - 1)
    return np.flatnonzero(keep).astype(np.int64), idx_2[keep].astype(np.int64)


def stamps_s(stamps_ns: np.ndarray) -> np.ndarray:
    """int64 ns -> float64 s, correctly rounded (Python's int / int is; numpy's int64 -> float64 is not
    above 2**53 ns), so a stamp read from "1305031102.160407" is the very double evo parses from it."""
    return np.array([s / 1_000_000_000 for s in np.asarray(stamps_ns).tolist()], dtype=np.float64)


def associate_poses(ref: Trajectory, est: Trajectory, max_diff_s: float = 0.01,
                    offset_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Indices (ref_idx (M,), est_idx (M,)) of associated poses, exactly as
    evo.core.sync.associate_trajectories(ref, est, max_diff, offset_2) pairs them (nearest_time):
    each stamp of the trajectory with fewer poses (est when both are as long) takes the nearest stamp of
    the other within `max_diff_s`, inclusive, ties to the earlier stamp; `offset_s` is added to the est
    stamps. No pose of the shorter one is used twice, but a pose of the longer one can be (evo does not
    make matches unique). Ordered by time.

    The arithmetic is evo's too, float64 seconds: at ~1.3e9 s their spacing is 0.24 us, so an exact
    tie, or a difference of exactly `max_diff_s`, is decided by rounding, as it is in evo."""
    ref_s, est_s = stamps_s(ref.stamps_ns), stamps_s(est.stamps_ns)
    if len(est) > len(ref):  # evo's "second_longer": the short ref is matched into est + offset
        ref_idx, est_idx = _match_nearest(ref_s, est_s + offset_s, max_diff_s)
    else:  # est is matched into ref - offset
        est_idx, ref_idx = _match_nearest(est_s, ref_s - offset_s, max_diff_s)
    return ref_idx, est_idx


# --- alignment ----------------------------------------------------------------------------------

def project_to_ground_plane(poses: np.ndarray) -> np.ndarray:
    """(N, 4, 4) -> (N, 4, 4) with z = 0 and the rotation reduced to its yaw about z, as evo's
    `PosePath3D.project(Plane.XY)` does (yaw = the static-xyz Euler angle about z, 0 in gimbal lock)."""
    out = np.array(poses, dtype=np.float64, copy=True)
    r = out[:, :3, :3]
    cy = np.hypot(r[:, 0, 0], r[:, 1, 0])
    yaw = np.where(cy > _EULER_EPS, np.arctan2(r[:, 1, 0], r[:, 0, 0]), 0.0)
    c, s = np.cos(yaw), np.sin(yaw)
    out[:, :3, :3] = 0.0
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1], out[:, 2, 2] = c, -s, s, c, 1.0
    out[:, 2, 3] = 0.0
    return out


@dataclass(frozen=True)
class AlignedPair:
    """Associated poses, the estimate moved onto the reference: est_aligned = s * R @ est + t.

    ref_poses, est_poses: (M, 4, 4); rotation (3, 3); translation (3,); ref_idx, est_idx (M,) into the
    inputs. With `ground_plane` both lie in z = 0 and the rotation is about z."""

    ref_poses: np.ndarray
    est_poses: np.ndarray
    ref_idx: np.ndarray
    est_idx: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    align: str
    ground_plane: bool

    def __len__(self) -> int:
        return int(self.ref_poses.shape[0])

    def path_length_m(self) -> float:
        """Path length of the reference over the associated poses."""
        if len(self) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.ref_poses[:, :3, 3], axis=0), axis=1).sum())

    def alignment_dict(self) -> dict[str, Any]:
        return {"rotation": self.rotation.tolist(), "translation": self.translation.tolist(), "scale": self.scale}


def align_pair(ref: Trajectory, est: Trajectory, align: str = "se3", ground_plane: bool = False,
               max_diff_s: float = 0.01, offset_s: float = 0.0) -> AlignedPair:
    """Associate (see associate_poses), optionally project onto the ground plane, then align the
    estimate's positions to the reference's: 'se3' (rotation + translation), 'sim3' (and scale) or
    'none'. As evo's `PoseTrajectory3D.align`, the estimate's poses are moved as wholes: scaled
    translations, then the rigid transform.

    `ground_plane` projects *before* aligning (evo's --project_to_plane projects after), and then
    aligns in 2-D, so a planar robot gets a yaw-only alignment that cannot tilt or mirror the plane.
    Both trajectories must then be in z-up frames: an estimate in its first camera's frame (monocular
    SLAM) is not, and has to be evaluated without it."""
    if align not in ALIGNMENTS:
        raise ValueError(f"align must be one of {', '.join(ALIGNMENTS)}, got {align!r}")
    ref_idx, est_idx = associate_poses(ref, est, max_diff_s, offset_s)
    if len(ref_idx) == 0:
        raise NoAssociationError(f"no poses within {max_diff_s:g} s of each other "
                                 f"(offset {offset_s:g} s); the trajectories do not overlap in time")
    ref_poses = np.asarray(ref.poses, dtype=np.float64)[ref_idx]
    est_poses = np.asarray(est.poses, dtype=np.float64)[est_idx]
    if ground_plane:
        ref_poses, est_poses = project_to_ground_plane(ref_poses), project_to_ground_plane(est_poses)
    r, t, s = np.eye(3), np.zeros(3), 1.0
    if align != "none":
        dims = 2 if ground_plane else 3
        r_d, t_d, s = umeyama(est_poses[:, :dims, 3], ref_poses[:, :dims, 3], with_scale=align == "sim3")
        r[:dims, :dims], t[:dims] = r_d, t_d
        moved = est_poses.copy()
        moved[:, :3, 3] *= s
        moved[:, :3, :3] = r @ est_poses[:, :3, :3]
        moved[:, :3, 3] = moved[:, :3, 3] @ r.T + t
        est_poses = moved
    return AlignedPair(ref_poses, est_poses, ref_idx, est_idx, r, t, float(s), align, ground_plane)


# --- errors -------------------------------------------------------------------------------------

def ate_errors(pair: AlignedPair) -> np.ndarray:
    """(M,) translation error per associated pose: evo's APE with PoseRelation.translation_part."""
    return np.linalg.norm(pair.est_poses[:, :3, 3] - pair.ref_poses[:, :3, 3], axis=1)


def ate(ref: Trajectory, est: Trajectory, align: str = "se3", ground_plane: bool = False,
        max_diff_s: float = 0.01, offset_s: float = 0.0) -> ErrorStats:
    """Absolute trajectory error (translation) after associating and aligning est to ref."""
    return ErrorStats.of(ate_errors(align_pair(ref, est, align, ground_plane, max_diff_s, offset_s)))


def _accumulated_m(positions: np.ndarray) -> np.ndarray:
    """evo's geometry.accumulated_distances: (N,) travelled path length up to each pose."""
    return np.concatenate(([0.0], np.cumsum(np.linalg.norm(positions[:-1] - positions[1:], axis=1))))


def rpe_pairs(poses: np.ndarray, delta: float, delta_unit: str = "frames", all_pairs: bool = True,
              rel_delta_tol: float = 0.1) -> np.ndarray:
    """(K, 2) index pairs (i, j), as evo's filters.filter_pairs_by_index / filter_pairs_by_path.

    frames: all pairs (i, i + delta), or with all_pairs=False the consecutive pairs of every delta-th pose.
    m: with all_pairs, each i with the pose whose travelled distance from i is nearest delta (first on
    ties), kept when within delta * rel_delta_tol; without, a new pose each time the path since the last
    one reaches delta."""
    n = len(poses)
    if delta_unit == "frames":
        if delta < 1 or int(delta) != delta:
            raise ValueError(f"delta in frames must be a positive integer, got {delta}")
        d = int(delta)
        if all_pairs:
            i = np.arange(max(0, n - d))
            return np.stack([i, i + d], axis=1).astype(np.int64)
        ids = np.arange(0, n, d)
        return np.stack([ids[:-1], ids[1:]], axis=1).astype(np.int64)
    if delta_unit != "m":
        raise ValueError(f"delta unit must be one of {', '.join(DELTA_UNITS)}, got {delta_unit!r}")
    if not delta > 0:
        raise ValueError(f"delta in metres must be positive, got {delta}")
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    positions = np.asarray(poses)[:, :3, 3]
    if not all_pairs:
        steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
        ids, path = [0], 0.0
        for k, step in enumerate(steps.tolist(), start=1):  # a running sum that resets: inherently serial
            path += step
            if path >= delta:
                ids.append(k)
                path = 0.0
        return np.stack([ids[:-1], ids[1:]], axis=1).astype(np.int64).reshape(-1, 2)
    dist = _accumulated_m(positions)
    i = np.arange(n - 1)
    # evo takes argmin_j |(dist[j] - dist[i]) - delta| over j > i by a full scan; dist is sorted, so the
    # minimum is next to where dist[i] + delta would go. Check its neighbours with evo's expression.
    k = np.searchsorted(dist, dist[i] + delta, side="left")
    cand = np.stack([k - 2, k - 1, k, k + 1], axis=1)
    cand = np.clip(cand, (i + 1)[:, None], n - 1)
    err = np.abs((dist[cand] - dist[i][:, None]) - delta)
    best = cand[np.arange(len(i)), np.argmin(err, axis=1)]  # argmin: the first (lowest j) on ties
    best = np.maximum(np.searchsorted(dist, dist[best], side="left"), i + 1)  # first of equal distances
    keep = np.abs((dist[best] - dist[i]) - delta) <= delta * rel_delta_tol
    return np.stack([i[keep], best[keep]], axis=1).astype(np.int64)


def rpe_errors(pair: AlignedPair, delta: float = 1, delta_unit: str = "frames", all_pairs: bool = True,
               pairs_from_reference: bool = False, rel_delta_tol: float = 0.1) -> np.ndarray:
    """(K,) translation norm of E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j) for the pairs of rpe_pairs (taken on the
    estimate's poses, as evo does unless `pairs_from_reference`): evo's RPE, translation_part."""
    poses = pair.ref_poses if pairs_from_reference else pair.est_poses
    ij = rpe_pairs(poses, delta, delta_unit, all_pairs, rel_delta_tol)
    if len(ij) == 0:
        raise ValueError(f"delta = {delta:g} {delta_unit} leaves no pose pairs among {len(pair)} associated poses; "
                         "use a smaller delta")
    q, p = pair.ref_poses, pair.est_poses

    def relative(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r_i_t = np.swapaxes(T[ij[:, 0], :3, :3], 1, 2)
        return r_i_t @ T[ij[:, 1], :3, :3], (r_i_t @ (T[ij[:, 1], :3, 3] - T[ij[:, 0], :3, 3])[..., None])[..., 0]

    rq, tq = relative(q)
    _, tp = relative(p)
    e = (np.swapaxes(rq, 1, 2) @ (tp - tq)[..., None])[..., 0]
    return np.linalg.norm(e, axis=1)


def rpe(ref: Trajectory, est: Trajectory, delta: float = 1, delta_unit: str = "frames", all_pairs: bool = True,
        align: str = "none", ground_plane: bool = False, max_diff_s: float = 0.01, offset_s: float = 0.0,
        pairs_from_reference: bool = False) -> ErrorStats:
    """Relative pose error (translation part) between associated pose pairs `delta` apart.

    Differs from evo's default in one place, on purpose: all overlapping pairs (evo's --all_pairs)
    rather than evo's non-overlapping ones. Rigid alignment does not change the RPE; 'sim3' rescales."""
    pair = align_pair(ref, est, align, ground_plane, max_diff_s, offset_s)
    return ErrorStats.of(rpe_errors(pair, delta, delta_unit, all_pairs, pairs_from_reference))
