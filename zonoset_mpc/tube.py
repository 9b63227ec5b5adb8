"""Offline tube design: ancillary gain, ε-mRPI tube, tightened sets, terminal set."""

from __future__ import annotations

from dataclasses import dataclass
from math import comb
from typing import Any

import numpy as np

import zonoset as zs
from zonoset import ConstrainedZonotope, HPolytope, InfeasibleError, ValidationError, Zonotope
from zonoset._validate import as_int, as_matrix

from .system import LinearSystem, dlqr

__all__ = ["TubeDesign", "design_tube", "as_hpolytope", "GAMMA_HREP_MAX_SUBSETS"]

#: Γ's exact H-rep is computed when its facet enumeration visits at most this many subsets.
GAMMA_HREP_MAX_SUBSETS = 200_000


def as_hpolytope(S: Any, name: str) -> HPolytope:
    """Exact H-rep of a constraint set given as an HPolytope or a Zonotope (box)."""
    if isinstance(S, HPolytope):
        return S
    if isinstance(S, Zonotope):
        return S.to_hpolytope()
    raise ValidationError(f"{name} must be an HPolytope or a Zonotope (e.g. a box), got {type(S).__name__}")


@dataclass(frozen=True, eq=False)
class TubeDesign:
    """Everything tube MPC computes offline (frozen).

    Attributes
    ----------
    system : LinearSystem
    K : ndarray (nu, nx)
        Ancillary gain, ``u = v - K (x - ξ)``.
    P : ndarray (nx, nx)
        Terminal cost (DARE solution for (Q, R)).
    Q, R : ndarrays
    horizon : int
    tube : zonoset.MRPIResult
        The ε-mRPI outer set Γ of ``e+ = (A - BK) e + w`` with its certificate.
    gamma : Zonotope
        ``tube.set``.
    gamma_hrep : HPolytope or None
        Exact H-rep of Γ when tractable (:data:`GAMMA_HREP_MAX_SUBSETS`).
    X, U, W : the original sets (X, U as HPolytope)
    X_tight, U_tight : HPolytope
        ``X ⊖ Γ`` and ``U ⊖ KΓ`` (exact).
    X_tight_grep, U_tight_grep : ConstrainedZonotope or None
        The same sets as CZs (exact; None when unbounded).
    terminal : HPolytope or None
        Maximal positively invariant set of ``ξ+ = (A - BK) ξ`` inside
        ``{ξ ∈ X ⊖ Γ, -K ξ ∈ U ⊖ KΓ}`` (Gilbert and Tan 1991), or None.
    terminal_grep : ConstrainedZonotope or None
    """

    system: LinearSystem
    K: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    horizon: int
    tube: zs.MRPIResult
    gamma: Any
    gamma_hrep: HPolytope | None
    X: HPolytope
    U: HPolytope
    W: Any
    X_tight: HPolytope
    U_tight: HPolytope
    X_tight_grep: ConstrainedZonotope | None
    U_tight_grep: ConstrainedZonotope | None
    terminal: HPolytope | None
    terminal_grep: ConstrainedZonotope | None

    @property
    def epsilon(self) -> float:
        """Requested accuracy of the ε-mRPI set."""
        return self.tube.epsilon


def design_tube(
    system: LinearSystem,
    X: Any,
    U: Any,
    W: Any,
    Q: Any,
    R: Any,
    horizon: int,
    K: Any = None,
    epsilon: float = 1e-3,
    terminal: str = "mpi",
    *,
    max_order: float | None = None,
) -> TubeDesign:
    """Design a tube MPC (Mayne, Seron and Raković, Automatica 41, 2005).

    Parameters
    ----------
    system : LinearSystem
    X, U : HPolytope or box Zonotope
        State and input constraints.
    W : Zonotope / CZ / HPolytope
        Additive disturbance set (contains the origin in its interior).
    Q, R : weights; K : ancillary gain (default ``dlqr(A, B, Q, R)``, u = -K e).
    horizon : int >= 1
    epsilon : accuracy of the ε-mRPI outer set Γ (:func:`zonoset.mrpi_outer`).
    terminal : {"mpi", "none"}
    max_order : optional order reduction of Γ (outer, re-certified RPI).

    Raises
    ------
    ValidationError
        ``A - B K`` not Schur (reports the spectral radius), bad shapes.
    InfeasibleError
        Γ does not fit: a tightened set is empty (says which and by how much),
        or the terminal set is empty.
    """
    if not isinstance(system, LinearSystem):
        raise ValidationError(f"system must be a LinearSystem, got {type(system).__name__}")
    horizon = as_int(horizon, "horizon", minimum=1)
    if terminal not in ("mpi", "none"):
        raise ValidationError(f"terminal must be 'mpi' or 'none', got {terminal!r}")
    Xh, Uh = as_hpolytope(X, "X"), as_hpolytope(U, "U")
    if Xh.dim != system.nx or Uh.dim != system.nu or W.dim != system.nx:
        raise zs.DimensionError(
            f"X (dim {Xh.dim}) and W (dim {W.dim}) must have nx={system.nx} dims, U (dim {Uh.dim}) nu={system.nu}"
        )
    Q = as_matrix(np.atleast_2d(Q), "Q", rows=system.nx, cols=system.nx)
    R = as_matrix(np.atleast_2d(R), "R", rows=system.nu, cols=system.nu)
    K_lqr, P, _ = dlqr(system.A, system.B, Q, R)
    K = K_lqr if K is None else as_matrix(np.atleast_2d(K), "K", rows=system.nu, cols=system.nx)
    AK = system.A - system.B @ K
    rho = float(np.max(np.abs(np.linalg.eigvals(AK))))
    if rho >= 1.0:
        raise ValidationError(f"A - B K must be Schur stable: spectral radius {rho:.6g} >= 1")
    tube = zs.mrpi_outer(AK, W, epsilon=epsilon, max_order=max_order)
    G = tube.set
    T = zs.tighten(Xh, Uh, G, K)
    gamma_hrep = None
    if isinstance(G, Zonotope):
        m = G.compact().n_gens
        if G.dim == 1 or comb(m, G.dim - 1) <= GAMMA_HREP_MAX_SUBSETS:
            gamma_hrep = G.to_hpolytope()
    term = term_g = None
    if terminal == "mpi":
        XU = HPolytope(np.vstack([T.state_hrep.H, -T.input_hrep.H @ K]),
                       np.concatenate([T.state_hrep.h, T.input_hrep.h]), dim=system.nx)
        try:
            term = zs.maximal_invariant(AK, XU)
        except InfeasibleError:
            raise InfeasibleError("the terminal set (maximal invariant set inside the tightened sets) is empty") from None
        lo, hi = term.interval_hull()
        if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)):
            term_g = ConstrainedZonotope.from_hpolytope(term)
    return TubeDesign(system, K, P, Q, R, horizon, tube, G, gamma_hrep, Xh, Uh, W, T.state_hrep, T.input_hrep,
                      T.state_grep, T.input_grep, term, term_g)
