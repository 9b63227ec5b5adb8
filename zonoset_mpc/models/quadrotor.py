"""Quadrotor study: Tube-MPC position loop + CFO-MCC attitude loop vs MPC, LQR and PID.

The plant, the disturbances, the attitude controller and the closed-loop
runner are in :mod:`zonoset_mpc.models.quadrotor_dynamics`; this module adds
the position controllers, the scenarios, the metrics, the plots and the
worked example (``run_quadrotor_example``). See ``docs/quadrotor.md``.

Design choices (the source does not give them; all are module constants):

* Position loop at ``DT_POS = 0.1`` s (10 Hz) on the exact-ZOH model of
  :func:`translational_model_3d` (drag included, input = world acceleration
  command without gravity), prediction horizon ``HORIZON = 10`` (1 s),
  control horizon ``CONTROL_HORIZON = 5`` (input blocking: ``v_k = v_4`` for
  ``k >= 5``).
* Weights ``Q = diag(Q_POS, Q_POS, Q_POS, Q_VEL, Q_VEL, Q_VEL)``, ``R = R_ACC I``,
  the same for Tube-MPC, MPC and the LQR; the ancillary gain K is the LQR gain
  of each axis (so K is exactly block diagonal and Γ is a product of per-axis
  sets).
* Study tilt limit ``STUDY_MAX_TILT = 45°`` (PX4's default ``MPC_TILTMAX_AIR``);
  the 30° default of :class:`QuadrotorParams` leaves 2.78 m/s^2 per horizontal
  axis, and the disturbance bound alone needs ~2.6 m/s^2 of ancillary
  authority (``K Γ``), so the tightened input set would be almost empty.
* Disturbance set ``W = B_d box(D_bound / m) ⊕ box(W_POS_BOX on positions)``,
  ``D_bound = force_disturbance_bound(N_SIGMA = 3)`` = (0.8, 0.8, 0.5) N; the
  tiny position box (1e-4 m) only gives W an interior (mrpi_outer needs 0 in
  the interior of W; ``B_d box`` is flat, rank 3 in R^6).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from typing import Any, Callable

import numpy as np

import zonoset as zs

from ..controller import MPC, LQRController, PIDController, TubeMPC
from ..system import LinearSystem, dlqr
from ..tube import TubeDesign, design_tube
from .quadrotor_dynamics import (
    STATE_DIM,
    QuadrotorParams,
    circle_reference,
    force_disturbance_bound,
    run_closed_loop,
    sigma_disturbance,
    step_metrics,
    translational_model_3d,
    wind_force,
)

__all__ = [
    "CONTROLLERS", "SCENARIOS", "DT_POS", "HORIZON", "CONTROL_HORIZON", "STUDY_MAX_TILT",
    "study_params", "acceleration_limits", "position_weights", "position_system", "design_position_tube",
    "tube_half_widths", "make_controller", "scenario_setup", "run_scenario", "scenario_metrics",
    "plot_circle", "plot_position_errors", "plot_tube_errors", "plot_attitude", "run_quadrotor_example",
    "SOURCE_TABLE", "CASES",
    "SOURCE_TUBE_HALF_WIDTH",
]

CONTROLLERS = ("tube_mpc", "mpc", "lqr", "pid")
SCENARIOS = ("step", "circle", "wind", "sigma")

# position loop ----------------------------------------------------------------
DT_POS = 0.1  # s, position-loop period (10 Hz); Np * DT_POS = 1 s preview
HORIZON = 10  # Np
CONTROL_HORIZON = 5  # Nc (input blocking)
DT_SIM = 0.002  # s, RK4 step of the plant = attitude-loop period (500 Hz)
Q_POS = 1.0  # weight on position error, 1/m^2
Q_VEL = 0.1  # weight on velocity, s^2/m^2
R_ACC = 0.04  # weight on the acceleration command, s^4/m^2
SOLVER = "daqp"  # dense active set: fastest on these small QPs (docs/mpc.md)

# limits -----------------------------------------------------------------------
STUDY_MAX_TILT = math.radians(45.0)  # rad, see the module docstring
A_Z_MAX = 3.0  # m/s^2, |a_z| limit of the vertical acceleration command
V_MAX = 2.0  # m/s, |v_i| limit (state constraint)
P_MAX = 20.0  # m, |xi_i| limit (keeps X bounded; far from all trajectories)

# disturbance set ----------------------------------------------------------------
N_SIGMA = 3.0  # the Gaussian part of sigma(t) is bounded by 3 standard deviations
W_POS_BOX = 1e-4  # m, tiny box on the position states so that W has an interior
EPSILON = 1e-3  # accuracy of the eps-mRPI outer set

# PID (per axis; poles of the drag-free closed loop at -PID_OMEGA, triple) -------
PID_OMEGA = 1.5  # rad/s

# scenarios ----------------------------------------------------------------------
STEP_TARGET = (1.0, 1.0, 1.0)  # m, set point (from hover at the origin)
CIRCLE_RADIUS = 1.0  # m
CIRCLE_OMEGA = 0.3  # rad/s (source)
CIRCLE_Z = 1.0  # m
WIND_SPEED = (2.0, 0.0, 0.0)  # m/s; extra drag Kd v_wind = (1.204, 0, 0) N (3.5 m/s: see docs)
WIND_ONSET = 1.0  # s, the wind force ramps up from here ...
WIND_RAMP = 0.5  # s, ... over this time, then stays
TORQUE_AMPLITUDE = (0.01, 0.01, 0.002)  # N m, injected body torque disturbance d(t)
TORQUE_OMEGA = (1.0, 1.0, 0.5)  # rad/s
DURATIONS = {"step": 10.0, "circle": 2 * math.pi / CIRCLE_OMEGA + 4.0, "wind": 12.0, "sigma": 30.0}
QUICK_DURATION = 0.5  # s, every scenario in run_quadrotor_example(quick=True) (base cases only)
#: Cases of the worked example: name -> (scenario, σ(t) on/off; None = the scenario's default).
CASES = {"step": ("step", None), "circle": ("circle", None), "wind": ("wind", None), "sigma": ("sigma", None),
         "step_sigma": ("step", True), "circle_sigma": ("circle", True)}

#: The source's table (step responses): RMSE (m), max overshoot (%), settling time (s).
SOURCE_TABLE = {"tube_mpc": (0.072, 2.5, 2.10), "mpc": (0.141, 14.6, 4.43), "pid": (0.693, 13.3, 9.57)}
#: The source's robust invariant set: [-0.527, 0.527] per position axis (m).
SOURCE_TUBE_HALF_WIDTH = 0.527


# ----------------------------------------------------------------------------
# models, limits, design
# ----------------------------------------------------------------------------
def study_params(**overrides: Any) -> QuadrotorParams:
    """Plant parameters of the study: :class:`QuadrotorParams` with ``max_tilt = 45°``.

    Keyword arguments override fields (e.g. ``study_params(max_tilt=math.radians(30))``).
    """
    fields = {"max_tilt": STUDY_MAX_TILT}
    fields.update(overrides)
    return QuadrotorParams(**fields)


def _p(params: QuadrotorParams | None) -> QuadrotorParams:
    if params is None:
        return study_params()
    if not isinstance(params, QuadrotorParams):
        raise ValueError(f"params must be a QuadrotorParams, got {type(params).__name__}")
    return params


def acceleration_limits(params: QuadrotorParams | None = None, a_z_max: float = A_Z_MAX
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Box ``lo <= a <= hi`` (m/s^2) of acceleration commands the vehicle can always realise.

    ``|a_z| <= a_z_max``; the horizontal box must fit in the tilt cone at the
    smallest vertical force, ``sqrt(2) a_xy = (g - a_z_max) tan(max_tilt)``,
    and its corners must respect the thrust limit,
    ``m sqrt(2 a_xy^2 + (g + a_z_max)^2) <= max_thrust`` (a_xy is reduced if not).
    Inside this box :func:`force_to_attitude` applies no limit.
    """
    p = _p(params)
    a_z_max = float(a_z_max)
    if not 0.0 < a_z_max < p.g:
        raise ValueError(f"a_z_max must be in (0, g), got {a_z_max}")
    a_xy = (p.g - a_z_max) * math.tan(p.max_tilt) / math.sqrt(2.0)
    t_acc = p.max_thrust / p.m
    if t_acc <= p.g + a_z_max:
        raise ValueError(f"max_thrust/m = {t_acc:.3g} m/s^2 leaves no room for a_z_max = {a_z_max}")
    a_xy = min(a_xy, math.sqrt(max(0.0, (t_acc**2 - (p.g + a_z_max) ** 2) / 2.0)))
    hi = np.array([a_xy, a_xy, a_z_max])
    return -hi, hi


