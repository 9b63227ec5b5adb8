"""Core set operations against the fixed reference problems in tests/data/reference_problems.json.

Each problem carries independently computed answers (see tests/data/REFERENCE_README.md); its
``source`` field is cited in a comment next to the test, its ``tolerance`` is used for comparisons.
"""

import json
from itertools import product
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import zonoset as zs

_DATA = Path(__file__).parent / "data" / "reference_problems.json"
_PROBLEMS = {p["id"]: p for p in json.loads(_DATA.read_text())["problems"]}


def _problem(pid):
    return _PROBLEMS[pid]


def _same_points(P, Q, atol):
    P, Q = np.asarray(P, dtype=float), np.asarray(Q, dtype=float)
    assert P.shape == Q.shape, (P.shape, Q.shape)
    D = np.linalg.norm(P[:, None, :] - Q[None, :, :], axis=2)
    assert D.min(axis=1).max() <= atol and D.min(axis=0).max() <= atol


def _shoelace(P):
    x, y = P[:, 0], P[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def test_zono2d_hrep():
    # source: "computed" (facet normals orthogonal to generators, cross-checked with pycddlib exact)
    p = _problem("zono2d_hrep")
    tol, exp = p["tolerance"], p["expected"]
    Z = zs.Zonotope(p["inputs"]["c"], p["inputs"]["G"])
    P = Z.to_hpolytope()
    assert P.n_facets == exp["num_facets"]
    nrm = np.linalg.norm(P.H, axis=1)
    mine = np.column_stack([P.H / nrm[:, None], P.h / nrm])
    ref = np.column_stack([exp["A_unit_normals_sorted_by_angle"], exp["b"]])
    _same_points(mine, ref, tol)
    _same_points(Z.vertices(), exp["vertices_ccw"], tol)
    assert Z.volume() == pytest.approx(exp["area"], abs=tol)
    assert _shoelace(np.asarray(exp["vertices_ccw"])) == pytest.approx(exp["area"])


def test_zono_volume():
    # source: Gover & Krikorian 2010 (determinant formula; cross-checked with ConvexHull)
    p = _problem("zono_volume")
    for case, vol in zip(p["inputs"]["cases"], p["expected"]["volumes"]):
        G = np.array(case["G"])
        Z = zs.Zonotope(np.zeros(G.shape[0]), G)
        assert Z.volume() == pytest.approx(vol, rel=p["tolerance"])
        # same zonotope shifted: volume is translation invariant
        assert (Z + np.ones(G.shape[0])).volume() == pytest.approx(vol, rel=p["tolerance"])


def test_minkowski_vrep_triangle_plus_square():
    # source: "computed" (pairwise vertex sums, hull by pycddlib exact fractions and scipy ConvexHull)
    p = _problem("minkowski_vrep")
    tol, exp = p["tolerance"], p["expected"]
    tri = np.array(p["inputs"]["P1"])
    assert tri.tolist() == [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    T = zs.HPolytope([[-1.0, 0.0], [0.0, -1.0], [1.0, 1.0]], [0.0, 0.0, 1.0])  # conv(P1)
    sq = np.array(p["inputs"]["Q1"])
    Q = zs.Zonotope.from_box(sq.min(axis=0), sq.max(axis=0))  # conv(Q1)
    for S in (T + Q, Q + T):
        assert isinstance(S, zs.ConstrainedZonotope)
        V = S.vertices()
        assert len(V) == exp["sum1_num_vertices"]
        _same_points(V, exp["sum1_vertices_ccw"], tol)
        assert _shoelace(V) == pytest.approx(exp["sum1_area"], abs=tol)


def test_minkowski_vrep_cube_plus_octahedron():
    # source: "computed" (pairwise vertex sums, hull by pycddlib exact fractions and scipy ConvexHull)
    p = _problem("minkowski_vrep")
    tol, exp = p["tolerance"], p["expected"]
    cube = zs.Zonotope.from_box(-np.ones(3), np.ones(3))
    octa = zs.HPolytope(np.array(list(product((-1.0, 1.0), repeat=3))), np.ones(8))  # conv(±e_i)
    S = cube + octa
    assert S.support([1.0, 1.0, 1.0]) == pytest.approx(exp["sum2_support_111"], abs=tol)
    assert S.support([1.0, 0.0, 0.0]) == pytest.approx(exp["sum2_support_100"], abs=tol)
    # hull of support points in many generic directions recovers the vertices (each is a unique maximizer)
    rng = np.random.default_rng(0)
    D = rng.normal(size=(3, 600))
    _, pts = zs.support_points(S, D)
    pts = np.unique(np.round(pts, 6), axis=0)
    hull = ConvexHull(pts)
    assert len(hull.vertices) == exp["sum2_num_vertices"]
    assert hull.volume == pytest.approx(exp["sum2_volume"], abs=tol)
    eq = np.round(hull.equations, 6)
    assert len(np.unique(eq, axis=0)) == exp["sum2_num_facets"]


def test_zono_minkowski():
    # source: "computed" (closed form vs vertex brute force)
    p = _problem("zono_minkowski")
    tol, inp, exp = p["tolerance"], p["inputs"], p["expected"]
    Z1, Z2 = zs.Zonotope(inp["c1"], inp["G1"]), zs.Zonotope(inp["c2"], inp["G2"])
    S = Z1 + Z2
    assert isinstance(S, zs.Zonotope)
    assert np.allclose(S.center, exp["c"], atol=tol) and np.allclose(S.generators, exp["G"], atol=tol)
    D = np.array(inp["directions"], dtype=float).T
    assert np.allclose(S.support(D), exp["support_bruteforce"], atol=tol)
    assert np.allclose(np.asarray(Z1.support(D)) + Z2.support(D), exp["support"], atol=tol)
    assert len(S.vertices()) == exp["num_vertices"]
    assert S.volume() == pytest.approx(exp["area"], abs=tol)
    # the CZ path gives the same sum
    C = Z1.to_cz() + Z2
    assert np.allclose(C.support(D), exp["support"], atol=tol)


def test_cz_support():
    # source: "computed" (LP over CZ factors with scipy HiGHS vs LP over the equivalent H-rep)
    p = _problem("cz_support")
    tol, inp, exp = p["tolerance"], p["inputs"], p["expected"]
    C = zs.ConstrainedZonotope(inp["c"], inp["G"], inp["A"], inp["b"])
    for key, d in inp["directions"].items():
        assert C.support(np.array(d, dtype=float)) == pytest.approx(exp["support"][key], abs=tol)
        assert exp["support"][key] == exp["expected_closed_form"][key]
    D = np.array(list(inp["directions"].values()), dtype=float).T
    assert np.allclose(C.support(D), [exp["support"][k] for k in inp["directions"]], atol=tol)
    V = C.vertices()
    _same_points(V, exp["vertices"], 1e-6)
    assert _shoelace(V) == pytest.approx(exp["area"], abs=1e-6)
    # the same set as box ∩ halfspace (the note of the problem)
    B = zs.Zonotope.from_box([-1.0, -1.0], [1.0, 1.0]) & zs.HPolytope([[1.0, 1.0]], [1.0])
    assert np.allclose(B.support(D), C.support(D), atol=tol)


def test_interval_hull():
    # source: Girard 2005 / Kuehn 1998 (box reduction)
    p = _problem("interval_hull")
    tol, inp, exp = p["tolerance"], p["inputs"], p["expected"]
    Z = zs.Zonotope(inp["c"], inp["G"])
    lo, hi = Z.interval_hull()
    assert np.allclose(lo, exp["lb"], atol=tol) and np.allclose(hi, exp["ub"], atol=tol)
    lo2, hi2 = Z.to_cz().interval_hull()  # LP path
    assert np.allclose(lo2, exp["lb"], atol=tol) and np.allclose(hi2, exp["ub"], atol=tol)
    assert Z.bounding_box().volume() == pytest.approx(exp["volume_box"], abs=tol)
    assert Z.volume() == pytest.approx(exp["volume_Z"], abs=tol)
    # containment_test: any order reduction contains Z (random unit directions)
    rng = np.random.default_rng(1)
    D = rng.normal(size=(3, 50))
    D /= np.linalg.norm(D, axis=0)
    hZ = np.asarray(Z.support(D))
    for method in ("girard", "combastel", "pca", "scott"):
        R = Z.reduce(1, method=method)
        assert R.n_gens <= 3
        assert np.all(np.asarray(R.support(D)) >= hZ - 1e-12)
        assert R.contains(Z)


def test_affine_and_intersection():
    # source: "computed" (closed form; emptiness = LP infeasibility of {xi : A xi = b, |xi| <= 1})
    p = _problem("affine_and_intersection")
    tol, inp, exp = p["tolerance"], p["inputs"], p["expected"]
    a = inp["affine"]
    Z = zs.Zonotope(a["c"], a["G"])
    Y = np.array(a["M"]) @ Z + np.array(a["t"], dtype=float)
    assert np.allclose(Y.center, exp["affine"]["c"], atol=tol)
    assert np.allclose(Y.generators, exp["affine"]["G"], atol=tol)
    Y2 = zs.affine_map(a["M"], Z, a["t"])
    assert np.allclose(Y2.center, exp["affine"]["c"], atol=tol)

    def box(b):
        b = np.array(b, dtype=float)
        return zs.Zonotope.from_box(b[:, 0], b[:, 1])

    i1 = inp["inter1"]
    X = box(i1["Z1_box"]) & box(i1["Z2_box"])
    assert isinstance(X, zs.ConstrainedZonotope)
    assert X.support([1.0, 0.0]) == pytest.approx(exp["inter1"]["support_e1"], abs=tol)
    assert X.support([-1.0, 0.0]) == pytest.approx(exp["inter1"]["support_minus_e1"], abs=tol)
    lo, hi = X.interval_hull()
    rb = np.array(exp["inter1"]["result_box"], dtype=float)
    assert np.allclose(lo, rb[:, 0], atol=tol) and np.allclose(hi, rb[:, 1], atol=tol)
    assert _shoelace(X.vertices()) == pytest.approx(exp["inter1"]["area"], abs=tol)

    i2 = inp["inter2"]
    E = box(i2["Z1_box"]) & box(i2["Z2_box"])
    assert E.is_empty() is exp["inter2"]["empty"]
    assert E.support([1.0]) == -np.inf
