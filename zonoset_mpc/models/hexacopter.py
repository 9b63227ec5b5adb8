"""Zonotopic Tube-MPC of a Pixhawk-stabilised hexacopter, reproduced in simulation.

The study follows the paper's pipeline (DJI F550, Pixhawk 4 closing the
velocity and yaw loops, Tube-MPC on a companion computer at ``Ts = 0.2 s``,
horizon 10) on the stand-in plant of :mod:`zonoset_mpc.models.hexacopter_plant`:

1. :func:`identify_hexacopter` -- multi-step experiment, least-squares
   4-state model ``v+ = A v + B u`` and its validation NRMSE fit;
2. :func:`disturbance_set` -- the box ``W`` from the one-step residuals,
   embedded in the 7-state model (zero on the positions);
3. :func:`augmented_model`, :func:`output_matrix`, :func:`constraint_sets`,
   :func:`design_hexacopter_tube` -- states ``(px, py, pz, vx, vy, vz, psi)``
   (NED, m, m/s, rad), the ancillary LQR on the velocity/yaw sub-system, the
   tube ``Gamma`` and the tightened sets;
4. :func:`run_closed_loop` -- the controller on the *stand-in plant* (not on
   the linear model);
5. :func:`run_hexacopter_example` -- four seeded experiments of sequential
   reference steps, Table II of the paper, comparison with plain MPC, LQR and
   PID, plots and JSON/Markdown reports.

Units everywhere: m, m/s, rad (degrees only in reports), s.

>>> C = output_matrix()
>>> C.shape, [int(i) for i in C.argmax(axis=1)]
((4, 7), [0, 1, 2, 6])
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

import zonoset as zs
from zonoset import HPolytope, Zonotope

from ..controller import MPC, LQRController, PIDController, TubeMPC
from ..simulation import rmse, solve_time_stats
from ..system import LinearSystem, dlqr
from ..tube import TubeDesign, design_tube
from . import hexacopter_plant as hp

__all__ = [
    "TS", "HORIZON", "NX", "NU", "NY", "STATE_NAMES", "INPUT_NAMES", "TUBE_STATES", "EXPERIMENT_SEEDS",
    "CONTROLLERS", "Identification", "identify_hexacopter", "disturbance_set", "augmented_model",
    "output_matrix", "constraint_sets", "ancillary_gain", "design_hexacopter_tube", "reference_schedule",
    "ClosedLoopRun", "run_closed_loop", "make_controller", "run_metrics", "tube_gauge",
    "run_hexacopter_example",
]

# ----------------------------------------------------------------------------
# Constants (every number of the study lives here)
# ----------------------------------------------------------------------------
TS = 0.2
"""s, sampling period of the companion computer (paper: 5 Hz)."""
HORIZON = 10
"""Prediction horizon (steps), 2 s (paper)."""
NX, NU, NY = 7, 4, 4
"""States (px, py, pz, vx, vy, vz, psi), inputs (vx_d, vy_d, vz_d, psi_d), outputs (x, y, z, psi)."""
N_POS = 3
STATE_NAMES = ("px", "py", "pz", "vx", "vy", "vz", "yaw")
INPUT_NAMES = ("u_vx", "u_vy", "u_vz", "u_yaw")
OUTPUT_STATES = (0, 1, 2, 6)
"""Indices of the outputs x, y, z, psi in the state."""
TUBE_STATES = (3, 4, 5, 6)
"""States the ancillary feedback and the tube act on (velocities and yaw)."""

IDENT_SEED = 0
"""Master seed of the identification experiment (train 180 s, validation 90 s)."""
IDENT_AMPLITUDE = (1.0, 1.0, 0.8, 0.8)
"""Multi-step amplitudes (m/s, m/s, m/s, rad).  Larger than the plant helper's default
(1, 1, 0.5, 0.5) on vz and yaw so that the experiment covers the flight's command range
(45 deg = 0.79 rad yaw step, vertical commands up to ~0.8 m/s): the residuals, hence W,
scale with the size of the command jumps (first-order fit of a second-order loop)."""
W_RULE = "max"
W_INFLATION = 1.2
"""W half-width = 1.2 x max |one-step residual| per state (disturbance_bounds, rule "max")."""

POS_BOUND_M = 50.0
"""m, |px|, |py|, |pz| bound: far from the flight, only makes X bounded (needed for the G-rep)."""
V_XY_MAX = 1.5
"""m/s, horizontal velocity bound (slow near-ground flight)."""
V_Z_MAX = 1.0
"""m/s, vertical velocity bound."""
YAW_MAX = math.pi
"""rad, yaw bound (unwrapped yaw stays in (-pi, pi))."""
U_XY_MAX = 2.5
"""m/s, horizontal velocity command bound (PX4 MPC_XY_VEL_MAX-like)."""
U_Z_MAX = 2.0
"""m/s, vertical velocity command bound."""
U_YAW_MAX = math.pi
"""rad, desired yaw bound."""

Q_DIAG = (2.0, 2.0, 2.0, 0.5, 0.5, 0.5, 2.0)
"""MPC stage weights on (px, py, pz, vx, vy, vz, psi): track positions and yaw, damp velocities."""
R_DIAG = (1.0, 1.0, 1.0, 1.0)
"""MPC input weights."""
ANC_Q_DIAG = (1.0, 1.0, 1.0, 1.0)
"""Weights of the ancillary LQR on the velocity/yaw sub-system."""
ANC_R_DIAG = (0.2, 0.2, 0.2, 0.2)
"""Input weights of the ancillary LQR (smaller -> smaller tube, larger K Gamma)."""
TUBE_EPSILON = 1e-2
"""Accuracy of the epsilon-mRPI outer set (m/s, rad)."""
TUBE_MAX_ORDER = 2.0
"""Gamma reduced to order 2 (8 generators in 4-D, outer and re-certified RPI): H-rep of 118 facets."""
SOLVER = "daqp"

POS_NOISE_STD = 0.02
"""m, position measurement noise std (RTK-GNSS / EKF-fused position); clipped at 3 std."""
POS_NOISE_CLIP = 3.0
GAUGE_TOL = 1e-6
"""Relative slack when counting tube exits (Gamma-gauge > 1 + GAUGE_TOL)."""

REFERENCE_STEPS = (
    (0.0, (2.0, 0.0, 0.0, 0.0)),
    (10.0, (2.0, 2.0, 0.0, 0.0)),
    (20.0, (2.0, 2.0, -1.0, 0.0)),
    (30.0, (2.0, 2.0, -1.0, math.radians(45.0))),
)
"""(start time s, output reference (x m, y m, z m NED, psi rad)): x +2 m, y +2 m, 1 m up, 45 deg."""
EXPERIMENT_S = 50.0
"""s, duration of one experiment (each step held 10 s, last one 20 s)."""
QUICK_TIME_SCALE = 0.2
"""quick=True: every time of the schedule multiplied by this (10 s experiments)."""
EXPERIMENT_SEEDS = (1, 2, 3, 4)
"""Seeds of gusts and noise of the four experiments."""

PID_KP, PID_KI, PID_KD = 0.8, 0.05, 0.2
"""Position PID (1/s, 1/s^2, -): position error -> velocity command; yaw command = yaw reference."""

CONTROLLERS = ("tube-hrep", "tube-grep", "mpc", "lqr", "pid")
RAD2DEG = 180.0 / math.pi


# ----------------------------------------------------------------------------
# 1-2. Identification and W
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Identification:
    """Identification data, the fitted model and its validation fit (percent per output)."""

    data: hp.IdentData
    model: hp.IdentifiedModel
    fit: np.ndarray


def identify_hexacopter(seed: int = IDENT_SEED, params: hp.HexacopterPlantParams | None = None,
                        amplitude: Sequence[float] = IDENT_AMPLITUDE) -> Identification:
    """Run the multi-step experiment on the stand-in and fit ``v+ = A v + B u`` by least squares.

    Returns
    -------
    Identification
        ``fit`` is the free-run NRMSE fit (MATLAB ``compare``) on the validation data, shape (4,), %.
    """
    data = hp.collect_identification_data(seed, params=params, amplitude=amplitude)
    model = hp.identify_linear_model(data.train.u, data.train.y, data.train.Ts)
    pred = hp.simulate_model(model, data.valid.u, data.valid.y[0])
    return Identification(data, model, hp.nrmse_fit(data.valid.y, pred))


def disturbance_set(model: hp.IdentifiedModel, rule: str = W_RULE, inflation: float = W_INFLATION) -> Zonotope:
    """The box ``W`` of the 7-state model: residual bounds on (vx, vy, vz, psi), zero on positions.

    Parameters
    ----------
    model : IdentifiedModel
    rule, inflation : see :func:`hexacopter_plant.disturbance_bounds`.

    Returns
    -------
    Zonotope
        Degenerate box in R^7 (4 generators).
    """
    lo, hi = hp.disturbance_bounds(model.residuals, rule=rule, inflation=inflation)
    z = np.zeros(N_POS)
    return Zonotope.from_box(np.concatenate([z, lo]), np.concatenate([z, hi]))


# ----------------------------------------------------------------------------
# 3. Augmented model, constraints, tube
# ----------------------------------------------------------------------------
def augmented_model(A4: np.ndarray, B4: np.ndarray, Ts: float = TS) -> LinearSystem:
    """7-state model: positions by forward Euler ``p+ = p + Ts v``, ``(v, psi)+ = A4 (v, psi) + B4 u``.

    Forward Euler uses the velocity sampled at ``t_k``; the true displacement
    over ``[t_k, t_k + Ts)`` differs by ``Ts (mean v - v_k)`` during
    accelerations.  That error carries no tube: the nominal positions are
    re-pinned to the measured ones at every step (``Gamma`` has zero width there).

    Parameters
    ----------
    A4, B4 : ndarray (4, 4)
        Identified velocity/yaw model.
    Ts : float
        Sampling period (s).
    """
    A4, B4 = np.asarray(A4, float), np.asarray(B4, float)
    if A4.shape != (4, 4) or B4.shape != (4, NU):
        raise ValueError(f"augmented_model: need A4 (4, 4) and B4 (4, 4), got {A4.shape} and {B4.shape}")
    A = np.zeros((NX, NX))
    B = np.zeros((NX, NU))
    A[:N_POS, :N_POS] = np.eye(N_POS)
    A[:N_POS, N_POS:2 * N_POS] = Ts * np.eye(N_POS)
    A[N_POS:, N_POS:] = A4
    B[N_POS:] = B4
    return LinearSystem(A, B, Ts)


def output_matrix() -> np.ndarray:
    """Selection ``C`` (4, 7): outputs x, y, z (m, NED) and psi (rad)."""
    C = np.zeros((NY, NX))
    C[np.arange(NY), list(OUTPUT_STATES)] = 1.0
    return C


def constraint_bounds() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(x_lo, x_hi, u_lo, u_hi)`` of the box constraints (m, m/s, rad)."""
    x_hi = np.array([POS_BOUND_M] * N_POS + [V_XY_MAX, V_XY_MAX, V_Z_MAX, YAW_MAX])
    u_hi = np.array([U_XY_MAX, U_XY_MAX, U_Z_MAX, U_YAW_MAX])
    return -x_hi, x_hi, -u_hi, u_hi


