"""Plotting helpers for closed-loop runs (matplotlib imported lazily, Agg-safe Figure API)."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from zonoset.atomic import save_figure_atomic

__all__ = ["plot_states_inputs", "plot_tube_2d", "plot_solve_times"]


def _fig(nrows: int = 1, ncols: int = 1, size=(7, 4)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def plot_states_inputs(traj: Any, *, state_names: Sequence[str] | None = None, input_names: Sequence[str] | None = None,
                       x_bounds: Any = None, u_bounds: Any = None, path: str | None = None):
    """States (actual solid, nominal dashed) and inputs vs time, with constraint lines ``(lo, hi)``."""
    nx, nu = traj.x.shape[1], traj.u.shape[1]
    fig, ax = _fig(nx + nu, 1, size=(7, 1.6 * (nx + nu)))
    t = traj.t
    for i in range(nx):
        a = ax[i, 0]
        a.plot(t, traj.x[:, i], label="actual")
        a.plot(t[:-1], traj.nominal[:, i], "--", label="nominal")
        if x_bounds is not None:
            for b in (x_bounds[0][i], x_bounds[1][i]):
                if np.isfinite(b):
                    a.axhline(b, color="r", lw=0.8)
        a.set_ylabel(state_names[i] if state_names else f"x{i + 1}")
    for j in range(nu):
        a = ax[nx + j, 0]
        a.step(t[:-1], traj.u[:, j], where="post", label="u")
        if u_bounds is not None:
            for b in (u_bounds[0][j], u_bounds[1][j]):
                if np.isfinite(b):
                    a.axhline(b, color="r", lw=0.8)
        a.set_ylabel(input_names[j] if input_names else f"u{j + 1}")
    ax[0, 0].legend(loc="best", fontsize=7)
    ax[-1, 0].set_xlabel("time")
    fig.tight_layout()
    if path:
        save_figure_atomic(fig, path, dpi=100)
    return fig


def plot_tube_2d(traj: Any, gamma: Any, *, dims=(0, 1), X: Any = None, every: int = 1, path: str | None = None):
    """Nominal trajectory with the tube ``ξ_k ⊕ Γ`` drawn around it, and the actual trajectory (2-D projection)."""
    import zonoset as zs

    fig, ax = _fig(1, 1, size=(6, 5))
    a = ax[0, 0]
    G = gamma.project(list(dims)) if gamma.dim > 2 else gamma
    V = G.vertices()
    from matplotlib.patches import Polygon

    for k in range(0, traj.nominal.shape[0], every):
        xi = traj.nominal[k, list(dims)]
        if np.all(np.isfinite(xi)):
            a.add_patch(Polygon(V + xi, closed=True, alpha=0.25, facecolor="tab:blue", edgecolor="none"))
    a.plot(traj.nominal[:, dims[0]], traj.nominal[:, dims[1]], "o--", ms=3, label="nominal ξ")
    a.plot(traj.x[:, dims[0]], traj.x[:, dims[1]], "k.-", ms=3, label="actual x")
    if X is not None:
        zs.plot(X.project(list(dims)) if X.dim > 2 else X, a, facecolor="none", edgecolor="r", alpha=1.0)
    a.legend(loc="best", fontsize=8)
    a.set_xlabel(f"x{dims[0] + 1}")
    a.set_ylabel(f"x{dims[1] + 1}")
    a.autoscale_view()
    fig.tight_layout()
    if path:
        save_figure_atomic(fig, path, dpi=100)
    return fig


def plot_solve_times(times: dict, *, path: str | None = None):
    """Histogram of per-step times (seconds) for several labelled runs."""
    fig, ax = _fig(1, 1)
    a = ax[0, 0]
    for label, t in times.items():
        a.hist(np.asarray(t) * 1e3, bins=40, alpha=0.5, label=label)
    a.set_xlabel("step time (ms)")
    a.set_ylabel("count")
    a.legend(fontsize=8)
    fig.tight_layout()
    if path:
        save_figure_atomic(fig, path, dpi=100)
    return fig
