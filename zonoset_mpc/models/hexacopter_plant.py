"""Hexacopter stand-in plant, identification experiment and 4-state model fit.

The paper flies a DJI F550 hexacopter whose Pixhawk 4 closes the velocity and
yaw loops; a companion computer runs zonotopic Tube-MPC at ``Ts = 0.2 s`` and
sees "Pixhawk + airframe" as a plant with

* inputs  ``u = (vx_d, vy_d, vz_d, psi_d)`` -- desired velocities in
  North-East-Down (m/s, **vz positive down**) and desired yaw (rad);
* outputs ``y = (vx, vy, vz, psi)`` -- measured NED velocities (m/s) and yaw
  (rad).  Yaw is treated as an unwrapped continuous angle (no +-pi wrapping).

This module provides

1. :class:`HexacopterPlant` / :func:`simulate_plant` -- a documented
   simulation standing in for the real closed loop (every number lives in
   :class:`HexacopterPlantParams`);
2. :func:`multistep_experiment` / :func:`collect_identification_data` --
   random multi-step excitation and train/validation data sets;
3. :func:`identify_linear_model`, :func:`simulate_model`, :func:`nrmse_fit`
   -- the paper's 4-state model ``x+ = A x + B u, y = x`` fitted by least
   squares, plus :func:`load_identification_data` /
   :func:`save_identification_data` for user data (CSV or NPZ);
4. :func:`disturbance_bounds` -- a symmetric box ``W`` from the one-step
   residuals;
5. :func:`plot_identification` -- model vs. data on validation data (Fig. 3).

The true stand-in is second order per channel, the identified model first
order per channel: the mismatch is intended and ends up in ``W``.

>>> HexacopterPlantParams().Ts
0.2
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "N_OUT",
    "N_IN",
    "OUTPUT_NAMES",
    "INPUT_NAMES",
    "CSV_COLUMNS",
    "HexacopterDataError",
    "HexacopterPlantParams",
    "HexacopterPlant",
    "plant_continuous_ss",
    "simulate_plant",
    "multistep_experiment",
    "IdentSegment",
    "IdentData",
    "collect_identification_data",
    "IdentifiedModel",
    "identify_linear_model",
    "simulate_model",
    "nrmse_fit",
    "load_identification_data",
    "save_identification_data",
    "disturbance_bounds",
    "plot_identification",
]

N_OUT = 4
"""Number of plant outputs / model states: vx, vy, vz (m/s, NED), psi (rad)."""
N_IN = 4
"""Number of plant inputs: desired vx, vy, vz (m/s, NED), desired psi (rad)."""
N_VEL = 3
"""Number of velocity channels (the ones wind gusts act on)."""
OUTPUT_NAMES = ("vx", "vy", "vz", "yaw")
INPUT_NAMES = ("u_vx", "u_vy", "u_vz", "u_yaw")
CSV_COLUMNS = ("t",) + INPUT_NAMES + OUTPUT_NAMES
"""Required CSV header columns (any order, extra columns are ignored)."""

STEP_RATIO_TOL = 1e-9
# Ts / dt must be an integer up to this relative error (float round-off only).
SAMPLING_REL_TOL = 1e-3
# Allowed (max - min) sampling step, relative to the median step, in loaded
# data.  Covers timestamps printed with ~6 significant digits; real jitter
# (e.g. raw PX4 logs) is larger and must be resampled by the user first.
MIN_IDENT_SAMPLES = 50
# Minimum number of samples of a loaded data set: the fit has 8 regression
# parameters per output, 50 samples give > 6 equations per parameter.
DEFAULT_AMPLITUDE = (1.0, 1.0, 0.5, 0.5)
# Multi-step amplitudes: +-1 m/s horizontal, +-0.5 m/s vertical (slow, safe
# indoor/near-ground flight), +-0.5 rad (~29 deg) yaw.


class HexacopterDataError(ValueError):
    """Identification data (file or arrays) is missing, malformed or unusable."""


# --------------------------------------------------------------------------
# 1. Plant stand-in
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class HexacopterPlantParams:
    """All parameters of the stand-in "Pixhawk + airframe" closed loop.

    Every channel ``i`` is a unit-DC-gain second-order system
    ``y_i'' + 2 zeta_i wn_i y_i' + wn_i**2 y_i = wn_i**2 (u_i + g_i)`` where
    ``g`` is the wind-gust input disturbance (velocity channels only, m/s).
    Tuples are ordered (vx, vy, vz, yaw) or (vx, vy, vz) for gusts.
    """

    Ts: float = 0.2
    # s, MPC / sampling period: the paper's companion computer runs at 5 Hz.
    dt: float = 0.01
    # s, internal integration step (exact ZOH per step); Ts/dt = 20.
    mass_kg: float = 3.37
    # kg, DJI F550 take-off mass from the paper.  Informational only: the
    # Pixhawk closes the loop, so the stand-in is specified by its closed-loop
    # response below, not by rigid-body physics.
    wn: tuple[float, float, float, float] = (3.5, 3.5, 3.0, 2.5)
    # rad/s, closed-loop natural frequencies.  Horizontal 3.5 rad/s gives a
    # ~0.6 s rise time typical of PX4 default velocity gains on a 3-4 kg
    # frame; vertical slightly slower (thrust/ESC lag); yaw slower still
    # (yaw authority of a multirotor comes from rotor drag torque only).
    zeta: tuple[float, float, float, float] = (0.65, 0.65, 0.65, 0.5)
    # -, damping ratios.  0.65 -> 6.8 % overshoot on velocities (slightly
    # underdamped, as seen in PX4 step responses); 0.5 -> 16.3 % on yaw
    # (lightly oscillating).
    gust_tau_s: float = 1.5
    # s, correlation time of the first-order low-pass gust filter: gusts at
    # low altitude / low airspeed change over about a second (Dryden-like).
    gust_std: tuple[float, float, float] = (0.15, 0.15, 0.07)
    # m/s, stationary std of the (unclipped) gust process; vertical gusts are
    # weaker near the ground.
    gust_bound: tuple[float, float, float] = (0.3, 0.3, 0.15)
    # m/s, saturation of the gust state (= 2 std): the disturbance is bounded,
    # as Tube-MPC assumes.
    noise_std: tuple[float, float, float, float] = (0.02, 0.02, 0.02, math.radians(0.2))
    # m/s and rad: EKF2 velocity-estimate noise ~0.02 m/s (GPS/optical flow
    # fused) and 0.2 deg yaw noise (magnetometer + gyro fusion).
    noise_clip_sigmas: float = 3.0
    # -, measurement noise is clipped at this many std so it is bounded too.

    def __post_init__(self) -> None:
        for name in ("Ts", "dt", "mass_kg", "gust_tau_s", "noise_clip_sigmas"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"HexacopterPlantParams.{name} must be finite and > 0, got {v!r}")
        ratio = self.Ts / self.dt
        if abs(ratio - round(ratio)) > STEP_RATIO_TOL * ratio:
            raise ValueError(f"HexacopterPlantParams: Ts/dt must be an integer, got {ratio!r}")
        sizes = {"wn": N_OUT, "zeta": N_OUT, "gust_std": N_VEL, "gust_bound": N_VEL,
                 "noise_std": N_OUT}
        for name, n in sizes.items():
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ValueError(f"HexacopterPlantParams.{name} must be {n} finite values >= 0")
        if np.any(np.asarray(self.wn) <= 0) or np.any(np.asarray(self.zeta) <= 0):
            raise ValueError("HexacopterPlantParams: wn and zeta must be > 0")

    @property
    def substeps(self) -> int:
        """Number of internal steps per sampling period (``Ts / dt``)."""
        return int(round(self.Ts / self.dt))

    def overshoot(self) -> np.ndarray:
        """Analytic step overshoot ``exp(-zeta pi / sqrt(1 - zeta^2))``, shape (4,), fraction."""
        z = np.asarray(self.zeta, dtype=float)
        out = np.zeros(N_OUT)
        under = z < 1.0
        out[under] = np.exp(-z[under] * np.pi / np.sqrt(1.0 - z[under] ** 2))
        return out


def plant_continuous_ss(params: HexacopterPlantParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous-time state space of the stand-in.

    Returns
    -------
    A : ndarray (8, 8)
        State ``(vx, vx', vy, vy', vz, vz', psi, psi')``.
    B : ndarray (8, 4)
        Input: commands (m/s, rad); the gust enters through ``B[:, :3]``.
    C : ndarray (4, 8)
        Output selector (noise-free vx, vy, vz, psi).
    """
    n = 2 * N_OUT
    A = np.zeros((n, n))
    B = np.zeros((n, N_IN))
    C = np.zeros((N_OUT, n))
    for i, (wn, z) in enumerate(zip(params.wn, params.zeta)):
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = -wn**2
        A[2 * i + 1, 2 * i + 1] = -2.0 * z * wn
        B[2 * i + 1, i] = wn**2
        C[i, 2 * i] = 1.0
    return A, B, C


