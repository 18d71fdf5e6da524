"""A small SE(3) pose-graph optimiser (Gauss-Newton on the Lie algebra), for loop closure.

Nodes are camera-to-world poses; an edge (i, j, Z_ij, w) says T_i^-1 T_j should be Z_ij. Node 0 is
held fixed (the gauge). Dense normal equations: fine for the few hundred keyframes of a session.
"""

from __future__ import annotations

import numpy as np

from recorders import geometry


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def so3_exp(w: np.ndarray) -> np.ndarray:
    th = np.linalg.norm(w)
    if th < 1e-10:
        return np.eye(3) + _hat(w)
    k = _hat(w / th)
    return np.eye(3) + np.sin(th) * k + (1 - np.cos(th)) * k @ k


def so3_log(R: np.ndarray) -> np.ndarray:
    c = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    th = np.arccos(c)
    if th < 1e-8:
        return np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2
    if np.pi - th < 1e-6:  # near pi: take the axis from the symmetric part
        axis = np.sqrt(np.clip((np.diag(R) + 1) / 2, 0, 1))
        axis *= np.sign(np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) + 1e-12)
        return axis * th
    return th / (2 * np.sin(th)) * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])


def se3_log(T: np.ndarray) -> np.ndarray:
    """A simple (rotation, translation) 6-vector; exact enough for the small residuals of a graph."""
    return np.concatenate([so3_log(T[:3, :3]), T[:3, 3]])


def se3_exp(xi: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = so3_exp(xi[:3])
    T[:3, 3] = xi[3:]
    return T


def residual(Ti: np.ndarray, Tj: np.ndarray, Z: np.ndarray) -> np.ndarray:
    return se3_log(geometry.invert(Z) @ geometry.invert(Ti) @ Tj)


def optimize(poses: list[np.ndarray], edges: list[tuple[int, int, np.ndarray, float]], iterations: int = 10,
             eps: float = 1e-6) -> list[np.ndarray]:
    """Poses (each (4, 4)) after Gauss-Newton on all edges, with numeric Jacobians (6 x 6 per block)."""
    P = [p.copy() for p in poses]
    n = len(P)
    if n < 2 or not edges:
        return P
    for _ in range(iterations):
        H = np.zeros((6 * n, 6 * n))
        b = np.zeros(6 * n)
        total = 0.0
        for i, j, Z, w in edges:
            r = residual(P[i], P[j], Z)
            total += w * float(r @ r)
            Ji = np.zeros((6, 6))
            Jj = np.zeros((6, 6))
            for k in range(6):
                d = np.zeros(6)
                d[k] = eps
                Ji[:, k] = (residual(P[i] @ se3_exp(d), P[j], Z) - r) / eps
                Jj[:, k] = (residual(P[i], P[j] @ se3_exp(d), Z) - r) / eps
            for a, Ja in ((i, Ji), (j, Jj)):
                b[6 * a : 6 * a + 6] += w * Ja.T @ r
                for c, Jc in ((i, Ji), (j, Jj)):
                    H[6 * a : 6 * a + 6, 6 * c : 6 * c + 6] += w * Ja.T @ Jc
        H[:6, :6] += 1e9 * np.eye(6)  # gauge: node 0 stays
        H += 1e-6 * np.eye(6 * n)
        dx = np.linalg.solve(H, -b)
        for a in range(n):
            P[a] = P[a] @ se3_exp(dx[6 * a : 6 * a + 6])
        if np.abs(dx).max() < 1e-7:
            break
    return P