def constraint_sets() -> tuple[HPolytope, HPolytope]:
    """State box X (7-D) and input box U (4-D) as H-polytopes."""
    xl, xh, ul, uh = constraint_bounds()
    return HPolytope.from_box(xl, xh), HPolytope.from_box(ul, uh)


def ancillary_gain(A4: np.ndarray, B4: np.ndarray) -> np.ndarray:
    """Ancillary LQR gain on the velocity/yaw sub-system, embedded as ``K`` (4, 7), zero on positions."""
    Ks, _, _ = dlqr(A4, B4, np.diag(ANC_Q_DIAG), np.diag(ANC_R_DIAG))
    K = np.zeros((NU, NX))
    K[:, list(TUBE_STATES)] = Ks
    return K


def design_hexacopter_tube(model: hp.IdentifiedModel, W: Zonotope) -> TubeDesign:
    """Tube design on the 7-state model: Gamma on the velocity/yaw states, no terminal set."""
    system = augmented_model(model.A, model.B, model.Ts)
    X, U = constraint_sets()
    return design_tube(system, X, U, W, np.diag(Q_DIAG), np.diag(R_DIAG), HORIZON,
                       K=ancillary_gain(model.A, model.B), epsilon=TUBE_EPSILON, terminal="none",
                       max_order=TUBE_MAX_ORDER, tube_states=list(TUBE_STATES))