def _zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation via the augmented matrix exponential."""
    from ..system import LinearSystem

    d = LinearSystem.from_continuous(A, B, dt)
    return d.A, d.B


class HexacopterPlant:
    """Sampled stand-in of the Pixhawk-stabilised hexacopter.

    Parameters
    ----------
    params : HexacopterPlantParams, optional
        Defaults to ``HexacopterPlantParams()``.
    seed : int
        Seed of ``numpy.random.default_rng``; gusts and measurement noise use
        two independent child streams, so the run is deterministic.

    Attributes
    ----------
    Ts : float
        Sampling period (s).
    t : float
        Current time (s).
    gust : ndarray (3,)
        Current gust input disturbance on vx, vy, vz (m/s).
    position : ndarray (3,)
        NED position (m), integrated from the *true* velocities with the
        trapezoidal rule on the internal ``dt`` grid (error ~ dt^2, i.e.
        negligible at dt = 0.01 s).  Not used by the plant itself; it is the
        hook the position-level closed loops (Tube-MPC study) read.
    """

    def __init__(self, params: HexacopterPlantParams | None = None, seed: int = 0) -> None:
        self.params = HexacopterPlantParams() if params is None else params
        self.Ts = self.params.Ts
        A, B, self._C = plant_continuous_ss(self.params)
        self._Ad, self._Bd = _zoh(A, B, self.params.dt)
        self._gust_a = math.exp(-self.params.dt / self.params.gust_tau_s)
        self._seed_rngs(seed)
        self.reset()

    def _seed_rngs(self, seed: int) -> None:
        # Two independent child streams of SeedSequence(seed) (what
        # default_rng(seed) uses); SeedSequence.spawn works on numpy >= 1.24.
        gust_ss, noise_ss = np.random.SeedSequence(seed).spawn(2)
        self._gust_rng = np.random.default_rng(gust_ss)
        self._noise_rng = np.random.default_rng(noise_ss)

    def reset(self, state: np.ndarray | None = None, seed: int | None = None,
              position: Sequence[float] | np.ndarray | None = None) -> None:
        """Reset time, gust, state and position (random streams continue unless ``seed`` given).

        Parameters
        ----------
        state : ndarray (4,) or (8,), optional
            ``(vx, vy, vz, psi)`` at rest (derivatives zero) or the full
            continuous state (see :func:`plant_continuous_ss`). Default zeros.
        seed : int, optional
            Re-seed the random streams.
        position : array_like (3,), optional
            Initial NED position (m). Default zeros.
        """
        if seed is not None:
            self._seed_rngs(seed)
        x = np.zeros(2 * N_OUT)
        if state is not None:
            s = np.asarray(state, dtype=float)
            if s.shape == (N_OUT,):
                x[0::2] = s
            elif s.shape == (2 * N_OUT,):
                x[:] = s
            else:
                raise ValueError(f"reset: state must have shape (4,) or (8,), got {s.shape}")
            if not np.all(np.isfinite(x)):
                raise ValueError("reset: state must be finite")
        self._x = x
        pos = np.zeros(N_VEL) if position is None else np.asarray(position, dtype=float)
        if pos.shape != (N_VEL,) or not np.all(np.isfinite(pos)):
            raise ValueError(f"reset: position must be 3 finite values, got shape {pos.shape}")
        self.position = pos.copy()
        self.gust = np.zeros(N_VEL)
        self.t = 0.0

    @property
    def state(self) -> np.ndarray:
        """Copy of the full continuous state, shape (8,)."""
        return self._x.copy()

    def true_output(self) -> np.ndarray:
        """Noise-free output ``(vx, vy, vz, psi)``, shape (4,), m/s and rad."""
        return self._C @ self._x

    def measure(self) -> np.ndarray:
        """Measured output (true output + clipped Gaussian noise), shape (4,)."""
        std = np.asarray(self.params.noise_std, dtype=float)
        e = np.clip(self._noise_rng.standard_normal(N_OUT), -self.params.noise_clip_sigmas,
                    self.params.noise_clip_sigmas)
        return self.true_output() + std * e

    def _advance(self, u_cmd: np.ndarray) -> None:
        p = self.params
        std = np.asarray(p.gust_std, dtype=float)
        bound = np.asarray(p.gust_bound, dtype=float)
        a = self._gust_a
        drive = math.sqrt(1.0 - a * a) * std
        d = np.zeros(N_IN)
        half_dt = 0.5 * p.dt
        for _ in range(p.substeps):
            d[:N_VEL] = self.gust
            v_before = self._x[0:2 * N_VEL:2]
            self._x = self._Ad @ self._x + self._Bd @ (u_cmd + d)
            self.position = self.position + half_dt * (v_before + self._x[0:2 * N_VEL:2])
            g = a * self.gust + drive * self._gust_rng.standard_normal(N_VEL)
            self.gust = np.clip(g, -bound, bound)
        self.t += p.Ts

    def step(self, u_cmd: Sequence[float] | np.ndarray) -> np.ndarray:
        """Hold ``u_cmd`` for one period ``Ts`` and return the new measurement.

        Parameters
        ----------
        u_cmd : array_like (4,)
            Desired ``(vx, vy, vz)`` in m/s (NED, vz down) and yaw in rad.

        Returns
        -------
        ndarray (4,)
            Measured ``(vx, vy, vz, psi)`` at ``t + Ts``.
        """
        u = np.asarray(u_cmd, dtype=float)
        if u.shape != (N_IN,) or not np.all(np.isfinite(u)):
            raise ValueError(f"step: u_cmd must be 4 finite values, got shape {u.shape}")
        self._advance(u)
        return self.measure()


def simulate_plant(
    u_sequence: np.ndarray, seed: int = 0, params: HexacopterPlantParams | None = None
) -> dict[str, np.ndarray]:
    """Run the stand-in from rest on a command sequence.

    Sample ``k`` is taken at ``t[k] = k Ts`` *before* ``u[k]`` is applied, so
    ``y[k+1]`` is the first sample affected by ``u[k]``.

    Parameters
    ----------
    u_sequence : ndarray (T, 4)
        Commands held over each period (m/s, rad).
    seed : int
        Random seed (gusts and noise).
    params : HexacopterPlantParams, optional

    Returns
    -------
    dict
        ``t`` (T,) s; ``u`` (T, 4); ``y`` (T, 4) measured; ``y_true`` (T, 4)
        noise-free; ``gust`` (T, 3) m/s at the sample instants.
    """
    u = np.asarray(u_sequence, dtype=float)
    if u.ndim != 2 or u.shape[1] != N_IN or not np.all(np.isfinite(u)):
        raise ValueError(f"simulate_plant: u_sequence must be finite with shape (T, 4), got {u.shape}")
    plant = HexacopterPlant(params, seed)
    T = u.shape[0]
    y, y_true, gust = np.zeros((T, N_OUT)), np.zeros((T, N_OUT)), np.zeros((T, N_VEL))
    for k in range(T):
        y_true[k] = plant.true_output()
        gust[k] = plant.gust
        y[k] = plant.measure()
        plant._advance(u[k])
    return {"t": np.arange(T) * plant.Ts, "u": u.copy(), "y": y, "y_true": y_true, "gust": gust}


# --------------------------------------------------------------------------
# 2. Experiment design
# --------------------------------------------------------------------------
def multistep_experiment(
    duration_s: float,
    seed: int,
    amplitude: Sequence[float] = DEFAULT_AMPLITUDE,
    min_hold_s: float = 1.0,
    max_hold_s: float = 4.0,
    Ts: float = 0.2,
) -> np.ndarray:
    """Random multi-step command sequence, independent on each channel.

    Each channel holds a level drawn uniformly in ``[-amplitude, amplitude]``
    for a time drawn uniformly in ``[min_hold_s, max_hold_s]`` (rounded to a
    multiple of ``Ts``, at least one sample), then jumps to a new level.
    The default holds (1-4 s) span the ~1-3 s settling times of the plant.

    Parameters
    ----------
    duration_s : float
        Length of the experiment (s); ``T = round(duration_s / Ts)``.
    seed : int
    amplitude : sequence of 4 floats
        Per-channel amplitude (m/s, m/s, m/s, rad).
    min_hold_s, max_hold_s : float
        Hold-time range (s).
    Ts : float
        Sampling period (s).

    Returns
    -------
    ndarray (T, 4)
    """
    amp = np.asarray(amplitude, dtype=float)
    if amp.shape != (N_IN,) or not np.all(np.isfinite(amp)) or np.any(amp < 0):
        raise ValueError("multistep_experiment: amplitude must be 4 finite values >= 0")
    if not (0 < min_hold_s <= max_hold_s) or not (Ts > 0) or not (duration_s > 0):
        raise ValueError("multistep_experiment: need duration_s > 0, Ts > 0, 0 < min_hold_s <= max_hold_s")
    T = int(round(duration_s / Ts))
    rng = np.random.default_rng(seed)
    u = np.zeros((T, N_IN))
    for j in range(N_IN):
        k = 0
        while k < T:
            hold = max(1, int(round(rng.uniform(min_hold_s, max_hold_s) / Ts)))
            u[k:k + hold, j] = rng.uniform(-amp[j], amp[j])
            k += hold
    return u


@dataclass(frozen=True)
class IdentSegment:
    """One data record sampled at ``Ts``: ``t`` (T,) s, ``u`` (T, 4), ``y`` (T, 4)."""

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray

    @property
    def Ts(self) -> float:
        """Sampling period (median time step, s)."""
        return float(np.median(np.diff(self.t)))


@dataclass(frozen=True)
class IdentData:
    """Training and validation records of an identification experiment."""

    train: IdentSegment
    valid: IdentSegment


def collect_identification_data(
    seed: int = 0,
    train_s: float = 180.0,
    valid_s: float = 90.0,
    params: HexacopterPlantParams | None = None,
    amplitude: Sequence[float] = DEFAULT_AMPLITUDE,
) -> IdentData:
    """Run two independent multi-step experiments on the stand-in plant.

    Parameters
    ----------
    seed : int
        Master seed; experiment and plant seeds of both parts derive from it.
    train_s, valid_s : float
        Durations (s) of the training and validation experiments.
    params : HexacopterPlantParams, optional
    amplitude : sequence of 4 floats
        Multi-step amplitudes (m/s, m/s, m/s, rad), see :func:`multistep_experiment`.

    Returns
    -------
    IdentData
        ``train`` and ``valid`` segments with measured outputs.
    """
    p = HexacopterPlantParams() if params is None else params
    seeds = np.random.SeedSequence(seed).generate_state(4)
    parts = []
    for duration, s_exp, s_plant in ((train_s, seeds[0], seeds[1]), (valid_s, seeds[2], seeds[3])):
        u = multistep_experiment(duration, int(s_exp), amplitude=amplitude, Ts=p.Ts)
        sim = simulate_plant(u, int(s_plant), p)
        parts.append(IdentSegment(t=sim["t"], u=sim["u"], y=sim["y"]))
    return IdentData(train=parts[0], valid=parts[1])


# --------------------------------------------------------------------------
# 3. Identification
# --------------------------------------------------------------------------
def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class IdentifiedModel:
    """Discrete-time model ``x[k+1] = A x[k] + B u[k] + w[k]``, ``y = x``.

    Attributes
    ----------
    A : ndarray (4, 4)
    B : ndarray (4, 4)
    Ts : float
        Sampling period (s).
    residuals : ndarray (T-1, 4)
        One-step residuals ``y[k+1] - (A y[k] + B u[k])`` on the training data.
    """

    A: np.ndarray
    B: np.ndarray
    Ts: float
    residuals: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        for name in ("A", "B", "residuals"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))


def _check_io(u: np.ndarray, y: np.ndarray, where: str) -> tuple[np.ndarray, np.ndarray]:
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.ndim != 2 or y.ndim != 2 or u.shape[0] != y.shape[0]:
        raise ValueError(f"{where}: u and y must be 2-D with equal rows, got {u.shape} and {y.shape}")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
        raise ValueError(f"{where}: u and y must be finite")
    return u, y


def identify_linear_model(
    u: np.ndarray, y: np.ndarray, Ts: float, order: int = 4, regularization: float = 0.0
) -> IdentifiedModel:
    """Least-squares fit of ``y[k+1] = A y[k] + B u[k]`` (states are the outputs).

    Solves ``min ||Y1 - [Y0 U0] Theta||_F^2 + regularization ||Theta||_F^2``.

    Parameters
    ----------
    u : ndarray (T, m)
        Inputs (m/s, rad), ``u[k]`` held over ``[t_k, t_k + Ts)``.
    y : ndarray (T, n)
        Measured outputs at ``t_k``.
    Ts : float
        Sampling period (s), stored in the model.
    order : int
        Model order; must equal ``n`` (the 4-state model of the paper).
    regularization : float
        Ridge weight ``>= 0`` (0: plain least squares).

    Returns
    -------
    IdentifiedModel

    Raises
    ------
    ValueError
        Bad shapes, too few samples, or rank-deficient data without
        regularisation (some channel not excited).
    """
    u, y = _check_io(u, y, "identify_linear_model")
    T, n = y.shape
    m = u.shape[1]
    if order != n:
        raise ValueError(f"identify_linear_model: order must equal the number of outputs ({n}), got {order}")
    if not (Ts > 0) or not (regularization >= 0):
        raise ValueError("identify_linear_model: need Ts > 0 and regularization >= 0")
    if T - 1 < n + m:
        raise ValueError(f"identify_linear_model: need at least {n + m + 1} samples, got {T}")
    phi = np.hstack([y[:-1], u[:-1]])
    target = y[1:]
    if regularization > 0:
        phi_s = np.vstack([phi, math.sqrt(regularization) * np.eye(n + m)])
        target_s = np.vstack([target, np.zeros((n + m, n))])
    else:
        phi_s, target_s = phi, target
    theta, _, rank, _ = np.linalg.lstsq(phi_s, target_s, rcond=None)
    if rank < n + m:
        raise ValueError(f"identify_linear_model: regressor rank {rank} < {n + m}; "
                         "excite every input or set regularization > 0")
    A, B = theta[:n].T, theta[n:].T
    return IdentifiedModel(A=A, B=B, Ts=float(Ts), residuals=target - phi @ theta)


def simulate_model(model: IdentifiedModel, u: np.ndarray, y0: np.ndarray) -> np.ndarray:
    """Free-run (multi-step) simulation ``y[k+1] = A y[k] + B u[k]``, ``y[0] = y0``.

    Parameters
    ----------
    model : IdentifiedModel
    u : ndarray (T, m)
    y0 : ndarray (n,)

    Returns
    -------
    ndarray (T, n)
        Predicted outputs at the same instants as ``u``.
    """
    u = np.asarray(u, dtype=float)
    y0 = np.asarray(y0, dtype=float)
    n, m = model.B.shape
    if u.ndim != 2 or u.shape[1] != m or y0.shape != (n,):
        raise ValueError(f"simulate_model: need u (T, {m}) and y0 ({n},), got {u.shape} and {y0.shape}")
    y = np.zeros((u.shape[0], n))
    if u.shape[0] == 0:
        return y
    y[0] = y0
    for k in range(u.shape[0] - 1):
        y[k + 1] = model.A @ y[k] + model.B @ u[k]
    return y


def nrmse_fit(y_true: np.ndarray, y_pred: np.ndarray) -> np.ndarray:
    """Normalised-RMSE fit in percent (MATLAB ``compare``).

    ``fit_i = 100 (1 - ||y_i - yhat_i|| / ||y_i - mean(y_i)||)``; 100 is a
    perfect fit, it can be negative.  A constant channel gives 100 if
    predicted exactly, ``-inf`` otherwise.

    Parameters
    ----------
    y_true, y_pred : ndarray (T, n) or (T,)

    Returns
    -------
    ndarray (n,)
    """
    yt = np.asarray(y_true, dtype=float)
    yp = np.asarray(y_pred, dtype=float)
    if yt.shape != yp.shape or yt.ndim not in (1, 2) or yt.shape[0] == 0:
        raise ValueError(f"nrmse_fit: shapes must match and be (T,) or (T, n), got {yt.shape} and {yp.shape}")
    if yt.ndim == 1:
        yt, yp = yt[:, None], yp[:, None]
    num = np.linalg.norm(yt - yp, axis=0)
    den = np.linalg.norm(yt - yt.mean(axis=0), axis=0)
    fit = np.where(num == 0, 100.0, -np.inf)
    ok = den > 0
    fit[ok] = 100.0 * (1.0 - num[ok] / den[ok])
    return fit


# --------------------------------------------------------------------------
# Data files
# --------------------------------------------------------------------------
def _read_csv(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    with path.open("r", encoding="utf-8") as fh:
        header = [c.strip() for c in fh.readline().strip().split(",")]
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise HexacopterDataError(f"{path.name}: missing column(s) {missing}; need header {','.join(CSV_COLUMNS)}")
    try:
        body = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=float)
    except ValueError as exc:
        raise HexacopterDataError(f"{path.name}: could not parse numeric rows ({exc})") from None
    if body.shape[0] > 0 and body.shape[1] != len(header):
        raise HexacopterDataError(f"{path.name}: {body.shape[1]} values per row but {len(header)} header columns")
    col = {name: body[:, header.index(name)] if body.size else np.zeros(0) for name in CSV_COLUMNS}
    t = col["t"]
    u = np.column_stack([col[c] for c in INPUT_NAMES])
    y = np.column_stack([col[c] for c in OUTPUT_NAMES])
    return t, u, y


def _read_npz(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in ("t", "u", "y") if k not in data.files]
            if missing:
                raise HexacopterDataError(f"{path.name}: missing array(s) {missing}; need t, u, y")
            t, u, y = (np.asarray(data[k], dtype=float) for k in ("t", "u", "y"))
    except (OSError, ValueError) as exc:
        if isinstance(exc, HexacopterDataError):
            raise
        raise HexacopterDataError(f"{path.name}: not a readable NPZ file ({exc})") from None
    return t, u, y


def _validate_data(t: np.ndarray, u: np.ndarray, y: np.ndarray, name: str) -> None:
    T = t.shape[0] if t.ndim == 1 else -1
    if t.ndim != 1 or u.shape != (T, N_IN) or y.shape != (T, N_OUT):
        raise HexacopterDataError(f"{name}: need t (T,), u (T, 4), y (T, 4); got {t.shape}, {u.shape}, {y.shape}")
    if T < MIN_IDENT_SAMPLES:
        raise HexacopterDataError(f"{name}: too few samples ({T} < {MIN_IDENT_SAMPLES})")
    for label, arr in (("t", t), ("u", u), ("y", y)):
        bad = ~np.isfinite(arr)
        if np.any(bad):
            row = int(np.argwhere(bad)[0][0])
            raise HexacopterDataError(f"{name}: non-finite value (NaN/inf) in {label} at row {row}")
    dt = np.diff(t)
    med = float(np.median(dt))
    spread = float(dt.max() - dt.min())
    if not (med > 0) or np.any(dt <= 0) or spread > SAMPLING_REL_TOL * med:
        raise HexacopterDataError(
            f"{name}: non-uniform sampling, step ranges {dt.min():.6g}..{dt.max():.6g} s "
            f"(spread {spread:.3g} s > {SAMPLING_REL_TOL:g} x median {med:.6g} s); resample first")


def load_identification_data(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Load and validate identification data from CSV or NPZ.

    CSV: header with columns ``t,u_vx,u_vy,u_vz,u_yaw,vx,vy,vz,yaw`` (any
    order, extras ignored).  NPZ: arrays ``t`` (T,), ``u`` (T, 4), ``y`` (T, 4).
    Units: s, m/s (NED, vz down), rad.

    Returns
    -------
    t : ndarray (T,)
    u : ndarray (T, 4)
    y : ndarray (T, 4)

    Raises
    ------
    HexacopterDataError
        Missing file or columns/arrays, wrong shapes, NaN/inf, non-uniform or
        non-increasing time, fewer than ``MIN_IDENT_SAMPLES`` samples.
    """
    p = Path(path)
    if not p.is_file():
        raise HexacopterDataError(f"identification data file not found: {p}")
    suffix = p.suffix.lower()
    if suffix == ".csv":
        t, u, y = _read_csv(p)
    elif suffix == ".npz":
        t, u, y = _read_npz(p)
    else:
        raise HexacopterDataError(f"{p.name}: unsupported file type {suffix!r}; use .csv or .npz")
    _validate_data(t, u, y, p.name)
    return t, u, y


