"""Procedural, seamlessly tileable 256 x 256 RGB textures and random indoor materials.

A texture repeats over every wall and floor, so its left/right and top/bottom edges must continue into
each other or every repeat shows a seam. Noise therefore comes from FFT-filtered white noise (periodic
by construction), patterns use whole numbers of periods per tile, and lines (grout, mortar, joints)
are drawn from cyclic distances so that they straddle the tile border instead of ending at it.
Every generator takes a numpy Generator and is deterministic given its state.
"""

from __future__ import annotations

from typing import Callable, Sequence

import cv2
import numpy as np

from recorders.sim.scene import TEXTURE_SIZE, Material

N = TEXTURE_SIZE
Color = Sequence[float]
_FY = np.fft.fftfreq(N)[:, None]  # cycles per pixel
_FX = np.fft.rfftfreq(N)[None, :]
_F = np.hypot(_FX, _FY)
_YY, _XX = np.mgrid[0:N, 0:N].astype(np.float64) + 0.5  # pixel centres: lines on borders stay symmetric

PALETTES: dict[str, list[tuple[int, int, int]]] = {
    "wall": [(236, 232, 222), (226, 218, 200), (214, 222, 214), (206, 214, 226), (232, 214, 196),
             (240, 236, 228), (196, 204, 188), (222, 200, 190), (184, 196, 208), (238, 226, 190)],
    "ceiling": [(244, 244, 240), (238, 238, 232), (246, 242, 232), (232, 234, 236)],
    "wood": [(150, 100, 60), (176, 128, 80), (120, 80, 50), (196, 156, 108), (96, 62, 40), (204, 176, 136),
             (140, 96, 70)],
    "tile": [(230, 230, 226), (200, 196, 188), (150, 150, 150), (210, 190, 160), (90, 96, 104), (176, 200, 210),
             (226, 214, 196), (60, 60, 62)],
    "carpet": [(150, 140, 120), (110, 120, 140), (170, 160, 150), (120, 80, 70), (90, 110, 90), (180, 170, 140),
               (80, 84, 96)],
    "fabric": [(60, 80, 130), (160, 60, 50), (90, 110, 70), (190, 170, 130), (70, 70, 76), (200, 190, 180),
               (140, 100, 140), (40, 110, 120), (210, 150, 60), (120, 120, 126)],
    "brick": [(150, 70, 50), (170, 90, 60), (130, 60, 45), (180, 120, 90), (120, 80, 70)],
    "marble": [(236, 234, 230), (220, 216, 208), (60, 60, 64), (200, 210, 200), (226, 206, 186)],
    "metal": [(180, 182, 186), (150, 152, 156), (200, 200, 196), (176, 150, 100), (90, 92, 96)],
    "concrete": [(160, 158, 152), (140, 140, 138), (180, 176, 168), (120, 122, 124)],
    "paint": [(236, 236, 232), (40, 40, 44), (180, 40, 40), (40, 80, 150), (60, 120, 80), (220, 190, 90),
              (200, 200, 196), (120, 150, 170), (170, 120, 90), (90, 60, 90)],
    "accent": [(200, 40, 40), (30, 90, 170), (240, 190, 40), (30, 140, 80), (230, 120, 30), (120, 50, 140),
               (20, 20, 24), (245, 245, 240), (0, 150, 160), (220, 90, 140)],
}


def _pick(rng: np.random.Generator, palette: str) -> np.ndarray:
    colors = PALETTES[palette]
    return np.asarray(colors[int(rng.integers(len(colors)))], float)


def _jitter(rng: np.random.Generator, color: Color, amount: float) -> np.ndarray:
    return np.clip(np.asarray(color, float) + rng.normal(0.0, amount, 3), 0, 255)