def reference_schedule(steps: int, time_scale: float = 1.0) -> np.ndarray:
    """Output references (steps, 4) of the sequential-step experiment, sampled at ``TS``."""
    t = np.arange(steps) * TS
    ref = np.zeros((steps, NY))
    for start, value in REFERENCE_STEPS:
        ref[t >= start * time_scale - 1e-9] = value
    return ref


# ----------------------------------------------------------------------------
# 4. Closed loop on the stand-in plant
# ----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ClosedLoopRun:
    """One closed-loop experiment on the stand-in.

    Attributes
    ----------
    name : str
        Controller label.
    seed : int
    t : ndarray (T+1,)
        s.
    x_true : ndarray (T+1, 7)
        True positions (integrated from the true velocities) and true velocities/yaw.
    x_meas : ndarray (T+1, 7)
        What the controller sees: noisy positions, measured velocities/yaw.
    nominal, nominal_next : ndarray (T, 7)
        ``xi_0*`` and ``xi_1*`` of each step (nan for LQR / PID).
    u : ndarray (T, 4)
    ref : ndarray (T, 4)
        Output reference (x, y, z, psi).
    solve_time, step_time : ndarray (T,)
        s.
    status : tuple of str
    """

    name: str
    seed: int
    t: np.ndarray
    x_true: np.ndarray
    x_meas: np.ndarray
    nominal: np.ndarray
    nominal_next: np.ndarray
    u: np.ndarray
    ref: np.ndarray
    solve_time: np.ndarray
    step_time: np.ndarray
    status: tuple


def _position_noise(rng: np.random.Generator) -> np.ndarray:
    e = np.clip(rng.standard_normal(N_POS), -POS_NOISE_CLIP, POS_NOISE_CLIP)
    return POS_NOISE_STD * e


