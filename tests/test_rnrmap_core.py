"""RNR-Map++ numerics: registration against a naive loop, fusion, rotation (eq. 7), standardisation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from workbench.rnrmap.camera import backproject, positional_encoding, ray_depth, standard_size, standardize
from workbench.rnrmap.config import GridConfig, ModelConfig
from workbench.rnrmap.decoder import Decoder
from workbench.rnrmap.encoder import Encoder
from workbench.rnrmap.registration import MapFrame, fuse, normalized, observed, register, rotate_map


def naive_register(latents, beta, points, valid, frame):
    """Eq. 2/4 cell by cell, the slow obvious way."""
    B, D, h, w = latents.shape
    U, V, s = frame.grid.size_u, frame.grid.size_v, frame.grid.cell_m
    S = torch.zeros(B, D, U, V, dtype=torch.float64)
    N = torch.zeros(B, U, V, dtype=torch.float64)
    for b in range(B):
        for i in range(h):
            for j in range(w):
                if not valid[b, i, j]:
                    continue
                u = math.floor((float(points[b, i, j, 0]) - frame.origin_x) / s)
                v = math.floor((float(points[b, i, j, 1]) - frame.origin_y) / s)
                if 0 <= u < U and 0 <= v < V:
                    S[b, :, u, v] += float(beta[b, i, j]) * latents[b, :, i, j].double()
                    N[b, u, v] += float(beta[b, i, j])
    return S, N


def test_register_matches_the_naive_loop():
    g = torch.Generator().manual_seed(0)
    grid = GridConfig(16, 12, 0.25)
    frame = MapFrame(-2.0, -1.5, grid)
    lat = torch.randn(2, 5, 7, 9, generator=g)
    beta = torch.rand(2, 7, 9, generator=g)
    pts = torch.rand(2, 7, 9, 3, generator=g) * 5 - 2.5  # some fall outside the grid
    valid = torch.rand(2, 7, 9, generator=g) > 0.2
    S, N = register(lat, beta, pts, valid, frame)
    S_ref, N_ref = naive_register(lat, beta, pts, valid, frame)
    assert torch.allclose(S.double(), S_ref, atol=1e-5) and torch.allclose(N.double(), N_ref, atol=1e-6)


def test_fusion_is_the_mask_weighted_average():
    grid = GridConfig(4, 4, 1.0)
    frame = MapFrame(0.0, 0.0, grid)
    lat = torch.tensor([[[[1.0]], [[0.0]]], [[[0.0]], [[1.0]]]])  # two frames, D = 2, one pixel each
    pts = torch.tensor([[[[1.5, 2.5, 0.0]]], [[[1.5, 2.5, 1.0]]]])
    beta = torch.tensor([[[3.0]], [[1.0]]])
    S, N = fuse(*register(lat, beta, pts, torch.ones(2, 1, 1, dtype=torch.bool), frame))
    M = normalized(S, N)
    assert N[1, 2] == 4.0 and torch.allclose(M[:, 1, 2], torch.tensor([0.75, 0.25]))
    assert (N.sum() == 4.0) and M[:, 0, 0].abs().sum() == 0


def test_rotate_map_quarter_turn_moves_x_to_y_and_keeps_weights():
    U = V = 9
    M = torch.zeros(1, 2, U, V)
    N = torch.zeros(1, U, V)
    M[0, :, 7, 4] = torch.tensor([1.0, -1.0])  # 3 cells along +x (u) from the centre cell (4, 4)
    N[0, 7, 4] = 2.0
    M_r, N_r = rotate_map(M, N, math.pi / 2)  # counter-clockwise: +x goes to +y
    assert torch.argmax(N_r[0]).item() == 4 * V + 7
    assert torch.isclose(N_r.sum(), torch.tensor(2.0), atol=1e-4)
    assert torch.allclose(M_r[0, :, 4, 7], torch.tensor([1.0, -1.0]), atol=1e-4)
    M_0, N_0 = rotate_map(M, N, 0.0)
    assert torch.allclose(N_0, N, atol=1e-6) and torch.allclose(M_0, M, atol=1e-5)


def test_rotate_map_by_quarter_turns_is_rot90_and_leaks_no_weight_beside_the_view():
    """cos(pi / 2) is -4e-8 in float: unsnapped, the cells beside an observed one got weights of that order and
    counted as observed (any positive weight does)."""
    torch.manual_seed(0)
    M, N = torch.randn(1, 3, 32, 32), torch.zeros(1, 32, 32)
    N[0, 4:20, 10:28] = torch.rand(16, 18) + 0.1
    for k in range(4):
        M_r, N_r = rotate_map(M, N, k * math.pi / 2)
        assert torch.equal(observed(N_r), observed(torch.rot90(N, k, dims=(-2, -1))))
        assert torch.allclose(N_r, torch.rot90(N, k, dims=(-2, -1)), atol=1e-6)
        assert torch.allclose(M_r, torch.rot90(M * observed(N)[:, None], k, dims=(-2, -1)), atol=1e-5)


def test_rotate_map_keeps_the_importance_of_codes():
    """Eq. 7: a cell rotated half-way between two cells keeps the weighted mean of their codes."""
    M = torch.zeros(1, 1, 5, 5)
    N = torch.zeros(1, 5, 5)
    M[0, 0, 2, 2], N[0, 2, 2] = 1.0, 9.0
    M[0, 0, 2, 3], N[0, 2, 3] = 3.0, 1.0
    M_r, N_r = rotate_map(M, N, 0.3)
    nz = N_r[0] > 1e-3
    assert float(M_r[0, 0][nz].min()) >= 1.0 - 1e-4 and float(M_r[0, 0][nz].max()) <= 3.0 + 1e-4


def test_standard_size_makes_the_focal_128():
    w, h, K = standard_size(np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]]), 640, 480)
    assert (w, h) == (156, 117) and abs(K[0, 0] - 128) < 0.5 and abs(K[1, 1] - 128) < 0.5
    w, h, _ = standard_size(np.array([[1170.0, 0, 648], [0, 1170.0, 484], [0, 0, 1]]), 1296, 968)  # ScanNet colour
    assert (w, h) == (142, 106)


def test_backprojection_and_positional_encoding():
    K = torch.tensor([[[2.0, 0, 1.0], [0, 2.0, 1.0], [0, 0, 1]]])
    T = torch.eye(4)[None]
    pts = backproject(torch.full((1, 3, 3), 2.0), K, T)
    assert torch.allclose(pts[0, 1, 1], torch.tensor([0.0, 0.0, 2.0]))
    assert torch.allclose(pts[0, 0, 2], torch.tensor([1.0, -1.0, 2.0]))
    pe = positional_encoding(torch.tensor([[0.5, 0.0, -1.0]]), 3)
    assert pe.shape == (1, 18) and torch.isclose(pe[0, 0], torch.sin(torch.tensor(0.5)))


def test_the_encoder_reads_colour_depth_and_gamma_of_each_pixel_s_point_in_the_trained_channel_order():
    """The input is assembled plane by plane for speed; its channels must stay those the shipped weights were
    trained on: r, g, b, depth / 5, then per band k sin(2^k x, y, z) and cos(2^k x, y, z), zero without depth."""
    from workbench.rnrmap.encoder import DEPTH_SCALE_M

    torch.manual_seed(2)
    enc = Encoder(ModelConfig.for_variant("rnrmap++", encoder_width=8, latent_dim=4, pe_bands=3))
    rgb, depth = torch.rand(2, 3, 6, 7), torch.rand(2, 6, 7) * 4 + 0.5
    depth[0, :2] = 0.0
    K = torch.tensor([[[8.0, 0, 3.0], [0, 8.0, 2.5], [0, 0, 1]]]).expand(2, 3, 3)
    T = torch.eye(4).repeat(2, 1, 1)
    T[1, :3, 3] = torch.tensor([1.0, -2.0, 0.6])
    q = backproject(depth, K, T)
    pe = [f(2.0 ** k * q) for k in range(3) for f in (torch.sin, torch.cos)]
    expected = torch.cat([rgb.permute(0, 2, 3, 1), depth[..., None] / DEPTH_SCALE_M,
                          torch.cat(pe, -1) * (depth > 0)[..., None]], -1).permute(0, 3, 1, 2)
    x = enc.inputs(rgb, depth, K, T)
    assert x.shape == (2, 4 + 18, 6, 7) and torch.equal(x, expected)
    assert (x[0, 4:, :2] == 0).all() and (x[0, 4:, 2:] != 0).any()
    plain = Encoder(ModelConfig.for_variant("rnrmap", encoder_width=8, latent_dim=4))  # no gamma(q): colour and depth
    assert torch.equal(plain.inputs(rgb, depth, K, T), expected[:, :4])
    # gradients reach the pose and the colour through the written planes, as through the formula
    T_grad, rgb_grad = T.clone().requires_grad_(), rgb.clone().requires_grad_()
    weights = torch.randn(2, 22, 6, 7)
    (enc.inputs(rgb_grad, depth, K, T_grad) * weights).sum().backward()
    q_ref = backproject(depth, K, T_ref := T.clone().requires_grad_())
    rgb_ref = rgb.clone().requires_grad_()
    pe_ref = [f(2.0 ** k * q_ref) for k in range(3) for f in (torch.sin, torch.cos)]
    formula = torch.cat([rgb_ref.permute(0, 2, 3, 1), depth[..., None] / DEPTH_SCALE_M,
                         torch.cat(pe_ref, -1) * (depth > 0)[..., None]], -1).permute(0, 3, 1, 2)
    (formula * weights).sum().backward()
    assert torch.allclose(T_grad.grad, T_ref.grad, rtol=1e-5, atol=1e-5) and T_grad.grad.abs().max() > 0
    assert torch.equal(rgb_grad.grad, rgb_ref.grad)


@pytest.mark.parametrize("variant", ["rnrmap", "weight", "pe", "rnrmap++"])
def test_encoder_weights_follow_the_variant(variant):
    cfg = ModelConfig.for_variant(variant, encoder_width=8, latent_dim=4, pe_bands=2)
    enc = Encoder(cfg)
    depth = torch.full((1, 12, 16), 2.0)
    depth[:, :4] = 0.0  # no reading in the top rows
    K = torch.tensor([[[16.0, 0, 7.5], [0, 16.0, 5.5], [0, 0, 1]]])
    lat, beta, pts, valid = enc(torch.rand(1, 3, 12, 16), depth, K, torch.eye(4)[None])
    assert lat.shape == (1, 4, 6, 8) and torch.allclose(lat.norm(dim=1), torch.ones(1, 6, 8), atol=1e-5)
    assert (beta[~valid] == 0).all()
    if cfg.weighted:
        assert torch.isclose(beta.sum(), torch.tensor(1.0), atol=1e-5)  # softmax over the valid pixels
    else:
        assert (beta[valid] == 1).all()  # plain mean of eq. 2


def test_rotate_map_keeps_every_cell_at_softmax_magnitudes():
    """Eq. 4's weights are a softmax over a frame's ~4500 pixels: cells hold weights of about 1e-6 to 1e-4.
    A fixed eps (1e-6) made more than half of a real frame's cells vanish under a 0-degree rotation."""
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(58 * 78, generator=g) * 5.0  # peaked, as trained weight channels are
    beta = torch.softmax(logits, 0).view(1, 58, 78)
    lat = torch.nn.functional.normalize(torch.randn(1, 4, 58, 78, generator=g), dim=1)
    pts = torch.rand(1, 58, 78, 3, generator=g) * torch.tensor([7.9, 7.9, 2.0]) + torch.tensor([-3.95, -3.95, 0.0])
    frame = MapFrame.centred_on(0.0, 0.0, GridConfig(32, 32, 0.25))
    S, N = register(lat, beta, pts, torch.ones(1, 58, 78, dtype=torch.bool), frame)
    M = normalized(S, N)
    assert float((N[N > 0] < 1e-6).float().mean()) > 0.25  # realistic magnitudes: a fixed 1e-6 drops these
    M_r, N_r = rotate_map(M, N, 0.0)
    kept = (M_r.abs().sum(dim=1) > 0) & (N > 0)
    assert int(kept.sum()) == int((N > 0).sum())
    assert torch.allclose(M_r, M, atol=1e-4)


