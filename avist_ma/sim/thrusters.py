"""Compiled per-thruster arithmetic of a control step, and the check every command passes."""

from __future__ import annotations

import numba
import numpy as np


def check_array(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float64 array of ``shape``; a clear error naming ``name`` for a wrong dtype, shape or a
    NaN/inf."""
    arr = np.asarray(value)
    if arr.dtype != np.float64 and (
        arr.dtype == bool or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer))
    ):
        raise ValueError(f"{name}: expected a real float or integer array, got dtype {arr.dtype}")
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    if not np.isfinite(arr.sum()) and not np.isfinite(arr).all():  # a finite sum (the usual case) rules out NaN and inf
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name}: non-finite value {arr[tuple(bad)]} at index {tuple(int(b) for b in bad)}")
    return arr


@numba.njit(cache=True)
def count_thrust(u, max_thrust, directions, mass, dt, fuel_delta_v, net_delta_v, on_time):
    """Add one control step of thrust to the fuel and net delta-v [N, K] (m/s) and to each
    thruster's on-time [N, K, 8] (s): thrust u x max_thrust along each thruster's direction."""
    for i in range(u.shape[0]):
        for k in range(u.shape[1]):
            total, f0, f1, f2 = 0.0, 0.0, 0.0, 0.0
            for t in range(u.shape[2]):
                thrust = u[i, k, t] * max_thrust[i, k]  # N
                total += thrust
                f0 += directions[i, k, t, 0] * thrust
                f1 += directions[i, k, t, 1] * thrust
                f2 += directions[i, k, t, 2] * thrust
                if u[i, k, t] > 0.0:
                    on_time[i, k, t] += dt
            fuel_delta_v[i, k] += total * dt / mass[i, k]
            net_delta_v[i, k] += np.sqrt(f0 * f0 + f1 * f1 + f2 * f2) * dt / mass[i, k]


@numba.njit(cache=True)
def _thrust_fraction(a: float, clip: bool) -> float:
    """The thrust fraction in [0, 1] of one command in [-1, 1]: max(a, 0) (``clip``) or (a + 1) / 2, clipped."""
    return min(max(a, 0.0), 1.0) if clip else (min(max(a, -1.0), 1.0) + 1.0) * 0.5


@numba.njit(cache=True)
def thrust_fractions(command, clip, out):
    for i in range(command.shape[0]):
        out[i] = _thrust_fraction(command[i], clip)


@numba.njit(cache=True)
def thrust_controls(command, clip, step, fault_onset, fault_efficiency, u, ctrl):
    """Thrust fractions u [N, K, 8] of commands in [-1, 1] (``clip``: max(a, 0); else (a + 1) / 2),
    derated by each thruster's fault from its onset step, and the same u as the first K x 8
    controls of every substep of ``ctrl`` [N, decimation, ncontrol]."""
    n, k, t = command.shape
    for i in range(n):
        for j in range(k):
            for c in range(t):
                v = _thrust_fraction(command[i, j, c], clip)
                if step[i] >= fault_onset[i, j, c]:
                    v = v * fault_efficiency[i, j, c]
                u[i, j, c] = v
                for s in range(ctrl.shape[1]):
                    ctrl[i, s, j * t + c] = v


@numba.njit(cache=True)
def take_final_states(state, trajectory, control_dt, tolerance, diverged):
    """Each env's state after the rollout's last substep, and whether its clock missed the step (a reset by MuJoCo)."""
    last = trajectory.shape[1] - 1
    for i in range(state.shape[0]):
        expected = state[i, 0] + control_dt
        for c in range(state.shape[1]):
            state[i, c] = trajectory[i, last, c]
        diverged[i] = abs(state[i, 0] - expected) > tolerance
