"""Test helpers for zonoset: hypothesis strategies and independent oracles.

This package is test-only: :mod:`zonoset.testing.strategies` imports
:mod:`hypothesis` (not a runtime dependency), and ``zonoset`` itself never
imports this package.

The oracles below are *independent* reference computations used to check the
library: they only use numpy, itertools and ``scipy`` (``linprog``, Qhull), never
zonoset's own operations or its HiGHS model.
"""

from __future__ import annotations

from itertools import product

import numpy as np

__all__ = ["sign_vertices", "lp_support_cz", "lp_support_hpolytope", "lp_point_in_cz"]


def sign_vertices(c, G) -> np.ndarray:
    """All ``2^m`` points ``c + G s`` with ``s in {-1, 1}^m`` (brute force), shape (2^m, n)."""
    c = np.asarray(c, dtype=float)
    G = np.asarray(G, dtype=float).reshape(c.shape[0], -1)
    m = G.shape[1]
    if m > 12:
        raise ValueError("sign_vertices: m <= 12 only")
    S = np.array(list(product((-1.0, 1.0), repeat=m)), dtype=float).reshape(2**m, m)
    return c + S @ G.T


def _linprog():
    from scipy.optimize import linprog

    return linprog


def lp_support_cz(c, G, A, b, d) -> float:
    """``max d'x`` over the CZ ``{c + G xi : A xi = b, |xi| <= 1}`` by ``scipy.optimize.linprog``.

    ``-inf`` when the CZ is empty.
    """
    c, G, d = (np.asarray(v, dtype=float) for v in (c, G, d))
    A, b = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
    m = G.shape[1]
    if m == 0:
        return float(c @ d) if np.all(np.abs(b) <= 1e-12) else -np.inf
    res = _linprog()(-(G.T @ d), A_eq=A if A.size else None, b_eq=b if A.size else None,
                     bounds=[(-1.0, 1.0)] * m, method="highs")
    if res.status == 2:
        return -np.inf
    assert res.status == 0, res.message
    return float(c @ d - res.fun)


def lp_support_hpolytope(H, h, d) -> float:
    """``max d'x`` over ``{x : H x <= h}`` by ``scipy.optimize.linprog`` (``inf`` unbounded, ``-inf`` empty)."""
    H, h, d = (np.asarray(v, dtype=float) for v in (H, h, d))
    res = _linprog()(-d, A_ub=H, b_ub=h, bounds=[(None, None)] * d.shape[0], method="highs")
    if res.status == 2:
        return -np.inf
    if res.status == 3:
        return np.inf
    assert res.status == 0, res.message
    return float(-res.fun)


def lp_point_in_cz(c, G, A, b, x, slack: float = 0.0) -> bool:
    """Whether ``x = c + G xi`` for some ``xi`` with ``A xi = b`` and ``|xi| <= 1 + slack`` (linprog)."""
    c, G, x = (np.asarray(v, dtype=float) for v in (c, G, x))
    A, b = np.asarray(A, dtype=float).reshape(-1, G.shape[1]), np.asarray(b, dtype=float)
    Aeq = np.vstack([G, A])
    beq = np.concatenate([x - c, b])
    res = _linprog()(np.zeros(G.shape[1]), A_eq=Aeq, b_eq=beq,
                     bounds=[(-1.0 - slack, 1.0 + slack)] * G.shape[1], method="highs")
    return res.status == 0