def test_rotate_map_refuses_a_non_square_grid():
    with pytest.raises(ValueError, match="square"):
        rotate_map(torch.zeros(1, 2, 8, 6), torch.zeros(1, 8, 6), 0.5)


def test_standardised_depth_samples_the_pixel_under_each_centre():
    """K' puts target pixel i's centre at source coordinate (i + 0.5) s - 0.5; its depth must come from there."""
    K = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
    v, u = np.mgrid[0:480, 0:640]
    depth = (1.0 + u * 0.001 + v * 0.0001).astype(np.float32)  # a distinct depth per source pixel
    _, d, K2 = standardize(np.zeros((480, 640, 3), np.uint8), depth, K)
    sx, sy = 640 / d.shape[1], 480 / d.shape[0]
    for i, j in ((0, 0), (50, 77), (d.shape[0] - 1, d.shape[1] - 1)):
        src_u, src_v = int((j + 0.5) * sx), int((i + 0.5) * sy)  # the source pixel containing the centre
        assert d[i, j] == depth[src_v, src_u], (i, j)
        assert abs((j - K2[0, 2]) / K2[0, 0] - (src_u - K[0, 2]) / K[0, 0]) < 0.5 / K2[0, 0]  # same ray


def test_ray_depth_reads_the_2x2_block_a_half_resolution_ray_passes_through():
    d = torch.tensor([[[1.0, 1.02, 3.0, 3.0], [1.0, 1.02, 0.0, 5.0]]])  # block 2 straddles an edge (3 vs 5)
    out = ray_depth(d, 1, 2)
    assert torch.isclose(out[0, 0, 0], torch.tensor(1.01)) and out[0, 0, 1] == 0


