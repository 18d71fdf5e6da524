"""The correlation localizer's geometry, the fast correlations, the particle filter and its recovery."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from workbench.localization.correlation import KeySpectrum, correlate_direct, correlate_window
from workbench.localization.heatmap import Heatmap
from workbench.localization.particle_filter import (FilterConfig, MotionNoise, sample_motion, systematic_resample,
                                                    weighted_mean)
from workbench.localization.pose2d import between, compose, egocentric, planar_pose, wrap_angle
from workbench.localization.replay import Replay, frames_to_recover, kidnapped
from workbench.rnrmap.config import GridConfig
from workbench.rnrmap.registration import MapFrame


def test_fft_and_window_correlation_give_the_direct_grouped_conv2d_scores():
    torch.manual_seed(0)
    key, query = torch.randn(16, 70, 64), torch.randn(9, 16, 32, 32)
    direct = correlate_direct(key, query)
    assert direct.shape == (9, 70, 64)
    fft = KeySpectrum(key, 32).correlate(query)
    assert torch.allclose(fft, direct, atol=1e-3 * direct.abs().max())
    for tile in (16, 30, 64, 1000):  # overlap-save tiles: many, uneven at the map's edges, one, one larger than it
        tiled = KeySpectrum(key, 32, tile=tile).correlate(query)
        assert torch.allclose(tiled, direct, atol=1e-3 * direct.abs().max()), tile
    for u0, v0 in ((10, 12), (-3, 50), (60, -2)):  # windows inside and across the map's edges
        win = correlate_window(key, query, u0, v0, 14, 11)
        iu, iv = max(u0, 0), max(v0, 0)
        ref = direct[:, iu:u0 + 14, iv:v0 + 11]
        assert torch.allclose(win[:, iu - u0:iu - u0 + ref.shape[1], iv - v0:iv - v0 + ref.shape[2]], ref,
                              atol=1e-3 * direct.abs().max())
    for u0, v0 in ((90, 20), (-60, 5)):  # wholly beyond the edge (a cloud that drifted off a narrow map)
        win = correlate_window(key, query, u0, v0, 14, 11)
        assert win.shape == (9, 14, 11) and not win.any()  # its placements overlap no key cell


def test_f_e_run_a_few_headings_at_a_time_gives_the_whole_stack_s_logits():
    from workbench.localization.network import F_E_CELLS, LocalizerConfig, LocalizerNet

    torch.manual_seed(1)
    net = LocalizerNet(LocalizerConfig())
    scores = torch.randn(36, 64, 80)  # 36 x 5120 cells: chunks of 12 headings
    assert scores[0].numel() * scores.shape[0] > F_E_CELLS
    with torch.no_grad():
        whole = net.f_e(scores[:, None] * net.scale)[:, 0]
        assert torch.allclose(net.logits(scores), whole, atol=1e-6)
    grad = torch.autograd.grad(net.logits(scores).sum(), net.scale)[0]  # training back-propagates through it
    assert torch.isfinite(grad)


def test_averaged_over_quarter_turns_a_map_drawn_a_quarter_turn_round_scores_as_the_same_map():
    """A robot's map has no canonical orientation (its frame starts wherever the survey did): with the networks
    averaged over quarter turns, the heatmap of a map turned by 90 degrees is the heatmap turned, and its
    heading bins moved by a quarter of R; and a tracking window gives the global search's scores."""
    from workbench.localization.localizer import CorrelationLocalizer
    from workbench.localization.network import LocalizerConfig, LocalizerNet
    from workbench.rnrmap.mapfile import RNRMap

    torch.manual_seed(2)
    net = LocalizerNet(LocalizerConfig(latent_dim=4, feature_dim=4, widths=(4, 4, 4)))
    M, N = torch.randn(4, 40, 40), (torch.rand(40, 40) > 0.3).float()
    frame = MapFrame(-5.0, -5.0, GridConfig(40, 40, 0.25))  # the map's centre at the world's origin
    maps = [RNRMap(m, n, frame, np.zeros((4, 4), np.uint8), (0.0, 0.0), 0.25, {}) for m, n in
            ((M, N), (torch.rot90(M, 1, dims=(-2, -1)), torch.rot90(N, 1, dims=(-2, -1))))]
    query = (torch.randn(4, 32, 32), (torch.rand(32, 32) > 0.5).float())
    with torch.no_grad():
        for turns in (4, 1):
            H, H_turned = (CorrelationLocalizer(None, net, m, turns=turns, query_precision="float32").global_heatmap(query).logits
                           for m in maps)
            # H holds grid points (Heatmap.pose_of): point (u, v) turns to (U - v, u), one row past the array's turn
            # (the map's edge rows aside, where F_E's padding falls one row apart)
            turned = torch.rot90(H, 1, dims=(-2, -1)).roll(9, dims=0)
            same = torch.allclose(H_turned[:, 3:-2, 2:-2], turned[:, 2:-3, 2:-2], atol=1e-4)
            assert same == (turns == 4)
        loc = CorrelationLocalizer(None, net, maps[0], turns=4, query_precision="float32")  # a window scores as the global search
        lo, hi = np.array([-1.0, -0.5]), np.array([1.0, 0.75])
        W, G = loc.window_heatmap(query, lo, hi, 1.0, 0.3), loc.global_heatmap(query)
        bins = (W.r0 + np.arange(W.logits.shape[0])) % 36
        assert torch.allclose(W.logits, G.logits[bins][:, W.u0:W.u0 + W.logits.shape[1], W.v0:W.v0 + W.logits.shape[2]],
                              atol=1e-4)