def save_identification_data(
    path: str | os.PathLike[str], t: np.ndarray, u: np.ndarray, y: np.ndarray
) -> None:
    """Write ``t`` (T,), ``u`` (T, 4), ``y`` (T, 4) as CSV or NPZ (by suffix)."""
    p = Path(path)
    t, u, y = (np.asarray(a, dtype=float) for a in (t, u, y))
    if p.suffix.lower() == ".csv":
        np.savetxt(p, np.column_stack([t, u, y]), delimiter=",", header=",".join(CSV_COLUMNS),
                   comments="", fmt="%.17g")
    elif p.suffix.lower() == ".npz":
        np.savez(p, t=t, u=u, y=y)
    else:
        raise HexacopterDataError(f"{p.name}: unsupported file type {p.suffix!r}; use .csv or .npz")


# --------------------------------------------------------------------------
# 4. Disturbance set
# --------------------------------------------------------------------------
def disturbance_bounds(
    residuals: np.ndarray, rule: str = "max", quantile: float = 0.999, inflation: float = 1.2
) -> tuple[np.ndarray, np.ndarray]:
    """Symmetric box bounds of the additive disturbance ``W`` from residuals.

    Rule (per state ``i``): half-width
    ``h_i = inflation * max_k |r[k, i]|`` (``rule="max"``) or
    ``h_i = inflation * quantile_q(|r[:, i]|)`` (``rule="quantile"``); the box
    is ``[-h, h]``, centred at 0 because Tube-MPC needs ``0 in W``.  With
    ``rule="max"`` and ``inflation >= 1`` every residual lies in the box; the
    quantile rule deliberately drops outliers and may not.

    Parameters
    ----------
    residuals : ndarray (N, n)
        One-step residuals (units of the states: m/s, rad).
    rule : {"max", "quantile"}
    quantile : float
        In (0, 1], used by ``rule="quantile"``.
    inflation : float
        Safety factor ``> 0`` (default 1.2: +20 % for unseen data).

    Returns
    -------
    lo, hi : ndarray (n,)
        ``lo = -hi``.
    """
    r = np.asarray(residuals, dtype=float)
    if r.ndim != 2 or r.shape[0] == 0 or not np.all(np.isfinite(r)):
        raise ValueError(f"disturbance_bounds: residuals must be finite with shape (N, n), N > 0, got {r.shape}")
    if not (np.isfinite(inflation) and inflation > 0):
        raise ValueError(f"disturbance_bounds: inflation must be finite and > 0, got {inflation!r}")
    a = np.abs(r)
    if rule == "max":
        half = a.max(axis=0)
    elif rule == "quantile":
        if not (0 < quantile <= 1):
            raise ValueError(f"disturbance_bounds: quantile must be in (0, 1], got {quantile!r}")
        half = np.quantile(a, quantile, axis=0)
    else:
        raise ValueError(f"disturbance_bounds: unknown rule {rule!r}; use 'max' or 'quantile'")
    hi = inflation * half
    return -hi, hi