def run_closed_loop(controller: Any, ref: np.ndarray, seed: int, name: str = "",
                    params: hp.HexacopterPlantParams | None = None) -> ClosedLoopRun:
    """Run ``controller`` on the stand-in plant from rest at the origin.

    Each step: ``x = [p + noise, y_meas]``, ``res = controller.step(x, ref[k])``,
    then ``res.u`` is held for ``Ts`` on the plant.

    Parameters
    ----------
    controller : object with ``reset()`` and ``step(x, ref) -> ControlResult``
    ref : ndarray (T, 4)
        Output references.
    seed : int
        Seed of gusts and velocity/yaw noise (plant) and of the position noise.
    """
    plant = hp.HexacopterPlant(params, seed)
    pos_rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    controller.reset()
    T = ref.shape[0]
    xt, xm = np.zeros((T + 1, NX)), np.zeros((T + 1, NX))
    nom, nom1 = np.full((T, NX), np.nan), np.full((T, NX), np.nan)
    u, st, tt, status = np.zeros((T, NU)), np.zeros(T), np.zeros(T), []
    y = plant.measure()
    for k in range(T + 1):
        xt[k] = np.concatenate([plant.position, plant.true_output()])
        xm[k] = np.concatenate([plant.position + _position_noise(pos_rng), y])
        if k == T:
            break
        res = controller.step(xm[k], ref[k])
        u[k], st[k], tt[k] = res.u, res.solve_time, res.step_time
        status.append(res.status)
        if res.nominal_state is not None and res.plan is not None:
            nom[k], nom1[k] = res.nominal_state, res.plan[0][1]
        y = plant.step(res.u)
    return ClosedLoopRun(name, seed, np.arange(T + 1) * TS, xt, xm, nom, nom1, u, ref.copy(), st, tt,
                         tuple(status))


class PositionPID:
    """PID from position error to velocity commands; the yaw command is the yaw reference.

    Wraps :class:`zonoset_mpc.PIDController` (conditional-integration anti-windup,
    derivative on the measurement) on the three position channels with output limits
    ``+-(V_XY_MAX, V_XY_MAX, V_Z_MAX)`` -- the velocity constraints, not the command limits.
    """

    def __init__(self) -> None:
        C = np.zeros((N_POS, NX))
        C[np.arange(N_POS), np.arange(N_POS)] = 1.0
        lim = np.array([V_XY_MAX, V_XY_MAX, V_Z_MAX])
        self._pid = PIDController([PID_KP] * N_POS, [PID_KI] * N_POS, [PID_KD] * N_POS, TS, C=C,
                                  u_min=-lim, u_max=lim)

    def reset(self) -> None:
        """Clear the PID memory."""
        self._pid.reset()

    def step(self, x: Any, ref: Any) -> Any:
        """Velocity commands from the position PID, yaw command = yaw reference."""
        r = np.asarray(ref, float)
        res = self._pid.step(x, r[:N_POS])
        return replace(res, u=np.concatenate([res.u, r[N_POS:]]))


def make_controller(name: str, design: TubeDesign) -> Any:
    """Controller ``name`` (one of :data:`CONTROLLERS`) on the design's model and weights."""
    C = output_matrix()
    if name in ("tube-hrep", "tube-grep"):
        return TubeMPC(design, rep=name.split("-")[1], solver=SOLVER, C=C)
    if name == "mpc":
        return MPC(design.system, design.X, design.U, design.Q, design.R, HORIZON, rep="hrep", solver=SOLVER, C=C)
    if name == "lqr":
        K, _, _ = dlqr(design.system.A, design.system.B, design.Q, design.R)
        ul, uh = design.U.interval_hull()
        return LQRController(K, design.system, C=C, u_min=ul, u_max=uh)
    if name == "pid":
        return PositionPID()
    raise ValueError(f"make_controller: unknown controller {name!r}; use one of {CONTROLLERS}")


# ----------------------------------------------------------------------------
# Metrics
# ----------------------------------------------------------------------------
def tube_gauge(design: TubeDesign) -> Callable[[np.ndarray], np.ndarray]:
    """Gauge function of Gamma on the velocity/yaw states: ``g(e) = min{t : e in t Gamma}``.

    ``e`` has shape (T, 4) (vx, vy, vz, psi deviations); ``g <= 1`` iff ``e in Gamma``.
    Uses Gamma's H-rep ``H e <= h`` (Gamma is centred at 0, so ``h > 0``).
    """
    G = design.gamma.project(list(TUBE_STATES)).to_hpolytope()
    c = design.gamma.center[list(TUBE_STATES)]
    H, h = G.H, G.h - G.H @ c
    if np.any(h <= 0):
        raise ValueError("tube_gauge: Gamma must contain the origin in its interior")
    return lambda e: np.max((np.atleast_2d(e) - c) @ H.T / h, axis=1)