def test_the_channels_last_copy_scores_as_the_network_and_leaves_the_caller_s_network_alone():
    """The localizer runs a channels-last copy of the networks (faster convolutions on the CPU): its heatmaps,
    global and windowed, are the default layout's to float precision, and the net it was given (one being
    trained, say) keeps its own layout and weights."""
    from workbench.localization.localizer import CorrelationLocalizer
    from workbench.localization.network import LocalizerConfig, LocalizerNet
    from workbench.rnrmap.mapfile import RNRMap

    torch.manual_seed(3)
    net = LocalizerNet(LocalizerConfig(latent_dim=4, feature_dim=4, widths=(4, 6, 8)))
    before = {k: v.clone() for k, v in net.state_dict().items()}
    M, N = torch.randn(4, 48, 40), (torch.rand(48, 40) > 0.3).float()
    rnrmap = RNRMap(M, N, MapFrame(-6.0, -5.0, GridConfig(48, 40, 0.25)), np.zeros((4, 4), np.uint8), (0.0, 0.0), 0.25, {})
    query = (torch.randn(4, 32, 32), (torch.rand(32, 32) > 0.5).float())
    fast, plain = (CorrelationLocalizer(None, net, rnrmap, channels_last=c, query_precision="float32") for c in (True, False))
    assert fast.net is not net and plain.net is net
    assert fast.net.f_q.d0[0].weight.is_contiguous(memory_format=torch.channels_last)
    lo, hi = np.array([-1.0, -0.5]), np.array([1.0, 0.75])
    with torch.no_grad():
        G_fast, G_plain = fast.global_heatmap(query).logits, plain.global_heatmap(query).logits
        W_fast, W_plain = (loc.window_heatmap(query, lo, hi, 1.0, 0.3).logits for loc in (fast, plain))
    spread = G_plain.std()  # how much the scores vary over the map: a wrong copy would err by about this
    assert spread > 0
    assert (G_fast - G_plain).abs().max() < 1e-3 * spread and (W_fast - W_plain).abs().max() < 1e-3 * spread
    for k, v in net.state_dict().items():
        assert v.is_contiguous() and torch.equal(v, before[k]), k


def test_the_cpu_s_bfloat16_instructions_are_read_from_its_flags(tmp_path):
    """`auto` runs F_q in bfloat16 only where the CPU multiplies it natively: elsewhere it would be slower."""
    from workbench.localization.precision import cpu_has_native_bf16, query_dtype

    zen4, older = tmp_path / "zen4", tmp_path / "older"
    zen4.write_text("processor\t: 0\nflags\t\t: fpu avx2 avx512f avx512_bf16 avx512_vnni\n")
    older.write_text("processor\t: 0\nflags\t\t: fpu avx2 avx512f avx512_vnni\nbugs\t\t: avx512_bf16\n")
    assert cpu_has_native_bf16(zen4) and not cpu_has_native_bf16(older)
    assert not cpu_has_native_bf16(tmp_path / "absent")
    assert query_dtype("float32") == torch.float32 and query_dtype("bfloat16") == torch.bfloat16
    with pytest.raises(ValueError, match="query precision"):
        query_dtype("half")


@pytest.mark.parametrize("native", [True, False])
def test_auto_precision_follows_the_cpu(monkeypatch, native):
    from workbench.localization import precision
    from workbench.localization.localizer import CorrelationLocalizer
    from workbench.localization.network import LocalizerConfig, LocalizerNet
    from workbench.rnrmap.mapfile import RNRMap

    monkeypatch.setattr(precision, "cpu_has_native_bf16", lambda: native)
    net = LocalizerNet(LocalizerConfig(latent_dim=4, feature_dim=4, widths=(4, 4, 4)))
    rnrmap = RNRMap(torch.randn(4, 40, 40), torch.ones(40, 40), MapFrame(-5.0, -5.0, GridConfig(40, 40, 0.25)),
                    np.zeros((4, 4), np.uint8), (0.0, 0.0), 0.25, {})
    loc = CorrelationLocalizer(None, net, rnrmap)
    expected = torch.bfloat16 if native else torch.float32
    assert loc.query_dtype == expected and loc.net.f_q.out.weight.dtype == expected
    assert loc.net.f_k.out.weight.dtype == torch.float32 and net.f_q.out.weight.dtype == torch.float32


