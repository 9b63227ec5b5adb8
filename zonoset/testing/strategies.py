"""Hypothesis strategies for zonoset sets (test-only; needs ``hypothesis``).

All sets are small (dimension 1-6, at most 8 generators, entries bounded by
``magnitude``) so property tests stay fast. Every strategy builds sets that are
**non-empty by construction**:

* :func:`zonotopes` -- any centre / generator matrix (``m = 0`` allowed: a point);
* :func:`czs` -- a zonotope cut by a halfspace through one of its points, or the
  intersection of two zonotopes that share a point;
* :func:`hpolytopes` -- a box cut by halfspaces that keep its centre (bounded),
  or the H-representation of a full-dimensional zonotope;
* :func:`directions` -- non-zero finite vectors;
* :func:`invertible_matrices` -- ``L D U`` products with unit-triangular ``L, U``
  and ``|D_ii| >= 0.5`` (always invertible, moderately conditioned).

Entries are rounded to three decimals so no tiny (e.g. ``1e-300``) values appear.
Usage::

    from hypothesis import given
    from zonoset.testing import strategies as zst

    @given(zst.zonotopes(dim=2))
    def test_dim(Z):
        assert Z.dim == 2
"""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import strategies as st

import zonoset as zs

__all__ = [
    "MAX_DIM", "MAX_GENS", "MAGNITUDE",
    "dims", "reals", "vectors", "matrices", "directions", "direction_matrices",
    "zonotopes", "full_dim_zonotopes", "czs", "cz_halfspace_cuts", "cz_intersections",
    "box_hpolytopes", "zonotope_hpolytopes", "hpolytopes", "sets", "invertible_matrices",
    "sets_with_dim",
]

MAX_DIM = 6
MAX_GENS = 8
MAGNITUDE = 2.0


def dims(min_dim: int = 1, max_dim: int = MAX_DIM) -> st.SearchStrategy[int]:
    """Dimensions in ``[min_dim, max_dim]``."""
    return st.integers(min_dim, max_dim)


def reals(magnitude: float = MAGNITUDE) -> st.SearchStrategy[float]:
    """Floats in ``[-magnitude, magnitude]`` rounded to 3 decimals."""
    return st.floats(-magnitude, magnitude, allow_nan=False, allow_infinity=False).map(
        lambda x: round(x, 3) + 0.0
    )


def vectors(n: int, magnitude: float = MAGNITUDE) -> st.SearchStrategy[np.ndarray]:
    """Float vectors of shape (n,)."""
    return st.lists(reals(magnitude), min_size=n, max_size=n).map(lambda v: np.array(v, dtype=float))


def matrices(rows: int, cols: int, magnitude: float = MAGNITUDE) -> st.SearchStrategy[np.ndarray]:
    """Float matrices of shape (rows, cols) (cols may be 0)."""
    return st.lists(reals(magnitude), min_size=rows * cols, max_size=rows * cols).map(
        lambda v: np.array(v, dtype=float).reshape(rows, cols)
    )


def directions(n: int, min_norm: float = 0.1) -> st.SearchStrategy[np.ndarray]:
    """Non-zero directions of shape (n,) with 2-norm at least ``min_norm``."""
    return vectors(n, 1.0).filter(lambda d: float(np.linalg.norm(d)) >= min_norm)


def direction_matrices(n: int, k: int = 4) -> st.SearchStrategy[np.ndarray]:
    """``k`` non-zero directions as the columns of an (n, k) matrix."""
    return st.lists(directions(n), min_size=k, max_size=k).map(lambda ds: np.column_stack(ds))


@st.composite
def zonotopes(draw: Any, dim: int | None = None, min_gens: int = 0, max_gens: int = MAX_GENS,
              magnitude: float = MAGNITUDE) -> zs.Zonotope:
    """Random zonotopes (possibly flat; ``min_gens = 0`` allows a single point)."""
    n = dim if dim is not None else draw(dims())
    m = draw(st.integers(min_gens, max_gens))
    c = draw(vectors(n, magnitude))
    G = draw(matrices(n, m, magnitude))
    return zs.Zonotope(c, G)


@st.composite
def full_dim_zonotopes(draw: Any, dim: int | None = None, max_extra: int = 3,
                       magnitude: float = MAGNITUDE) -> zs.Zonotope:
    """Full-dimensional zonotopes: a diagonally dominant n x n block plus up to ``max_extra`` generators."""
    n = dim if dim is not None else draw(dims())
    c = draw(vectors(n, magnitude))
    diag = draw(st.lists(st.floats(0.5, magnitude).map(lambda x: round(x, 3)), min_size=n, max_size=n))
    B = np.diag(diag) + draw(matrices(n, n, 0.4 / n)) * (1 - np.eye(n))
    k = draw(st.integers(0, max_extra))
    return zs.Zonotope(c, np.hstack([B, draw(matrices(n, k, magnitude))]))


def _point_in(draw: Any, Z: zs.Zonotope, shrink: float = 0.5) -> np.ndarray:
    xi = draw(vectors(Z.n_gens, shrink))
    return Z.center + Z.generators @ xi


