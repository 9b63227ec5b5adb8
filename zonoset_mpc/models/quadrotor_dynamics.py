"""Quadrotor plant, disturbances and CFO-MCC attitude control (numpy only).

Conventions
-----------
* World frame: z up (ENU-like), gravity ``-g e3``.
* Attitude ``Theta = (phi, theta, psi)``: ZYX Euler angles (roll, pitch, yaw),
  ``R(Theta) = Rz(psi) Ry(theta) Rx(phi)`` maps body to world.
* Body rates ``omega = (p, q, r)`` in rad/s, ``Theta' = W(Theta) omega``.
* State ``x = [xi (3, m), v (3, m/s), Theta (3, rad), omega (3, rad/s)]``,
  shape (12,).
* Inputs: collective thrust ``u1`` (N, along body z), body torques ``tau``
  (3,) N m, world-frame disturbance force ``D`` (3,) N, body torque
  disturbance ``d`` (3,) N m.

Model (Newton-Euler)::

    xi'   = v
    m v'  = R(Theta) [0, 0, u1] - [0, 0, m g] - Kd v + D
    Theta' = W(Theta) omega
    J omega' = -omega x (J omega) + tau + d

With these conventions and ``psi = 0`` the small-angle model is
``vx' = g theta``, ``vy' = -g phi`` (positive pitch accelerates along +x,
positive roll along -y).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Protocol

import numpy as np
import scipy.linalg

__all__ = [
    "QuadrotorParams",
    "STATE_DIM",
    "rotation_matrix",
    "euler_rate_matrix",
    "dynamics",
    "rk4_step",
    "hover_thrust",
    "lumped_attitude_disturbance",
    "SIGMA_AMPLITUDES",
    "SIGMA_NOISE_STD",
    "sigma_disturbance",
    "wind_force",
    "force_disturbance_bound",
    "HighOrderDifferentiator",
    "CompensationFunctionObserver",
    "CFOMCCAttitudeController",
    "force_to_attitude",
    "translational_model",
    "translational_model_3d",
    "run_closed_loop",
    "step_metrics",
    "circle_reference",
]

STATE_DIM = 12

# Source (paper) values ------------------------------------------------------
_M_SOURCE = 0.318  # kg, Table 1
_JX_SOURCE = 4.524e-3  # kg m^2, Table 1
_JY_SOURCE = 6.933e-3  # kg m^2, Table 1
_K_SOURCE = 0.602  # N s/m, horizontal drag K1 = K2, Table 1

# Numerical guards ------------------------------------------------------------
_MIN_VERTICAL_FORCE_FRACTION = 0.05  # F_z is kept >= this * m g in force_to_attitude
_GIMBAL_MARGIN = 1e-6  # |theta| must stay below pi/2 - margin for W(Theta)
_DIVERGENCE_LIMIT = 1e6  # |x| above this ends run_closed_loop (diverged=True)
_RATE_MATCH_TOL = 1e-9  # relative tolerance for dt ratios being integers


# ----------------------------------------------------------------------------
# validation helpers
# ----------------------------------------------------------------------------
def _vec(value: Any, name: str, n: int) -> np.ndarray:
    """Return ``value`` as a finite float64 array of shape (n,)."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric with shape ({n},): {exc}") from None
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a}")
    return a


def _scalar(value: Any, name: str, *, positive: bool = False) -> float:
    """Return ``value`` as a finite float (optionally > 0)."""
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real scalar, got {value!r}") from None
    if not math.isfinite(f):
        raise ValueError(f"{name} must be finite, got {f}")
    if positive and f <= 0.0:
        raise ValueError(f"{name} must be > 0, got {f}")
    return f


def _per_channel(value: Any, name: str, n: int = 3) -> np.ndarray:
    """Broadcast a positive scalar or (n,) array to a positive (n,) array."""
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(n, float(a))
    a = _vec(a, name, n)
    if np.any(a <= 0.0):
        raise ValueError(f"{name} must be > 0, got {a}")
    return a


