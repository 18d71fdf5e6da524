"""Time association of two timestamp lists, with the semantics of TUM's associate.py.

Every pair closer than the tolerance is a candidate; candidates are taken greedily from the
smallest difference up, each stamp used at most once.
"""

from __future__ import annotations

import numpy as np

TUM_TOLERANCE_S = 0.02


def associate(a_ns: np.ndarray, b_ns: np.ndarray, tolerance_ns: int) -> list[tuple[int, int]]:
    """Indices (i, j) of matched stamps a[i] ~ b[j], sorted by i. Both inputs must be sorted."""
    a = np.asarray(a_ns, dtype=np.int64)
    b = np.asarray(b_ns, dtype=np.int64)
    if len(a) == 0 or len(b) == 0:
        return []
    lo = np.searchsorted(b, a - tolerance_ns, side="left")
    hi = np.searchsorted(b, a + tolerance_ns, side="right")
    counts = hi - lo
    ia = np.repeat(np.arange(len(a)), counts)
    if len(ia) == 0:
        return []
    jb = np.concatenate([np.arange(l, h) for l, h in zip(lo, hi) if h > l])
    diff = np.abs(a[ia] - b[jb])
    keep = diff < tolerance_ns
    ia, jb, diff = ia[keep], jb[keep], diff[keep]
    order = np.lexsort((jb, ia, diff))
    used_a = np.zeros(len(a), dtype=bool)
    used_b = np.zeros(len(b), dtype=bool)
    pairs = []
    for k in order:
        i, j = ia[k], jb[k]
        if not used_a[i] and not used_b[j]:
            used_a[i] = used_b[j] = True
            pairs.append((int(i), int(j)))
    pairs.sort()
    return pairs
