"""Mayne, Seron and Raković (Automatica 41(2), 2005), Sec. 4: tube MPC of a double integrator.

``A = [[1, 1], [0, 1]]``, ``B = [[0.5], [1]]``, ``x2 <= 2``, ``|u| <= 1``,
``||w||_inf <= 0.1``, ``Q = I``, ``R = 0.01``, ``N = 9``, ``x0 = (-5, -2)``.
For the G-rep (a CZ needs a bounded set) X is also bounded by ``|x1| <= 50``
and ``x2 >= -50``, far from the trajectories, so that both representations
solve the same problem.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import zonoset as zs

from ..system import LinearSystem
from ..tube import TubeDesign, design_tube

__all__ = ["double_integrator_problem", "double_integrator_design", "X0"]

X0 = np.array([-5.0, -2.0])


def double_integrator_problem() -> dict:
    """The problem data: system, X, U, W, Q, R, horizon."""
    system = LinearSystem([[1.0, 1.0], [0.0, 1.0]], [[0.5], [1.0]], dt=1.0)
    X = zs.HPolytope([[0.0, 1.0], [0.0, -1.0], [1.0, 0.0], [-1.0, 0.0]], [2.0, 50.0, 50.0, 50.0])
    U = zs.HPolytope.from_box([-1.0], [1.0])
    W = zs.Zonotope.from_box([-0.1, -0.1], [0.1, 0.1])
    return {"system": system, "X": X, "U": U, "W": W, "Q": np.eye(2), "R": np.array([[0.01]]), "horizon": 9}


def double_integrator_design(epsilon: float = 1e-3) -> TubeDesign:
    """The tube design of the example (LQR ancillary gain, ε-mRPI tube, MPI terminal set).

    >>> d = double_integrator_design()
    >>> round(float(d.X_tight.support([0.0, 1.0])), 4)
    1.7499
    """
    p = double_integrator_problem()
    return design_tube(p["system"], p["X"], p["U"], p["W"], p["Q"], p["R"], p["horizon"], epsilon=epsilon)


def run_double_integrator_example(out_dir: Any, *, n_runs: int = 20, steps: int = 40, progress: Any = None) -> dict:
    """Run the worked example: design, closed loop over ``n_runs`` seeded disturbance sequences
    (half uniform, half vertex-switching) for both representations; write results.json,
    results.md, tube.json and PNG plots into ``out_dir``. Returns the results dict."""
    from pathlib import Path

    from .. import controller as ctl
    from .. import simulation as sim
    from ..plotting import plot_solve_times, plot_states_inputs, plot_tube_2d
    from ..tube_io import tube_to_dict
    from ._common import write_json_atomic, write_text_atomic

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda msg: None)
    p = double_integrator_problem()
    say("designing the tube (ε-mRPI, tightening, terminal set)")
    d = double_integrator_design()
    rows, times, first = [], {}, None
    for rep in ("hrep", "grep"):
        c = ctl.TubeMPC(d, rep=rep, solver="daqp")
        viol = exits = bad = 0
        st = []
        for i in range(n_runs):
            gen = sim.uniform_disturbance(p["W"]) if i % 2 == 0 else sim.vertex_disturbance(p["W"])
            tr = sim.simulate(p["system"], c, X0, steps, disturbance=gen, seed=i)
            v = sim.constraint_violations(tr, p["X"], p["U"])
            viol += v["state"] + v["input"]
            exits += sim.tube_exits(tr, d.gamma_hrep)
            bad += sum(s != "optimal" for s in tr.status)
            st.extend(tr.step_time)
            if first is None:
                first = tr
        say(f"{rep}: {n_runs} runs done")
        times[rep] = st
        rows.append({"rep": rep, "runs": n_runs, "constraint_violations": viol, "tube_exits": exits,
                     "non_optimal_steps": bad, "step_time": sim.solve_time_stats(np.array(st))})
    plot_states_inputs(first, state_names=["x1", "x2"], input_names=["u"],
                       x_bounds=p["X"].interval_hull(), u_bounds=p["U"].interval_hull(),
                       path=str(out / "trajectory.png"))
    plot_tube_2d(first, d.gamma, path=str(out / "tube.png"))
    plot_solve_times(times, path=str(out / "step_times.png"))
    tube_doc = tube_to_dict(d, meta={"example": "double-integrator"})
    write_json_atomic(out / "tube.json", tube_doc)
    res = {"example": "double-integrator", "source": "Mayne, Seron, Rakovic, Automatica 41(2), 2005",
           "s": d.tube.s, "alpha": d.tube.alpha, "tightened_x2_max": float(d.X_tight.support([0.0, 1.0])),
           "tightened_u_max": float(d.U_tight.support([1.0])), "runs": rows}
    write_json_atomic(out / "results.json", res)
    md = ["| rep | runs | constraint violations | tube exits | non-optimal steps | median step (ms) | max step (ms) |",
          "|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['rep']} | {r['runs']} | {r['constraint_violations']} | {r['tube_exits']} | "
                  f"{r['non_optimal_steps']} | {r['step_time']['median'] * 1e3:.3f} | {r['step_time']['max'] * 1e3:.3f} |")
    write_text_atomic(out / "results.md", "\n".join(md) + "\n")
    return res