def test_the_window_s_quarter_turns_by_rot90_give_f_q_on_every_heading_turned_by_eq_7():
    """A window's bins b + j R / 4 are taken from F_q on the residues' queries turned by rot90, not by eq. 7 again:
    the features must be those of F_q on the queries eq. 7 turns to each heading, averaged over quarter turns."""
    from workbench.localization.localizer import CorrelationLocalizer
    from workbench.localization.network import LocalizerConfig, LocalizerNet
    from workbench.localization.query import rotated_queries
    from workbench.rnrmap.mapfile import RNRMap
    from workbench.rnrmap.registration import observed

    torch.manual_seed(5)
    net = LocalizerNet(LocalizerConfig(latent_dim=4, feature_dim=4, widths=(4, 6, 8)))
    rnrmap = RNRMap(torch.randn(4, 40, 40), torch.ones(40, 40), MapFrame(-5.0, -5.0, GridConfig(40, 40, 0.25)),
                    np.zeros((4, 4), np.uint8), (0.0, 0.0), 0.25, {})
    loc = CorrelationLocalizer(None, net, rnrmap, query_precision="float32")
    N = torch.zeros(32, 32)
    N[4:20, 10:28] = torch.rand(16, 18) + 0.1  # an off-centre view, so that a wrong turn moves it
    query = (torch.randn(4, 32, 32), N)
    bins = np.array([34, 35, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10])  # a window across bin 0 and a quarter turn
    with torch.no_grad():
        got = loc._query_features(query, bins)
        M_r, N_r = rotated_queries(*query, loc.angles[torch.from_numpy(bins)])
        want = []
        for r in bins:  # each heading's features: F_q on its four quarter turns' eq. 7 queries, turned back
            turned = [rotated_queries(*query, loc.angles[[(r + k * 9) % 36]]) for k in range(4)]
            feats = [torch.rot90(loc.net.query_features(*t), -k, dims=(-2, -1)) for k, t in enumerate(turned)]
            want.append(sum(feats) / 4)
        want = torch.cat(want)
    seen = observed(N_r)[:, None].expand_as(got)
    assert want[seen].abs().max() > 0.01
    assert torch.allclose(got[seen], want[seen], atol=1e-4)


def test_a_frame_registered_egocentrically_and_rotated_matches_its_own_world_map(sample_session):
    """The chain query map -> eq. 7 rotation -> correlation lands on the camera's cell and heading bin,
    with the raw codes as features (no learned network in the way)."""
    from workbench.localization.query import headings, query_map, rotated_queries
    from workbench.rnrmap.checkpoint import load_checkpoint, shipped
    from workbench.rnrmap.dataset import load_scene
    from workbench.rnrmap.registration import normalized, observed

    enc, _ = load_checkpoint(shipped("rnrmap++"))
    scene = load_scene(sample_session, every=6)
    for k in range(0, scene.rgb.shape[0], 2):
        rgb, T = scene.rgb[k:k + 1].float() / 255, scene.T[k].double().numpy()
        x, y, yaw = planar_pose(T)
        frame = MapFrame.centred_on(x + 1.3, y - 0.7, enc.config.grid)
        with torch.no_grad():
            S, N = enc.local_maps(rgb, scene.depth[k:k + 1], scene.K[k:k + 1], scene.T[k:k + 1], frame)
            M_q, N_q = query_map(enc, rgb, scene.depth[k:k + 1], scene.K[k:k + 1], T)
            M_r, N_r = rotated_queries(M_q, N_q, headings(36))
            scores = KeySpectrum(normalized(S, N)[0] * observed(N[0]), 32).correlate(M_r * observed(N_r)[:, None])
        r, rest = divmod(int(scores.argmax()), 128 * 128)
        i, j = divmod(rest, 128)
        cu, cv = frame.cell_coords(torch.tensor([x, y])).tolist()
        assert abs(i - cu) <= 2.5 and abs(j - cv) <= 2.5
        assert abs((r * 10 - math.degrees(yaw) + 180) % 360 - 180) <= 15


def test_planar_pose_and_the_egocentric_camera():
    yaw = 0.7
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    # optical frame (x right, y down, z forward) of a level camera heading `yaw`, 0.5 m up
    T[:3, :3] = np.column_stack([[s, -c, 0], [0, 0, -1], [c, s, 0]])
    T[:3, 3] = [2.0, -1.0, 0.5]
    assert np.allclose(planar_pose(T), [2.0, -1.0, yaw])
    E = egocentric(T)
    assert np.allclose(planar_pose(E), [0, 0, 0]) and E[2, 3] == pytest.approx(0.5)
    a, b = np.array([1.0, 2.0, 3.0]), np.array([-0.5, 4.0, -2.9])
    assert np.allclose(compose(a, between(a, b)), b)


