"""Predicates: emptiness, point containment, set containment."""

from __future__ import annotations

from math import comb
from typing import Any

import numpy as np
import scipy.sparse as sp

from .._validate import points, same_dim
from ..errors import SolverError, ValidationError
from ..sets import ConstrainedZonotope, ConvexSet, HPolytope, Zonotope
from ..solvers import LPModel
from ..tolerances import DEFAULT, Tolerances
from ._lp import as_cz, feasible_set_lp

__all__ = ["is_empty", "contains", "contains_points", "contains_set", "EXACT_HREP_MAX_SUBSETS"]

#: Zonotope containment ``Z.contains(T)`` goes through Z's exact H-rep when its facet
#: enumeration visits at most this many (n-1)-subsets of generators; otherwise the LP
#: sufficient condition is used.
EXACT_HREP_MAX_SUBSETS = 20_000


def is_empty(S: ConvexSet, *, tol: Tolerances = DEFAULT) -> bool:
    """True when S is empty.

    Zonotopes are never empty (no solver). CZ: one feasibility LP over
    ``A xi = b, |xi| <= 1``; HPolytope: one LP over ``H x <= h``. Emptiness is
    claimed only on HiGHS's proven-infeasible status (within
    ``tol.feasibility``); any other non-optimal status raises SolverError.

    >>> from zonoset import ConstrainedZonotope
    >>> ConstrainedZonotope.empty(2).is_empty()
    True
    """
    if isinstance(S, Zonotope):
        return False
    if isinstance(S, ConstrainedZonotope) and S.n_gens == 0:
        return bool(np.any(np.abs(S.b) > tol.feasibility))
    if isinstance(S, HPolytope) and S.n_facets == 0:
        return False
    if not isinstance(S, (ConstrainedZonotope, HPolytope)):
        raise TypeError(f"is_empty: expected a zonoset set, got {type(S).__name__}")
    r = feasible_set_lp(S, tol).solve()
    if r.status == "infeasible":
        return True
    if r.status in ("optimal", "unbounded"):
        return False
    raise SolverError(f"emptiness test of {S!r}: HiGHS returned '{r.status}' ({r.native_status})")


def contains(S: ConvexSet, other: Any, *, tol: Tolerances = DEFAULT, method: str = "auto") -> Any:
    """Point containment (``other`` an array) or set containment (``other`` a set).

    Points: ``other`` of shape (n,) gives a bool, (k, n) gives a bool array;
    see :func:`contains_points`. Sets: see :func:`contains_set`.

    >>> from zonoset import Zonotope
    >>> B = Zonotope.from_box([-1, -1], [1, 1])
    >>> B.contains([[0.5, 0.5], [2.0, 0.0]]).tolist()
    [True, False]
    >>> B.contains(0.5 * B)
    True
    """
    if isinstance(other, ConvexSet):
        return contains_set(S, other, tol=tol, method=method)
    if method != "auto":
        raise ValidationError(f"method applies to set containment only, got method={method!r} for points")
    return contains_points(S, other, tol=tol)


def contains_points(S: ConvexSet, x: Any, *, tol: Tolerances = DEFAULT) -> Any:
    """Exact membership of points, with slack ``tol``.

    HPolytope: ``H x <= h + slack`` (vectorized, no solver). Zonotope / CZ:
    one LP model ``min t s.t. G xi = x - c, A xi = b, |xi_i| <= t`` whose row
    bounds change per point; ``x`` is inside when ``t <= 1 + tol.containment``.
    """
    X, single = points(x, S.dim)
    if isinstance(S, HPolytope):
        viol = X @ S.H.T - S.h
        out = np.all(viol <= tol.slack(np.maximum(1.0, np.abs(S.h))), axis=1)
    elif isinstance(S, (Zonotope, ConstrainedZonotope)):
        out = _contains_points_gen(as_cz(S, tol), X, tol)
    else:
        raise TypeError(f"contains: expected a zonoset set, got {type(S).__name__}")
    return bool(out[0]) if single else out