# --------------------------------------------------------------------------
# 5. Plot
# --------------------------------------------------------------------------
_UNITS = ("m/s", "m/s", "m/s", "rad")


def plot_identification(
    model: IdentifiedModel,
    data: IdentData | IdentSegment,
    ax: Sequence[Axes] | None = None,
    path: str | os.PathLike[str] | None = None,
) -> Figure:
    """Free-run model output vs. measured validation data (paper Fig. 3).

    Parameters
    ----------
    model : IdentifiedModel
    data : IdentData or IdentSegment
        For ``IdentData`` the ``valid`` segment is drawn.
    ax : sequence of 4 matplotlib Axes, optional
        Draw into these; otherwise a new ``matplotlib.figure.Figure`` is made
        (no pyplot, no global backend change).
    path : path, optional
        Save the figure there.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    seg = data.valid if isinstance(data, IdentData) else data
    y_pred = simulate_model(model, seg.u, seg.y[0])
    fit = nrmse_fit(seg.y, y_pred)
    if ax is None:
        fig: Any = Figure(figsize=(8.0, 8.0), layout="constrained")
        axes = list(fig.subplots(N_OUT, 1, sharex=True))
    else:
        axes = list(np.ravel(np.asarray(ax, dtype=object)))
        if len(axes) != N_OUT:
            raise ValueError(f"plot_identification: need {N_OUT} axes, got {len(axes)}")
        fig = axes[0].figure
    for i, a in enumerate(axes):
        a.plot(seg.t, seg.y[:, i], color="0.3", lw=1.0, label="measured")
        a.plot(seg.t, y_pred[:, i], color="C0", lw=1.2, label=f"model (fit {fit[i]:.1f} %)")
        a.step(seg.t, seg.u[:, i], where="post", color="C1", lw=0.8, ls="--", label="command")
        a.set_ylabel(f"{OUTPUT_NAMES[i]} [{_UNITS[i]}]")
        a.legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("t [s]")
    if path is not None:
        fig.savefig(path)
    return fig