@st.composite
def cz_halfspace_cuts(draw: Any, dim: int | None = None, max_gens: int = 6) -> zs.ConstrainedZonotope:
    """``Z ∩ {x : a'x <= a'p + t}`` with ``p`` a point of Z and ``t >= 0`` (non-empty)."""
    n = dim if dim is not None else draw(dims())
    Z = draw(zonotopes(dim=n, min_gens=1, max_gens=max_gens))
    p = _point_in(draw, Z)
    a = draw(directions(n))
    t = draw(st.floats(0.0, 1.0).map(lambda x: round(x, 3)))
    cz = Z & zs.HPolytope(a.reshape(1, n), [float(a @ p) + t])
    return cz if isinstance(cz, zs.ConstrainedZonotope) else zs.ConstrainedZonotope.from_zonotope(cz)


@st.composite
def cz_intersections(draw: Any, dim: int | None = None, max_gens: int = 4) -> zs.ConstrainedZonotope:
    """``Z1 ∩ Z2`` where Z2 is centred at a point of Z1 (non-empty)."""
    n = dim if dim is not None else draw(dims())
    Z1 = draw(zonotopes(dim=n, min_gens=1, max_gens=max_gens))
    p = _point_in(draw, Z1)
    G2 = draw(matrices(n, draw(st.integers(1, max_gens))))
    return Z1 & zs.Zonotope(p, G2)


def czs(dim: int | None = None) -> st.SearchStrategy[zs.ConstrainedZonotope]:
    """Non-empty constrained zonotopes (halfspace cuts or zonotope intersections)."""
    return st.one_of(cz_halfspace_cuts(dim=dim), cz_intersections(dim=dim))


@st.composite
def box_hpolytopes(draw: Any, dim: int | None = None, max_cuts: int = 3) -> zs.HPolytope:
    """A box ``[lo, hi]`` (positive widths) cut by halfspaces that keep its centre: bounded, full-dimensional."""
    n = dim if dim is not None else draw(dims())
    lo = draw(vectors(n))
    w = np.array(draw(st.lists(st.floats(0.2, 2.0).map(lambda x: round(x, 3)), min_size=n, max_size=n)))
    hi = lo + w
    mid = (lo + hi) / 2.0
    k = draw(st.integers(0, max_cuts))
    H = [np.eye(n), -np.eye(n)]
    h = [hi, -lo]
    for _ in range(k):
        a = draw(directions(n))
        t = draw(st.floats(0.05, 1.0).map(lambda x: round(x, 3)))
        H.append(a.reshape(1, n))
        h.append(np.array([float(a @ mid) + t * float(np.linalg.norm(a))]))
    return zs.HPolytope(np.vstack(H), np.concatenate(h))


@st.composite
def zonotope_hpolytopes(draw: Any, dim: int | None = None) -> zs.HPolytope:
    """H-representation of a full-dimensional zonotope (n <= 4 to keep the facet count small)."""
    n = dim if dim is not None else draw(dims(1, 4))
    return draw(full_dim_zonotopes(dim=n, max_extra=2)).to_hpolytope()


def hpolytopes(dim: int | None = None) -> st.SearchStrategy[zs.HPolytope]:
    """Bounded, non-empty H-polytopes."""
    if dim is not None and dim > 4:
        return box_hpolytopes(dim=dim)
    return st.one_of(box_hpolytopes(dim=dim), zonotope_hpolytopes(dim=dim))


def sets(dim: int | None = None) -> st.SearchStrategy[zs.ConvexSet]:
    """Any of the three set types (non-empty, bounded)."""
    return st.one_of(zonotopes(dim=dim), czs(dim=dim), hpolytopes(dim=dim))


@st.composite
def sets_with_dim(draw: Any, kinds: tuple[str, ...] = ("zono", "cz", "hpoly"), count: int = 1,
                  min_dim: int = 1, max_dim: int = MAX_DIM) -> tuple:
    """``(n, S1, ..., Scount)``: sets of one common dimension n of the given kinds (one per slot)."""
    n = draw(dims(min_dim, max_dim))
    make = {"zono": zonotopes, "cz": czs, "hpoly": hpolytopes}
    out = [n]
    for i in range(count):
        kind = kinds[i] if len(kinds) == count else draw(st.sampled_from(kinds))
        out.append(draw(make[kind](dim=n)))
    return tuple(out)


@st.composite
def invertible_matrices(draw: Any, n: int) -> np.ndarray:
    """``L D U`` with unit-triangular L, U (entries <= 0.5) and ``0.5 <= |D_ii| <= 2``: always invertible."""
    L = np.tril(draw(matrices(n, n, 0.5)), -1) + np.eye(n)
    U = np.triu(draw(matrices(n, n, 0.5)), 1) + np.eye(n)
    d = draw(st.lists(st.floats(0.5, 2.0).map(lambda x: round(x, 3)), min_size=n, max_size=n))
    s = draw(st.lists(st.sampled_from([-1.0, 1.0]), min_size=n, max_size=n))
    return L @ np.diag(np.array(d) * np.array(s)) @ U
