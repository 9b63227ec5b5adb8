"""Figure drawing for ``zonoset plot`` (the PNG is rendered in memory, then written atomically)."""

from __future__ import annotations

from typing import Any

from .atomic import save_figure_atomic


def draw_sets(sets: list[tuple[str, Any]], dims: tuple[int, int], out: str) -> None:
    """Draw each (label, set) projected on ``dims`` and write a PNG to ``out`` atomically."""
    from matplotlib.figure import Figure

    from .plotting import plot

    fig = Figure(figsize=(6, 5))
    ax = fig.subplots()
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    for i, (label, S) in enumerate(sets):
        plot(S, ax, dims=dims, facecolor=colors[i % len(colors)], edgecolor="k", label=label, alpha=0.35)
    ax.set_xlabel(f"x{dims[0]}")
    ax.set_ylabel(f"x{dims[1]}")
    ax.legend(loc="best", fontsize=8)
    save_figure_atomic(fig, out, dpi=100)
