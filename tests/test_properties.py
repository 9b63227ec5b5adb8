"""Property-based tests (hypothesis, dimensions 1-6) of the set algebra.

Every property compares two *different* computations (e.g. the support of a
sum against the sum of supports, a set against an independent scipy LP or a
brute-force vertex enumeration), so a wrong operation makes it fail.
"""

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import zonoset as zs
from zonoset.testing import lp_support_cz, lp_support_hpolytope, sign_vertices
from zonoset.testing import strategies as zst


def _close(a, b, scale=1.0, rtol=1e-6):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.allclose(a, b, rtol=0.0, atol=rtol * max(1.0, scale))


def _scale(*sets):
    s = 1.0
    for S in sets:
        for name in ("center", "generators", "h"):
            if hasattr(S, name) and getattr(S, name).size:
                s = max(s, float(np.abs(getattr(S, name)).sum()))
    return s


@st.composite
def _pair(draw, k1, k2):
    n = draw(zst.dims())
    make = {"zono": zst.zonotopes, "cz": zst.czs, "hpoly": zst.hpolytopes}
    return n, draw(make[k1](dim=n)), draw(make[k2](dim=n)), draw(zst.direction_matrices(n, 3))


# --- Minkowski sum ------------------------------------------------------------------------------

@pytest.mark.parametrize("k1,k2", [("zono", "zono"), ("zono", "cz"), ("cz", "cz")])
@given(data=st.data())
def test_support_of_minkowski_sum_is_sum_of_supports(k1, k2, data):
    n, X, Y, D = data.draw(_pair(k1, k2))
    S = X + Y
    expected = np.asarray(X.support(D)) + np.asarray(Y.support(D))
    assert _close(S.support(D), expected, _scale(X, Y))
    if k1 == k2 == "zono":
        assert isinstance(S, zs.Zonotope)
    else:
        assert isinstance(S, zs.ConstrainedZonotope)


@pytest.mark.parametrize("k1,k2", [("zono", "cz"), ("cz", "cz"), ("hpoly", "zono")])
@given(data=st.data())
def test_minkowski_sum_commutes(k1, k2, data):
    n, X, Y, D = data.draw(_pair(k1, k2))
    assert _close((X + Y).support(D), (Y + X).support(D), _scale(X, Y))


# --- linear maps --------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["zono", "cz"])
@given(data=st.data())
def test_support_of_linear_map(kind, data):
    n = data.draw(zst.dims())
    S = data.draw(zst.zonotopes(dim=n) if kind == "zono" else zst.czs(dim=n))
    p = data.draw(zst.dims())
    M = data.draw(zst.matrices(p, n, 1.5))
    D = data.draw(zst.direction_matrices(p, 3))
    MS = M @ S
    assert MS.dim == p
    assert _close(MS.support(D), S.support(M.T @ D), _scale(S) * (1 + np.abs(M).sum()))


@given(data=st.data())
def test_support_of_invertible_linear_map_of_hpolytope(data):
    n = data.draw(zst.dims())
    P = data.draw(zst.hpolytopes(dim=n))
    M = data.draw(zst.invertible_matrices(n))
    D = data.draw(zst.direction_matrices(n, 3))
    MP = M @ P
    assert isinstance(MP, zs.HPolytope)
    # reference: an independent linprog over P's own H-rep at M' d
    ref = [lp_support_hpolytope(P.H, P.h, M.T @ D[:, j]) for j in range(D.shape[1])]
    assert _close(MP.support(D), ref, _scale(P) * (1 + np.abs(M).sum()))


# --- intersection, sampling ---------------------------------------------------------------------

@given(S=zst.sets(), data=st.data())
def test_self_intersection_is_identity(S, data):
    D = data.draw(zst.direction_matrices(S.dim, 3))
    assert _close((S & S).support(D), S.support(D), _scale(S))


@given(S=zst.sets(), seed=st.integers(0, 2**16))
def test_sampled_points_are_inside(S, seed):
    X = S.sample(5, rng=seed)
    assert X.shape == (5, S.dim)
    assert np.all(S.contains(X))
    # the points are also inside according to the supports (independent of contains)
    D = np.vstack([np.eye(S.dim), -np.eye(S.dim)]).T
    h = np.asarray(S.support(D))
    assert np.all(X @ D <= h + 1e-6 * _scale(S))