def test_motion_model_is_centred_on_the_odometry_and_spreads_with_distance():
    rng = np.random.default_rng(0)
    start = np.tile([1.0, 1.0, math.pi / 2], (4000, 1))
    d = np.array([0.5, 0.0, 0.2])
    moved = sample_motion(start, d, MotionNoise(0.05, 0.05, 0.05, 0.05), rng)
    assert np.allclose(weighted_mean(moved, np.full(4000, 1 / 4000)), compose(start[0], d), atol=0.02)
    far = sample_motion(start, np.array([2.0, 0, 0]), MotionNoise(0.05, 0.05, 0.05, 0.05), rng)
    assert far[:, :2].std(0).sum() > 2 * moved[:, :2].std(0).sum()
    back = sample_motion(start, np.array([-0.5, 0, 0]), MotionNoise(0.01, 0.01, 0.01, 0.01), rng)
    assert np.allclose(back[:, :2].mean(0), [1.0, 0.5], atol=0.02)  # backwards is not half a turn
    # the camera 0.12 m ahead of the axle, the robot turning 17 deg on the spot (every 6th frame): the
    # camera slides 3.5 cm sideways; the heading must spread like a 17-degree turn's, not a 90-degree one's
    turn = sample_motion(start, np.array([-0.005, -0.035, -0.3]), MotionNoise(0.05, 0.05, 0.05, 0.05), rng)
    spread = np.std(wrap_angle(turn[:, 2] - (math.pi / 2 - 0.3)))
    assert spread < math.radians(6)


