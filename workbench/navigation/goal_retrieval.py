"""`--goal-check views`, beside the paper's protocol: the goal image looked up among the map's own keyframes
(the survey frames the map was fused from, with the poses it was built with), and its pose taken from the
best-matching keyframe's pose and PnP on that keyframe's depth. Where no keyframe matches, the goal falls
back to the heatmap's best place, as the protocol has it.

Why: a goal image is one close view of a wall or an object, whose best placement on the map is most often
a look-alike place (a median 5.5 m off in the lab, docs/results/navigation.md). Relocalizing against
keyframes by their features is what a SLAM system does when it loses track (ORB-SLAM's relocalization),
and a robot that built a map from a survey still has the survey's images: an image-based answer a real
Jackal can use too, not an oracle.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import cv2
import numpy as np

from recorders.errors import UserInputError
from recorders.session.reader import FrameConfig, SessionReader
from workbench.localization.pose2d import compose, planar_pose
from workbench.navigation.goal_confirmation import MIN_INLIERS, ViewMatcher, orb_features
from workbench.rnrmap.gravity import GravityAlignment
from workbench.rnrmap.mapfile import RNRMap


@dataclass
class Keyframe:
    """One map frame as the goal is matched against it: its camera's planar pose on the map, its ORB
    features (as the goal's matcher computes them) and its depth (mm)."""

    pose: np.ndarray
    features: tuple
    depth_mm: np.ndarray


@dataclass
class GoalMatch:
    """The goal image's place from the keyframes: its camera pose on the map, the keyframe it was found in
    (its index among the map's keyframes) and the homography inliers that decided it."""

    pose: np.ndarray
    keyframe: int
    inliers: int

    @property
    def source(self) -> str:
        """How episodes.csv names where an image was placed from."""
        return f"keyframe {self.keyframe} ({self.inliers} inliers)"


def map_keyframes(rnrmap: RNRMap, map_path: Path | str) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(rgb, depth_mm, camera pose on the map) of each frame the map was built from: the session, pose
    source, frame step and gravity alignment its metadata names."""
    info = rnrmap.info
    session = Path(info.get("session_path") or info.get("session") or "")
    if not session.is_file():
        raise UserInputError(map_path, f"names its session {str(session)!r}, which is not there: its keyframes are "
                             "needed to look the goal image up among them")
    alignment = GravityAlignment.from_dict(info["gravity"])
    frames = []
    with SessionReader(session) as reader:
        config = FrameConfig(pose_source=info["pose_source"], require_pose=True, every=int(info.get("every", 1)))
        for f in reader.frames(config):
            depth_mm = np.round(f.depth_m * 1000.0).astype(np.uint16)
            frames.append((f.color, depth_mm, planar_pose(alignment.apply(f.T_world_camera))))
    return frames


# Keyframes checked in full (homography, PnP): those with the most votes of the goal's features, each voting
# for the keyframes of its VOTE_NEIGHBOURS nearest descriptors among all of theirs (Hamming, at most
# VOTE_MAX_DISTANCE bits). A full check costs tens of milliseconds a keyframe (all 802 of a lab survey mapped
# every 10th frame took 30-37 s beside two other runs), the shortlist's about 1 s; on 4 lab goals both chose alike.
SHORTLIST = 40
VOTE_NEIGHBOURS = 8
VOTE_MAX_DISTANCE = 64


class KeyframeIndex:
    """The map's keyframes with their features, for one camera (K): `locate` finds a goal image among them."""

    def __init__(self, frames: Iterable[tuple[np.ndarray, np.ndarray, np.ndarray]], K: np.ndarray,
                 shortlist: int | None = SHORTLIST, min_inliers: int = MIN_INLIERS) -> None:
        self.K = np.asarray(K, float)
        self.shortlist, self.min_inliers = shortlist, min_inliers
        self.keyframes = [Keyframe(np.asarray(pose, float), orb_features(rgb), depth_mm)
                          for rgb, depth_mm, pose in frames]
        self.described = [k for k, kf in enumerate(self.keyframes) if kf.features[1] is not None]
        self.bank = cv2.BFMatcher(cv2.NORM_HAMMING)  # every keyframe's descriptors, one image each
        self.bank.add([self.keyframes[k].features[1] for k in self.described])

    def __len__(self) -> int:
        return len(self.keyframes)

    def locate(self, goal_rgb: np.ndarray) -> GoalMatch | None:
        """The goal camera's pose from the keyframe that shares the most homography inliers with it (at least
        the matcher's bar, and a PnP solution on its depth); None where no keyframe shows the goal's view."""
        matcher = ViewMatcher(goal_rgb, self.K, self.min_inliers)
        best: GoalMatch | None = None
        for k in self.candidates(matcher.goal[1]):
            kf = self.keyframes[k]
            matched, rel, inliers = matcher.check_counted(None, kf.depth_mm, kf.features)
            if matched and rel is not None and (best is None or inliers > best.inliers):
                best = GoalMatch(compose(kf.pose, rel), k, inliers)
        return best

    def candidates(self, descriptors: np.ndarray | None) -> list[int]:
        """The keyframes worth a full check, most votes first (all of them without a shortlist)."""
        if self.shortlist is None or len(self.described) <= self.shortlist:
            return list(self.described)
        if descriptors is None or len(descriptors) == 0:
            return []
        votes = np.zeros(len(self.described))
        for row in self.bank.knnMatch(descriptors, k=VOTE_NEIGHBOURS):
            for i in {m.imgIdx for m in row if m.distance <= VOTE_MAX_DISTANCE}:
                votes[i] += 1
        order = np.argsort(-votes, kind="stable")
        return [self.described[i] for i in order[: self.shortlist] if votes[i] > 0]
