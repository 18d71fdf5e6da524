"""ORB-style RGB-D odometry: features, depth back-projection, PnP-RANSAC against keyframes, keyframe
selection, local refinement, relocalisation when lost, and loop closure with a pose graph.

Poses are camera-to-world in the first frame's camera frame, unless a starting pose is given (the
ground-truth or odometry frame of the session); frames that cannot be tracked get no pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from recorders import geometry
from recorders.poses.fusion import VisualConstraints
from recorders.pinhole import unproject
from recorders.poses import pose_graph


@dataclass(frozen=True)
class OrbConfig:
    features: int = 1200
    min_depth_m: float = 0.3
    max_depth_m: float = 5.0
    min_inliers: int = 25  # fewer and the frame counts as lost
    keyframe_inliers: int = 120  # fewer inliers against the keyframe -> make this frame a keyframe
    keyframe_translation_m: float = 0.08
    keyframe_rotation_rad: float = np.radians(8)
    ransac_reprojection_px: float = 3.0
    local_keyframes: int = 3  # refinement uses the map points of this many recent keyframes
    loop_min_gap: int = 15  # keyframes between a loop candidate and the current one
    loop_min_inliers: int = 60
    loop_candidates: int = 5  # earlier keyframes tried per new keyframe (most similar descriptors first)
    relocalisation_candidates: int = 8  # keyframes tried when tracking is lost
    guided_radius_px: float = 20.0  # guided matching: search this far around a map point's predicted pixel
    max_hamming: int = 64  # descriptor distance above which a match is not believed


@dataclass
class Keyframe:
    index: int  # frame index
    T_world_camera: np.ndarray
    keypoints: np.ndarray  # (N, 2) pixels
    descriptors: np.ndarray  # (N, 32) uint8
    points_camera: np.ndarray  # (N, 3) metres, camera frame
    signature: np.ndarray = field(default=None)  # a global descriptor for loop candidate ranking

    def points_world(self) -> np.ndarray:
        return self.points_camera @ self.T_world_camera[:3, :3].T + self.T_world_camera[:3, 3]


@dataclass
class TrackResult:
    poses: dict[int, np.ndarray]  # frame index -> camera-to-world
    lost: list[int]
    keyframes: list[int]
    loops: list[tuple[int, int]]  # (earlier keyframe frame index, current keyframe frame index)
    relocalised: list[int]
    visual: VisualConstraints | None = None  # the raw measurements, for a factor graph with other sensors
    dense_s: float = 0.0  # seconds spent in dense alignment beside ORB (recovery.py)


class OrbOdometry:
    """Feed frames in order with `track(index, gray, depth_m, K)`; call `finish()` for the optimised poses."""

    def __init__(self, config: OrbConfig = OrbConfig(), T_world_start: np.ndarray | None = None) -> None:
        self.c = config
        self.orb = cv2.ORB_create(nfeatures=config.features, scaleFactor=1.2, nlevels=8, fastThreshold=12)
        self.matcher = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)
        self.guided_matcher = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=False)
        self.T0 = np.eye(4) if T_world_start is None else T_world_start
        self.keyframes: list[Keyframe] = []
        self.rel_to_kf: dict[int, tuple[int, np.ndarray]] = {}  # frame -> (keyframe slot, T_kf_frame)
        self.edges: list[tuple[int, int, np.ndarray, float]] = []
        self.lost: list[int] = []
        self.loops: list[tuple[int, int]] = []
        self.relocalised: list[int] = []
        self._last_pose: np.ndarray | None = None
        self._velocity = np.eye(4)
        # With wheel odometry as the motion prior, a lost tracker keeps dead-reckoning a *prediction*
        # (never an output pose) to search around and to reject look-alike relocalisations.
        self.trust_prior = False
        self._lost_m = 0.0

    # --- features -----------------------------------------------------------------------------

    def _features(self, gray: np.ndarray, depth: np.ndarray, K: np.ndarray):
        kps, desc = self.orb.detectAndCompute(gray, None)
        if desc is None or len(kps) == 0:
            return np.zeros((0, 2)), np.zeros((0, 32), np.uint8), np.zeros((0, 3))
        uv = np.array([k.pt for k in kps], dtype=np.float64)
        iu = np.clip(np.round(uv[:, 0]).astype(int), 0, depth.shape[1] - 1)
        iv = np.clip(np.round(uv[:, 1]).astype(int), 0, depth.shape[0] - 1)
        z = depth[iv, iu].astype(np.float64)
        pts = unproject(uv, z, K)
        return uv, desc, pts

    def _valid(self, pts: np.ndarray) -> np.ndarray:
        return (pts[:, 2] > self.c.min_depth_m) & (pts[:, 2] < self.c.max_depth_m)

    # --- pose estimation ----------------------------------------------------------------------

    def _matches(self, world_pts: np.ndarray, desc_map: np.ndarray, uv: np.ndarray, desc: np.ndarray, K: np.ndarray,
                 guess: np.ndarray | None) -> list:
        """Descriptor matches map -> frame. With a predicted pose, only keypoints near where each map point
        should appear are candidates (guided matching): repetitive textures such as floor tiles otherwise
        match the wrong copy. Without one, mutual nearest neighbours over the whole image."""
        if guess is not None:
            T_cw = geometry.invert(guess)
            pc = world_pts @ T_cw[:3, :3].T + T_cw[:3, 3]
            front = pc[:, 2] > 0.1
            proj = np.full((len(pc), 2), -1e6, dtype=np.float32)
            proj[front] = (pc[front, :2] / pc[front, 2:3]) * np.array([K[0, 0], K[1, 1]]) + np.array([K[0, 2], K[1, 2]])
            r = self.c.guided_radius_px
            w, h = 2 * K[0, 2] + 1, 2 * K[1, 2] + 1
            seen = (proj[:, 0] > -r) & (proj[:, 0] < w + r) & (proj[:, 1] > -r) & (proj[:, 1] < h + r)
            mask = np.zeros((len(pc), len(uv)), np.uint8)
            if seen.any():  # distances only for the map points that project near the image
                a, b = proj[seen], uv.astype(np.float32)
                d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * (a @ b.T)  # one matrix product
                mask[seen] = d2 < r * r
            raw = self.guided_matcher.match(desc_map, desc, mask)
            best: dict[int, cv2.DMatch] = {}
            for m in raw:
                if m.distance <= self.c.max_hamming and (m.trainIdx not in best or m.distance < best[m.trainIdx].distance):
                    best[m.trainIdx] = m
            if len(best) >= self.c.min_inliers:
                return list(best.values())
        return [m for m in self.matcher.match(desc_map, desc) if m.distance <= self.c.max_hamming]

    def _pnp(self, world_pts: np.ndarray, desc_map: np.ndarray, uv: np.ndarray, desc: np.ndarray, K: np.ndarray,
             guess: np.ndarray | None) -> tuple[np.ndarray | None, int]:
        """Camera-to-world of the current frame from 3-D map points matched to its keypoints."""
        if len(desc_map) < 8 or len(desc) < 8:
            return None, 0
        matches = self._matches(world_pts, desc_map, uv, desc, K, guess)
        if len(matches) < self.c.min_inliers:
            return None, len(matches)
        obj = np.array([world_pts[m.queryIdx] for m in matches], dtype=np.float64)
        img = np.array([uv[m.trainIdx] for m in matches], dtype=np.float64)
        use_guess = guess is not None
        rvec = tvec = None
        if use_guess:
            T_cw = geometry.invert(guess)
            rvec, _ = cv2.Rodrigues(T_cw[:3, :3])
            tvec = T_cw[:3, 3].reshape(3, 1)
        ok, rvec, tvec, inliers = cv2.solvePnPRansac(obj, img, K, None, rvec, tvec, useExtrinsicGuess=use_guess,
                                                     iterationsCount=150, reprojectionError=self.c.ransac_reprojection_px,
                                                     confidence=0.999, flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok or inliers is None or len(inliers) < self.c.min_inliers:
            return None, 0 if inliers is None else len(inliers)
        inl = inliers[:, 0]
        rvec, tvec = cv2.solvePnPRefineLM(obj[inl], img[inl], K, None, rvec, tvec)
        R, _ = cv2.Rodrigues(rvec)
        T_cw = np.eye(4)
        T_cw[:3, :3], T_cw[:3, 3] = R, tvec[:, 0]
        return geometry.invert(T_cw), len(inl)

    def _local_map(self) -> tuple[np.ndarray, np.ndarray]:
        kfs = self.keyframes[-self.c.local_keyframes :]
        pts = [kf.points_world() for kf in kfs]
        desc = [kf.descriptors for kf in kfs]
        return np.concatenate(pts), np.concatenate(desc)

    # --- public -------------------------------------------------------------------------------

    def track(self, index: int, gray: np.ndarray, depth_m: np.ndarray, K: np.ndarray) -> np.ndarray | None:
        self._K = K  # loop detection solves PnP against the current keyframe with these intrinsics
        uv, desc, pts = self._features(gray, depth_m, K)
        keep = self._valid(pts)
        uv3, desc3, pts3 = uv[keep], desc[keep], pts[keep]
        if not self.keyframes:
            if len(pts3) < self.c.min_inliers:
                self.lost.append(index)
                return None
            self._add_keyframe(index, self.T0, uv3, desc3, pts3)
            self._last_pose = self.T0
            return self.T0
        guess = self._last_pose @ self._velocity if self._last_pose is not None else None
        world, dmap = self._local_map()
        pose, inliers = self._pnp(world, dmap, uv, desc, K, guess)
        if pose is None:
            prior = guess if self.trust_prior else None
            pose, inliers = self._relocalise(uv, desc, K, prior)
            if pose is None:
                self.lost.append(index)
                if prior is not None:
                    self._lost_m += float(np.linalg.norm(self._velocity[:3, 3]))
                    self._last_pose = prior
                else:
                    self._last_pose, self._velocity = None, np.eye(4)
                return None
            self.relocalised.append(index)
        self._lost_m = 0.0
        if self._last_pose is not None:
            self._velocity = geometry.invert(self._last_pose) @ pose
        self._last_pose = pose
        kf = self.keyframes[-1]
        rel = geometry.invert(kf.T_world_camera) @ pose
        moved = np.linalg.norm(rel[:3, 3]) > self.c.keyframe_translation_m
        turned = np.arccos(np.clip((np.trace(rel[:3, :3]) - 1) / 2, -1, 1)) > self.c.keyframe_rotation_rad
        if (inliers < self.c.keyframe_inliers or moved or turned) and len(pts3) >= self.c.min_inliers:
            self._add_keyframe(index, pose, uv3, desc3, pts3)
        else:
            self.rel_to_kf[index] = (len(self.keyframes) - 1, rel)
        return pose

    def _relocalise(self, uv: np.ndarray, desc: np.ndarray, K: np.ndarray,
                    prior: np.ndarray | None = None) -> tuple[np.ndarray | None, int]:
        """Try the earlier keyframes whose descriptors look most alike (a bounded number) until one gives
        enough PnP inliers; with a dead-reckoned prior, a result far from it is a look-alike place."""
        if len(desc) == 0:
            return None, 0
        sig = np.unpackbits(desc, axis=1).mean(axis=0)
        order = np.argsort([np.abs(kf.signature - sig).sum() for kf in self.keyframes])
        gate_m = 0.5 + 0.2 * self._lost_m
        for k in order[: self.c.relocalisation_candidates]:
            kf = self.keyframes[int(k)]
            pose, n = self._pnp(kf.points_world(), kf.descriptors, uv, desc, K, None)
            if pose is None:
                continue
            if prior is not None:
                diff = geometry.invert(prior) @ pose
                angle = np.arccos(np.clip((np.trace(diff[:3, :3]) - 1) / 2, -1, 1))
                if np.linalg.norm(diff[:3, 3]) > gate_m or angle > np.radians(30):
                    continue
            return pose, n
        return None, 0

    def _add_keyframe(self, index: int, pose: np.ndarray, uv: np.ndarray, desc: np.ndarray, pts: np.ndarray) -> None:
        sig = np.unpackbits(desc, axis=1).mean(axis=0)
        kf = Keyframe(index, pose, uv, desc, pts, sig)
        slot = len(self.keyframes)
        if slot > 0:
            prev = self.keyframes[-1]
            self.edges.append((slot - 1, slot, geometry.invert(prev.T_world_camera) @ pose, 1.0))
        self.keyframes.append(kf)
        self.rel_to_kf[index] = (slot, np.eye(4))
        self._detect_loop(slot)

    def _detect_loop(self, slot: int) -> None:
        if slot < self.c.loop_min_gap:
            return
        cur = self.keyframes[slot]
        older = self.keyframes[: slot - self.c.loop_min_gap]
        order = np.argsort([np.abs(kf.signature - cur.signature).sum() for kf in older])[: self.c.loop_candidates]
        for k in order:
            cand = older[int(k)]
            matches = self.matcher.match(cand.descriptors, cur.descriptors)
            if len(matches) < self.c.loop_min_inliers:
                continue
            obj = np.array([cand.points_camera[m.queryIdx] for m in matches])
            img = np.array([cur.keypoints[m.trainIdx] for m in matches])
            ok, rvec, tvec, inl = cv2.solvePnPRansac(obj, img, self._K, None, iterationsCount=200,
                                                     reprojectionError=self.c.ransac_reprojection_px)
            if ok and inl is not None and len(inl) >= self.c.loop_min_inliers:
                R, _ = cv2.Rodrigues(rvec)
                T_cur_cand = np.eye(4)
                T_cur_cand[:3, :3], T_cur_cand[:3, 3] = R, tvec[:, 0]
                measured = geometry.invert(T_cur_cand)  # the current keyframe seen from the candidate
                tracked = geometry.invert(cand.T_world_camera) @ cur.T_world_camera
                if not self._plausible_loop(measured, tracked, int(k), slot):
                    continue  # a look-alike place (a monotonous corridor, repeated tiles), not a revisit
                self.edges.append((int(k), slot, measured, 2.0))
                self.loops.append((cand.index, cur.index))
                return

    def _plausible_loop(self, measured: np.ndarray, tracked: np.ndarray, a: int, b: int) -> bool:
        """A loop may correct the drift accumulated since the candidate, not more: its disagreement with
        tracking must stay within 0.2 m + 10 % of the path between the two keyframes (and 20 degrees)."""
        path = sum(np.linalg.norm(self.keyframes[i + 1].T_world_camera[:3, 3] - self.keyframes[i].T_world_camera[:3, 3])
                   for i in range(a, b))
        diff = geometry.invert(tracked) @ measured
        angle = np.arccos(np.clip((np.trace(diff[:3, :3]) - 1) / 2, -1, 1))
        return bool(np.linalg.norm(diff[:3, 3]) < 0.2 + 0.1 * path and angle < np.radians(20))

    def set_motion_prior(self, step: np.ndarray) -> None:
        """The predicted camera motion (4, 4) from the last frame to the next (e.g. from wheel odometry);
        without it a constant-velocity model is used."""
        self._velocity = step

    def finish(self, optimise: bool = True) -> TrackResult:
        kf_poses = [kf.T_world_camera for kf in self.keyframes]
        if optimise and self.loops:
            kf_poses = pose_graph.optimize(kf_poses, self.edges)
        poses = {f: kf_poses[slot] @ rel for f, (slot, rel) in self.rel_to_kf.items()}
        return TrackResult(dict(sorted(poses.items())), sorted(self.lost), [kf.index for kf in self.keyframes],
                           self.loops, self.relocalised, self.constraints())

    def constraints(self) -> VisualConstraints:
        """The keyframe chain, loop closures and every tracked frame relative to its keyframe, by frame index."""
        kf_index = [kf.index for kf in self.keyframes]
        out = VisualConstraints(tracked=set(self.rel_to_kf))
        for a, b, Z, w in self.edges:
            (out.chain if b == a + 1 and w == 1.0 else out.loops).append((kf_index[a], kf_index[b], Z))
        for f, (slot, rel) in self.rel_to_kf.items():
            if kf_index[slot] != f:
                out.members.append((kf_index[slot], f, rel))
        return out