def test_systematic_resampling_and_the_circular_mean():
    rng = np.random.default_rng(1)
    w = np.array([0.7, 0.1, 0.1, 0.1])
    counts = np.bincount(systematic_resample(np.repeat(w, 250) / 250, rng) // 250, minlength=4)
    assert counts[0] == pytest.approx(700, abs=2)
    p = np.array([[0, 0, math.radians(179)], [2, 0, math.radians(-179)]])
    est = weighted_mean(p, np.array([0.5, 0.5]))
    assert est[0] == pytest.approx(1.0) and abs(abs(est[2]) - math.pi) < 1e-6


def _peak(frame: MapFrame, pose: tuple[float, float, float], R: int = 36, height: float = 12.0) -> Heatmap:
    """A heatmap with one Gaussian peak at pose (the placement a perfect localizer would score best)."""
    U, V = frame.grid.size_u, frame.grid.size_v
    s = frame.grid.cell_m
    i = (pose[0] - frame.origin_x) / s
    j = (pose[1] - frame.origin_y) / s
    r = pose[2] / (2 * math.pi / R)
    uu, vv = torch.meshgrid(torch.arange(U, dtype=torch.float32), torch.arange(V, dtype=torch.float32), indexing="ij")
    rr = torch.arange(R, dtype=torch.float32)[:, None, None]
    dr = torch.remainder(rr - r + R / 2, R) - R / 2
    logits = height * torch.exp(-((uu - i) ** 2 + (vv - j) ** 2) / 8 - dr ** 2 / 2)
    return Heatmap(logits, 0, 0, 0, R, frame)


class FakeLocalizer:
    """Stands in for CorrelationLocalizer: the heatmap of wherever the robot truly is."""

    def __init__(self, frame: MapFrame) -> None:
        self.frame = frame
        self.where = (0.0, 0.0, 0.0)
        self.decoy: tuple[float, float, float] | None = None  # a look-alike place, matching 12 logits better than the truth

    def encode(self, *args):
        return None

    def codes(self, *args):
        return None

    def combine(self, codes, placed):
        return None

    def global_heatmap(self, query):
        H = _peak(self.frame, self.where)
        if self.decoy is not None:
            H.logits = torch.maximum(H.logits, _peak(self.frame, self.decoy, height=24.0).logits)
        return H

    def window_heatmap(self, query, lo, hi, yaw, half):
        H = self.global_heatmap(query)
        s = self.frame.grid.cell_m
        u0, v0 = int((lo[0] - self.frame.origin_x) / s), int((lo[1] - self.frame.origin_y) / s)
        u1, v1 = int((hi[0] - self.frame.origin_x) / s) + 2, int((hi[1] - self.frame.origin_y) / s) + 2
        return Heatmap(H.logits[:, u0:u1, v0:v1], u0, v0, 0, H.R, self.frame)

    def window_cells(self, lo, hi):
        s = self.frame.grid.cell_m
        return int(((hi[0] - lo[0]) / s + 3) * ((hi[1] - lo[1]) / s + 3))


@pytest.mark.parametrize("recovery", ["inject", "rival"])
def test_the_filter_tracks_then_finds_a_kidnapped_robot_again(recovery):
    errors = _kidnap_errors(FilterConfig(recovery=recovery))
    assert errors[0] > 2.0 and frames_to_recover(np.array(errors), 0) <= 3
    without_recovery = _kidnap_errors(FilterConfig(recovery=recovery, recovery_drop=math.inf, global_check_every=0))
    assert min(without_recovery) > 2.0  # what recovery is for: the plain filter stays where it was
    periodic_only = _kidnap_errors(FilterConfig(recovery=recovery, recovery_drop=math.inf, global_check_every=5))
    assert frames_to_recover(np.array(periodic_only), 0) is not None  # the periodic global check finds it too


def _kidnap_errors(cfg) -> list[float]:
    from workbench.localization.methods import CorrelationFilter, Observation

    frame = MapFrame(-8.0, -8.0, GridConfig(64, 64, 0.25))
    loc = FakeLocalizer(frame)
    pf = CorrelationFilter(loc, 300, np.random.default_rng(0), cfg)
    obs = Observation(None, None, None, np.eye(4))
    pose = np.array([-3.0, -2.0, 0.3])
    loc.where = tuple(pose)
    assert np.hypot(*(pf.start(obs, None).estimate[:2] - pose[:2])) < 0.3  # global initialisation
    step = np.array([0.1, 0.0, 0.02])
    for _ in range(15):
        pose = compose(pose, step)
        loc.where = tuple(pose)
        est = pf.step(obs, step).estimate
        assert np.hypot(*(est[:2] - pose[:2])) < 0.3
    pose = np.array([4.0, 3.0, -2.0])  # carried off, the odometry says nothing
    loc.where = tuple(pose)
    return [np.hypot(*(pf.step(obs, np.zeros(3)).estimate[:2] - pose[:2])) for _ in range(12)]


def test_a_rival_must_keep_out_matching_the_cloud_where_the_odometry_carries_it():
    """Injecting moves the cloud to wherever the global best out-matched it on 3 consecutive frames; a
    rival must keep out-matching it along the odometry. A look-alike view matches some other place, and
    the next view another one (a mirrored corridor runs the other way)."""
    errors, rivals = _look_alike_errors("rival")
    assert max(errors) < 0.3
    assert rivals >= 2  # it was considered, not missed
    assert max(_look_alike_errors("inject")[0]) > 2.0  # the other recovery is taken away


def test_look_alikes_that_come_and_go_are_not_injected_when_the_confirmations_must_agree():
    """A kidnapped robot's true place is the global best frame after frame, where the odometry carries it;
    look-alike views beat the cloud at a different place each time (FilterConfig.confirm_radius_m)."""
    assert max(_look_alike_errors("inject", confirm_radius_m=1.0)[0]) < 0.3
    assert max(_look_alike_errors("inject", confirm_radius_m=0.0)[0]) > 2.0  # without the test: injected
    kidnapped = _kidnap_errors(FilterConfig(confirm_radius_m=1.0))  # the kidnapped robot is still found
    assert kidnapped[0] > 2.0 and frames_to_recover(np.array(kidnapped), 0) <= 3


def test_an_unknown_recovery_is_refused():
    with pytest.raises(ValueError, match="rival"):
        FilterConfig(recovery="rivals")


def _look_alike_errors(recovery: str, confirm_radius_m: float = 0.0) -> tuple[list[float], int]:
    from workbench.localization.methods import CorrelationFilter, Observation

    frame = MapFrame(-8.0, -8.0, GridConfig(64, 64, 0.25))
    loc = FakeLocalizer(frame)
    pf = CorrelationFilter(loc, 300, np.random.default_rng(0), FilterConfig(global_check_every=1, recovery=recovery,
                                                                              confirm_radius_m=confirm_radius_m))
    obs = Observation(None, None, None, np.eye(4))
    pose = np.array([-3.0, -2.0, 0.3])
    loc.where = tuple(pose)
    pf.start(obs, pose)
    step = np.array([0.1, 0.0, 0.02])
    errors, rivals = [], 0
    for k in range(30):
        pose = compose(pose, step)
        loc.where = tuple(pose)
        loc.decoy = [(4.0, 3.0, -2.0), (3.0, 4.0, 1.0), (5.0, -3.0, 2.5), (-4.0, 5.0, 0.0)][k - 5] if 5 <= k < 9 else None
        errors.append(np.hypot(*(pf.step(obs, step).estimate[:2] - pose[:2])))
        rivals += pf.rival is not None
    return errors, rivals


def test_a_given_start_is_kept_while_a_look_alike_outscores_it_for_a_few_frames():
    """Started at a known pose (--start, --start-from-truth), the score averages start from the cloud's own
    window: seeded with the map's best, which a look-alike held here, the next frames read as a collapse and
    the cloud was injected into the look-alike 3 frames in (a corridor driven from its true start)."""
    from workbench.localization.methods import CorrelationFilter, Observation

    frame = MapFrame(-8.0, -8.0, GridConfig(64, 64, 0.25))
    loc = FakeLocalizer(frame)
    pf = CorrelationFilter(loc, 300, np.random.default_rng(0), FilterConfig())
    obs = Observation(None, None, None, np.eye(4))
    pose = np.array([-3.0, -2.0, 0.3])
    loc.where, loc.decoy = tuple(pose), (4.0, 3.0, -2.0)  # the corridor turned about: it matches 12 logits better
    pf.start(obs, pose)
    step = np.array([0.1, 0.0, 0.02])
    errors = []
    for k in range(20):
        pose = compose(pose, step)
        loc.where = tuple(pose)
        if k == 6:
            loc.decoy = None  # the views that matched elsewhere have passed
        errors.append(np.hypot(*(pf.step(obs, step).estimate[:2] - pose[:2])))
    assert max(errors) < 0.3


class SingleFrameLookAlike(FakeLocalizer):
    """A look-alike that only single frames see: the query map of several frames tells it from the truth."""

    def combine(self, codes, placed):
        return {"frames": len(codes)}  # a new object each time, as a real query map is

    def global_heatmap(self, query):
        decoy, self.decoy = self.decoy, (self.decoy if query is None or query["frames"] == 1 else None)
        H = super().global_heatmap(query)
        self.decoy = decoy
        return H


def _following_look_alike_errors(full_query_gap: float | None) -> list[float]:
    from workbench.localization.methods import CorrelationFilter, Observation

    frame = MapFrame(-8.0, -8.0, GridConfig(64, 64, 0.25))
    loc = SingleFrameLookAlike(frame)
    pf = CorrelationFilter(loc, 300, np.random.default_rng(0), FilterConfig(global_check_every=1,
                                                                              full_query_gap=full_query_gap))
    obs = Observation(None, None, None, np.eye(4))
    pose, decoy = np.array([-3.0, -2.0, 0.3]), np.array([4.0, 3.0, -2.0])
    loc.where = tuple(pose)
    pf.start(obs, pose)
    step = np.array([0.1, 0.0, 0.02])
    errors = []
    for k in range(20):
        pose, decoy = compose(pose, step), compose(decoy, step)
        loc.where, loc.decoy = tuple(pose), (tuple(decoy) if k >= 5 else None)
        errors.append(np.hypot(*(pf.step(obs, step).estimate[:2] - pose[:2])))
    return errors


def test_a_look_alike_that_follows_the_odometry_on_single_frames_is_not_injected_while_the_full_query_disagrees():
    """A room turned by 90 degrees moves with the odometry as the truth does, so the confirmations agree;
    the query map of three frames does not see it, and the cloud's score never collapsed
    (FilterConfig.full_query_gap)."""
    assert max(_following_look_alike_errors(7.0)) < 0.3
    assert max(_following_look_alike_errors(None)) > 2.0  # without the test: injected there


def test_heatmap_reads_probabilities_at_particles_inside_and_outside_a_window():
    frame = MapFrame(0.0, 0.0, GridConfig(32, 32, 0.25))
    logits = torch.zeros(3, 4, 5)
    logits[1, 2, 3] = 5.0
    H = Heatmap(logits, 10, 20, 35, 36, frame)  # headings 350, 0, 10 degrees
    lp = H.log_probs()
    at = H.log_prob_at(np.array([[12 * 0.25, 23 * 0.25, 0.0], [12.5 * 0.25, 23 * 0.25, 0.0], [0.0, 0.0, 0.0]]))
    assert at[0] == pytest.approx(lp[1, 2, 3])
    assert at[1] == pytest.approx(0.5 * (lp[1, 2, 3] + lp[1, 3, 3]))
    assert at[2] < lp.min()  # outside the window: below everything inside
    assert np.allclose(H.best(), [12 * 0.25, 23 * 0.25, 0.0])
    # raw logits compare across windows (the rival test): a sub-window reads the same values inside it
    sub = Heatmap(logits[:, 1:, 2:], 11, 22, 35, 36, frame)
    inside = np.array([[12 * 0.25, 23 * 0.25, 0.0], [11.5 * 0.25, 22.25 * 0.25, math.radians(355)]])
    assert np.allclose(sub.logits_at(inside), H.logits_at(inside), atol=1e-5)
    assert H.logits_at(inside[:1])[0] == pytest.approx(5.0)


def test_kidnapping_cuts_to_a_far_frame_without_odometry():
    n = 40
    truth = np.column_stack([np.linspace(0, 8, n), np.zeros(n), np.zeros(n)])
    r = Replay([None] * n, [int(k * 1e8) for k in range(n)], truth, np.tile([0.2, 0, 0], (n, 1)), "test", None)
    k = kidnapped(r, 1.0)  # at frame 10 (x = 2.05 m), to the first frame 3 m away
    assert k.kidnap["at_frame"] == 10 and k.kidnap["distance_m"] >= 3.0
    assert np.allclose(k.increments[10], 0) and len(k.truth) < n
    assert frames_to_recover(np.array([0.1] * 10 + [3.0] * 4 + [0.2] * 6), 10) == 4
    assert frames_to_recover(np.array([0.1] * 10 + [3.0] * 10), 10) is None


def _room(res: float = 0.05) -> tuple[np.ndarray, tuple[float, float]]:
    """Occupancy (Y, X) of a 12 x 10 m room with a wall jutting in (not symmetric), seen from inside: its
    floor free, its walls occupied, the rest never seen."""
    from workbench.rnrmap.mapfile import OCC_FREE, OCC_OCCUPIED

    n = int(16 / res)
    occ = np.zeros((n, n), np.uint8)
    cell = lambda x: int((x + 8.0) / res)  # noqa: E731
    occ[cell(-5):cell(5), cell(-6):cell(6)] = OCC_FREE
    for x0, x1, y0, y1 in ((-6, 6, -5, -4.95), (-6, 6, 4.95, 5), (-6, -5.95, -5, 5), (5.95, 6, -5, 5), (1, 1.05, -5, 1)):
        occ[cell(y0):cell(y1) + 1, cell(x0):cell(x1) + 1] = OCC_OCCUPIED
    return occ, (-8.0, -8.0)


def _depth_view(occ: np.ndarray, origin: tuple[float, float], pose: np.ndarray, res: float = 0.05):
    """A Kinect-like depth image (1, 60, 80) of walls as tall as the room, from a camera 0.5 m above the floor
    at a planar pose, looking level; its K (1, 3, 3) and camera pose T (4, 4) (optical frame)."""
    from workbench.rnrmap.mapfile import OCC_OCCUPIED

    h, w, f = 60, 80, 60.0
    K = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1]], np.float32)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    fwd, right = np.array([c, s]), np.array([s, -c])
    depth = np.zeros((h, w), np.float32)
    t = np.arange(0.05, 6.0, 0.01)
    for u in range(w):
        a = (u + 0.5 - K[0, 2]) / f
        p = pose[:2] + t[:, None] * (fwd + a * right)
        ix, iy = ((p[:, 0] - origin[0]) / res).astype(int), ((p[:, 1] - origin[1]) / res).astype(int)
        hit = np.flatnonzero(occ[iy, ix] == OCC_OCCUPIED)
        if len(hit):
            depth[:, u] = t[hit[0]]
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = [s, -c, 0], [0, 0, -1], [c, s, 0]
    T[:3, 3] = [pose[0], pose[1], 0.5]
    return torch.from_numpy(depth)[None], torch.from_numpy(K)[None], T


