"""Does the wheel odometry describe this camera's motion? A test of the motion prior against vision.

The odometry becomes the tracker's motion prior only through the camera mount; with odometry merged
from another robot, a wrong mount or a wrong clock offset, the prior pulls every PnP guess and every
relocalisation the wrong way (teddy with the Jackal's odometry: ATE 0.015 m -> 0.34 m). The check
compares the camera's motion over short windows (about half a second) as vision measured it with the
motion the odometry predicts through the mount. Wheel odometry is good over half a second even when
it drifts over minutes, so when most windows disagree by more than noise and slip allow, the prior
is wrong for this session.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from recorders import geometry
from recorders.trajectory import Trajectory

WINDOW_S = 0.5
MIN_WINDOWS = 3  # fewer comparable windows: too little to judge, the prior is kept
TRANSLATION_SLACK_M = 0.05  # plus TRANSLATION_FRACTION of the larger motion
TRANSLATION_FRACTION = 0.5
ROTATION_SLACK_DEG = 5.0  # plus ROTATION_FRACTION of the larger turn
ROTATION_FRACTION = 0.5
ODOMETRY_TOLERANCE_NS = 50_000_000  # odometry runs at 10-50 Hz


@dataclass(frozen=True)
class PriorCheck:
    windows: int  # windows with a visual and an odometry motion at both ends
    disagreeing: int
    median_translation_error_m: float
    median_rotation_error_deg: float

    @property
    def judged(self) -> bool:
        return self.windows >= MIN_WINDOWS

    @property
    def agrees(self) -> bool:
        """True unless enough windows were compared and most of them disagree."""
        return not self.judged or self.disagreeing * 2 <= self.windows

    def describe(self) -> str:
        return (f"{self.disagreeing} of {self.windows} windows of {WINDOW_S:g} s disagree with the visual motion "
                f"(median error {self.median_translation_error_m:.3f} m, {self.median_rotation_error_deg:.1f} deg)")

    def to_dict(self) -> dict[str, Any]:
        return {"windows": self.windows, "disagreeing": self.disagreeing, "agrees": self.agrees,
                "median_translation_error_m": round(self.median_translation_error_m, 4),
                "median_rotation_error_deg": round(self.median_rotation_error_deg, 2)}


def _angle_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def check_prior(stamps_ns: np.ndarray, poses: np.ndarray, odometry: Trajectory, T_base_camera: np.ndarray,
                window_s: float = WINDOW_S) -> PriorCheck:
    """Compare visual camera motion (stamps (N,), camera-to-world poses (N, 4, 4), in time order) with
    the odometry's base motion seen through the mount T_base_camera, window by window."""
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    odom, valid = odometry.sample(stamps_ns, ODOMETRY_TOLERANCE_NS)
    M, M_inv = T_base_camera, geometry.invert(T_base_camera)
    errors_t, errors_r, bad = [], [], 0
    i = 0
    while i < len(stamps_ns):
        j = int(np.searchsorted(stamps_ns, stamps_ns[i] + int(window_s * 1e9)))
        if j >= len(stamps_ns):
            break
        if valid[i] and valid[j]:
            seen = geometry.invert(poses[i]) @ poses[j]
            predicted = M_inv @ geometry.invert(odom[i]) @ odom[j] @ M
            diff = geometry.invert(predicted) @ seen
            e_t, e_r = float(np.linalg.norm(diff[:3, 3])), _angle_deg(diff[:3, :3])
            moved = max(np.linalg.norm(seen[:3, 3]), np.linalg.norm(predicted[:3, 3]))
            turned = max(_angle_deg(seen[:3, :3]), _angle_deg(predicted[:3, :3]))
            if (e_t > TRANSLATION_SLACK_M + TRANSLATION_FRACTION * moved
                    or e_r > ROTATION_SLACK_DEG + ROTATION_FRACTION * turned):
                bad += 1
            errors_t.append(e_t)
            errors_r.append(e_r)
        i = j
    return PriorCheck(len(errors_t), bad, float(np.median(errors_t)) if errors_t else 0.0,
                      float(np.median(errors_r)) if errors_r else 0.0)