def position_weights() -> tuple[np.ndarray, np.ndarray]:
    """``(Q (6, 6), R (3, 3))`` of the position controllers."""
    return np.diag([Q_POS] * 3 + [Q_VEL] * 3), R_ACC * np.eye(3)


def position_system(params: QuadrotorParams | None = None, dt_pos: float = DT_POS) -> LinearSystem:
    """The translational model at the position-loop rate as a :class:`LinearSystem`."""
    A, B = translational_model_3d(_p(params), dt_pos)
    return LinearSystem(A, B, dt_pos)


def _axis_gain(system: LinearSystem, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """LQR gain computed per axis and assembled (exactly block diagonal, (3, 6))."""
    K = np.zeros((3, 6))
    for i in range(3):
        idx = [i, 3 + i]
        Ki, _, _ = dlqr(system.A[np.ix_(idx, idx)], system.B[idx][:, [i]], Q[np.ix_(idx, idx)], R[i:i + 1, i:i + 1])
        K[i, idx] = Ki[0]
    return K


def _constraint_sets(p: QuadrotorParams) -> tuple[zs.HPolytope, zs.HPolytope]:
    lo, hi = acceleration_limits(p)
    xmax = np.array([P_MAX] * 3 + [V_MAX] * 3)
    return zs.HPolytope.from_box(-xmax, xmax), zs.HPolytope.from_box(lo, hi)


def _product_hrep(G: zs.Zonotope) -> zs.HPolytope:
    """Exact H-rep of a zonotope whose generators each live in one axis pair ``(i, 3+i)``."""
    gens = G.generators
    H_rows, h_rows = [], []
    used = np.zeros(gens.shape[1], dtype=bool)
    for i in range(3):
        idx = [i, 3 + i]
        other = [j for j in range(6) if j not in idx]
        cols = np.any(gens[idx] != 0.0, axis=0)
        if np.any(gens[np.ix_(other, np.nonzero(cols)[0])] != 0.0):
            raise ValueError("Γ is not a product of per-axis sets (a generator couples two axes)")
        used |= cols
        Gi = zs.Zonotope(G.center[idx], gens[idx][:, cols]).to_hpolytope()
        Hi = np.zeros((Gi.H.shape[0], 6))
        Hi[:, idx] = Gi.H
        H_rows.append(Hi)
        h_rows.append(Gi.h)
    return zs.HPolytope(np.vstack(H_rows), np.concatenate(h_rows), dim=6)


@functools.lru_cache(maxsize=8)
def _design_cached(p: QuadrotorParams, dt_pos: float, n_sigma: float) -> TubeDesign:
    system = position_system(p, dt_pos)
    Q, R = position_weights()
    K = _axis_gain(system, Q, R)
    X, U = _constraint_sets(p)
    w_acc = force_disturbance_bound(n_sigma, p=p) / p.m  # m/s^2
    E = np.zeros((6, 3))
    E[:3] = np.eye(3) * W_POS_BOX
    W = zs.Zonotope(np.zeros(6), np.hstack([system.B * w_acc, E]))
    d = design_tube(system, X, U, W, Q, R, HORIZON, K=K, epsilon=EPSILON, terminal="none")
    if d.gamma_hrep is None:
        d = dataclasses.replace(d, gamma_hrep=_product_hrep(d.gamma))
    return d


def design_position_tube(params: QuadrotorParams | None = None, *, dt_pos: float = DT_POS,
                         n_sigma: float = N_SIGMA) -> TubeDesign:
    """Tube design of the position loop (cached per parameters).

    ``W = B_d box(force_disturbance_bound(n_sigma) / m) ⊕ box(±W_POS_BOX on the
    positions)``; ancillary gain K = per-axis LQR gain of ``(Q, R)``; Γ the
    ε-mRPI outer set (ε = 1e-3) of ``e+ = (A - BK) e + w``; X = |ξ_i| <= 20 m,
    |v_i| <= 2 m/s; U = :func:`acceleration_limits`; terminal set = maximal
    positively invariant set. Γ is a product of per-axis zonotopes, so its
    exact H-rep is assembled from the three 2-D H-reps.
    """
    return _design_cached(_p(params), float(dt_pos), float(n_sigma))


def tube_half_widths(design: TubeDesign) -> np.ndarray:
    """Half widths (3,) m of the interval hull of Γ on the positions (the band 𝕊 per axis)."""
    lo, hi = design.gamma.interval_hull()
    return np.maximum(-lo[:3], hi[:3])


# ----------------------------------------------------------------------------
# controllers
# ----------------------------------------------------------------------------
class _Recorder:
    """Wraps a zonoset_mpc controller; keeps every ControlResult's status, times and plan."""

    def __init__(self, name: str, inner: Any) -> None:
        self.name, self.inner = name, inner
        self.reset()

    def reset(self) -> None:
        self.inner.reset()
        self.status: list[str] = []
        self.solve_times: list[float] = []
        self.step_times: list[float] = []
        self.xi1: list[np.ndarray] = []  # ξ_1 of each plan (nan when none)
        self.last_plan: tuple | None = None

    def step(self, x_pos: np.ndarray, ref: np.ndarray) -> Any:
        res = self.inner.step(x_pos, ref)
        self.status.append(res.status)
        self.solve_times.append(res.solve_time)
        self.step_times.append(res.step_time)
        if res.plan is not None:
            self.last_plan = (np.array(res.plan[0]), np.array(res.plan[1]))
            self.xi1.append(self.last_plan[0][1].copy())
        else:
            self.xi1.append(np.full(6, np.nan))
        return res


def _pid_gains(p: QuadrotorParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-axis PID gains placing ``s^3 + (k + kd) s^2 + kp s + ki`` at ``(s + ω)^3``."""
    w = PID_OMEGA
    kdrag = p.Kd / p.m
    return np.full(3, 3 * w**2), np.maximum(3 * w - kdrag, 0.0), np.full(3, w**3)


def make_controller(controller_name: str, params: QuadrotorParams | None = None) -> _Recorder:
    """Build one position controller (wrapped so its plans and timings are recorded).

    * ``"tube_mpc"``: :class:`TubeMPC` on :func:`design_position_tube`, H-rep,
      ``initial="free"``, ``input_blocking=CONTROL_HORIZON``.
    * ``"mpc"``: :class:`MPC` with the same system, Q, R, P, horizon and Nc,
      untightened X and U, no terminal set, ``u = v_0*``.
    * ``"lqr"``: :class:`LQRController` with the ancillary (dlqr) gain,
      saturated to the acceleration box.
    * ``"pid"``: :class:`PIDController` on the positions, gains from a triple
      pole at ``-PID_OMEGA``, conditional-integration anti-windup, output
      limits = the acceleration box, derivative on the measurement
      (filtered, ``tau_d = 2 DT_POS``).
    """
    name = _check_name(controller_name, CONTROLLERS, "controller_name")
    p = _p(params)
    system = position_system(p)
    Q, R = position_weights()
    X, U = _constraint_sets(p)
    lo, hi = acceleration_limits(p)
    if name == "tube_mpc":
        inner = TubeMPC(design_position_tube(p), rep="hrep", solver=SOLVER, initial="free",
                        input_blocking=CONTROL_HORIZON)
    elif name == "mpc":
        inner = MPC(system, X, U, Q, R, HORIZON, solver=SOLVER, input_blocking=CONTROL_HORIZON)
    elif name == "lqr":
        inner = LQRController(design_position_tube(p).K, system, u_min=lo, u_max=hi)  # the per-axis dlqr gain
    else:
        kp, kd, ki = _pid_gains(p)
        C = np.hstack([np.eye(3), np.zeros((3, 3))])
        inner = PIDController(kp, ki, kd, DT_POS, C=C, u_min=lo, u_max=hi)
    return _Recorder(name, inner)


def _check_name(value: Any, allowed: tuple[str, ...], what: str) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{what} must be one of {', '.join(allowed)}; got {value!r}")
    return value


# ----------------------------------------------------------------------------
# scenarios
# ----------------------------------------------------------------------------
def _torque_disturbance(t: float, x: np.ndarray, rng: Any) -> np.ndarray:
    a, w = np.asarray(TORQUE_AMPLITUDE), np.asarray(TORQUE_OMEGA)
    return a * np.sin(w * t + np.array([0.0, math.pi / 2, 0.0]))


def _sigma_fn(clip_sigmas: float | None) -> Callable:
    return lambda t, x, rng: sigma_disturbance(t, rng, clip_sigmas=clip_sigmas)


def scenario_setup(scenario: str, params: QuadrotorParams | None = None, *, clip_sigmas: float | None = None,
                   sigma: bool | None = None) -> dict[str, Any]:
    """Reference, initial state, disturbances and default duration of a scenario.

    * ``"step"``: hover at the origin, set point ``STEP_TARGET`` = (1, 1, 1) m
      from t = 0, 10 s.
    * ``"circle"``: circle of radius 1 m at 0.3 rad/s, z = 1 m, starting at
      rest on the circle, one lap + 4 s.
    * ``"wind"``: hover at (0, 0, 1) m; from t = 1 s the extra drag of a
      2 m/s wind along x (``wind_force``: 1.204 N = 3.79 m/s^2, ramped over
      0.5 s), 12 s. (A 3.5 m/s wind, 2.107 N = 6.6 m/s^2, needs 34° of tilt
      and exceeds the 4.82 m/s^2 acceleration box: every controller drifts.)
    * ``"sigma"``: hover at (0, 0, 1) m under the force disturbance σ(t), 30 s.

    ``sigma`` switches σ(t) on or off (default: on only in ``"sigma"``; it
    adds to the wind in ``"wind"``). All scenarios add the body torque
    disturbance ``d_i = a_i sin(ω_i t + φ_i)`` (a = (0.01, 0.01, 0.002) N m)
    for the CFO to estimate. ``clip_sigmas`` clips σ's Gaussian part (then
    ``force_disturbance_bound(N_SIGMA)`` is a hard bound when
    ``clip_sigmas <= N_SIGMA``).
    """
    name = _check_name(scenario, SCENARIOS, "scenario")
    p = _p(params)
    x0 = np.zeros(STATE_DIM)
    use_sigma = (name == "sigma") if sigma is None else bool(sigma)
    sig = _sigma_fn(clip_sigmas) if use_sigma else None
    if name == "step":
        target = np.array(STEP_TARGET)
        ref_fn: Callable = lambda t: (target, 0.0)  # noqa: E731
        dist = sig
    elif name == "circle":
        ref_fn = circle_reference(CIRCLE_RADIUS, CIRCLE_OMEGA, CIRCLE_Z)
        x0[:3] = ref_fn(0.0)[0]
        dist = sig
    else:
        hold = np.array([0.0, 0.0, 1.0])
        x0[:3] = hold
        ref_fn = lambda t: (hold, 0.0)  # noqa: E731
        if name == "wind":
            Fw = wind_force(WIND_SPEED, p)

            def dist(t: float, x: np.ndarray, rng: Any) -> np.ndarray:
                ramp = Fw * min(1.0, max(0.0, (t - WIND_ONSET) / WIND_RAMP))
                return ramp if sig is None else ramp + sig(t, x, rng)
        else:
            dist = sig
    return {"scenario": name, "reference_fn": ref_fn, "x0": x0, "disturbance_fn": dist,
            "torque_disturbance_fn": _torque_disturbance, "duration_s": DURATIONS[name]}


def _successor_errors(rec: _Recorder, log: dict[str, Any]) -> np.ndarray:
    """``x_{k+1} - ξ_1(k)`` (K-1, 6): what the tube invariance bounds (nan without plans)."""
    n = log["t_pos"].size
    stride = int(round(log["dt_pos"] / log["dt_sim"]))
    xi1 = np.array(rec.xi1[:n]) if rec.xi1 else np.full((n, 6), np.nan)
    idx = np.arange(1, n) * stride
    ok = idx < log["x"].shape[0]
    return log["x"][idx[ok], :6] - xi1[:-1][ok]


def scenario_metrics(log: dict[str, Any], scenario: str, design: TubeDesign | None = None) -> dict[str, Any]:
    """Metrics of a :func:`run_closed_loop` record (all in SI units).

    Always: ``rmse`` (m, RMS over time and the 3 axes of the position error
    at the simulation rate), ``max_error`` (m, largest Euclidean position
    error), ``rmse_axis`` (3,), ``max_tilt_deg``. Step: per-axis
    :func:`step_metrics` and ``overshoot_pct`` / ``settling_time`` (worst
    axis). Circle: ``max_turn_error`` (m, max radial deviation ``| ||p_xy -
    c|| - R |``) and ``max_error_after_1s``. Wind / sigma: ``steady_error``
    (m, mean position error over the last 25 %) and ``rejection_ratio``
    (max error / (||D||_max / (m ω_c^2)), ω_c = 1 rad/s: small = good).
    Tube-MPC (``design`` given and nominal states logged): ``tube_exit_steps``
    (steps with ``x_{k+1} - ξ_1(k) ∉ Γ``) and ``max_abs_succ_error`` (3,)
    vs ``tube_half_width`` (3,).
    """
    x, t = log["x"], log["t"]
    ref_pos = np.repeat(log["ref"][:, :3], int(round(log["dt_pos"] / log["dt_sim"])), axis=0)
    n = min(x.shape[0] - 1, ref_pos.shape[0])
    e = x[:n, :3] - ref_pos[:n]
    tt = t[:n]
    out: dict[str, Any] = {
        "rmse": float(np.sqrt(np.mean(e**2))),
        "rmse_axis": np.sqrt(np.mean(e**2, axis=0)).tolist(),
        "max_error": float(np.max(np.linalg.norm(e, axis=1))),
        "max_tilt_deg": float(np.degrees(np.max(np.arccos(np.clip(np.cos(x[:, 6]) * np.cos(x[:, 7]), -1, 1))))),
        "diverged": bool(log["diverged"]),
    }
    if scenario == "step":
        y0 = x[0, :3]
        per = [step_metrics(tt, x[:n, i], float(ref_pos[0, i]), float(y0[i])) for i in range(3)]
        out["per_axis"] = per
        out["overshoot_pct"] = max(m["overshoot_pct"] for m in per)
        out["settling_time"] = max(m["settling_time"] for m in per)
    elif scenario == "circle":
        radial = np.abs(np.linalg.norm(x[:n, :2], axis=1) - CIRCLE_RADIUS)
        out["max_turn_error"] = float(np.max(radial))
        late = tt >= 1.0
        out["max_error_after_1s"] = float(np.max(np.linalg.norm(e[late], axis=1))) if np.any(late) else math.nan
    else:
        tail = tt >= 0.75 * tt[-1]
        out["steady_error"] = float(np.mean(np.linalg.norm(e[tail], axis=1)))
        p = log["params"]
        d_max = float(np.max(np.linalg.norm(np.nan_to_num(log["D"]), axis=1)))
        out["max_force"] = d_max
        out["rejection_ratio"] = out["max_error"] / (d_max / p.m) if d_max > 0 else math.nan
    if design is not None and log.get("nominal_state") is not None and "_recorder" in log:
        succ = _successor_errors(log["_recorder"], log)
        good = np.all(np.isfinite(succ), axis=1)
        G = design.gamma_hrep
        inside = np.all(succ[good] @ G.H.T <= G.h + 1e-9, axis=1) if np.any(good) else np.array([], bool)
        out["tube_exit_steps"] = int(np.sum(~inside))
        out["tube_checked_steps"] = int(inside.size)
        out["max_abs_succ_error"] = np.max(np.abs(succ[good][:, :3]), axis=0).tolist() if np.any(good) \
            else [math.nan] * 3
        e0 = x[::int(round(log["dt_pos"] / log["dt_sim"]))][: log["nominal_state"].shape[0], :3] \
            - log["nominal_state"][:, :3]
        out["max_abs_error_to_xi0"] = np.nanmax(np.abs(e0), axis=0).tolist()
        out["tube_half_width"] = tube_half_widths(design).tolist()
    rec = log.get("_recorder")
    if rec is not None:
        out["non_optimal_steps"] = int(sum(s not in ("optimal", "n/a") for s in rec.status))
        st = np.asarray(rec.step_times)
        sv = np.asarray(rec.solve_times)
        out["step_time_mean_ms"] = float(st.mean() * 1e3) if st.size else math.nan
        out["step_time_max_ms"] = float(st.max() * 1e3) if st.size else math.nan
        out["solve_time_mean_ms"] = float(sv.mean() * 1e3) if sv.size else math.nan
        out["solve_time_max_ms"] = float(sv.max() * 1e3) if sv.size else math.nan
    return out


def run_scenario(controller_name: str, scenario: str, *, seed: int = 0, duration_s: float | None = None,
                 params: QuadrotorParams | None = None, clip_sigmas: float | None = None,
                 sigma: bool | None = None) -> dict[str, Any]:
    """Run one controller on one scenario (nonlinear plant, CFO-MCC attitude loop).

    Parameters
    ----------
    controller_name : {"tube_mpc", "mpc", "lqr", "pid"}
    scenario : {"step", "circle", "wind", "sigma"} (see :func:`scenario_setup`)
    seed : seed of σ(t)'s Gaussian noise.
    duration_s : simulated time, s (default: the scenario's).
    params : plant parameters (default :func:`study_params`).
    clip_sigmas : clip σ's noise at this many standard deviations (default: unclipped).
    sigma : σ(t) on / off (default: the scenario's, see :func:`scenario_setup`).

    Returns
    -------
    The :func:`run_closed_loop` record plus ``controller``, ``scenario``,
    ``metrics`` (:func:`scenario_metrics`), ``status`` (per position step),
    ``step_times`` / ``solve_times`` (s), ``succ_error`` (``x_{k+1} - ξ_1(k)``,
    Tube-MPC and MPC), ``last_plan`` (ξ (Np+1, 6), v (Np, 3)) for the MPCs,
    ``tube_half_width`` (Tube-MPC) and ``design`` (Tube-MPC's TubeDesign).

    Raises
    ------
    ValueError : unknown controller or scenario name, bad duration.
    """
    name = _check_name(controller_name, CONTROLLERS, "controller_name")
    setup = scenario_setup(scenario, params, clip_sigmas=clip_sigmas, sigma=sigma)
    p = _p(params)
    dur = setup["duration_s"] if duration_s is None else float(duration_s)
    if not (math.isfinite(dur) and dur > 0):
        raise ValueError(f"duration_s must be > 0, got {duration_s!r}")
    rec = make_controller(name, p)
    design = design_position_tube(p) if name == "tube_mpc" else None
    t0 = time.perf_counter()
    log = run_closed_loop(rec, setup["reference_fn"], dur, p, dt_sim=DT_SIM, dt_pos=DT_POS,
                          disturbance_fn=setup["disturbance_fn"], seed=seed, x0=setup["x0"],
                          torque_disturbance_fn=setup["torque_disturbance_fn"])
    wall = time.perf_counter() - t0
    log["_recorder"] = rec
    metrics = scenario_metrics(log, setup["scenario"], design)
    del log["_recorder"]
    log.update(controller=name, scenario=setup["scenario"], metrics=metrics, status=list(rec.status),
               step_times=np.asarray(rec.step_times), solve_times=np.asarray(rec.solve_times),
               succ_error=_successor_errors(rec, log) if rec.xi1 and name in ("tube_mpc", "mpc") else None,
               last_plan=rec.last_plan, design=design, wall_time=wall,
               tube_half_width=None if design is None else tube_half_widths(design))
    return log


# ----------------------------------------------------------------------------
# plots (matplotlib Figure API, Agg-safe)
# ----------------------------------------------------------------------------
_COLORS = {"tube_mpc": "tab:blue", "mpc": "tab:orange", "lqr": "tab:green", "pid": "tab:red"}
_LABELS = {"tube_mpc": "Tube-MPC", "mpc": "MPC", "lqr": "LQR", "pid": "PID"}


def _figure(nrows: int, ncols: int, size: tuple[float, float]):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def plot_circle(records: dict[str, dict], path: Any = None, dpi: int = 100):
    """Top view (x-y) and altitude of the circular trajectory for every controller."""
    fig, ax = _figure(1, 2, (11, 5))
    a, b = ax[0, 0], ax[0, 1]
    first = next(iter(records.values()))
    a.plot(first["ref"][:, 0], first["ref"][:, 1], "k--", lw=1, label="reference")
    for name, log in records.items():
        a.plot(log["x"][:, 0], log["x"][:, 1], color=_COLORS.get(name), lw=1.2, label=_LABELS.get(name, name))
        b.plot(log["t"], log["x"][:, 2], color=_COLORS.get(name), lw=1.0, label=_LABELS.get(name, name))
    b.plot(first["t_pos"], first["ref"][:, 2], "k--", lw=1, label="reference")
    a.set_aspect("equal", adjustable="datalim")
    a.set_xlabel("x (m)")
    a.set_ylabel("y (m)")
    a.set_title("circle at 0.3 rad/s, top view")
    a.legend(loc="best", fontsize=8)
    b.set_xlabel("t (s)")
    b.set_ylabel("z (m)")
    b.set_title("altitude")
    fig.tight_layout()
    if path is not None:
        fig.savefig(str(path), dpi=dpi)
    return fig


def plot_position_errors(records: dict[str, dict], half_width: Any = None, path: Any = None, title: str = "",
                         dpi: int = 100):
    """Position errors vs time (three axes) for every controller, with the band 𝕊 = ±half_width."""
    fig, ax = _figure(3, 1, (8, 7))
    for name, log in records.items():
        stride = int(round(log["dt_pos"] / log["dt_sim"]))
        ref = np.repeat(log["ref"][:, :3], stride, axis=0)
        n = min(ref.shape[0], log["x"].shape[0])
        for i in range(3):
            ax[i, 0].plot(log["t"][:n], log["x"][:n, i] - ref[:n, i], color=_COLORS.get(name), lw=1.0,
                          label=_LABELS.get(name, name))
    for i, lab in enumerate("xyz"):
        a = ax[i, 0]
        if half_width is not None:
            hw = float(np.asarray(half_width)[i])
            a.axhspan(-hw, hw, color="tab:blue", alpha=0.1, label="𝕊 (Γ interval hull)")
        a.set_ylabel(f"e_{lab} (m)")
    ax[0, 0].legend(loc="best", fontsize=7, ncol=3)
    ax[0, 0].set_title(title)
    ax[-1, 0].set_xlabel("t (s)")
    fig.tight_layout()
    if path is not None:
        fig.savefig(str(path), dpi=dpi)
    return fig


def plot_tube_errors(log: dict, half_width: Any, path: Any = None, dpi: int = 100):
    """Tube-MPC: ``x_{k+1} - ξ_1(k)`` and ``x_k - ξ_0(k)`` on the positions with 𝕊."""
    fig, ax = _figure(3, 1, (8, 6))
    tp = log["t_pos"]
    succ = log["succ_error"]
    nom = log["nominal_state"]
    stride = int(round(log["dt_pos"] / log["dt_sim"]))
    xk = log["x"][::stride][: nom.shape[0], :3]
    for i, lab in enumerate("xyz"):
        a = ax[i, 0]
        hw = float(np.asarray(half_width)[i])
        a.axhspan(-hw, hw, color="tab:blue", alpha=0.1, label="𝕊")
        a.plot(tp[1:succ.shape[0] + 1], succ[:, i], ".-", ms=2, lw=0.8, label="x(k+1) - ξ1(k)")
        a.plot(tp[: xk.shape[0]], xk[:, i] - nom[:, i], lw=0.8, label="x(k) - ξ0*(k)")
        a.set_ylabel(f"{lab} (m)")
    ax[0, 0].legend(loc="best", fontsize=7, ncol=3)
    ax[-1, 0].set_xlabel("t (s)")
    fig.tight_layout()
    if path is not None:
        fig.savefig(str(path), dpi=dpi)
    return fig


def plot_attitude(log: dict, path: Any = None, dpi: int = 100):
    """Roll/pitch/yaw tracking (HOD reference vs actual) and the CFO estimate z3 vs the true lumped disturbance."""
    fig, ax = _figure(3, 2, (11, 7))
    t = log["t"][:-1]
    x = log["x"][:-1]
    for i, lab in enumerate(("roll φ", "pitch θ", "yaw ψ")):
        a = ax[i, 0]
        a.plot(t, np.degrees(log["att_ref"][:, i]), color="0.6", lw=0.8, label="raw reference")
        a.plot(t, np.degrees(log["att_ref_hod"][:, i]), "k--", lw=0.8, label="HOD reference")
        a.plot(t, np.degrees(x[:, 6 + i]), color="tab:blue", lw=1.0, label="actual")
        a.set_ylabel(f"{lab} (deg)")
        b = ax[i, 1]
        b.plot(t, log["f_true"][:, i], color="k", lw=0.8, label="true lumped f")
        b.plot(t, log["f_hat"][:, i], color="tab:red", lw=0.8, ls="--", label="CFO z3")
        b.set_ylabel(f"f_{lab.split()[0]} (rad/s²)")
    ax[0, 0].legend(loc="best", fontsize=7)
    ax[0, 1].legend(loc="best", fontsize=7)
    ax[0, 0].set_title(f"attitude tracking ({_LABELS.get(log['controller'], log['controller'])}, {log['scenario']})")
    ax[0, 1].set_title("CFO disturbance estimate vs true")
    ax[-1, 0].set_xlabel("t (s)")
    ax[-1, 1].set_xlabel("t (s)")
    fig.tight_layout()
    if path is not None:
        fig.savefig(str(path), dpi=dpi)
    return fig


# ----------------------------------------------------------------------------
# worked example
# ----------------------------------------------------------------------------
def _json_clean(v: Any) -> Any:
    """Make metrics JSON-safe (inf/nan -> None)."""
    if isinstance(v, dict):
        return {k: _json_clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_clean(x) for x in v]
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "∞" if isinstance(v, float) and math.isinf(v) else "–"
    return f"{v:.{nd}f}"


def _markdown(res: dict[str, Any]) -> str:
    m = res["metrics"]
    names = [c for c in CONTROLLERS if c in m["step"]]
    L = [f"# Quadrotor study results ({'quick' if res['quick'] else 'full'} run)", ""]
    hw = res["tube"]["half_width"]
    L.append(f"Tube 𝕊 (interval hull of Γ on positions): x ±{hw[0]:.3f} m, y ±{hw[1]:.3f} m, "
             f"z ±{hw[2]:.3f} m (source: ±{SOURCE_TUBE_HALF_WIDTH} m per axis).")
    for case, title in (("step", "(a) Step: hover (0,0,0) → (1,1,1) m, no force disturbance"),
                        ("step_sigma", "(a') The same step with σ(t) on")):
        if case not in m:
            continue
        L += ["", f"## {title}", "",
              "| Controller | RMSE (m) | Max overshoot (%) | Settling time (s) | source RMSE / OS / Ts |",
              "|---|---|---|---|---|"]
        for c in names:
            s = m[case][c]
            src = SOURCE_TABLE.get(c)
            src_s = "–" if src is None else f"{src[0]} / {src[1]} / {src[2]}"
            L.append(f"| {_LABELS[c]} | {_fmt(s['rmse'])} | {_fmt(s['overshoot_pct'], 1)} | "
                     f"{_fmt(s['settling_time'], 2)} | {src_s} |")
    for case, title in (("circle", "(b) Circle: R = 1 m, 0.3 rad/s, z = 1 m, no force disturbance"),
                        ("circle_sigma", "(b') The same circle with σ(t) on")):
        if case not in m:
            continue
        L += ["", f"## {title}", "",
              "| Controller | RMSE (m) | Max turn error (m) | Max error after 1 s (m) |", "|---|---|---|---|"]
        for c in names:
            s = m[case][c]
            L.append(f"| {_LABELS[c]} | {_fmt(s['rmse'])} | {_fmt(s['max_turn_error'])} | "
                     f"{_fmt(s['max_error_after_1s'])} |")
    wf = res["settings"]["wind_force"][0]
    for sc, title in (("wind", f"(c1) Hold under a {res['settings']['wind_speed'][0]:g} m/s wind along x "
                               f"({wf:.3f} N from t = 1 s)"),
                      ("sigma", "(c2) Hold under σ(t)")):
        L += ["", f"## {title}", "",
              "| Controller | RMSE (m) | Max error (m) | Steady error (m) | Max error / (max ‖D‖/m) (s²) |",
              "|---|---|---|---|---|"]
        for c in names:
            s = m[sc][c]
            L.append(f"| {_LABELS[c]} | {_fmt(s['rmse'])} | {_fmt(s['max_error'])} | {_fmt(s['steady_error'])} | "
                     f"{_fmt(s['rejection_ratio'], 4)} |")
    L += ["", "## Tube-MPC vs MPC: relative error reduction (1 - RMSE_tube / RMSE_mpc)", "",
          "| Case | reduction (%) |", "|---|---|"]
    for sc, r in res["tube_vs_mpc_rmse_reduction_pct"].items():
        L.append(f"| {sc} | {_fmt(r, 1)} |")
    L += ["", "## Tube-MPC: does the error stay in 𝕊?", "",
          "| Scenario | steps checked | exits of x(k+1) − ξ1(k) from Γ | max |x(k+1) − ξ1(k)| per axis (m) | "
          "max |x(k) − ξ0*(k)| (m) | non-optimal QPs |", "|---|---|---|---|---|---|"]
    for sc in m:
        s = m[sc].get("tube_mpc")
        if s is None:
            continue
        me = ", ".join(_fmt(v) for v in s["max_abs_succ_error"])
        m0 = ", ".join(_fmt(v) for v in s["max_abs_error_to_xi0"])
        L.append(f"| {sc} | {s['tube_checked_steps']} | {s['tube_exit_steps']} | {me} | {m0} | "
                 f"{s['non_optimal_steps']} |")
    ch = res.get("tube_check_bounded")
    if ch:
        L += ["", f"With σ clipped at {N_SIGMA:g} standard deviations (inside W), σ scenario: "
              f"{ch['tube_exit_steps']} exits in {ch['tube_checked_steps']} steps."]
    L += ["", "## Computation time per control step (all scenarios pooled)", "",
          "| Controller | mean step (ms) | max step (ms) | mean solve (ms) | max solve (ms) |", "|---|---|---|---|---|"]
    for c in names:
        tmg = res["timing"][c]
        L.append(f"| {_LABELS[c]} | {_fmt(tmg['step_mean_ms'])} | {_fmt(tmg['step_max_ms'])} | "
                 f"{_fmt(tmg['solve_mean_ms'])} | {_fmt(tmg['solve_max_ms'])} |")
    L += ["", "Plots: " + ", ".join(res["plots"]), ""]
    return "\n".join(L)


def run_quadrotor_example(out_dir: Any, *, quick: bool = False, progress: Callable[[str], Any] | None = None
                          ) -> dict[str, Any]:
    """Run the study: every controller on every scenario; write results.json, results.md and PNG plots.

    Parameters
    ----------
    out_dir : output folder (created).
    quick : every scenario shortened to ``QUICK_DURATION`` s (a few seconds in total; for tests).
    progress : callable receiving progress messages (str).

    Returns
    -------
    The results dict written to results.json.
    """
    from pathlib import Path

    from ..examples._common import write_json_atomic, write_text_atomic

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda msg: None)
    t_start = time.perf_counter()
    p = study_params()
    say("designing the position tube (ε-mRPI, tightening, terminal set)")
    t0 = time.perf_counter()
    design = design_position_tube(p)
    t_design = time.perf_counter() - t0
    hw = tube_half_widths(design)
    lo, hi = acceleration_limits(p)
    ut_lo, ut_hi = design.U_tight.interval_hull()
    xt_lo, xt_hi = design.X_tight.interval_hull()
    cases = {k: v for k, v in CASES.items() if not quick or k in SCENARIOS}
    records = {case: {} for case in cases}
    metrics = {case: {} for case in cases}
    for case, (sc, sig) in cases.items():
        for c in CONTROLLERS:
            dur = QUICK_DURATION if quick else None
            log = run_scenario(c, sc, seed=0, duration_s=dur, params=p, sigma=sig)
            records[case][c] = log
            metrics[case][c] = log["metrics"]
            say(f"{case}: {c} done (RMSE {log['metrics']['rmse']:.3f} m, {log['wall_time']:.1f} s)")
    say("tube check with σ clipped inside W")
    chk = run_scenario("tube_mpc", "sigma", seed=1, duration_s=QUICK_DURATION if quick else None, params=p,
                       clip_sigmas=N_SIGMA)["metrics"]
    timing = {}
    for c in CONTROLLERS:
        st = np.concatenate([records[case][c]["step_times"] for case in cases])
        sv = np.concatenate([records[case][c]["solve_times"] for case in cases])
        timing[c] = {"step_mean_ms": float(st.mean() * 1e3), "step_max_ms": float(st.max() * 1e3),
                     "solve_mean_ms": float(sv.mean() * 1e3), "solve_max_ms": float(sv.max() * 1e3),
                     "n_steps": int(st.size)}
    red = {}
    for case in cases:
        r_t, r_m = metrics[case]["tube_mpc"]["rmse"], metrics[case]["mpc"]["rmse"]
        red[case] = 100.0 * (1.0 - r_t / r_m) if r_m > 0 else math.nan
    say("plotting")
    dpi = 50 if quick else 100
    plots = []
    for fname, make in (
        ("circle.png", lambda f: plot_circle(records["circle"], f, dpi)),
        ("errors_step.png", lambda f: plot_position_errors(records["step"], hw, f, "step: position error", dpi)),
        ("errors_circle.png", lambda f: plot_position_errors(records["circle"], hw, f, "circle: position error", dpi)),
        ("errors_wind.png", lambda f: plot_position_errors(records["wind"], hw, f, "wind: position error", dpi)),
        ("errors_sigma.png", lambda f: plot_position_errors(records["sigma"], hw, f, "σ(t): position error", dpi)),
        ("errors_step_sigma.png", lambda f: plot_position_errors(records.get("step_sigma", records["step"]), hw, f,
                                                                 "step with σ(t): position error", dpi)),
        ("tube_errors_sigma.png", lambda f: plot_tube_errors(records["sigma"]["tube_mpc"], hw, f, dpi)),
        ("attitude_circle.png", lambda f: plot_attitude(records["circle"]["tube_mpc"], f, dpi)),
    ):
        make(out / fname)
        plots.append(fname)
    res = {
        "example": "quadrotor", "quick": bool(quick),
        "source": "Tube-MPC position + CFO-MCC attitude quadrotor control (comparison with MPC, PID)",
        "settings": {"dt_pos": DT_POS, "dt_sim": DT_SIM, "horizon": HORIZON, "control_horizon": CONTROL_HORIZON,
                     "Q_diag": [Q_POS] * 3 + [Q_VEL] * 3, "R_diag": [R_ACC] * 3,
                     "max_tilt_deg": math.degrees(p.max_tilt),
                     "accel_limits": hi.tolist(), "v_max": V_MAX, "n_sigma": N_SIGMA, "w_pos_box": W_POS_BOX,
                     "pid": dict(zip(("kp", "kd", "ki"), (g.tolist() for g in _pid_gains(p)))),
                     "K": design.K.tolist(), "wind_speed": list(WIND_SPEED),
                     "wind_force": wind_force(WIND_SPEED, p).tolist(),
                     "durations_s": {sc: (QUICK_DURATION if quick else DURATIONS[sc]) for sc in SCENARIOS},
                     "cases": {case: {"scenario": sc, "sigma": sig} for case, (sc, sig) in cases.items()}},
        "tube": {"half_width": hw.tolist(), "source_half_width": SOURCE_TUBE_HALF_WIDTH,
                 "velocity_half_width": np.maximum(-design.gamma.interval_hull()[0][3:],
                                                   design.gamma.interval_hull()[1][3:]).tolist(),
                 "s": int(design.tube.s), "alpha": float(design.tube.alpha), "n_generators": int(design.gamma.n_gens),
                 "gamma_facets": int(design.gamma_hrep.H.shape[0]),
                 "accel_tight": ut_hi.tolist(), "accel_tight_lo": ut_lo.tolist(),
                 "velocity_tight": xt_hi[3:].tolist(),
                 "terminal_facets": None if design.terminal is None else int(design.terminal.H.shape[0]),
                 "design_time_s": t_design},
        "metrics": metrics, "tube_vs_mpc_rmse_reduction_pct": red, "tube_check_bounded": chk,
        "timing": timing, "plots": plots, "wall_time_s": time.perf_counter() - t_start,
    }
    res = _json_clean(res)
    write_json_atomic(out / "results.json", res)
    write_text_atomic(out / "results.md", _markdown(res))
    say(f"done in {res['wall_time_s']:.1f} s")
    return res