def _contains_points_gen(Z: ConstrainedZonotope, X: np.ndarray, tol: Tolerances) -> np.ndarray:
    n, m, nc = Z.dim, Z.n_gens, Z.n_cons
    k = X.shape[0]
    if m == 0:
        ok = np.all(np.abs(Z.b) <= tol.feasibility)
        d = np.abs(X - Z.center).max(axis=1)
        return (d <= tol.slack(np.maximum(1.0, np.abs(Z.center).max()))) & ok
    # variables [xi (m), t]; rows: G xi = x - c (n), A xi = b (nc), xi - t <= 0, -xi - t <= 0
    I = sp.eye(m, format="csr")
    one = sp.csr_matrix(np.ones((m, 1)))
    A = sp.vstack([
        sp.hstack([sp.csr_matrix(Z.generators), sp.csr_matrix((n, 1))]),
        sp.hstack([sp.csr_matrix(Z.A), sp.csr_matrix((nc, 1))]),
        sp.hstack([I, -one]),
        sp.hstack([-I, -one]),
    ], format="csc")
    lo = np.concatenate([np.zeros(n), Z.b, np.full(2 * m, -np.inf)])
    hi = np.concatenate([np.zeros(n), Z.b, np.zeros(2 * m)])
    c = np.zeros(m + 1)
    c[-1] = 1.0
    model = LPModel(c, A, lo, hi, np.r_[np.full(m, -np.inf), 0.0], np.full(m + 1, np.inf), tol=tol)
    out = np.zeros(k, dtype=bool)
    for i in range(k):
        r = X[i] - Z.center
        lo[:n] = r
        hi[:n] = r
        model.set_row_bounds(lo, hi)
        res = model.solve()
        if res.status == "optimal":
            out[i] = res.objective <= 1.0 + tol.containment
        elif res.status != "infeasible":
            raise SolverError(f"point containment in {Z!r}: HiGHS returned '{res.status}' ({res.native_status})")
    return out


def contains_set(S: ConvexSet, T: ConvexSet, *, tol: Tolerances = DEFAULT, method: str = "auto") -> bool:
    """Whether ``T ⊆ S``.

    Parameters
    ----------
    method : {"auto", "exact", "lp"}
        * S an HPolytope: always exact, ``h_T(H_i) <= h_i + slack`` for every
          facet (one LP model over T).
        * S a Zonotope, ``"exact"`` (and ``"auto"`` when its facet enumeration
          visits at most :data:`EXACT_HREP_MAX_SUBSETS` subsets): exact through
          ``S.to_hpolytope()``.
        * otherwise (``"lp"``, or S a CZ): the LP sufficient condition of
          Sadraddini and Tedrake (2019) in the CZ form of Raghuraman and Koeln
          (2022, Thm. 3): ``T ⊆ S`` if there are ``Γ, β, Λ`` with
          ``G_T = G_S Γ``, ``c_T - c_S = G_S β``, ``A_S Γ = Λ A_T``,
          ``A_S β + Λ b_T = b_S`` and ``|Γ| 1 + |β| <= 1`` (one LP).
          **True is a certificate; False may be a false negative.**

    Returns
    -------
    bool
    """
    same_dim("contains", S, T)
    if method not in ("auto", "exact", "lp"):
        raise ValidationError(f"method must be 'auto', 'exact' or 'lp', got {method!r}")
    if is_empty(T, tol=tol):
        return True
    if isinstance(S, HPolytope):
        if S.n_facets == 0:
            return True
        hT = np.asarray(T.support(S.H.T, tol=tol))
        return bool(np.all(hT <= S.h + tol.slack(np.maximum(1.0, np.abs(S.h)))))
    if isinstance(S, Zonotope):
        m_eff = S.n_gens
        small = S.dim == 1 or comb(m_eff, S.dim - 1) <= EXACT_HREP_MAX_SUBSETS
        if method == "exact" or (method == "auto" and small):
            return contains_set(S.to_hpolytope(tol=tol), T, tol=tol)
    elif method == "exact":
        raise ValidationError("method='exact' needs S to be an HPolytope or a Zonotope; use 'lp' for a CZ")
    if is_empty(S, tol=tol):
        return False
    return _contains_lp(as_cz(S, tol), as_cz(T, tol), tol)