# ----------------------------------------------------------------------------
# parameters
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class QuadrotorParams:
    """Physical parameters of the quadrotor (SI units).

    Attributes
    ----------
    m : float
        Mass, kg (source: 0.318).
    g : float
        Gravity, m/s^2.
    Jx, Jy, Jz : float
        Principal inertias, kg m^2 (source gives Jx, Jy).
    K1, K2, K3 : float
        Linear translational drag coefficients along world x, y, z, N s/m
        (source gives K1 = K2 = 0.602).
    max_thrust : float
        Upper limit of the collective thrust ``u1``, N.
    max_tilt : float
        Largest angle between body z and world z commanded by
        :func:`force_to_attitude`, rad.
    tau_max : tuple of 3 float
        Symmetric body-torque limits ``|tau_i| <= tau_max[i]``, N m.
    """

    m: float = _M_SOURCE
    g: float = 9.81  # chosen: standard gravity (not in the source table)
    Jx: float = _JX_SOURCE
    Jy: float = _JY_SOURCE
    Jz: float = _JX_SOURCE + _JY_SOURCE  # chosen: perpendicular-axis estimate, flat frame
    K1: float = _K_SOURCE
    K2: float = _K_SOURCE
    K3: float = 0.75  # chosen: vertical drag a bit larger than horizontal (rotor inflow)
    max_thrust: float = 2.0 * _M_SOURCE * 9.81  # chosen: thrust-to-weight ratio 2
    max_tilt: float = math.radians(30.0)  # chosen: 30 deg tilt limit
    tau_max: tuple[float, float, float] = (0.15, 0.15, 0.05)  # chosen: ~0.1 m arm, N m

    def __post_init__(self) -> None:
        for name in ("m", "g", "Jx", "Jy", "Jz", "max_thrust", "max_tilt"):
            _scalar(getattr(self, name), name, positive=True)
        for name in ("K1", "K2", "K3"):
            if _scalar(getattr(self, name), name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.max_tilt >= math.pi / 2:
            raise ValueError(f"max_tilt must be < pi/2, got {self.max_tilt}")
        tm = _vec(self.tau_max, "tau_max", 3)
        if np.any(tm <= 0.0):
            raise ValueError(f"tau_max must be > 0, got {tm}")
        if self.max_thrust <= self.m * self.g:
            raise ValueError("max_thrust must exceed the hover thrust m*g")

    @property
    def J(self) -> np.ndarray:
        """Diagonal of the inertia matrix, (3,) kg m^2."""
        return np.array([self.Jx, self.Jy, self.Jz])

    @property
    def Kd(self) -> np.ndarray:
        """Diagonal of the drag matrix, (3,) N s/m."""
        return np.array([self.K1, self.K2, self.K3])

    @property
    def tau_limit(self) -> np.ndarray:
        """Torque limits as an array, (3,) N m."""
        return np.array(self.tau_max, dtype=np.float64)


def _params(p: QuadrotorParams | None) -> QuadrotorParams:
    if p is None:
        return QuadrotorParams()
    if not isinstance(p, QuadrotorParams):
        raise ValueError(f"p must be a QuadrotorParams, got {type(p).__name__}")
    return p


def hover_thrust(p: QuadrotorParams | None = None) -> float:
    """Collective thrust balancing gravity at level attitude, ``m g`` in N."""
    p = _params(p)
    return p.m * p.g


# ----------------------------------------------------------------------------
# kinematics and dynamics
# ----------------------------------------------------------------------------
def rotation_matrix(Theta: Any) -> np.ndarray:
    """Body-to-world rotation ``Rz(psi) Ry(theta) Rx(phi)``, (3, 3)."""
    phi, th, psi = _vec(Theta, "Theta", 3)
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(th),
                              math.sin(th), math.cos(psi), math.sin(psi))
    return np.array([
        [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
        [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ])


def _euler_rate(phi: float, th: float) -> tuple[np.ndarray, float, float, float, float]:
    """W(Theta) plus the trig values reused by callers."""
    if abs(th) >= math.pi / 2 - _GIMBAL_MARGIN:
        raise ValueError(f"pitch angle {th} rad is at the ZYX gimbal singularity (|theta| = pi/2)")
    cf, sf, ct = math.cos(phi), math.sin(phi), math.cos(th)
    tt = math.tan(th)
    W = np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])
    return W, cf, sf, ct, tt


def euler_rate_matrix(Theta: Any) -> np.ndarray:
    """Matrix ``W`` with ``Theta' = W(Theta) omega`` (ZYX), (3, 3).

    Raises ValueError at the singularity ``|theta| = pi/2``.
    """
    phi, th, _ = _vec(Theta, "Theta", 3)
    return _euler_rate(phi, th)[0]


def _dynamics_core(x: np.ndarray, u1: float, tau: np.ndarray, D: np.ndarray,
                   d: np.ndarray, p: QuadrotorParams) -> np.ndarray:
    """Unchecked right-hand side (hot loop)."""
    phi, th, psi = x[6], x[7], x[8]
    w = x[9:12]
    W, cf, sf, ct, _ = _euler_rate(phi, th)
    st, cp, sp = math.sin(th), math.cos(psi), math.sin(psi)
    out = np.empty(STATE_DIM)
    out[0:3] = x[3:6]
    thrust_dir = (cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf)
    m = p.m
    out[3] = (u1 * thrust_dir[0] - p.K1 * x[3] + D[0]) / m
    out[4] = (u1 * thrust_dir[1] - p.K2 * x[4] + D[1]) / m
    out[5] = (u1 * thrust_dir[2] - p.K3 * x[5] + D[2]) / m - p.g
    out[6:9] = W @ w
    wx, wy, wz = w[0], w[1], w[2]
    out[9] = ((p.Jy - p.Jz) * wy * wz + tau[0] + d[0]) / p.Jx
    out[10] = ((p.Jz - p.Jx) * wx * wz + tau[1] + d[1]) / p.Jy
    out[11] = ((p.Jx - p.Jy) * wx * wy + tau[2] + d[2]) / p.Jz
    return out


def _check_inputs(x: Any, u1: Any, tau: Any, D: Any, d: Any
                  ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray, np.ndarray]:
    return (_vec(x, "x", STATE_DIM), _scalar(u1, "u1"), _vec(tau, "tau", 3),
            _vec(D, "D", 3), _vec(d, "d", 3))


def dynamics(x: Any, u1: float, tau: Any, D: Any, d: Any,
             p: QuadrotorParams | None = None) -> np.ndarray:
    """Nonlinear Newton-Euler right-hand side ``x' = f(x, u1, tau, D, d)``.

    Parameters
    ----------
    x : (12,) state ``[xi (m), v (m/s), Theta (rad), omega (rad/s)]``.
    u1 : collective thrust, N (along body +z).
    tau : (3,) body torques, N m.
    D : (3,) world-frame disturbance force, N.
    d : (3,) body torque disturbance, N m.
    p : parameters (default :class:`QuadrotorParams`).

    Returns
    -------
    (12,) time derivative of ``x``.
    """
    x, u1, tau, D, d = _check_inputs(x, u1, tau, D, d)
    return _dynamics_core(x, u1, tau, D, d, _params(p))