class _FieldDecoder(Decoder):
    """The renderer with a hand-written density field instead of the learned one."""

    def __init__(self, config, density_fn):
        super().__init__(config)
        self.density_fn = density_fn

    def _field(self, M, occ, frame, pts):
        return self.density_fn(pts), torch.zeros(*pts.shape[:-1], self.config.feature_dim)


def _render_field(density_fn, samples: int = 64):
    cfg = ModelConfig(eval_samples=samples, eval_fine_samples=32, feature_dim=4)
    dec = _FieldDecoder(cfg, density_fn)
    frame = MapFrame.centred_on(0.0, 0.0, cfg.grid)
    M = torch.zeros(1, cfg.latent_dim, cfg.grid.size_u, cfg.grid.size_v)
    N = torch.ones(1, cfg.grid.size_u, cfg.grid.size_v)
    K = torch.tensor([[[64.0, 0, 63.5], [0, 64.0, 47.5], [0, 0, 1]]])  # 128 x 96, a wide field of view
    with torch.no_grad():
        return dec(M, N, frame, K, torch.eye(4)[None], 96, 128), K


def test_rendering_a_known_plane_gives_its_depth():
    out, _ = _render_field(lambda p: torch.where(p[..., 2] > 3.0, 1e3, 0.0))  # opaque beyond z = 3 m
    assert float((out["depth"] - 3.0).abs().max()) < 0.1
    assert float(out["opacity"].min()) > 0.99


def test_volume_rendering_integrates_distance_not_depth():
    """A slab 0.5 m thick (2 < z < 2.5) of density 1 per metre: a ray at angle a crosses 0.5 / cos(a) of it."""
    out, K = _render_field(lambda p: ((p[..., 2] > 2.0) & (p[..., 2] < 2.5)).float(), samples=256)
    h, w = out["opacity"].shape[1:]
    Kh = K[0].clone()
    Kh[:2] *= 0.5
    Kh[0, 2], Kh[1, 2] = (K[0, 0, 2] + 0.5) * 0.5 - 0.5, (K[0, 1, 2] + 0.5) * 0.5 - 0.5
    for i, j in ((h // 2, w // 2), (0, 0), (h - 1, w - 1)):
        norm = math.sqrt(((j - Kh[0, 2]) / Kh[0, 0]) ** 2 + ((i - Kh[1, 2]) / Kh[1, 1]) ** 2 + 1)
        expected = 1 - math.exp(-0.5 * norm)
        assert abs(float(out["opacity"][0, i, j]) - expected) < 0.01, (i, j, float(out["opacity"][0, i, j]), expected)
