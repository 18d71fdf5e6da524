"""Dense RGB-D alignment: point-to-plane ICP with projective association and an intensity term, coarse to fine.

The ORB tracker needs corners; a plain wall, a floor of identical tiles or a dim corridor has too few, but its
depth still has shape and its surfaces still have shading and texture. This front end aligns a frame's depth to
a reference frame's (KinectFusion's projective point-to-plane ICP, Newcombe et al. 2011) and, at the fine level,
its grey values to the reference image's (the photometric error of dense RGB-D odometry), needing no features.
Its Gauss-Newton information matrix says which directions the geometry fixes: a corridor's parallel walls leave motion along the corridor free, and the motion
prior (the wheels) fills exactly those directions, both here (a weak prior term) and in the factor graph
(the information handed on without the prior).

Poses: T_ref_cur maps points of the current camera frame into the reference camera frame (optical frames).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from recorders import geometry
from recorders.pinhole import scale_intrinsics


@dataclass(frozen=True)
class DenseConfig:
    levels: tuple[int, ...] = (8, 4)  # image downsampling factors, coarse to fine
    iterations: tuple[int, ...] = (6, 4)
    # a step smaller than this in rotation and in translation ends a level (3e-4 rather than 1e-4: as accurate
    # on the held-out survey, 0.0037 against 0.0038 m, and 14 % faster)
    converged_rad: float = 3e-4
    converged_m: float = 3e-4
    strides: tuple[int, ...] = (2, 1)  # use every n-th pixel of the current frame per level (the reference keeps all)
    min_points_for_stride: int = 1000  # ... where that leaves at least this many pixels
    min_depth_m: float = 0.5
    max_depth_m: float = 4.5
    max_point_distance_m: tuple[float, ...] = (0.3, 0.1)  # per level: a pair farther apart is not one surface
    min_normal_cos: float = 0.95  # the same surface faces the same way in both frames
    point_sigma_m: float = 0.01  # residual scale of one association (Kinect noise at 2-3 m plus model error)
    correlation: float = 50.0  # neighbouring residuals are not independent: information divided by this
    prior_sigma_t_m: float = 0.05  # weak pull towards the motion prior in directions the geometry leaves free
    prior_sigma_r_rad: float = np.radians(2.0)
    min_inlier_share: float = 0.35  # of the current frame's valid points, associated at the finest level
    max_rms_m: float = 0.02
    # the photometric term (frames prepared with an intensity image): each associated point's intensity
    # against the reference image's at its projection, so texture on a floor or a wall fixes the motion its
    # flat geometry leaves free; brightness offset between the frames removed (auto-exposure)
    intensity_sigma: float = 0.03  # of [0, 1] grey values
    # the levels (factors) that use it: the finest alone was as good as both and faster (docs/poses.md)
    photometric_levels: tuple[int, ...] = (4,)
    min_gradient: float = 0.01  # points whose grey value changes less per pixel add (almost) nothing: skipped


@dataclass
class DenseFrame:
    """One frame prepared for alignment: per level the vertex and normal maps and K."""

    vertices: list[np.ndarray]  # (h, w, 3) camera frame, nan where invalid
    normals: list[np.ndarray]  # (h, w, 3) unit, nan where invalid
    K: list[np.ndarray]
    # per level (None where the level has no photometric term) (h, w, 3): grey value [0, 1], its x, y gradients
    intensity: list[np.ndarray | None] | None = None


@dataclass
class DenseResult:
    T_ref_cur: np.ndarray
    information: np.ndarray  # (6, 6) in GTSAM's Pose3 tangent order (rotation, translation), right perturbation
    inlier_share: float
    rms_m: float
    ok: bool


def _nearest_surface_mean(P: np.ndarray, factor: int) -> np.ndarray:
    """(H, W, 3) points (nan: none) -> (H/f, W/f, 3): each block's point is the mean of the points of its
    nearest surface (within a few per cent of the block's nearest depth). Averaging many samples removes the
    sensor's quantisation steps, which move with the camera and would hold the estimate back; the nearest
    surface alone keeps a block across a depth edge from making a point in mid-air; averaging points rather
    than depths keeps a wall seen at a grazing angle (its depth spans the block) on the wall."""
    h, w = P.shape[0] // factor, P.shape[1] // factor
    B = P[: h * factor, : w * factor].reshape(h, factor, w, factor, 3)
    z = np.where(np.isfinite(B[..., 2]), B[..., 2], np.inf)
    near = z.min(axis=(1, 3), keepdims=True)
    sel = z <= near * 1.03 + 0.01
    count = sel.sum(axis=(1, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        V = np.where(sel[..., None], B, 0.0).sum(axis=(1, 3)) / count[..., None]
    V[count < max(1, factor * factor // 4)] = np.nan
    return V.astype(np.float32)


def _points(depth_m: np.ndarray, K: np.ndarray, config: DenseConfig) -> np.ndarray:
    z = depth_m.astype(np.float32)
    z = np.where((z >= config.min_depth_m) & (z <= config.max_depth_m), z, np.nan)
    u = (np.arange(z.shape[1], dtype=np.float32) - np.float32(K[0, 2])) / np.float32(K[0, 0])
    v = (np.arange(z.shape[0], dtype=np.float32) - np.float32(K[1, 2])) / np.float32(K[1, 1])
    return np.stack([z * u[None, :], z * v[:, None], z], axis=-1)


def _first_level(depth_m: np.ndarray, K: np.ndarray, factor: int, config: DenseConfig) -> np.ndarray:
    """_nearest_surface_mean(_points(depth)) for the full image, with OpenCV's block filters (several times
    faster than numpy's strided reductions on 640 x 480)."""
    h, w = depth_m.shape[0] // factor, depth_m.shape[1] // factor
    z = depth_m[: h * factor, : w * factor].astype(np.float32)
    z = np.where((z >= config.min_depth_m) & (z <= config.max_depth_m), z, np.float32(1e6))
    near = cv2.erode(z, np.ones((factor, factor), np.uint8), anchor=(0, 0), borderType=cv2.BORDER_REPLICATE)
    near = near[::factor, ::factor][:h, :w]
    up = cv2.resize(near, (w * factor, h * factor), interpolation=cv2.INTER_NEAREST)
    sel = ((z <= up * 1.03 + 0.01) & (z < 1e5)).astype(np.float32)
    zs = z * sel
    u = (np.arange(w * factor, dtype=np.float32) - np.float32(K[0, 2])) / np.float32(K[0, 0])
    v = (np.arange(h * factor, dtype=np.float32) - np.float32(K[1, 2])) / np.float32(K[1, 1])

    def block_sum(a: np.ndarray) -> np.ndarray:
        return cv2.resize(a, (w, h), interpolation=cv2.INTER_AREA) * np.float32(factor * factor)

    count = block_sum(sel)
    with np.errstate(invalid="ignore", divide="ignore"):
        V = np.stack([block_sum(zs * u[None, :]), block_sum(zs * v[:, None]), block_sum(zs)], axis=-1) / count[..., None]
    V[count < max(1, factor * factor // 4) - 0.5] = np.nan
    return V.astype(np.float32)


def _intensity_level(gray: np.ndarray, factor: int) -> np.ndarray:
    """The grey image's block means at one level, with central-difference gradients (zero at the border)."""
    h, w = gray.shape[0] // factor, gray.shape[1] // factor
    g = gray[: h * factor, : w * factor].astype(np.float32) * np.float32(1 / 255)
    I = cv2.resize(g, (w, h), interpolation=cv2.INTER_AREA) if factor > 1 else g
    out = np.zeros((h, w, 3), np.float32)
    out[..., 0] = I
    out[:, 1:-1, 1] = 0.5 * (I[:, 2:] - I[:, :-2])
    out[1:-1, :, 2] = 0.5 * (I[2:] - I[:-2])
    return out


def prepare(depth_m: np.ndarray, K: np.ndarray, config: DenseConfig | None = None,
            gray: np.ndarray | None = None) -> DenseFrame:
    """Vertex and normal maps per level; the finest level from the image, each coarser one from the next.
    With `gray` (uint8, registered to the depth) the frame also carries its intensity for the photometric term."""
    config = config or DenseConfig()
    order = sorted(config.levels)  # fine to coarse
    maps: dict[int, np.ndarray] = {}
    P, at = None, 1
    for f in order:
        if P is None:
            P = _first_level(depth_m, K, f, config) if f > 1 else _points(depth_m, K, config)
        else:
            P = _nearest_surface_mean(P, f // at)
        maps[f], at = P, f
    verts, norms, Ks = [], [], []
    for f in config.levels:
        V = maps[f]
        z = V[..., 2]
        dx = np.full_like(V, np.nan)
        dy = np.full_like(V, np.nan)
        with np.errstate(invalid="ignore"):  # nan marks pixels without depth
            dx[:, 1:-1] = V[:, 2:] - V[:, :-2]
            dy[1:-1] = V[2:] - V[:-2]
            n = np.cross(dx, dy)
            n /= np.linalg.norm(n, axis=-1, keepdims=True) + 1e-12
            # a neighbour across a depth edge makes a meaningless normal
            # neighbours two pixels apart lie 2 z / fx apart on a surface facing the camera: a jump of 6.5x that
            # (0.1 z at 1/4 of a 640 x 480 image) is an edge, whatever the image size
            step = 13.1 * z / (K[0, 0] / f)
            jump = (np.linalg.norm(dx, axis=-1) > step) | (np.linalg.norm(dy, axis=-1) > step)
        n[jump] = np.nan
        verts.append(V)
        norms.append(n)
        Ks.append(scale_intrinsics(K, 1.0 / f))
    intensity = None if gray is None else [_intensity_level(gray, f) if f in config.photometric_levels else None
                                           for f in config.levels]
    return DenseFrame(verts, norms, Ks, intensity)


def _bilinear(img: np.ndarray, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """img (h, w, 3) at sub-pixel (u, v) (OpenCV's remap, in C); also whether all four neighbours lie inside.
    The coordinates go in as rows of 1,024 (remap takes fewer than 32,767 rows)."""
    h, w = img.shape[:2]
    n = len(u)
    ok = (u >= 0) & (v >= 0) & (u < w - 1) & (v < h - 1)
    rows = -(-n // 1024)
    mu = np.zeros(rows * 1024, np.float32)
    mv = np.zeros(rows * 1024, np.float32)
    mu[:n], mv[:n] = u, v
    val = cv2.remap(img, mu.reshape(rows, 1024), mv.reshape(rows, 1024), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE)
    return val.reshape(-1, 3)[:n], ok


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b for (n, 3) arrays (np.cross's axis handling costs more than the products here)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


def _exp(xi: np.ndarray) -> np.ndarray:
    """SE(3) exponential of (rotation, translation), first-order translation (small steps)."""
    T = np.eye(4)
    T[:3, :3], _ = cv2.Rodrigues(xi[:3].reshape(3, 1))
    T[:3, 3] = xi[3:]
    return T


def _log_small(T: np.ndarray) -> np.ndarray:
    r, _ = cv2.Rodrigues(T[:3, :3])
    return np.concatenate([r[:, 0], T[:3, 3]])


def _huber_normal_equations(J: np.ndarray, r: np.ndarray, sigma: float, correlation: float
                            ) -> tuple[np.ndarray, np.ndarray]:
    """(H, g) = (J^T W J, J^T W r) / (sigma^2 correlation), W the Huber weights at 3 sigma."""
    s = 3.0 * sigma
    wts = np.where(np.abs(r) <= s, 1.0, s / np.maximum(np.abs(r), 1e-12)).astype(np.float32)
    Jw = J * wts[:, None]
    scale = 1.0 / (sigma ** 2 * correlation)
    return (Jw.T @ J).astype(np.float64) * scale, (Jw.T @ r).astype(np.float64) * scale


def _photometric_rows(q: np.ndarray, I_cur: np.ndarray, I_ref: np.ndarray, K: np.ndarray,
                      config: DenseConfig) -> tuple[np.ndarray, np.ndarray]:
    """Normal equations of the intensity residuals I_ref(pi(q)) - I_cur - offset for points q already
    associated geometrically (the same surface, so no occlusion), left perturbation like the geometric rows.
    Too few textured points (a plain wall, a dark frame): no rows."""
    if len(q) < 50:
        return np.zeros((6, 6)), np.zeros(6)
    z = q[:, 2]
    u = q[:, 0] / z * K[0, 0] + K[0, 2]
    v = q[:, 1] / z * K[1, 1] + K[1, 2]
    val, ok = _bilinear(I_ref, u, v)
    if ok.sum() < 50:
        return np.zeros((6, 6)), np.zeros(6)
    val, qq, Ic, z = val[ok], q[ok], I_cur[ok], z[ok]
    r = val[:, 0] - Ic
    r = r - np.median(r)  # the brightness offset between the two exposures
    gx, gy = val[:, 1] * np.float32(K[0, 0]) / z, val[:, 2] * np.float32(K[1, 1]) / z
    g3 = np.stack([gx, gy, -(gx * qq[:, 0] + gy * qq[:, 1]) / z], axis=1)  # dI / dq
    J = np.concatenate([_cross(qq, g3), g3], axis=1)
    return _huber_normal_equations(J, r, config.intensity_sigma, config.correlation)


def align(ref: DenseFrame, cur: DenseFrame, guess_ref_cur: np.ndarray,
          config: DenseConfig = DenseConfig()) -> DenseResult:
    """T_ref_cur by point-to-plane ICP (left perturbation, reference points and normals fixed), pulled weakly
    towards `guess_ref_cur` (the motion prior) so that directions the geometry leaves free stay there."""
    T = np.array(guess_ref_cur, dtype=np.float64, copy=True)
    guess_inv = geometry.invert(guess_ref_cur)
    prior_info = np.diag([1 / config.prior_sigma_r_rad ** 2] * 3 + [1 / config.prior_sigma_t_m ** 2] * 3)
    H = np.zeros((6, 6))
    share, rms = 0.0, np.inf
    for level in range(len(config.levels)):
        Kr = ref.K[level]
        h, w = ref.vertices[level].shape[:2]
        Vr = ref.vertices[level].reshape(-1, 3)
        Nr = ref.normals[level].reshape(-1, 3)
        stride = config.strides[level] if level < len(config.strides) else 1
        if h * w < config.min_points_for_stride * stride * stride:
            stride = 1  # a small image keeps every point
        P = cur.vertices[level][::stride, ::stride].reshape(-1, 3)
        Pn = cur.normals[level][::stride, ::stride].reshape(-1, 3)
        keep = np.isfinite(P[:, 2]) & np.isfinite(Pn[:, 0])
        P, Pn = P[keep], Pn[keep]
        photometric = (ref.intensity is not None and cur.intensity is not None
                       and ref.intensity[level] is not None and cur.intensity[level] is not None)
        if photometric:
            C = cur.intensity[level][::stride, ::stride].reshape(-1, 3)[keep]
            Ic = C[:, 0]
            textured = np.hypot(C[:, 1], C[:, 2]) >= config.min_gradient
            Ir = ref.intensity[level]
        if len(P) < 100:
            return DenseResult(T, np.eye(6) * 1e-9, 0.0, np.inf, False)
        for _ in range(config.iterations[level]):
            R, t = T[:3, :3].astype(np.float32), T[:3, 3].astype(np.float32)
            q = P @ R.T + t
            z = np.maximum(q[:, 2], 1e-3)
            u = np.rint(q[:, 0] / z * Kr[0, 0] + Kr[0, 2]).astype(np.int32)
            v = np.rint(q[:, 1] / z * Kr[1, 1] + Kr[1, 2]).astype(np.int32)
            inside = np.flatnonzero((q[:, 2] > 0.1) & (u >= 0) & (u < w) & (v >= 0) & (v < h))
            diff = q[inside] - Vr[v[inside] * w + u[inside]]
            d2 = np.einsum("ij,ij->i", diff, diff)
            gate = config.max_point_distance_m[min(level, len(config.max_point_distance_m) - 1)]
            near = d2 < gate * gate  # nan (no reference point) compares false
            sel, diff = inside[near], diff[near]
            nr = Nr[v[sel] * w + u[sel]]
            # the same surface faces the same way: a corner's or an edge's mixed normal finds no partner
            same = np.einsum("ij,ij->i", Pn[sel] @ R.T, nr) > config.min_normal_cos
            pair = sel[same]
            qi, nr, diff = q[pair], nr[same], diff[same]
            if len(qi) < 50:
                return DenseResult(T, np.eye(6) * 1e-9, 0.0, np.inf, False)
            r = np.einsum("ij,ij->i", nr, diff)
            J = np.concatenate([_cross(qi, nr), nr], axis=1)  # d r / d (rotation, translation), left
            H, g = _huber_normal_equations(J, r, config.point_sigma_m, config.correlation)
            if photometric:
                tex = textured[pair]
                Hp, gp = _photometric_rows(qi[tex], Ic[pair[tex]], Ir, Kr, config)
                H, g = H + Hp, g + gp
            # the prior on the whole pose, as a residual of the current estimate against the guess
            e_prior = _log_small(T @ guess_inv)
            delta = np.linalg.solve(H + prior_info, -(g + prior_info @ e_prior))
            T = _exp(delta) @ T
            share = len(qi) / len(P)
            rms = float(np.sqrt(np.mean(r.astype(np.float64) ** 2)))
            if np.linalg.norm(delta[:3]) < config.converged_rad and np.linalg.norm(delta[3:]) < config.converged_m:
                break
    ok = share >= config.min_inlier_share and rms <= config.max_rms_m and np.isfinite(rms)
    # GTSAM's Between error is a right perturbation of T_ref_cur: xi_left = Ad_T xi_right
    import gtsam

    A = gtsam.Pose3(T).AdjointMap()
    info = A.T @ H @ A
    return DenseResult(T, 0.5 * (info + info.T), share, rms, bool(ok))