def _rk4_core(x: np.ndarray, u1: float, tau: np.ndarray, D: np.ndarray, d: np.ndarray,
              dt: float, p: QuadrotorParams) -> np.ndarray:
    k1 = _dynamics_core(x, u1, tau, D, d, p)
    k2 = _dynamics_core(x + 0.5 * dt * k1, u1, tau, D, d, p)
    k3 = _dynamics_core(x + 0.5 * dt * k2, u1, tau, D, d, p)
    k4 = _dynamics_core(x + dt * k3, u1, tau, D, d, p)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_step(x: Any, u1: float, tau: Any, D: Any, d: Any, dt: float,
             p: QuadrotorParams | None = None) -> np.ndarray:
    """One classical RK4 step of :func:`dynamics`, inputs held over the step.

    Parameters are as in :func:`dynamics`; ``dt`` is the step in s (> 0).
    Returns the (12,) state at ``t + dt``.
    """
    x, u1, tau, D, d = _check_inputs(x, u1, tau, D, d)
    return _rk4_core(x, u1, tau, D, d, _scalar(dt, "dt", positive=True), _params(p))


def _lumped_core(x: np.ndarray, tau: np.ndarray, d: np.ndarray, p: QuadrotorParams,
                 J: np.ndarray) -> np.ndarray:
    phi, th = x[6], x[7]
    W, cf, sf, ct, tt = _euler_rate(phi, th)
    w = x[9:12]
    rates = W @ w
    dphi, dth = rates[0], rates[1]
    dW_dphi = np.array([[0.0, cf * tt, -sf * tt], [0.0, -sf, -cf], [0.0, cf / ct, -sf / ct]])
    sec2 = 1.0 / (ct * ct)
    dW_dth = np.array([[0.0, sf * sec2, cf * sec2], [0.0, 0.0, 0.0],
                       [0.0, sf * tt / ct, cf * tt / ct]])
    Jw = J * w
    wdot = (-np.cross(w, Jw) + tau + d) / J
    theta_dd = (dW_dphi * dphi + dW_dth * dth) @ w + W @ wdot
    return theta_dd - tau / J


def lumped_attitude_disturbance(x: Any, tau: Any, d: Any,
                                p: QuadrotorParams | None = None) -> np.ndarray:
    """True lumped disturbance ``f`` of the channel models ``Theta_i'' = tau_i/J_i + f_i``.

    ``f = Theta'' - tau / J`` with ``Theta'' = W' omega + W omega'`` evaluated
    on the nonlinear model; it contains ``d/J``, the gyroscopic coupling and
    the Euler-kinematics terms. Units rad/s^2, shape (3,). This is what the
    CFO state ``z3`` estimates.
    """
    x = _vec(x, "x", STATE_DIM)
    p = _params(p)
    return _lumped_core(x, _vec(tau, "tau", 3), _vec(d, "d", 3), p, p.J)


# ----------------------------------------------------------------------------
# disturbances
# ----------------------------------------------------------------------------
SIGMA_AMPLITUDES = np.array([0.5, 0.5, 0.2])  # N, amplitudes of sigma(t)
SIGMA_PHASES = np.array([0.0, math.pi / 3, math.pi / 7])  # rad
SIGMA_FREQUENCY = 0.1  # rad/s
SIGMA_NOISE_STD = 0.1  # N, standard deviation of eta (source writes N(0, 0.1))


def sigma_disturbance(t: float, rng_or_eta: Any, clip_sigmas: float | None = None) -> np.ndarray:
    """Source disturbance force ``sigma(t)`` (N, world frame), shape (3,).

    ``sigma = [0.5 sin(0.1 t) + eta_x, 0.5 sin(0.1 t + pi/3) + eta_y,
    0.2 sin(0.1 t + pi/7) + eta_z]``.

    ``eta ~ N(0, 0.1)`` is read with 0.1 as the STANDARD DEVIATION (N), and
    the three components ``eta_x, eta_y, eta_z`` are drawn independently at
    every call (white noise at the caller's sampling rate).

    Parameters
    ----------
    t : time, s.
    rng_or_eta : ``numpy.random.Generator`` (eta drawn from it, so the
        sequence is deterministic given the seed), or a given eta as a scalar
        (same for all components) or a (3,) array, N.
    clip_sigmas : if given, eta is clipped to ``+-clip_sigmas * 0.1`` so that
        :func:`force_disturbance_bound` with ``n_sigma >= clip_sigmas`` is a
        hard bound. ``None`` (default) keeps the Gaussian unbounded.
    """
    t = _scalar(t, "t")
    if isinstance(rng_or_eta, np.random.Generator):
        eta = rng_or_eta.normal(0.0, SIGMA_NOISE_STD, size=3)
    else:
        e = np.asarray(rng_or_eta, dtype=np.float64)
        eta = _vec(np.full(3, float(e)) if e.ndim == 0 else e, "eta", 3)
    if clip_sigmas is not None:
        c = _scalar(clip_sigmas, "clip_sigmas", positive=True) * SIGMA_NOISE_STD
        eta = np.clip(eta, -c, c)
    return SIGMA_AMPLITUDES * np.sin(SIGMA_FREQUENCY * t + SIGMA_PHASES) + eta


def wind_force(v_wind: Any, p: QuadrotorParams | None = None) -> np.ndarray:
    """Extra drag force of a steady wind, ``Kd v_wind`` (N, world frame), (3,).

    Drag with wind is ``Kd (v_wind - v)``; the ``-Kd v`` part is already in
    the plant, so the additional disturbance ``D`` is the constant
    ``Kd v_wind`` = the force on a hovering vehicle. For a 3.5 m/s wind along
    x: ``0.602 * 3.5 = 2.107 N``.
    """
    return _params(p).Kd * _vec(v_wind, "v_wind", 3)