def _to_u8(img: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def _mix(c0: Color, c1: Color, t: np.ndarray) -> np.ndarray:
    c0, c1 = np.asarray(c0, float), np.asarray(c1, float)
    return c0 + (c1 - c0) * np.asarray(t)[..., None]


def _filtered(rng: np.random.Generator, filt: np.ndarray) -> np.ndarray:
    """White noise shaped by a frequency filter: periodic over the tile, zero mean, unit std."""
    white = rng.standard_normal((N, N), dtype=np.float32)  # single precision: plenty for 8-bit output
    out = np.fft.irfft2(np.fft.rfft2(white) * filt.astype(np.float32), s=(N, N))
    return (out - out.mean()) / max(float(out.std()), 1e-9)


def smooth_noise(rng: np.random.Generator, length_px: float, stretch: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """Gaussian-correlated noise; correlation lengths length_px * stretch along (x, y)."""
    f2 = (_FX * length_px * stretch[0]) ** 2 + (_FY * length_px * stretch[1]) ** 2
    return _filtered(rng, np.exp(-2.0 * np.pi ** 2 * f2))


def fbm(rng: np.random.Generator, beta: float = 1.5) -> np.ndarray:
    """Fractal (1/f^beta) noise: clouds and stains at every scale down to the pixel."""
    filt = 1.0 / np.maximum(_F, 1.0 / N) ** beta
    filt[0, 0] = 0.0
    return _filtered(rng, filt)


def _blur(img: np.ndarray, sigma_px: float) -> np.ndarray:
    """Gaussian blur that wraps around the tile edges."""
    filt = np.exp(-2.0 * np.pi ** 2 * sigma_px ** 2 * _F ** 2)
    return np.fft.irfft2(np.fft.rfft2(img) * filt, s=(N, N))


def _spots(rng: np.random.Generator, count: int, sigma_px: float) -> np.ndarray:
    """`count` soft round spots at random places (wrapping), peak about 1."""
    img = np.zeros((N, N))
    np.add.at(img, (rng.integers(0, N, count), rng.integers(0, N, count)), rng.uniform(0.5, 1.0, count))
    out = _blur(img, sigma_px) * (2 * np.pi * sigma_px ** 2)
    return np.clip(out, 0.0, 1.0)


def _cyc_dist(coord: np.ndarray, period: float) -> np.ndarray:
    """Distance to the nearest multiple of `period`: lines centred on cell borders, also at the tile edge."""
    d = np.mod(coord, period)
    return np.minimum(d, period - d)


def plaster(rng: np.random.Generator, color: Color | None = None) -> np.ndarray:
    c = np.asarray(color, float) if color is not None else _pick(rng, "wall")
    tint = _jitter(rng, c, 10.0)
    clouds = np.tanh(0.8 * fbm(rng, 1.7))
    trowel = smooth_noise(rng, 2.5, (3.0, 1.0))
    img = _mix(c * 0.95, tint, 0.5 + 0.5 * clouds) + (4.0 * trowel + 2.0 * smooth_noise(rng, 0.6))[..., None]
    return _to_u8(img)


def paint(rng: np.random.Generator, color: Color) -> np.ndarray:
    """Painted surface: the colour with faint roller stipple and uneven coverage."""
    c = np.asarray(color, float)
    shade = 1.0 + 0.02 * fbm(rng, 1.8) + 0.015 * smooth_noise(rng, 1.2)
    return _to_u8(c * shade[..., None] + 1.5 * smooth_noise(rng, 0.5)[..., None])


def wood(rng: np.random.Generator, color: Color | None = None, joints: bool = True) -> np.ndarray:
    """Planks along x with staggered butt joints (floors; `joints=False`: veneer boards for furniture),
    growth rings and fine grain."""
    c = np.asarray(color, float) if color is not None else _pick(rng, "wood")
    rows = int(rng.choice([4, 5, 6, 8]))
    ph = N / rows
    row = np.floor(_YY / ph).astype(int) % rows
    v = np.mod(_YY, ph) / ph
    xs = np.arange(N) + 0.5
    seg_rows, joint_rows = np.zeros((rows, N), int), np.zeros((rows, N), bool)
    for r in range(rows):  # per plank row: 1-2 butt joints, cyclic so the segment across x = 0 is one board
        k = int(rng.integers(1, 3)) if joints else 1
        j = np.sort(np.mod(rng.uniform(0, N) + np.arange(k) * N / k + rng.uniform(-20, 20, k), N))
        j = np.sort(np.where(_cyc_dist(j, N) < 4.0, j + 8.0, j))  # keep joints off the tile edge
        seg_rows[r] = np.searchsorted(j, xs, side="right") % k + 3 * r
        joint_rows[r] = joints & (np.min(np.abs((xs[:, None] - j + N / 2) % N - N / 2), axis=1) < 1.0)
    seg, joint = seg_rows[row[:, 0]], joint_rows[row[:, 0]]
    tone = rng.normal(1.0, 0.07, 3 * rows)[seg]
    freq = rng.uniform(1.5, 5.0, 3 * rows)[seg]
    phase = rng.uniform(0, 1, 3 * rows)[seg]
    warp = smooth_noise(rng, 14.0, (4.0, 1.0))
    rings = np.sin(2 * np.pi * (v * freq + phase + 0.35 * warp))
    grain = smooth_noise(rng, 1.0, (30.0, 1.0))
    t = np.clip(0.55 + 0.2 * np.sign(rings) * np.abs(rings) ** 0.6 + 0.12 * grain, 0, 1)
    img = _mix(c * 0.7, np.minimum(c * 1.2, 255), t) * tone[..., None]
    line = (_cyc_dist(_YY, ph) < 1.0) | joint
    img[line] *= 0.55 if joints else 0.8
    return _to_u8(img)


def parquet(rng: np.random.Generator, color: Color | None = None) -> np.ndarray:
    """Basket-weave parquet: square blocks of strips, alternating orientation, per-strip tone."""
    c = np.asarray(color, float) if color is not None else _pick(rng, "wood")
    nb, ns = 4, int(rng.choice([3, 4]))
    B = N / nb
    S = B / ns
    bi, bj = np.floor(_XX / B).astype(int), np.floor(_YY / B).astype(int)
    horiz = (bi + bj) % 2 == 0
    along = np.where(horiz, _XX, _YY)
    across = np.where(horiz, _YY, _XX)
    sid = ((bj * nb + bi) * ns + np.floor(np.mod(across, B) / S).astype(int)) % (nb * nb * ns)
    tone = rng.normal(1.0, 0.08, nb * nb * ns)[sid]
    freq, phase = rng.uniform(1.0, 3.0, nb * nb * ns)[sid], rng.uniform(0, 1, nb * nb * ns)[sid]
    grain = np.where(horiz, smooth_noise(rng, 1.0, (20.0, 1.0)), smooth_noise(rng, 1.0, (1.0, 20.0)))
    warp = smooth_noise(rng, 10.0)
    rings = np.sin(2 * np.pi * (np.mod(across, S) / S * freq + phase + 0.3 * warp))
    t = np.clip(0.55 + 0.18 * rings + 0.12 * grain, 0, 1)
    img = _mix(c * 0.72, np.minimum(c * 1.2, 255), t) * tone[..., None]
    img[(_cyc_dist(across, S) < 1.0) | (_cyc_dist(along, B) < 1.0)] *= 0.5
    return _to_u8(img)


def tiles(rng: np.random.Generator, color: Color | None = None, per_side: int | None = None) -> np.ndarray:
    """Square tiles with grout, per-tile colour variation, optional checkerboard and bevelled edges."""
    c = np.asarray(color, float) if color is not None else _pick(rng, "tile")
    n = int(per_side) if per_side is not None else int(rng.choice([2, 4]))
    T = N / n
    other = _pick(rng, "tile") if rng.random() < 0.25 else c
    ti, tj = np.floor(_XX / T).astype(int), np.floor(_YY / T).astype(int)
    base = np.where(((ti + tj) % 2 == 0)[..., None], c, other)
    tone = rng.normal(1.0, 0.035, n * n)[(tj * n + ti) % (n * n)]
    surface = 1.0 + 0.03 * smooth_noise(rng, 6.0) + 0.02 * fbm(rng, 1.2)
    img = base * (tone * surface)[..., None]
    g = rng.uniform(1.0, 2.2)  # half grout width
    edge = np.minimum(_cyc_dist(_XX, T), _cyc_dist(_YY, T))
    img *= (1.0 - 0.12 * np.clip(1.0 - (edge - g) / 3.0, 0, 1))[..., None]  # bevel darkens the rim
    grout = _jitter(rng, (150, 148, 140) if c.mean() > 120 else (200, 198, 190), 10.0)
    img[edge < g] = grout + 6.0 * smooth_noise(rng, 1.0)[edge < g, None]
    return _to_u8(img)


def carpet(rng: np.random.Generator, color: Color | None = None) -> np.ndarray:
    """Loop pile: pixel-scale fibres, a 4-px loop lattice and faint mottling."""
    c = np.asarray(color, float) if color is not None else _pick(rng, "carpet")
    fibres = 0.5 * smooth_noise(rng, 0.5, (3.0, 1.0)) + 0.5 * smooth_noise(rng, 0.5, (1.0, 3.0))
    loops = np.sin(2 * np.pi * _XX / 4) * np.sin(2 * np.pi * _YY / 4)
    t = np.clip(0.5 + 0.2 * smooth_noise(rng, 0.6) + 0.12 * fibres + 0.08 * loops + 0.08 * fbm(rng, 2.0), 0, 1)
    return _to_u8(_mix(c * 0.65, np.minimum(c * 1.25, 255), t))


def brick(rng: np.random.Generator, color: Color | None = None) -> np.ndarray:
    """Stretcher bond: 8 rows of 3 bricks, odd rows offset half a brick, mortar joints."""
    c = np.asarray(color, float) if color is not None else _pick(rng, "brick")
    rows, per = 8, 3
    bh, bw = N / rows, N / per
    r = np.floor(_YY / bh).astype(int) % rows
    xo = _XX + (r % 2) * bw / 2
    bid = r * per + np.floor(np.mod(xo, N) / bw).astype(int) % per
    colors = c * rng.normal(1.0, 0.09, (rows * per, 1)) + rng.normal(0.0, 5.0, (rows * per, 3))  # tone, slight hue
    img = colors[bid] * (1.0 + 0.07 * smooth_noise(rng, 1.5) + 0.05 * fbm(rng, 1.5))[..., None]
    m = rng.uniform(1.2, 2.2)
    edge = np.minimum(_cyc_dist(_YY, bh), _cyc_dist(xo, bw))
    img *= (1.0 - 0.15 * np.clip(1.0 - (edge - m) / 2.5, 0, 1))[..., None]
    mortar = _jitter(rng, (190, 186, 176), 8.0)
    img[edge < m] = mortar + 10.0 * smooth_noise(rng, 0.8)[edge < m, None]
    return _to_u8(img)


def _stripes(rng: np.random.Generator, colors: np.ndarray, coord: np.ndarray) -> np.ndarray:
    """Colour of bands of random widths along `coord`, tiling exactly once per texture."""
    widths = rng.uniform(0.3, 1.0, int(rng.integers(3, 9)))
    edges = np.cumsum(widths) / widths.sum() * N
    shift = 0.5 * widths[-1] / widths.sum() * N  # the tile edge falls inside a band, not on a colour change
    return colors[np.searchsorted(edges, np.mod(coord + shift, N), side="right") % len(colors)]


def fabric(rng: np.random.Generator, color: Color | None = None) -> np.ndarray:
    """Woven cloth: plain weave micro-structure, dyed plain, striped or checked."""
    c = np.asarray(color, float) if color is not None else _pick(rng, "fabric")
    p = int(rng.choice([4, 8]))
    over = ((np.floor((_XX + p / 4) / (p / 2)) + np.floor((_YY + p / 4) / (p / 2))) % 2 == 0)  # edge mid-cell
    thread = np.where(over, 0.5 + 0.5 * np.cos(2 * np.pi * _XX / p), 0.5 + 0.5 * np.cos(2 * np.pi * _YY / p))
    slub = np.where(over, smooth_noise(rng, 1.0, (1.0, 12.0)), smooth_noise(rng, 1.0, (12.0, 1.0)))
    kind = rng.choice(["weave", "stripes", "checks"])
    palette = np.stack([c, _pick(rng, "fabric"), _jitter(rng, c * 0.6 + 90, 10.0)])
    if kind == "weave":
        base = np.where(over[..., None], c, _jitter(rng, c, 25.0))
    elif kind == "stripes":
        base = _stripes(rng, palette, _XX)
    else:
        base = 0.5 * (_stripes(rng, palette, _XX) + _stripes(rng, palette, _YY))
    shade = 0.78 + 0.3 * thread + 0.06 * slub + 0.03 * fbm(rng, 1.8)
    return _to_u8(base * shade[..., None])


def marble(rng: np.random.Generator, color: Color | None = None) -> np.ndarray:
    """Polished stone: cloudy base with sharp turbulent veins at whole-number tile frequencies."""
    c = np.asarray(color, float) if color is not None else _pick(rng, "marble")
    vein_c = np.clip(c * 0.45, 0, 255) if c.mean() > 128 else np.array([230.0, 228, 222])
    turb = fbm(rng, 2.6) + 0.15 * smooth_noise(rng, 3.0)  # smooth large swirls, a little fine wobble
    img = _mix(c * 0.9, np.minimum(c * 1.05, 255), 0.5 + 0.25 * np.tanh(fbm(rng, 1.4)))
    for amp, width, strength in ((1.6, 0.07, 0.75), (1.0, 0.04, 0.45)):
        kx, ky = int(rng.integers(1, 4)), int(rng.integers(-2, 3))
        phase = 2 * np.pi * (kx * _XX + ky * _YY) / N + amp * turb + rng.uniform(0, 2 * np.pi)
        veins = np.exp(-(np.abs(np.sin(phase)) / width) ** 2) * strength
        img = img + (vein_c - img) * veins[..., None]
    return _to_u8(img)


def metal(rng: np.random.Generator, color: Color | None = None) -> np.ndarray:
    """Brushed metal: long streaks along x over a broad sheen."""
    c = np.asarray(color, float) if color is not None else _pick(rng, "metal")
    brushed = smooth_noise(rng, 0.7, (180.0, 1.0))
    fine = smooth_noise(rng, 0.5, (25.0, 1.0))
    sheen = smooth_noise(rng, 40.0)
    return _to_u8(c * (1.0 + 0.06 * brushed + 0.04 * fine + 0.06 * sheen)[..., None])


def concrete(rng: np.random.Generator, color: Color | None = None) -> np.ndarray:
    """Cast concrete: mottled stains, sand grain, dark air pores and light aggregate specks."""
    c = np.asarray(color, float) if color is not None else _pick(rng, "concrete")
    tone = 1.0 + 0.07 * fbm(rng, 1.4) + 0.05 * smooth_noise(rng, 1.5) + 0.04 * smooth_noise(rng, 0.5)
    tone -= 0.35 * _spots(rng, int(rng.integers(120, 300)), 0.9)
    tone += 0.12 * _spots(rng, int(rng.integers(200, 500)), 0.7)
    return _to_u8(c * tone[..., None])


def _draw_motif(m: np.ndarray, kind: str, cx: int, cy: int, s: int) -> None:
    """One wallpaper motif of cell size `s` centred at (cx, cy) on the uint8 mask `m`."""
    h = s // 2
    if kind == "diamond":
        pts = np.array([[cx, cy - h + s // 8], [cx + h - s // 8, cy], [cx, cy + h - s // 8], [cx - h + s // 8, cy]])
        cv2.polylines(m, [pts.astype(np.int32)], True, 255, max(1, s // 32), cv2.LINE_AA)
        cv2.circle(m, (cx, cy), s // 10, 255, -1, cv2.LINE_AA)
    elif kind == "dots":
        cv2.circle(m, (cx, cy), s // 6, 255, -1, cv2.LINE_AA)
        cv2.circle(m, (cx + h, cy + h), s // 10, 255, -1, cv2.LINE_AA)
    elif kind == "flower":
        for k in range(6):
            a = k * np.pi / 3
            c = (int(cx + 0.22 * s * np.cos(a)), int(cy + 0.22 * s * np.sin(a)))
            cv2.ellipse(m, c, (s // 7, s // 14), np.degrees(a), 0, 360, 255, -1, cv2.LINE_AA)
        cv2.circle(m, (cx, cy), s // 12, 128, -1, cv2.LINE_AA)
    else:  # "damask": a filled rose curve with a small dot between motifs
        th = np.linspace(0, 2 * np.pi, 120)
        r = 0.42 * s * np.abs(np.cos(2 * th)) ** 0.7
        cv2.fillPoly(m, [np.stack([cx + r * np.cos(th), cy + 1.15 * r * np.sin(th)], -1).astype(np.int32)], 255,
                     cv2.LINE_AA)
        cv2.circle(m, (cx + h, cy + h), s // 14, 255, -1, cv2.LINE_AA)


def wallpaper(rng: np.random.Generator, color: Color | None = None) -> np.ndarray:
    """A repeating printed motif (diamonds, dots, flowers, damask), optionally half-dropped, on paper."""
    bg = np.asarray(color, float) if color is not None else _pick(rng, "wall")
    fg = _jitter(rng, bg * 0.7, 12.0) if rng.random() < 0.6 else _mix(bg, _pick(rng, "accent"), np.array(0.6))
    per = int(rng.choice([2, 4]))
    cell = N // per
    kind, drop = str(rng.choice(["diamond", "dots", "flower", "damask"])), rng.random() < 0.5
    mask = np.zeros((N, N), np.uint8)
    for i in range(per):  # lattice of motifs; half-drop shifts every other column by half a motif
        for j in range(per):
            cx, cy = cell * i + cell // 2, cell * j + cell // 2 + (cell // 2 if drop and i % 2 else 0)
            for dx in (-N, 0, N):  # copies across the tile edge so clipped motifs continue on the far side
                for dy in (-N, 0, N):
                    _draw_motif(mask, kind, cx + dx, cy + dy, cell)
    tile = mask.astype(np.float64) / 255.0
    if rng.random() < 0.3:
        tile = np.maximum(tile, 0.6 * (_cyc_dist(_XX, cell / 2) < 1.0))
    img = _mix(bg, fg, tile) * (1.0 + 0.015 * fbm(rng, 1.5) + 0.02 * smooth_noise(rng, 0.7))[..., None]
    return _to_u8(img)


def poster(rng: np.random.Generator) -> np.ndarray:
    """A framed abstract print (not tileable): bold, distinct compositions for wall landmarks."""
    bg = _pick(rng, "accent") if rng.random() < 0.5 else np.array(PALETTES["paint"][0], float)
    img = np.empty((N, N, 3), np.uint8)
    img[:] = _to_u8(bg)
    cols = [tuple(int(v) for v in _pick(rng, "accent")) for _ in range(5)]
    style = rng.choice(["rings", "blocks", "waves", "rays", "shapes"])
    if style == "rings":
        cx, cy = (int(v) for v in rng.integers(60, 196, 2))
        for k, r in enumerate(range(int(rng.integers(150, 220)), 10, -int(rng.integers(14, 30)))):
            cv2.circle(img, (cx, cy), r, cols[k % 5], -1, cv2.LINE_AA)
    elif style == "blocks":
        for _ in range(int(rng.integers(6, 12))):
            (x0, x1), (y0, y1) = np.sort(rng.integers(0, N, 2)), np.sort(rng.integers(0, N, 2))
            cv2.rectangle(img, (int(x0), int(y0)), (int(x1), int(y1)), cols[int(rng.integers(5))], -1)
            cv2.rectangle(img, (int(x0), int(y0)), (int(x1), int(y1)), (20, 20, 20), 4)
    elif style == "waves":
        band = np.floor((_YY + 18 * np.sin(_XX / rng.uniform(12, 40) + rng.uniform(0, 6))) / rng.uniform(18, 40))
        img[:] = np.asarray(cols)[band.astype(int) % 5].astype(np.uint8)
    elif style == "rays":
        cx, cy = rng.uniform(40, 216, 2)
        ang = np.floor((np.arctan2(_YY - cy, _XX - cx) + np.pi) / (2 * np.pi) * int(rng.integers(8, 24)))
        img[:] = np.asarray(cols)[ang.astype(int) % 2 * 2 + (np.hypot(_YY - cy, _XX - cx) < 40)].astype(np.uint8)
    else:
        for _ in range(int(rng.integers(8, 16))):
            pts = rng.integers(10, 246, (int(rng.integers(3, 6)), 2)).astype(np.int32)
            cv2.fillPoly(img, [pts], cols[int(rng.integers(5))], cv2.LINE_AA)
    b = N // 16
    frame = (30, 30, 30) if rng.random() < 0.6 else (200, 170, 110)
    img[:b], img[-b:], img[:, :b], img[:, -b:] = frame, frame, frame, frame
    return img


def flat(color: Color, name: str) -> Material:
    """A single-colour material (books, screens, light covers): cheap, for small details."""
    return Material(name, np.full((N, N, 3), np.clip(np.rint(color), 0, 255), np.uint8), 1.0)


# role -> [(kind, weight, metres_per_repeat)]
ROLE_KINDS: dict[str, list[tuple[str, float, float]]] = {
    "wall": [("plaster", 0.3, 2.0), ("paint", 0.3, 2.0), ("wallpaper", 0.25, 1.2), ("brick", 0.08, 0.6),
             ("concrete", 0.07, 2.0)],
    "floor": [("wood", 0.3, 1.2), ("parquet", 0.15, 1.0), ("tiles", 0.2, 0.6), ("carpet", 0.15, 0.5),
              ("concrete", 0.1, 2.0), ("marble", 0.1, 1.2)],
    "ceiling": [("plaster", 0.5, 2.0), ("paint", 0.4, 2.0), ("tiles", 0.1, 1.2)],
    "furniture": [("wood", 0.45, 1.0), ("paint", 0.25, 1.0), ("metal", 0.15, 0.6), ("marble", 0.15, 0.8)],
    "door": [("wood", 0.6, 1.0), ("paint", 0.3, 1.0), ("metal", 0.1, 1.0)],
    "fabric": [("fabric", 0.7, 0.4), ("carpet", 0.3, 0.4)],
}
_ROLE_PALETTE = {"wall": "wall", "ceiling": "ceiling", "furniture": "paint", "door": "paint"}


def random_material(rng: np.random.Generator, role: str, kind: str | None = None) -> Material:
    """A plausible material for `role` ('wall', 'floor', 'ceiling', 'furniture', 'door', 'fabric').

    `kind` forces the generator (e.g. 'tiles' for a kitchen floor); the tiling period is that of the
    role's table entry (or 1 m) with +-10 % jitter so repeats do not line up across rooms.
    """
    table = ROLE_KINDS[role]
    if kind is None:
        w = np.array([t[1] for t in table])
        kind = table[int(rng.choice(len(table), p=w / w.sum()))][0]
    period = next((t[2] for t in table if t[0] == kind), 1.0) * rng.uniform(0.9, 1.1)
    palette = _ROLE_PALETTE.get(role)
    if kind == "paint":
        tex = paint(rng, _jitter(rng, _pick(rng, palette or "paint"), 4.0))
    elif kind == "tiles" and role == "ceiling":
        tex = tiles(rng, _pick(rng, "ceiling"), per_side=2)
    elif kind in ("plaster", "wallpaper") and palette in ("wall", "ceiling"):
        tex = GENERATORS[kind](rng, _pick(rng, palette))
    elif kind == "wood" and role in ("furniture", "door"):
        tex = wood(rng, joints=False)
    else:
        tex = GENERATORS[kind](rng)
    return Material(f"{role}_{kind}", tex, float(period))


GENERATORS: dict[str, Callable[..., np.ndarray]] = {
    "plaster": plaster, "wood": wood, "parquet": parquet, "tiles": tiles, "carpet": carpet, "brick": brick,
    "fabric": fabric, "marble": marble, "metal": metal, "concrete": concrete, "wallpaper": wallpaper,
}
