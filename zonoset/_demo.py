"""A small built-in demo: a few sets computed and drawn to a PNG with a JSON summary."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .io import to_dict
from .ops.intersection import intersection
from .sets import HPolytope, Zonotope


def run_demo(out: Path) -> Path:
    """Compute a zonotope, its H-rep, a Minkowski sum and an intersection; write demo.json and demo.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plotting import plot

    out.mkdir(parents=True, exist_ok=True)
    Z = Zonotope([0.0, 0.0], [[1.0, 0.5, 0.2], [0.0, 0.8, -0.4]])
    B = Zonotope.from_box([-0.3, -0.3], [0.3, 0.3])
    S = Z + B
    C = intersection(S, HPolytope([[1.0, 1.0]], [1.0]))
    fig, ax = plt.subplots(figsize=(5, 5))
    plot(S, ax, facecolor="tab:blue", label="Z ⊕ B")
    plot(Z, ax, facecolor="tab:orange", label="Z")
    plot(C, ax, facecolor="tab:green", label="(Z ⊕ B) ∩ {x1 + x2 <= 1}")
    ax.legend(loc="lower right")
    ax.set_aspect("equal")
    fig.savefig(out / "demo.png", dpi=100)
    plt.close(fig)
    summary = {
        "Z": to_dict(Z), "Z_hrep": to_dict(Z.to_hpolytope()), "sum": to_dict(S), "cut": to_dict(C),
        "sum_volume": S.volume(), "cut_vertices": np.asarray(C.vertices()).tolist(),
    }
    path = out / "demo.json"
    path.write_text(json.dumps(summary, indent=1))
    return path