def _residuals(run: ClosedLoopRun, design: TubeDesign) -> np.ndarray:
    """Closed-loop one-step residuals ``y+ - A4 y - B4 u`` of the measured velocity/yaw, (T, 4)."""
    idx = list(TUBE_STATES)
    A4 = design.system.A[np.ix_(idx, idx)]
    B4 = design.system.B[idx]
    y = run.x_meas[:, idx]
    return y[1:] - y[:-1] @ A4.T - run.u @ B4.T


def run_metrics(run: ClosedLoopRun, design: TubeDesign, gauge: Callable | None = None) -> dict:
    """Metrics of one run: Table II RMSEs, tracking, constraints, tube, residuals vs W, timing."""
    idx = list(TUBE_STATES)
    gauge = tube_gauge(design) if gauge is None else gauge
    deg = np.array([1.0, 1.0, 1.0, RAD2DEG])
    out: dict = {"controller": run.name, "seed": run.seed, "steps": int(run.u.shape[0])}
    if run.name.startswith("tube") and bool(np.all(np.isfinite(run.nominal))):
        e0 = run.x_meas[:-1, idx] - run.nominal[:, idx]
        e1 = run.x_meas[1:, idx] - run.nominal_next[:, idx]
        g0, g1 = gauge(e0), gauge(e1)
        out["nominal_rmse"] = dict(zip(("vx", "vy", "vz", "yaw_deg"), (rmse(e0, 0.0) * deg).tolist()))
        out["tube"] = {"max_gauge_now": float(g0.max()), "max_gauge_next": float(g1.max()),
                       "exits_now": int(np.sum(g0 > 1 + GAUGE_TOL)), "exits_next": int(np.sum(g1 > 1 + GAUGE_TOL))}
    track = rmse(run.x_true[1:, list(OUTPUT_STATES)], run.ref)
    out["tracking_rmse"] = {"x": float(track[0]), "y": float(track[1]), "z": float(track[2]),
                            "pos_3d": float(np.sqrt(np.sum(track[:3] ** 2))), "yaw_deg": float(track[3] * RAD2DEG)}
    out["violations"] = {"state": int(np.sum(~design.X.contains(run.x_true))),
                         "input": int(np.sum(~design.U.contains(run.u)))}
    out["max_abs_velocity"] = np.max(np.abs(run.x_true[:, 3:6]), axis=0).tolist()
    w = _residuals(run, design)
    w_hi = design.W.interval_hull()[1][idx]
    out["residual_max_abs"] = np.max(np.abs(w), axis=0).tolist()
    out["residuals_outside_W"] = int(np.sum(np.any(np.abs(w) > w_hi, axis=1)))
    out["non_optimal_steps"] = int(sum(s not in ("optimal", "n/a") for s in run.status))
    out["solve_time"] = solve_time_stats(run.solve_time)
    out["step_time"] = solve_time_stats(run.step_time)
    return out


# ----------------------------------------------------------------------------
# 6. Plots (Figure API, no pyplot state)
# ----------------------------------------------------------------------------
def _figure(nrows: int, ncols: int, size: tuple[float, float]) -> tuple[Any, np.ndarray]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    return fig, np.atleast_2d(fig.subplots(nrows, ncols, squeeze=False))


def plot_vx_experiments(runs: Sequence[ClosedLoopRun], path: Any) -> Any:
    """vx (actual and nominal) in the experiments, one panel each (paper Fig. 7)."""
    fig, ax = _figure(len(runs), 1, (8.0, 2.0 * len(runs)))
    _, xh, _, _ = constraint_bounds()
    for a, run in zip(ax[:, 0], runs):
        a.plot(run.t, run.x_meas[:, 3], color="0.2", lw=1.0, label="measured vx")
        a.plot(run.t[:-1], run.nominal[:, 3], "--", color="C0", lw=1.2, label="nominal vx")
        for b in (-xh[3], xh[3]):
            a.axhline(b, color="r", lw=0.8)
        a.set_ylabel(f"vx [m/s]\nexp. seed {run.seed}")
    ax[0, 0].legend(loc="upper right", fontsize="small")
    ax[-1, 0].set_xlabel("t [s]")
    fig.savefig(path, dpi=100)
    return fig