class _MappedLocalizer(FakeLocalizer):
    """FakeLocalizer with a map whose occupancy is the room (what DepthScan reads)."""

    def __init__(self, frame: MapFrame) -> None:
        from types import SimpleNamespace

        super().__init__(frame)
        occ, origin = _room()
        self.map = SimpleNamespace(occupancy=torch.from_numpy(occ), occupancy_origin=origin, occupancy_resolution_m=0.05)


def test_the_depth_scan_scores_walls_above_unseen_cells_above_free_floor_and_peaks_at_the_pose():
    from workbench.localization.depth_scan import DepthScan
    from workbench.localization.methods import Observation

    loc = _MappedLocalizer(MapFrame(-8.0, -8.0, GridConfig(64, 64, 0.25)))
    scan = DepthScan(loc.map)
    on_wall, unseen, free = scan.log_likelihood(np.array([[0.0, 0.0]]), np.array([[-6.0, 0.0, 0], [-7.0, 0, 0], [0, 0, 0]]))
    assert on_wall > unseen > free
    pose = np.array([-3.0, -2.0, 0.3])
    obs = Observation(None, *_depth_view(*_room(), pose))
    points = scan.points(obs)
    assert len(points) > 50
    # off the pose across the wall it sees, turned, elsewhere in the room: worse; along that wall the scan
    # cannot tell (the heatmap and the motion must)
    offsets = np.array([[0, 0, 0], [0.3, 0, 0], [-0.3, 0, 0], [0.2, 0.2, 0], [0, 0, math.radians(10)], [4, 3, -2.3]])
    ll = scan.log_likelihood(points, pose + offsets)
    assert ll[0] > ll[1:].max() + 0.2
    assert scan.log_likelihood(points, pose + np.array([[0, -0.3, 0]]))[0] == pytest.approx(ll[0], abs=0.05)