# --- H-representation of zonotopes --------------------------------------------------------------

@given(Z=zst.zonotopes(max_gens=6), seed=st.integers(0, 2**16))
def test_to_hpolytope_agrees_with_zonotope_on_points(Z, seed):
    P = Z.to_hpolytope()
    lo, hi = Z.interval_hull()
    pad = 0.2 * (hi - lo) + 0.1
    rng = np.random.default_rng(seed)
    X = rng.uniform(lo - pad, hi + pad, size=(12, Z.dim))
    X = np.vstack([X, Z.center])  # the centre is always inside
    viol = (X @ P.H.T - P.h).max(axis=1)
    X = X[np.abs(viol) >= 1e-6]
    assume(X.shape[0] > 0)
    assert np.array_equal(Z.contains(X), P.contains(X))


# --- interval hull ------------------------------------------------------------------------------

def _ref_support(S, d):
    if isinstance(S, zs.Zonotope):
        return float((sign_vertices(S.center, S.generators) @ d).max())
    if isinstance(S, zs.ConstrainedZonotope):
        return lp_support_cz(S.center, S.generators, S.A, S.b, d)
    return lp_support_hpolytope(S.H, S.h, d)


@given(S=zst.sets())
def test_interval_hull_is_tight_on_every_side(S):
    lo, hi = S.interval_hull()
    n = S.dim
    E = np.eye(n)
    ref_hi = np.array([_ref_support(S, E[i]) for i in range(n)])
    ref_lo = np.array([-_ref_support(S, -E[i]) for i in range(n)])
    sc = _scale(S)
    assert _close(hi, ref_hi, sc) and _close(lo, ref_lo, sc)
    # every side is touched by a point of S
    _, pts = zs.support_points(S, np.hstack([E, -E]))
    assert np.all(S.contains(pts))
    assert _close(pts[np.arange(n), np.arange(n)], hi, sc)
    assert _close(pts[n + np.arange(n), np.arange(n)], lo, sc)


# --- serialization ------------------------------------------------------------------------------

@given(S=zst.sets())
def test_json_round_trip_is_bitwise_identity(S):
    R = zs.from_json(zs.to_json(S))
    assert type(R) is type(S)
    names = {zs.Zonotope: ("center", "generators"), zs.ConstrainedZonotope: ("center", "generators", "A", "b"),
             zs.HPolytope: ("H", "h")}[type(S)]
    for name in names:
        a, b = getattr(S, name), getattr(R, name)
        assert a.shape == b.shape and a.dtype == b.dtype
        assert a.tobytes() == b.tobytes(), name


# --- conversions --------------------------------------------------------------------------------

@given(P=zst.hpolytopes(), data=st.data())
def test_cz_from_hpolytope_equals_polytope(P, data):
    D = data.draw(zst.direction_matrices(P.dim, 4))
    C = zs.ConstrainedZonotope.from_hpolytope(P)
    ref = [lp_support_hpolytope(P.H, P.h, D[:, j]) for j in range(D.shape[1])]
    assert _close(C.support(D), ref, _scale(P))


# --- order reduction ----------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["girard", "combastel", "pca", "scott"])
@given(Z=zst.zonotopes(min_gens=1), order=st.sampled_from([1, 1.5, 2, 3]), data=st.data())
def test_reduce_order_is_outer_and_meets_bound(method, Z, order, data):
    R = zs.reduce_order(Z, order, method=method)
    assert R.n_gens <= int(np.floor(order * Z.dim))
    assert np.array_equal(R.center, Z.center)
    D = np.column_stack([data.draw(zst.direction_matrices(Z.dim, 6)), np.eye(Z.dim), -np.eye(Z.dim)])
    # Z's support by brute force over its sign vertices, R's in closed form
    hZ = (sign_vertices(Z.center, Z.generators) @ D).max(axis=0)
    assert np.all(np.asarray(R.support(D)) >= hZ - 1e-9 * _scale(Z))