def plot_nominal_vs_actual(run: ClosedLoopRun, path: Any) -> Any:
    """States (measured, nominal, reference) and inputs of one experiment (paper Fig. 8)."""
    fig, ax = _figure(NX + NU, 1, (8.0, 1.5 * (NX + NU)))
    xl, xh, ul, uh = constraint_bounds()
    scale = np.array([1.0] * 6 + [RAD2DEG])
    for i in range(NX):
        a = ax[i, 0]
        a.plot(run.t, run.x_meas[:, i] * scale[i], color="0.2", lw=1.0, label="actual (measured)")
        a.plot(run.t[:-1], run.nominal[:, i] * scale[i], "--", color="C0", lw=1.2, label="nominal ξ0")
        if i in OUTPUT_STATES:
            a.step(run.t[:-1], run.ref[:, OUTPUT_STATES.index(i)] * scale[i], where="post", color="C2",
                   lw=0.8, label="reference")
        elif i < NX - 1:
            for b in (xl[i], xh[i]):
                a.axhline(b, color="r", lw=0.8)
        a.set_ylabel(STATE_NAMES[i] + (" [deg]" if i == NX - 1 else " [m/s]" if i >= N_POS else " [m]"))
    uscale = np.array([1.0, 1.0, 1.0, RAD2DEG])
    for j in range(NU):
        a = ax[NX + j, 0]
        a.step(run.t[:-1], run.u[:, j] * uscale[j], where="post", color="C1", lw=1.0)
        if j < NU - 1:
            for b in (ul[j], uh[j]):
                a.axhline(b, color="r", lw=0.8)
        a.set_ylabel(INPUT_NAMES[j] + (" [deg]" if j == NU - 1 else " [m/s]"))
    ax[0, 0].legend(loc="lower right", fontsize="small")
    ax[-1, 0].set_xlabel("t [s]")
    fig.savefig(path, dpi=100)
    return fig


def plot_tube_projections(design: TubeDesign, run: ClosedLoopRun | None, path: Any) -> Any:
    """Gamma projected on (vx, vy) and (vz, psi), with the deviations ``x - xi0`` of a run."""
    fig, ax = _figure(1, 2, (10.0, 4.5))
    for a, dims, labels in ((ax[0, 0], [3, 4], ("vx [m/s]", "vy [m/s]")),
                            (ax[0, 1], [5, 6], ("vz [m/s]", "yaw [rad]"))):
        zs.plot(design.gamma.project(dims), a, facecolor="C0", alpha=0.3, edgecolor="C0", label="Γ")
        zs.plot(design.W.project(dims), a, facecolor="C3", alpha=0.3, edgecolor="C3", label="W")
        if run is not None and np.all(np.isfinite(run.nominal)):
            e = run.x_meas[:-1, dims] - run.nominal[:, dims]
            a.plot(e[:, 0], e[:, 1], ".", color="0.2", ms=3, label="x - ξ0")
        a.set_xlabel(labels[0])
        a.set_ylabel(labels[1])
        a.legend(loc="upper right", fontsize="small")
    fig.savefig(path, dpi=100)
    return fig


def plot_controller_comparison(runs: dict[str, ClosedLoopRun], path: Any) -> Any:
    """Outputs x, y, z, psi of all controllers on the same experiment."""
    fig, ax = _figure(NY, 1, (8.0, 8.0))
    scale = (1.0, 1.0, 1.0, RAD2DEG)
    labels = ("x [m]", "y [m]", "z [m] (NED)", "yaw [deg]")
    first = next(iter(runs.values()))
    for i, (a, s) in enumerate(zip(ax[:, 0], scale)):
        a.step(first.t[:-1], first.ref[:, i] * s, where="post", color="k", lw=0.8, label="reference")
        for name, run in runs.items():
            a.plot(run.t, run.x_true[:, OUTPUT_STATES[i]] * s, lw=1.0, label=name)
        a.set_ylabel(labels[i])
    ax[0, 0].legend(loc="lower right", fontsize="small", ncol=3)
    ax[-1, 0].set_xlabel("t [s]")
    fig.savefig(path, dpi=100)
    return fig


# ----------------------------------------------------------------------------
# 7. The whole study
# ----------------------------------------------------------------------------
def experiment_reference(quick: bool = False) -> np.ndarray:
    """Output references (T, 4) of one experiment (50 s, or 10 s with ``quick``)."""
    scale = QUICK_TIME_SCALE if quick else 1.0
    return reference_schedule(int(round(EXPERIMENT_S * scale / TS)), scale)


def run_experiments(design: TubeDesign, ref: np.ndarray, controllers: Sequence[str] = CONTROLLERS,
                    seeds: Sequence[int] = EXPERIMENT_SEEDS, progress: Callable[[str], None] | None = None
                    ) -> dict[str, list[ClosedLoopRun]]:
    """All controllers on all seeded experiments (same gusts and noise for every controller)."""
    say = progress or (lambda msg: None)
    runs: dict[str, list[ClosedLoopRun]] = {}
    for name in controllers:
        ctrl = make_controller(name, design)
        runs[name] = [run_closed_loop(ctrl, ref, seed, name) for seed in seeds]
        say(f"{name}: {len(seeds)} experiments of {ref.shape[0]} steps done")
    return runs


