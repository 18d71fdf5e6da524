"""The filter's query map of several frames: which frames are kept, and where the odometry places them."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from workbench.localization.query_history import HistoryConfig, QueryHistory


def test_a_kept_frame_is_placed_where_the_odometry_left_it():
    h = QueryHistory(HistoryConfig(frames=3))
    frames, poses = h.frames("a", None)
    assert frames == ["a"] and np.allclose(poses, 0)
    # forward 0.5 m, then a quarter turn left: the first camera now stands 0.5 m to the left, turned right
    frames, poses = h.frames("b", np.array([0.5, 0.0, math.pi / 2]))
    assert frames == ["b", "a"]
    assert poses[1] == pytest.approx([0.0, 0.5, -math.pi / 2])


def test_frames_are_kept_only_when_the_robot_has_moved_and_only_the_newest():
    h = QueryHistory(HistoryConfig(frames=3, spacing_m=0.1, spacing_yaw=math.radians(10)))
    h.frames("a", None)
    assert h.frames("b", np.array([0.05, 0.0, 0.0]))[0] == ["b", "a"]  # b is 5 cm from a: not kept
    assert h.frames("c", np.array([0.06, 0.0, 0.0]))[0] == ["c", "a"]  # c is 11 cm from a: kept
    assert h.frames("d", np.array([0.0, 0.0, math.radians(12)]))[0] == ["d", "c", "a"]  # d turned: kept, a goes
    assert h.frames("e", np.zeros(3))[0] == ["e", "d", "c"]
    assert h.frames("f", None)[0] == ["f"]  # a new start forgets them


def test_one_frame_history_is_the_single_frame_query():
    h = QueryHistory(HistoryConfig(frames=1))
    h.frames("a", None)
    assert h.frames("b", np.array([1.0, 0.0, 0.0]))[0] == ["b"]


def test_a_frame_placed_one_metre_ahead_registers_four_cells_further_along_x(sample_session):
    """A kept frame's codes, encoded once, are binned again where the odometry has moved it."""
    from workbench.localization.query import binned_query, frame_codes, query_map
    from workbench.rnrmap.checkpoint import load_checkpoint, shipped
    from workbench.rnrmap.dataset import load_scene

    enc, _ = load_checkpoint(shipped("rnrmap++"))
    scene = load_scene(sample_session, every=6)
    rgb, depth, K, T = scene.rgb[:1].float() / 255, scene.depth[:1], scene.K[:1], scene.T[0].double().numpy()
    codes = frame_codes(enc, rgb, depth, K, T)
    M0, N0 = binned_query([codes], np.zeros((1, 3)), 0.25)
    M_one, N_one = query_map(enc, rgb, depth, K, T)
    assert N0.sum() > 0 and torch.equal(N0, N_one) and torch.equal(M0, M_one)  # the single frame's query map
    M1, N1 = binned_query([codes], np.array([[1.0, 0.0, 0.0]]), 0.25)  # 0.25 m cells
    assert torch.allclose(N1[4:], N0[:-4], atol=1e-12) and float(N1[:4].sum()) == 0.0
    assert torch.allclose(M1[:, 4:], M0[:, :-4], atol=1e-6)  # the same codes, moved
    _, N_turned = binned_query([codes], np.array([[0.0, 0.0, math.pi / 2]]), 0.25)  # turned left about the camera
    assert float((N_turned - torch.rot90(N0, 1, dims=(0, 1))).abs().sum()) < 1e-3 * float(N0.sum())
    _, N2 = binned_query([codes, codes], np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), 0.25)
    assert torch.allclose(N2, N0 + N1, atol=1e-12)  # two frames: their weights add up