def force_disturbance_bound(n_sigma: float = 3.0, wind_speed: Any = (0.0, 0.0, 0.0),
                            p: QuadrotorParams | None = None) -> np.ndarray:
    """Per-axis bound ``|D_i| <= bound_i`` (N) for tube design, shape (3,).

    ``bound = SIGMA_AMPLITUDES + n_sigma * SIGMA_NOISE_STD + |Kd v_wind|``.
    It is a hard bound of :func:`sigma_disturbance` (+ :func:`wind_force`)
    only if eta is clipped with ``clip_sigmas <= n_sigma``; otherwise it holds
    with per-component probability ``erf(n_sigma / sqrt 2)`` (0.9973 for 3).
    Divide by ``m`` for the acceleration-disturbance bound of
    :func:`translational_model`.
    """
    n_sigma = _scalar(n_sigma, "n_sigma")
    if n_sigma < 0.0:
        raise ValueError(f"n_sigma must be >= 0, got {n_sigma}")
    wind = np.abs(wind_force(wind_speed, p))
    return SIGMA_AMPLITUDES + n_sigma * SIGMA_NOISE_STD + wind


# ----------------------------------------------------------------------------
# CFO-MCC attitude control
# ----------------------------------------------------------------------------
def _zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``x' = A x + B u``."""
    from ..system import LinearSystem

    d = LinearSystem.from_continuous(A, B, dt)
    return d.A, d.B