def replay_max_input_difference(design: TubeDesign, run: ClosedLoopRun, rep: str) -> float:
    """Max |u_rep(x_k) - u_k| when a fresh ``rep`` controller is fed the states of ``run``."""
    ctrl = make_controller(f"tube-{rep}", design)
    ctrl.reset()
    diff = [np.max(np.abs(ctrl.step(run.x_meas[k], run.ref[k]).u - run.u[k])) for k in range(run.u.shape[0])]
    return float(max(diff))


def _sum_stats(runs: Sequence[ClosedLoopRun], attr: str) -> dict:
    return solve_time_stats(np.concatenate([getattr(r, attr) for r in runs]))


def comparison_row(name: str, metrics: Sequence[dict], runs: Sequence[ClosedLoopRun]) -> dict:
    """One row of the controller comparison, aggregated over the experiments."""
    tr = np.array([[m["tracking_rmse"][k] for k in ("x", "y", "z", "pos_3d", "yaw_deg")] for m in metrics])
    row = {"controller": name, "tracking_rmse_mean": dict(zip(("x", "y", "z", "pos_3d", "yaw_deg"),
                                                              tr.mean(axis=0).tolist())),
           "state_violations": sum(m["violations"]["state"] for m in metrics),
           "input_violations": sum(m["violations"]["input"] for m in metrics),
           "non_optimal_steps": sum(m["non_optimal_steps"] for m in metrics),
           "residuals_outside_W": sum(m["residuals_outside_W"] for m in metrics),
           "max_abs_velocity": np.max([m["max_abs_velocity"] for m in metrics], axis=0).tolist(),
           "step_time": _sum_stats(runs, "step_time"), "solve_time": _sum_stats(runs, "solve_time")}
    if "tube" in metrics[0]:
        row["tube_exits_now"] = sum(m["tube"]["exits_now"] for m in metrics)
        row["tube_exits_next"] = sum(m["tube"]["exits_next"] for m in metrics)
        row["max_gauge_next"] = max(m["tube"]["max_gauge_next"] for m in metrics)
    return row


def design_summary(ident: Identification, design: TubeDesign) -> dict:
    """Identified model, W, Gamma and tightened sets (zonoset dicts) and their interval bounds."""
    idx = list(TUBE_STATES)
    xt_lo, xt_hi = design.X_tight.interval_hull()
    ut_lo, ut_hi = design.U_tight.interval_hull()
    return {
        "identification": {"A": ident.model.A.tolist(), "B": ident.model.B.tolist(), "Ts": ident.model.Ts,
                           "amplitude": list(IDENT_AMPLITUDE), "valid_nrmse_fit_pct":
                           dict(zip(hp.OUTPUT_NAMES, ident.fit.tolist())),
                           "dc_gain": np.diag(np.linalg.solve(np.eye(4) - ident.model.A, ident.model.B)).tolist()},
        "W_rule": {"rule": W_RULE, "inflation": W_INFLATION},
        "W_half_width": design.W.interval_hull()[1][idx].tolist(),
        "K": design.K.tolist(),
        "gamma_half_width": design.gamma.interval_hull()[1][idx].tolist(),
        "gamma_generators": int(design.gamma.n_gens),
        "gamma_facets_4d": int(design.gamma.project(idx).to_hpolytope().n_facets),
        "gamma_s": int(design.tube.s), "gamma_alpha": float(design.tube.alpha),
        "rpi_verified": bool(design.tube.certificate.rpi_verified),
        "X_bounds": [v.tolist() for v in design.X.interval_hull()],
        "U_bounds": [v.tolist() for v in design.U.interval_hull()],
        "X_tight_bounds": [xt_lo.tolist(), xt_hi.tolist()], "U_tight_bounds": [ut_lo.tolist(), ut_hi.tolist()],
        "sets": {"W": zs.to_dict(design.W), "gamma": zs.to_dict(design.gamma),
                 "X_tight_hrep": zs.to_dict(design.X_tight), "U_tight_hrep": zs.to_dict(design.U_tight),
                 "X_tight_grep": zs.to_dict(design.X_tight_grep), "U_tight_grep": zs.to_dict(design.U_tight_grep)},
    }


def _fmt(v: float, nd: int = 3) -> str:
    return f"{v:.{nd}f}"


