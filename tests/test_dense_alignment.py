"""Dense RGB-D alignment (point-to-plane ICP, an intensity term) and the dense tracker: the motion recovered
from depth, what the geometry cannot fix left to the prior (or fixed by texture) and said so in the
information, revisits closed as loops."""

from __future__ import annotations

import math

import numpy as np

from recorders import geometry
from recorders.pinhole import kinect_v1_K
from recorders.poses.dense_alignment import align, prepare
from recorders.poses.dense_tracking import DenseTracker

K = kinect_v1_K(320, 240)
# a room 6 m (x) by 5 m (z) with a 3 m ceiling, in a world with y down (optical-like), and a box on the floor
ROOM = [(np.array([1.0, 0, 0]), -3.0), (np.array([-1.0, 0, 0]), -3.0), (np.array([0, 0, 1.0]), -2.5),
        (np.array([0, 0, -1.0]), -2.5), (np.array([0, 1.0, 0]), -0.5), (np.array([0, -1.0, 0]), -2.5)]
CORRIDOR = [(np.array([1.0, 0, 0]), -1.0), (np.array([-1.0, 0, 0]), -1.0),
            (np.array([0, 1.0, 0]), -0.5), (np.array([0, -1.0, 0]), -2.0)]  # endless along z


def render_depth(T_world_camera: np.ndarray, planes, box: bool = True) -> np.ndarray:
    """Depth (z in the camera) of the first plane n.x + d = 0 each pixel's ray meets (inside the room)."""
    return _render(T_world_camera, planes, box)[0]


def render_gray(T_world_camera: np.ndarray, planes, box: bool = True) -> np.ndarray:
    """The grey image of the same view: a texture painted on every surface (smooth, not periodic within a few
    metres, so a 12 cm wrong guess lies inside its basin)."""
    _, points = _render(T_world_camera, planes, box)
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    tex = (0.5 + 0.2 * np.sin(2 * np.pi * z / 1.1 + 0.7 * y) + 0.12 * np.sin(2 * np.pi * z / 0.37 + 2.0 * y + x)
           + 0.1 * np.sin(2 * np.pi * (y + 0.5 * x) / 0.6))
    return np.clip(np.nan_to_num(tex, nan=0.0) * 255, 0, 255).astype(np.uint8)


def _render(T_world_camera: np.ndarray, planes, box: bool) -> tuple[np.ndarray, np.ndarray]:
    h, w = 240, 320
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    rays_c = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, dtype=float)], -1)
    R, o = T_world_camera[:3, :3], T_world_camera[:3, 3]
    rays = rays_c @ R.T
    t_best = np.full((h, w), np.inf)
    for n, d in planes:
        denom = rays @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -(o @ n + d) / denom
        t_best = np.where((t > 0) & (t < t_best), t, t_best)
    if box:  # an axis-aligned box standing at x in [0.5, 1.3], z in [1.0, 1.6], up to 0.8 m high
        lo, hi = np.array([0.5, -0.3, 1.0]), np.array([1.3, 0.5, 1.6])
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (lo - o) / rays, (hi - o) / rays
        tn, tf = np.nanmax(np.minimum(t1, t2), -1), np.nanmin(np.maximum(t1, t2), -1)
        hit = (tn <= tf) & (tn > 0)
        t_best = np.where(hit & (tn < t_best), tn, t_best)
    depth = t_best  # rays_c has z = 1, so the ray parameter is the depth
    points = o + rays * np.where(np.isfinite(depth), depth, np.nan)[..., None]
    return np.where(np.isfinite(depth) & (depth < 4.5), depth, 0.0).astype(np.float32), points


def pose(x: float, z: float, yaw_deg: float) -> np.ndarray:
    """A camera at (x, 0, z) looking along +z turned by yaw about the vertical (y down)."""
    a = math.radians(yaw_deg)
    T = np.eye(4)
    T[:3, :3] = [[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]]
    T[0, 3], T[2, 3] = x, z
    return T