def _foh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation for a piecewise-linear input (first-order hold).

    With ``u`` going linearly from ``u_{k-1}`` to ``u_k`` over the step,
    ``x_k = Ad x_{k-1} + G0 u_{k-1} + G1 (u_k - u_{k-1}) / dt``.
    """
    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A
    M[:n, n:n + m] = B
    M[n:n + m, n + m:] = np.eye(m)
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:n + m], E[:n, n + m:]


class HighOrderDifferentiator:
    """3rd-order linear tracking differentiator (HOD), one per channel.

    ``h1' = h2, h2' = h3, h3' = a^3 (r - h1) - 3 a^2 h2 - 3 a h3``, i.e.
    ``h1 / r = a^3 / (s + a)^3``; ``(h1, h2, h3)`` estimate ``(r, r', r'')``
    with a lag of about ``3 / a_h`` s. Discretised exactly for ``r``
    interpolated linearly between samples (first-order hold; a zero-order
    hold would bias ``h3`` by ~``r' a_h^3 dt^2``).

    Parameters
    ----------
    dt : sample time, s.
    a_h : bandwidth, rad/s, scalar or (n_channels,).
    n_channels : number of independent channels.
    """

    def __init__(self, dt: float, a_h: Any, n_channels: int = 3) -> None:
        self.dt = _scalar(dt, "dt", positive=True)
        self.n = int(n_channels)
        self.a_h = _per_channel(a_h, "a_h", self.n)
        self._Ad = np.empty((self.n, 3, 3))
        self._G0 = np.empty((self.n, 3))
        self._G1 = np.empty((self.n, 3))
        for i, a in enumerate(self.a_h):
            A = np.array([[0, 1, 0], [0, 0, 1], [-a**3, -3 * a**2, -3 * a]], dtype=float)
            Ad, G0, G1 = _foh(A, np.array([[0.0], [0.0], [a**3]]), self.dt)
            self._Ad[i], self._G0[i], self._G1[i] = Ad, G0[:, 0], G1[:, 0] / self.dt
        self.state: np.ndarray | None = None
        self._r_prev = np.zeros(self.n)

    def reset(self, r0: Any = None) -> None:
        """Clear the state; with ``r0`` (n,) start at rest at ``r0``, else at the first sample."""
        self.state = None
        if r0 is not None:
            self.state = np.zeros((self.n, 3))
            self.state[:, 0] = self._r_prev = _vec(r0, "r0", self.n)

    def step(self, r: Any) -> np.ndarray:
        """Feed sample ``r`` (n,) at ``t_k``; return (n, 3) ``[r, r', r'']`` estimates at ``t_k``."""
        r = _vec(r, "r", self.n)
        if self.state is None:
            self.reset(r)
            return self.state.copy()
        self.state = (np.einsum("cij,cj->ci", self._Ad, self.state)
                      + self._G0 * self._r_prev[:, None] + self._G1 * (r - self._r_prev)[:, None])
        self._r_prev = r
        return self.state.copy()


def _current_observer_gain(Phi: np.ndarray, C: np.ndarray, pole: float) -> np.ndarray:
    """Gain ``L`` placing all eigenvalues of ``(I - L C) Phi`` at ``pole`` (Ackermann)."""
    n = Phi.shape[0]
    Co = C @ Phi
    O = np.vstack([Co @ np.linalg.matrix_power(Phi, i) for i in range(n)])
    alpha = np.linalg.matrix_power(Phi - pole * np.eye(n), n)
    e_n = np.zeros(n)
    e_n[-1] = 1.0
    return alpha @ np.linalg.solve(O, e_n)


class CompensationFunctionObserver:
    """Compensation function observer (3rd-order ESO) per channel.

    For ``y'' = b u + f`` the continuous observer is::

        z1' = z2 + l1 (y - z1)
        z2' = z3 + l2 (y - z1) + b u
        z3' = l3 (y - z1),       l = (3 a_c, 3 a_c^2, a_c^3)

    ``z1 ~ y``, ``z2 ~ y'``, ``z3 ~ f`` (units of y/s^2). Implemented as its
    sampled-data counterpart with the same bandwidth: the exact discrete
    model of the chain (``u`` held over the step, ``f`` constant), predict
    ``z- = Phi z + Gamma u_prev``, correct ``z = z- + L (y_k - z1-)``, with
    ``L`` placing the triple error pole at ``exp(-a_c dt)`` (``L / dt -> l``
    as ``dt -> 0``). Stable for any ``dt``; exact for constant ``f``.
    (Discretising the continuous ESO with ``y`` held between samples is
    biased by ~``y' a_c^3 dt^2`` in ``z3`` whenever ``y`` moves.)

    Parameters
    ----------
    dt : sample time, s.
    a_c : observer bandwidth, rad/s, scalar or (n,).
    b : input gains, scalar or (n,) (``1/J_i`` for attitude).
    """

    def __init__(self, dt: float, a_c: Any, b: Any, n_channels: int = 3) -> None:
        self.dt = dt = _scalar(dt, "dt", positive=True)
        self.n = int(n_channels)
        self.a_c = _per_channel(a_c, "a_c", self.n)
        self.b = _per_channel(b, "b", self.n)
        self._Phi = np.array([[1.0, dt, 0.5 * dt**2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        self._Gamma = np.outer(self.b, [0.5 * dt**2, dt, 0.0])  # (n, 3)
        C = np.array([[1.0, 0.0, 0.0]])
        self._L = np.array([_current_observer_gain(self._Phi, C, math.exp(-a * dt))
                            for a in self.a_c])  # (n, 3)
        self.z: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the state; the next :meth:`update` initialises ``z = [y, 0, 0]``."""
        self.z = None

    def update(self, y: Any, u_prev: Any) -> np.ndarray:
        """Predict with ``u_prev`` (n,) held over the last step, correct with ``y`` (n,); return ``z`` (n, 3)."""
        y = _vec(y, "y", self.n)
        u_prev = _vec(u_prev, "u_prev", self.n)
        if self.z is None:
            self.z = np.zeros((self.n, 3))
            self.z[:, 0] = y
            return self.z.copy()
        z_pred = self.z @ self._Phi.T + self._Gamma * u_prev[:, None]
        self.z = z_pred + self._L * (y - z_pred[:, 0])[:, None]
        return self.z.copy()


DEFAULT_DT_ATT = 0.002  # s, attitude loop period (500 Hz)
DEFAULT_A_H = 40.0  # rad/s, HOD bandwidth (smooths 20 Hz position-loop steps)
DEFAULT_A_C = 100.0  # rad/s, CFO bandwidth (~4-5 x a_p; a_c dt = 0.2 at 500 Hz)
DEFAULT_A_P = 20.0  # rad/s, controller bandwidth (kp = a_p^2, kd = 2 a_p)


class CFOMCCAttitudeController:
    """CFO-based model compensation control of roll, pitch and yaw.

    Each channel is ``Theta_i'' = b_i tau_i + f_i`` with ``b_i = 1/J_i``::

        tau_i = (r'' + kp (r - z1) + kd (r' - z2) - z3) / b_i,
        kp = a_p^2, kd = 2 a_p,

    saturated to ``+-tau_max``; the saturated torque is fed to the CFO. ``r,
    r', r''`` come from the :class:`HighOrderDifferentiator`. Angles are not
    wrapped (keep yaw references continuous and errors below pi). After
    :meth:`reset` the HOD starts at rest at the first measured attitude, so a
    reference jump is smoothed by the HOD instead of hitting the loop as a step.

    Parameters
    ----------
    params : plant parameters (``J``, ``tau_max``).
    dt : controller period, s (default 0.002).
    a_h, a_c, a_p : HOD, CFO and controller bandwidths, rad/s, scalar or (3,)
        (defaults 40, 100, 20: stable with margin at 200-500 Hz).

    Attributes
    ----------
    f_hat : (3,) CFO estimates ``z3`` of the lumped disturbances, rad/s^2.
    rate_hat : (3,) CFO estimates ``z2`` of the Euler-angle rates, rad/s.
    ref : (3, 3) last HOD output ``[r, r', r'']`` per channel.
    """

    def __init__(self, params: QuadrotorParams | None = None, dt: float = DEFAULT_DT_ATT,
                 a_h: Any = DEFAULT_A_H, a_c: Any = DEFAULT_A_C, a_p: Any = DEFAULT_A_P) -> None:
        self.params = _params(params)
        self.dt = _scalar(dt, "dt", positive=True)
        self.b = 1.0 / self.params.J
        self.a_p = _per_channel(a_p, "a_p")
        self.kp, self.kd = self.a_p**2, 2.0 * self.a_p
        self.tau_max = self.params.tau_limit
        self.hod = HighOrderDifferentiator(self.dt, a_h)
        self.cfo = CompensationFunctionObserver(self.dt, a_c, self.b)
        self.reset()

    def reset(self) -> None:
        """Reset HOD, CFO and the stored torque."""
        self.hod.reset()
        self.cfo.reset()
        self.tau = np.zeros(3)
        self.f_hat = np.zeros(3)
        self.rate_hat = np.zeros(3)
        self.ref = np.zeros((3, 3))
        self.t_last: float | None = None

    def step(self, theta_ref: Any, theta_meas: Any, t: float) -> np.ndarray:
        """One control period.

        Parameters
        ----------
        theta_ref : (3,) reference ``(phi, theta, psi)``, rad.
        theta_meas : (3,) measured Euler angles, rad.
        t : current time, s (logged in ``t_last``; the law is time-invariant).

        Returns
        -------
        (3,) saturated body torques, N m (held until the next call).
        """
        self.t_last = _scalar(t, "t")
        theta_ref = _vec(theta_ref, "theta_ref", 3)
        theta_meas = _vec(theta_meas, "theta_meas", 3)
        if self.hod.state is None:  # first call: reference trajectory starts at the vehicle
            self.hod.reset(theta_meas)
        ref = self.hod.step(theta_ref)
        z = self.cfo.update(theta_meas, self.tau)
        u = (ref[:, 2] + self.kp * (ref[:, 0] - z[:, 0]) + self.kd * (ref[:, 1] - z[:, 1])
             - z[:, 2]) / self.b
        self.tau = np.clip(u, -self.tau_max, self.tau_max)
        self.f_hat = z[:, 2].copy()
        self.rate_hat = z[:, 1].copy()
        self.ref = ref
        return self.tau.copy()


# ----------------------------------------------------------------------------
# force -> attitude, translational models
# ----------------------------------------------------------------------------
def _limit_force(F: np.ndarray, p: QuadrotorParams) -> np.ndarray:
    """Apply the vertical-force floor, tilt and thrust limits to a force vector."""
    F = F.copy()
    F[2] = max(F[2], _MIN_VERTICAL_FORCE_FRACTION * p.m * p.g)
    h = math.hypot(F[0], F[1])
    h_max = F[2] * math.tan(p.max_tilt)
    if h > h_max:
        F[0:2] *= h_max / h
    norm = float(np.linalg.norm(F))
    if norm > p.max_thrust:
        F *= p.max_thrust / norm
    return F


def force_to_attitude(F_des: Any, psi_des: float, p: QuadrotorParams | None = None
                      ) -> tuple[float, float, float]:
    """Map a desired rotor force to thrust and roll/pitch references.

    Parameters
    ----------
    F_des : (3,) desired TOTAL world-frame force the rotors must produce, N,
        i.e. ``m (a_des + g e3)`` (+ drag compensation ``Kd v`` if wanted);
        gravity compensation is NOT added here.
    psi_des : desired yaw, rad.
    p : parameters.

    Returns
    -------
    u1 : thrust ``||F||`` after limits, N, in ``(0, max_thrust]``.
    phi_des, theta_des : roll and pitch, rad, such that
        ``R(phi, theta, psi) e3 = F / ||F||`` (exact ZYX inversion).

    Notes
    -----
    Limits, in order: ``F_z >= 0.05 m g`` (no inverted flight); horizontal
    part scaled so the tilt ``angle(F, e3) <= max_tilt`` (keeps ``F_z``, so
    altitude has priority); magnitude scaled to ``<= max_thrust``.
    """
    p = _params(p)
    F = _limit_force(_vec(F_des, "F_des", 3), p)
    psi = _scalar(psi_des, "psi_des")
    u1 = float(np.linalg.norm(F))
    b3 = F / u1
    cp, sp = math.cos(psi), math.sin(psi)
    cx = cp * b3[0] + sp * b3[1]
    cy = -sp * b3[0] + cp * b3[1]
    phi = math.asin(max(-1.0, min(1.0, -cy)))
    theta = math.atan2(cx, b3[2])
    return u1, phi, theta


def _axis_drag(p: QuadrotorParams, axis: int) -> float:
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0, 1 or 2 (x, y, z), got {axis!r}")
    return (p.K1, p.K2, p.K3)[axis]


def translational_model(p: QuadrotorParams | None = None, dt: float = 0.05, axis: int = 0
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Exact-ZOH per-axis model, states ``(position m, velocity m/s)``.

    Continuous model ``p' = v``, ``v' = -(K/m) v + a + D/m`` with ``K`` the
    drag of ``axis`` (K1, K2, K3 for 0, 1, 2) and ``a`` the commanded
    acceleration in m/s^2 (world frame, WITHOUT gravity: the rotor force is
    ``m (a + g e3)``, no drag compensation). ``D/m`` enters like ``a``, so the
    same ``B`` maps the acceleration disturbance ``w = D/m``.

    Returns
    -------
    A : (2, 2), B : (2, 1) with ``x_{k+1} = A x_k + B (a_k + w_k)``.
    """
    p = _params(p)
    dt = _scalar(dt, "dt", positive=True)
    k = _axis_drag(p, axis) / p.m
    A_c = np.array([[0.0, 1.0], [0.0, -k]])
    return _zoh(A_c, np.array([[0.0], [1.0]]), dt)


def translational_model_3d(p: QuadrotorParams | None = None, dt: float = 0.05
                           ) -> tuple[np.ndarray, np.ndarray]:
    """3-axis version of :func:`translational_model`.

    States ``[x, y, z, vx, vy, vz]`` (m, m/s), input ``a`` (3,) m/s^2.

    Returns
    -------
    A : (6, 6), B : (6, 3).
    """
    A = np.zeros((6, 6))
    B = np.zeros((6, 3))
    for i in range(3):
        Ai, Bi = translational_model(p, dt, axis=i)
        idx = [i, 3 + i]
        A[np.ix_(idx, idx)] = Ai
        B[idx, i] = Bi[:, 0]
    return A, B


# ----------------------------------------------------------------------------
# closed-loop runner
# ----------------------------------------------------------------------------
class _PositionController(Protocol):
    def reset(self) -> None: ...

    def step(self, x_pos: np.ndarray, ref: np.ndarray) -> Any: ...


def _ratio(dt_slow: float, dt_sim: float, name: str) -> int:
    r = dt_slow / dt_sim
    n = int(round(r))
    if n < 1 or abs(r - n) > _RATE_MATCH_TOL * max(1.0, r):
        raise ValueError(f"{name} must be a positive integer multiple of dt_sim={dt_sim}, got {dt_slow}")
    return n


def _alloc_log(n_sim: int, n_pos: int) -> dict[str, Any]:
    z3 = lambda n: np.full((n, 3), np.nan)  # noqa: E731
    return {
        "t": np.full(n_sim + 1, np.nan), "x": np.full((n_sim + 1, STATE_DIM), np.nan),
        "u1": np.full(n_sim, np.nan), "tau": z3(n_sim), "att_ref": z3(n_sim),
        "att_ref_hod": z3(n_sim), "f_hat": z3(n_sim), "f_true": z3(n_sim), "D": z3(n_sim), "d": z3(n_sim),
        "t_pos": np.full(n_pos, np.nan), "ref": np.full((n_pos, 6), np.nan),
        "psi_ref": np.full(n_pos, np.nan), "u": z3(n_pos),
        "solve_time": np.full(n_pos, np.nan), "nominal_state": None,
    }


def _position_update(log: dict[str, Any], j: int, t: float, x: np.ndarray, ctrl: Any,
                     reference_fn: Callable, p: QuadrotorParams, drag_comp: bool
                     ) -> tuple[float, float, float, float]:
    """Call the position controller; return ``(u1, phi_des, theta_des, psi_des)``."""
    pos_ref, psi_ref = reference_fn(t)
    ref = np.zeros(6)
    ref[:3] = _vec(pos_ref, "pos_ref (from reference_fn)", 3)
    psi_ref = _scalar(psi_ref, "psi_ref (from reference_fn)")
    t0 = time.perf_counter()
    res = ctrl.step(x[:6].copy(), ref)
    log["solve_time"][j] = time.perf_counter() - t0
    a = _vec(getattr(res, "u", None), "position_controller result.u", 3)
    nom = getattr(res, "nominal_state", None)
    if nom is not None:
        nom = np.asarray(nom, dtype=np.float64).ravel()
        if log["nominal_state"] is None:
            log["nominal_state"] = np.full((log["u"].shape[0], nom.size), np.nan)
        log["nominal_state"][j] = nom
    log["t_pos"][j], log["ref"][j], log["psi_ref"][j], log["u"][j] = t, ref, psi_ref, a
    F = p.m * (a + np.array([0.0, 0.0, p.g]))
    if drag_comp:
        F = F + p.Kd * x[3:6]
    u1, phi_d, th_d = force_to_attitude(F, psi_ref, p)
    return u1, phi_d, th_d, psi_ref


def _truncate(log: dict[str, Any], n_sim: int, n_pos: int) -> None:
    for key, val in log.items():
        if isinstance(val, np.ndarray):
            is_sim_state = key in ("t", "x")
            is_pos = key in ("t_pos", "ref", "psi_ref", "u", "solve_time", "nominal_state")
            n = n_sim + 1 if is_sim_state else (n_pos if is_pos else n_sim)
            log[key] = val[:n]


def run_closed_loop(position_controller: _PositionController, reference_fn: Callable[[float], tuple[Any, float]],
                    duration_s: float, p: QuadrotorParams | None = None, dt_sim: float = 0.002,
                    dt_pos: float = 0.05, dt_att: float | None = None,
                    disturbance_fn: Callable | None = None, seed: int = 0,
                    x0: Any = None, *, attitude_controller: Any = None,
                    torque_disturbance_fn: Callable | None = None,
                    drag_compensation: bool = False) -> dict[str, Any]:
    """Simulate position controller + attitude controller + nonlinear plant.

    Every ``dt_pos``: ``ref = [pos_ref, 0, 0, 0]`` (6,) from ``reference_fn(t)
    -> (pos_ref (3,) m, psi_ref rad)``; ``res = position_controller.step(x[:6],
    ref)``; ``res.u`` (3,) is the world-frame acceleration command WITHOUT
    gravity, m/s^2; rotor force ``F = m (a + g e3)`` (+ ``Kd v`` if
    ``drag_compensation``; keep False when the controller models drag as in
    :func:`translational_model`); ``force_to_attitude`` gives ``u1, phi_des,
    theta_des``. ``D = disturbance_fn(t, x, rng)`` (3,) N is sampled at the
    same instants and held over ``dt_pos``. Every ``dt_att`` (default
    ``dt_sim``) the attitude controller (default :class:`CFOMCCAttitudeController`)
    computes ``tau``. ``d = torque_disturbance_fn(t, x, rng)`` (3,) N m is
    evaluated every ``dt_sim``. The plant is integrated with RK4 at ``dt_sim``.

    Returns
    -------
    dict with sim-rate arrays ``t`` (N+1,), ``x`` (N+1, 12), ``u1`` (N,),
    ``tau``, ``att_ref`` (raw roll, pitch, yaw refs), ``att_ref_hod`` (the
    HOD-smoothed refs the attitude loop tracks, NaN if none), ``f_hat`` (CFO z3, NaN if the
    controller has none), ``f_true`` (:func:`lumped_attitude_disturbance`),
    ``D``, ``d`` (N, 3); position-rate arrays ``t_pos`` (K,), ``ref`` (K, 6),
    ``psi_ref`` (K,), ``u`` (K, 3), ``solve_time`` (K,) s, ``nominal_state``
    (K, n) or None; ``diverged`` (bool, run stopped when |x| > 1e6 or
    non-finite, or pitch reached +-pi/2); ``params``, ``dt_sim``, ``dt_pos``, ``dt_att``.
    """
    p = _params(p)
    duration_s = _scalar(duration_s, "duration_s", positive=True)
    dt_sim = _scalar(dt_sim, "dt_sim", positive=True)
    dt_att = dt_sim if dt_att is None else _scalar(dt_att, "dt_att", positive=True)
    n_pos_ratio = _ratio(_scalar(dt_pos, "dt_pos", positive=True), dt_sim, "dt_pos")
    n_att_ratio = _ratio(dt_att, dt_sim, "dt_att")
    x = np.zeros(STATE_DIM) if x0 is None else _vec(x0, "x0", STATE_DIM).copy()
    att = CFOMCCAttitudeController(p, dt_att) if attitude_controller is None else attitude_controller
    rng = np.random.default_rng(seed)
    position_controller.reset()
    att.reset()
    n_sim = int(round(duration_s / dt_sim))
    n_pos = (n_sim + n_pos_ratio - 1) // n_pos_ratio
    log = _alloc_log(n_sim, n_pos)
    log["t"][0], log["x"][0] = 0.0, x
    J, zero3, nan3 = p.J, np.zeros(3), np.full(3, np.nan)
    D, d, tau = zero3, zero3, zero3
    diverged, k_end = False, n_sim
    for k in range(n_sim):
        t = k * dt_sim
        if k % n_pos_ratio == 0:
            j = k // n_pos_ratio
            u1, phi_d, th_d, psi_d = _position_update(log, j, t, x, position_controller,
                                                      reference_fn, p, drag_compensation)
            if disturbance_fn is not None:
                D = _vec(disturbance_fn(t, x.copy(), rng), "disturbance_fn output", 3)
        if k % n_att_ratio == 0:
            tau = _vec(att.step(np.array([phi_d, th_d, psi_d]), x[6:9].copy(), t), "tau", 3)
        if torque_disturbance_fn is not None:
            d = _vec(torque_disturbance_fn(t, x.copy(), rng), "torque_disturbance_fn output", 3)
        log["u1"][k], log["tau"][k], log["D"][k], log["d"][k] = u1, tau, D, d
        log["att_ref"][k] = (phi_d, th_d, psi_d)
        log["f_hat"][k] = getattr(att, "f_hat", nan3)
        hod_ref = getattr(att, "ref", None)
        log["att_ref_hod"][k] = nan3 if hod_ref is None else hod_ref[:, 0]
        log["f_true"][k] = _lumped_core(x, tau, d, p, J)
        try:
            x = _rk4_core(x, u1, tau, D, d, dt_sim, p)
        except ValueError:  # pitch reached the gimbal singularity: treat as divergence
            diverged, k_end = True, k
            break
        log["t"][k + 1], log["x"][k + 1] = (k + 1) * dt_sim, x
        if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > _DIVERGENCE_LIMIT:
            diverged, k_end = True, k + 1
            break
    _truncate(log, k_end, (k_end + n_pos_ratio - 1) // n_pos_ratio)
    log.update(diverged=diverged, params=p, dt_sim=dt_sim, dt_pos=dt_pos, dt_att=dt_att)
    return log


# ----------------------------------------------------------------------------
# metrics and references
# ----------------------------------------------------------------------------
SETTLING_BAND = 0.02  # fraction of the step size for the settling time


def step_metrics(t: Any, y: Any, y_ref_final: float, y0: float) -> dict[str, float]:
    """RMSE, overshoot and 2 % settling time of a scalar step response.

    Parameters
    ----------
    t : (N,) increasing times, s; y : (N,) response.
    y_ref_final : final reference value; y0 : initial value (step from y0).

    Returns
    -------
    dict ``rmse`` (RMS of ``y - y_ref_final`` over all samples), ``overshoot_pct``
    (peak excursion beyond ``y_ref_final`` in the step direction, % of
    ``|step|``, >= 0) and ``settling_time`` (s since ``t[0]`` after which ``|y -
    y_ref_final| <= 0.02 |step|`` holds to the end; ``inf`` if never).
    """
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t must be a 1-D array with >= 2 samples, got shape {t.shape}")
    t = _vec(t, "t", t.size)
    y = _vec(y, "y", t.size)
    if np.any(np.diff(t) <= 0.0):
        raise ValueError("t must be strictly increasing")
    y_f, y_0 = _scalar(y_ref_final, "y_ref_final"), _scalar(y0, "y0")
    step = y_f - y_0
    if step == 0.0:
        raise ValueError("step size y_ref_final - y0 must be nonzero")
    err = y - y_f
    overshoot = max(0.0, float(np.max(err * math.copysign(1.0, step)))) / abs(step) * 100.0
    outside = np.nonzero(np.abs(err) > SETTLING_BAND * abs(step))[0]
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == t.size - 1:
        settling = math.inf
    else:
        settling = float(t[outside[-1] + 1] - t[0])
    return {"rmse": float(np.sqrt(np.mean(err**2))), "overshoot_pct": overshoot,
            "settling_time": settling}


def circle_reference(radius: float, omega: float = 0.3, z: float = 1.0,
                     center: Any = (0.0, 0.0), psi: float = 0.0
                     ) -> Callable[[float], tuple[np.ndarray, float]]:
    """Circular reference ``reference_fn(t) -> (pos_ref (3,) m, psi rad)``.

    ``pos_ref = [cx + R cos(omega t), cy + R sin(omega t), z]``, counter-clockwise
    at ``omega`` rad/s (source: 0.3), constant yaw ``psi``. It starts at
    ``(cx + R, cy, z)`` at ``t = 0``.
    """
    r = _scalar(radius, "radius", positive=True)
    w = _scalar(omega, "omega")
    zz = _scalar(z, "z")
    c = _vec(center, "center", 2)
    ps = _scalar(psi, "psi")

    def reference_fn(t: float) -> tuple[np.ndarray, float]:
        t = float(t)
        return np.array([c[0] + r * math.cos(w * t), c[1] + r * math.sin(w * t), zz]), ps

    return reference_fn