def results_markdown(res: dict) -> str:
    """Markdown tables of a results dict (Table II, comparison, timing, identification, sets)."""
    d = res["design"]
    md = ["# Hexacopter Tube-MPC study (simulation)", "",
          f"quick = {res['quick']}, {res['steps_per_experiment']} steps of {TS} s per experiment, "
          f"horizon {HORIZON}, solver {SOLVER}.", "",
          "## Identification (validation NRMSE fit, %)", "", "| vx | vy | vz | yaw |", "|---|---|---|---|",
          "| " + " | ".join(_fmt(v, 1) for v in d["identification"]["valid_nrmse_fit_pct"].values()) + " |", "",
          "## Sets (half-widths on vx, vy, vz [m/s], yaw [rad])", "", "| set | vx | vy | vz | yaw |",
          "|---|---|---|---|---|"]
    for label, vals in (("W", d["W_half_width"]), ("Γ", d["gamma_half_width"]),
                        ("X", d["X_bounds"][1][3:]), ("X ⊖ Γ", d["X_tight_bounds"][1][3:]),
                        ("U", d["U_bounds"][1]), ("U ⊖ KΓ", d["U_tight_bounds"][1])):
        md.append(f"| {label} | " + " | ".join(_fmt(v) for v in vals) + " |")
    for rep in ("hrep", "grep"):
        md += ["", f"## Table II: RMSE nominal vs actual, Tube-MPC {rep}", "",
               "| experiment (seed) | vx [m/s] | vy [m/s] | vz [m/s] | yaw [deg] | max Γ-gauge of x+ - ξ1 |",
               "|---|---|---|---|---|---|"]
        for m in res["metrics"][f"tube-{rep}"]:
            r = m["nominal_rmse"]
            md.append(f"| {m['seed']} | {_fmt(r['vx'])} | {_fmt(r['vy'])} | {_fmt(r['vz'])} | "
                      f"{_fmt(r['yaw_deg'], 2)} | {_fmt(m['tube']['max_gauge_next'])} |")
    md += ["", "## Controller comparison (4 experiments; tracking RMSE is the mean over experiments)", "",
           "| controller | RMSE x [m] | RMSE y [m] | RMSE z [m] | RMSE yaw [deg] | X viol. | U viol. | "
           "tube exits | residuals ∉ W | non-optimal | step mean [ms] | step max [ms] |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in res["comparison"]:
        t = row["tracking_rmse_mean"]
        ex = str(row["tube_exits_next"]) if "tube_exits_next" in row else "n/a"
        md.append(f"| {row['controller']} | {_fmt(t['x'])} | {_fmt(t['y'])} | {_fmt(t['z'])} | {_fmt(t['yaw_deg'], 2)}"
                  f" | {row['state_violations']} | {row['input_violations']} | {ex} | {row['residuals_outside_W']} | "
                  f"{row['non_optimal_steps']} | {_fmt(row['step_time']['mean'] * 1e3)} | "
                  f"{_fmt(row['step_time']['max'] * 1e3)} |")
    md += ["", f"H-rep vs G-rep, same states: max |Δu| = {res['hrep_grep_max_input_difference']:.2e}", "",
           "Plots: " + ", ".join(res["plots"]), ""]
    return "\n".join(md)


def run_hexacopter_example(out_dir: Any, *, quick: bool = False, progress: Callable[[str], None] | None = None
                           ) -> dict:
    """Run the whole study and write ``results.json``, ``results.md``, ``tube.json`` and PNGs to ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Created if missing.
    quick : bool
        10 s experiments instead of 50 s (the design is the same); used in tests.
    progress : callable ``str -> None``, optional

    Returns
    -------
    dict
        The content of ``results.json``.
    """
    from ..examples._common import write_json_atomic, write_text_atomic
    from ..tube_io import tube_to_dict

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda msg: None)
    say("identification experiment on the stand-in plant")
    ident = identify_hexacopter()
    say("tube design (ε-mRPI on the velocity/yaw states, tightening)")
    design = design_hexacopter_tube(ident.model, disturbance_set(ident.model))
    ref = experiment_reference(quick)
    runs = run_experiments(design, ref, progress=say)
    gauge = tube_gauge(design)
    metrics = {name: [run_metrics(r, design, gauge) for r in rs] for name, rs in runs.items()}
    plots = {"identification.png": lambda p: hp.plot_identification(ident.model, ident.data, path=p),
             "vx_experiments.png": lambda p: plot_vx_experiments(runs["tube-hrep"], p),
             "nominal_vs_actual.png": lambda p: plot_nominal_vs_actual(runs["tube-hrep"][0], p),
             "tube.png": lambda p: plot_tube_projections(design, runs["tube-hrep"][0], p),
             "comparison.png": lambda p: plot_controller_comparison({n: rs[0] for n, rs in runs.items()}, p)}
    say("plots")
    for fname, draw in plots.items():
        draw(out / fname)
    res = {"example": "hexacopter", "quick": quick, "Ts": TS, "horizon": HORIZON, "seeds": list(EXPERIMENT_SEEDS),
           "steps_per_experiment": int(ref.shape[0]), "design": design_summary(ident, design), "metrics": metrics,
           "comparison": [comparison_row(n, metrics[n], runs[n]) for n in runs],
           "hrep_grep_max_input_difference": replay_max_input_difference(design, runs["tube-hrep"][0], "grep"),
           "plots": list(plots)}
    write_json_atomic(out / "tube.json", tube_to_dict(design, meta={"example": "hexacopter"}))
    write_json_atomic(out / "results.json", res)
    write_text_atomic(out / "results.md", results_markdown(res))
    say(f"wrote results to {out}")
    return res