def _contains_lp(S: ConstrainedZonotope, T: ConstrainedZonotope, tol: Tolerances) -> bool:
    """Sufficient LP test for T ⊆ S (CZs); True is a certificate.

    x = c_T + G_T xi_T with A_T xi_T = b_T, |xi_T| <= 1 is mapped to
    xi_S = Γ xi_T + β. Then x = c_S + G_S xi_S for all such xi_T when
    G_S Γ = G_T and c_S + G_S β = c_T; A_S xi_S = b_S holds when
    A_S Γ = Λ A_T and A_S β + Λ b_T = b_S; |xi_S| <= 1 holds when
    |Γ| 1 + |β| <= 1.
    """
    mS, mT, ncS, ncT, n = S.n_gens, T.n_gens, S.n_cons, T.n_cons, S.dim
    nG, nb, nL = mS * mT, mS, ncS * ncT
    nv = 2 * nG + 2 * nb + nL  # Γ, β, Λ, |Γ| bounds, |β| bounds
    oG, ob, oL, oaG, oab = 0, nG, nG + nb, nG + nb + nL, 2 * nG + nb + nL
    rows, lo, hi = [], [], []
    # Γ is stored row-major: Γ[i, j] at oG + i*mT + j
    GS = sp.csr_matrix(S.generators)
    # G_S Γ = G_T  -> kron(G_S, I_mT) vec(Γ) = vec(G_T)
    rows.append(sp.hstack([sp.kron(GS, sp.eye(mT)), sp.csr_matrix((n * mT, nv - nG))]))
    lo.append(T.generators.ravel()); hi.append(T.generators.ravel())
    # G_S β = c_T - c_S
    rows.append(sp.hstack([sp.csr_matrix((n, nG)), GS, sp.csr_matrix((n, nv - nG - nb))]))
    lo.append(T.center - S.center); hi.append(T.center - S.center)
    if ncS:
        AS = sp.csr_matrix(S.A)
        # A_S Γ - Λ A_T = 0   (Λ row-major: Λ[i, l] at oL + i*ncT + l)
        left = sp.kron(AS, sp.eye(mT))
        right = sp.kron(sp.eye(ncS), sp.csr_matrix(T.A.T)) if ncT else sp.csr_matrix((ncS * mT, 0))
        rows.append(sp.hstack([left, sp.csr_matrix((ncS * mT, nb)), -right, sp.csr_matrix((ncS * mT, nv - oaG))]))
        lo.append(np.zeros(ncS * mT)); hi.append(np.zeros(ncS * mT))
        # A_S β + Λ b_T = b_S
        Lb = sp.kron(sp.eye(ncS), sp.csr_matrix(T.b.reshape(1, -1))) if ncT else sp.csr_matrix((ncS, 0))
        rows.append(sp.hstack([sp.csr_matrix((ncS, nG)), AS, Lb, sp.csr_matrix((ncS, nv - oaG))]))
        lo.append(S.b); hi.append(S.b)
    # |Γ| <= aΓ, |β| <= aβ
    for off, cnt, aoff in ((oG, nG, oaG), (ob, nb, oab)):
        E = sp.csr_matrix((np.ones(cnt), (np.arange(cnt), off + np.arange(cnt))), shape=(cnt, nv))
        Aa = sp.csr_matrix((np.ones(cnt), (np.arange(cnt), aoff + np.arange(cnt))), shape=(cnt, nv))
        rows += [E - Aa, -E - Aa]
        lo += [np.full(cnt, -np.inf)] * 2
        hi += [np.zeros(cnt)] * 2
    # sum_j aΓ[i, j] + aβ[i] <= 1
    R = sp.hstack([sp.csr_matrix((mS, oaG)), sp.kron(sp.eye(mS), sp.csr_matrix(np.ones((1, mT)))), sp.eye(mS)])
    rows.append(R)
    lo.append(np.full(mS, -np.inf)); hi.append(np.full(mS, 1.0 + tol.containment))
    A = sp.vstack(rows, format="csc")
    r = LPModel(np.zeros(nv), A, np.concatenate(lo), np.concatenate(hi), tol=tol).solve()
    if r.status == "optimal":
        return True
    if r.status == "infeasible":
        return False
    raise SolverError(f"containment LP for {T!r} in {S!r}: HiGHS returned '{r.status}' ({r.native_status})")