def errors(T: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    D = geometry.invert(truth) @ T
    return float(np.linalg.norm(D[:3, 3])), math.degrees(math.acos(np.clip((np.trace(D[:3, :3]) - 1) / 2, -1, 1)))


def test_the_motion_between_two_depth_images_is_recovered_from_a_wrong_guess():
    A, B = pose(0.0, -0.5, 30.0), pose(0.06, -0.42, 34.0)  # towards a corner: two walls, the floor, the box
    ref, cur = prepare(render_depth(A, ROOM), K), prepare(render_depth(B, ROOM), K)
    truth = geometry.invert(A) @ B
    result = align(ref, cur, np.eye(4))  # the guess: not moved at all
    t_err, r_err = errors(result.T_ref_cur, truth)
    assert result.ok and result.inlier_share > 0.6  # the rest is out of the reference view or on an edge
    assert t_err < 0.003 and r_err < 0.1, (t_err, r_err)
    assert errors(np.eye(4), truth)[0] > 0.09  # the guess was 10 cm and 4 degrees off


def test_a_corridor_leaves_the_motion_along_it_to_the_prior_and_says_so():
    A, B = pose(0.0, 0.0, 0.0), pose(0.05, 0.30, 20.0)  # 30 cm along the corridor, 5 cm across, turned 20 deg
    ref, cur = prepare(render_depth(A, CORRIDOR, box=False), K), prepare(render_depth(B, CORRIDOR, box=False), K)
    truth = geometry.invert(A) @ B
    guess = truth.copy()
    guess[:3, 3] += [-0.03, 0.0, -0.12]  # the prior: 3 cm off across, 12 cm short along the corridor
    result = align(ref, cur, guess)
    assert result.ok
    across = abs(result.T_ref_cur[0, 3] - truth[0, 3])
    along = result.T_ref_cur[2, 3] - truth[2, 3]
    assert across < 0.005  # the walls fix the lateral position
    assert abs(along + 0.12) < 0.02  # nothing fixes the axial one: it stays the prior's
    # the information (GTSAM tangent: rotation, translation; right perturbation, so translation in the current
    # camera's axes) is all but zero along the corridor's axis seen from the current camera: R^T e_z, 20 deg
    # away from the current camera's own z (a left-perturbation matrix would put it on ref's z instead)
    e, vecs = np.linalg.eigh(result.information[3:, 3:])
    axis_in_cur = result.T_ref_cur[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    assert abs(vecs[:, 0] @ axis_in_cur) > 0.995 and e[0] < 1e-3 * e[-1]


def test_texture_fixes_the_motion_along_the_corridor_that_its_walls_leave_free():
    """The photometric term: the same corridor, painted, with the frames' grey images. The intensity residuals
    pull the axial motion from the wrong prior to the truth, and the information says the axis is now fixed."""
    A, B = pose(0.0, 0.0, 0.0), pose(0.05, 0.30, 20.0)
    ref = prepare(render_depth(A, CORRIDOR, box=False), K, gray=render_gray(A, CORRIDOR, box=False))
    cur = prepare(render_depth(B, CORRIDOR, box=False), K, gray=render_gray(B, CORRIDOR, box=False))
    truth = geometry.invert(A) @ B
    guess = truth.copy()
    guess[:3, 3] += [-0.03, 0.0, -0.12]
    result = align(ref, cur, guess)
    t_err, r_err = errors(result.T_ref_cur, truth)
    assert result.ok and t_err < 0.01 and r_err < 0.3, (t_err, r_err)  # depth alone: 0.12 m off
    e, vecs = np.linalg.eigh(result.information[3:, 3:])
    assert e[0] > 0.02 * e[-1]  # no direction left to the prior any more (depth alone: 7e-5)


def test_a_plain_grey_view_falls_back_to_depth_and_an_exposure_change_is_not_motion():
    A, B = pose(0.0, -0.5, 30.0), pose(0.06, -0.42, 34.0)
    dA, dB = render_depth(A, ROOM), render_depth(B, ROOM)
    truth = geometry.invert(A) @ B
    depth_only = align(prepare(dA, K), prepare(dB, K), np.eye(4))
    plain = np.full(dA.shape, 128, np.uint8)  # no texture anywhere: no intensity rows, the depth's answer
    grey = align(prepare(dA, K, gray=plain), prepare(dB, K, gray=plain), np.eye(4))
    assert grey.ok and np.allclose(grey.T_ref_cur, depth_only.T_ref_cur, atol=1e-6)
    # the corridor painted, the current frame 25 grey levels brighter (the auto-exposure): the axis still fixed
    C0, C1 = pose(0.0, 0.0, 0.0), pose(0.05, 0.30, 20.0)
    brighter = np.clip(render_gray(C1, CORRIDOR, box=False).astype(int) + 25, 0, 255).astype(np.uint8)
    ref = prepare(render_depth(C0, CORRIDOR, box=False), K, gray=render_gray(C0, CORRIDOR, box=False))
    cur = prepare(render_depth(C1, CORRIDOR, box=False), K, gray=brighter)
    guess = geometry.invert(C0) @ C1
    guess[:3, 3] += [-0.03, 0.0, -0.12]
    t_err, _ = errors(align(ref, cur, guess).T_ref_cur, geometry.invert(C0) @ C1)
    assert t_err < 0.01, t_err


def test_no_depth_is_no_alignment():
    blank = prepare(np.zeros((240, 320), np.float32), K)
    assert not align(prepare(render_depth(pose(0, 0, 0), ROOM), K), blank, np.eye(4)).ok


def test_the_tracker_measures_a_turn_on_the_spot_and_closes_it_where_it_began():
    # the camera turns 90 degrees left and back in 3-degree steps, while the prior says it stands still
    yaws = list(range(0, 91, 3)) + list(range(87, -1, -3))
    truth = [pose(0.3, -0.4, float(y)) for y in yaws]
    tracker = DenseTracker(T_world_start=truth[0])
    for i, T in enumerate(truth):
        assert tracker.track(i, render_depth(T, ROOM), K, motion=np.eye(4)) or i == 0
    assert tracker.tracked == set(range(1, len(truth)))
    t_err, r_err = errors(tracker.poses[len(truth) - 1], truth[-1])
    assert t_err < 0.01 and r_err < 0.3, (t_err, r_err)
    # on the way back it sees the keyframes of the way out again: loop constraints to them, and right ones
    assert len(tracker.loops) >= 3
    for a, b, Z, _ in tracker.loops:
        assert errors(Z, geometry.invert(truth[a]) @ truth[b])[1] < 0.1


def test_frames_of_one_keyframe_share_its_information_in_the_graph():
    """Every frame aligned to one keyframe repeats that keyframe's error: the graph gets the chain edge (to the
    next keyframe) at full weight and the frames in between splitting one measurement's worth."""
    truth = [pose(0.02 * i, -0.4, 0.5 * i) for i in range(12)]  # 2 cm and 0.5 deg per frame
    tracker = DenseTracker(T_world_start=truth[0])
    for i, T in enumerate(truth):
        tracker.track(i, render_depth(T, ROOM), K, motion=geometry.invert(truth[i - 1]) @ T if i else None)
    keyframes = {kf.index for kf in tracker.keyframes}
    assert len(keyframes) >= 2 and len(tracker.edges) == 11
    raw = {(a, b): info for a, b, _, info in tracker.edges}
    for a, b, _, info in tracker.span_edges():
        n = sum(1 for a2, *_ in tracker.edges if a2 == a)
        expected = raw[(a, b)] if b in keyframes else raw[(a, b)] / n
        assert np.allclose(info, expected)
    assert any(b not in keyframes for _, b, _, _ in tracker.edges)  # some frames did share


def test_turning_on_the_spot_again_adds_loops_but_no_loop_targets():
    """Memory grows with the places and views covered, not with the time driven: a second turn on the same spot
    keeps no new keyframe images, and still closes loops against the first turn's."""
    yaws = range(0, 721, 4)
    truth = [pose(0.3, -0.4, float(y)) for y in yaws]
    Z_UP = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])  # this file's y-down world, z up
    tracker = DenseTracker(T_world_start=Z_UP @ truth[0])  # as on a robot: its bins are on the floor
    kept_after_first_turn = None
    for i, T in enumerate(truth):
        tracker.track(i, render_depth(T, ROOM), K, motion=geometry.invert(truth[i - 1]) @ T if i else None)
        if yaws[i] == 360:
            kept_after_first_turn = sum(kf.frame is not None for kf in tracker.keyframes)
            loops_after_first_turn = len(tracker.loops)
    kept = sum(kf.frame is not None for kf in tracker.keyframes)
    # the first turn's targets, plus at most the recent window (loop_skip_recent) and one bin boundary's worth
    assert kept <= kept_after_first_turn + tracker.c.loop_skip_recent + 2
    assert len(tracker.keyframes) > kept + 20
    assert len(tracker.loops) > loops_after_first_turn + 10