def test_the_depth_term_keeps_the_filter_where_look_alike_heatmaps_would_pull_it():
    """The same look-alike places as above, which pull the injecting filter away: with the depth image weighed
    on the map's occupancy (FilterConfig.depth_weight), the places whose walls do not fit the view lose.
    (The confirmations' agreement test is off: it turns these look-alikes away by itself.)"""
    from workbench.localization.methods import CorrelationFilter, Observation

    errors = {}
    for weight in (0.0, 20.0):
        frame = MapFrame(-8.0, -8.0, GridConfig(64, 64, 0.25))
        loc = _MappedLocalizer(frame)
        pf = CorrelationFilter(loc, 300, np.random.default_rng(0), FilterConfig(global_check_every=1, depth_weight=weight,
                                                                                     confirm_radius_m=0.0))
        pose = np.array([-3.0, -2.0, 0.3])
        loc.where = tuple(pose)
        pf.start(Observation(None, *_depth_view(*_room(), pose)), pose)
        step = np.array([0.1, 0.0, 0.02])
        errors[weight] = []
        for k in range(30):
            pose = compose(pose, step)
            loc.where = tuple(pose)
            loc.decoy = [(4.0, 3.0, -2.0), (3.0, 4.0, 1.0), (5.0, -3.0, 2.5), (-4.0, 4.0, 0.0)][k - 5] if 5 <= k < 9 else None
            est = pf.step(Observation(None, *_depth_view(*_room(), pose)), step).estimate
            errors[weight].append(np.hypot(*(est[:2] - pose[:2])))
    assert max(errors[0.0]) > 2.0  # taken away without it
    assert max(errors[20.0]) < 0.3


