"""LP formulations shared by the operations (solver calls go through zonoset.solvers)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..sets import ConstrainedZonotope, HPolytope, Zonotope
from ..solvers import LPModel
from ..tolerances import Tolerances


def feasible_set_lp(S: ConstrainedZonotope | HPolytope, tol: Tolerances, *, maximize: bool = True) -> LPModel:
    """LP model over the parameter space of S with a zero objective.

    For a CZ the variables are ``xi`` (``A xi = b``, ``-1 <= xi <= 1``); for an
    HPolytope they are ``x`` (``H x <= h``).
    """
    if isinstance(S, ConstrainedZonotope):
        m = S.n_gens
        return LPModel(np.zeros(m), S.A, S.b, S.b, -np.ones(m), np.ones(m), maximize=maximize, tol=tol)
    return LPModel(np.zeros(S.dim), S.H, np.full(S.n_facets, -np.inf), S.h, maximize=maximize, tol=tol)


def as_cz(S, tol: Tolerances) -> ConstrainedZonotope:
    """Exact CZ of a Zonotope, CZ or bounded HPolytope."""
    if isinstance(S, ConstrainedZonotope):
        return S
    if isinstance(S, Zonotope):
        return ConstrainedZonotope.from_zonotope(S)
    if isinstance(S, HPolytope):
        return ConstrainedZonotope.from_hpolytope(S, tol=tol)
    raise TypeError(f"expected a zonoset set, got {type(S).__name__}")


def blockdiag(*mats: np.ndarray) -> np.ndarray:
    """Dense block-diagonal matrix of 2-D arrays (zero-size blocks allowed)."""
    return sp.block_diag([sp.csr_matrix(M) for M in mats], format="csr").toarray() if mats else np.zeros((0, 0))