def test_the_tracking_window_holds_every_particle_s_cells_and_heading_bins_and_no_more_headings():
    """The window is F_q's cost while tracking: it must hold the cells and the two heading bins each particle
    is read between (trilinear), for clouds of any spread and heading (across 0 too), and no wider in heading
    than that: a cloud within 10 degrees of its heading is scored on 5 bins (20 of F_q's queries, not 28)."""
    from workbench.localization.localizer import CorrelationLocalizer
    from workbench.localization.methods import CorrelationFilter
    from workbench.localization.network import LocalizerConfig, LocalizerNet
    from workbench.rnrmap.mapfile import RNRMap

    torch.manual_seed(1)
    net = LocalizerNet(LocalizerConfig(latent_dim=4, feature_dim=4, widths=(4, 4, 4)))
    rnrmap = RNRMap(torch.randn(4, 64, 64), torch.ones(64, 64), MapFrame(-8.0, -8.0, GridConfig(64, 64, 0.25)),
                    np.zeros((4, 4), np.uint8), (0.0, 0.0), 0.25, {})
    filt = CorrelationFilter(CorrelationLocalizer(None, net, rnrmap, query_precision="float32"), 200,
                             np.random.default_rng(0))
    query = (torch.randn(4, 32, 32), (torch.rand(32, 32) > 0.5).float())
    rng = np.random.default_rng(3)
    for trial in range(40):
        spread = math.radians(rng.uniform(0.5, 60.0))
        yaw = rng.uniform(-math.pi, math.pi) if trial % 4 else rng.choice([0.0, math.pi, -math.pi + 1e-3])
        n = filt.pf.n
        filt.pf.particles = np.column_stack([rng.uniform(-2.0, 1.0, n), rng.uniform(-1.0, 2.5, n),
                                             wrap_angle(yaw + rng.uniform(-spread, spread, n))])
        filt.pf.weights = np.full(n, 1.0 / n)
        with torch.no_grad():
            H, search = filt._heatmap(filt.pf, query)
        assert search == "window"
        A, su, sv = H.logits.shape
        step = 2 * math.pi / H.R
        fr = (np.mod(filt.pf.particles[:, 2], 2 * math.pi) / step - H.r0) % H.R
        fu = (filt.pf.particles[:, 0] - H.frame.origin_x) / H.frame.grid.cell_m - H.u0
        fv = (filt.pf.particles[:, 1] - H.frame.origin_y) / H.frame.grid.cell_m - H.v0
        assert (np.floor(fr) >= 0).all() and (np.floor(fr) + 1 < A).all(), (trial, A, fr.min(), fr.max())
        assert (fu >= 0).all() and (np.floor(fu) + 1 < su).all() and (fv >= 0).all() and (np.floor(fv) + 1 < sv).all()
        assert np.isfinite(H.log_prob_at(filt.pf.particles)).all()
        if filt.pf.spread()[3] <= math.radians(10):
            assert A == 5, (trial, A)
