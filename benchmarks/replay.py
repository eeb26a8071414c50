"""Raw physics cost on the very states a controlled run went through (shared by benchmarks)."""

from __future__ import annotations

import copy
import time
from collections.abc import Callable

import mujoco
import numpy as np

STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # positions, velocities, controls, time, ...


def record_and_time(
    model: mujoco.MjModel, data: mujoco.MjData, step: Callable[[], None], steps: int
) -> tuple[float, np.ndarray]:
    """Run ``step`` ``steps`` times; microseconds per step, and the state before each step."""
    states = np.empty((steps, mujoco.mj_stateSize(model, STATE)))
    elapsed = 0.0
    for k in range(steps):
        mujoco.mj_getState(model, data, states[k], STATE)
        start = time.perf_counter()
        step()
        elapsed += time.perf_counter() - start
    return elapsed / steps * 1e6, states


def raw_physics_us(model: mujoco.MjModel, states: np.ndarray) -> float:
    """Microseconds per ``mj_step`` from each recorded state, with its recorded controls."""
    return _stepped_us(model, states)


def free_space_physics_us(model: mujoco.MjModel, states: np.ndarray) -> float:
    """Microseconds per ``mj_step`` from the same states in free space: a copy of the model with
    its contacts disabled and no gravity, the floor under any cell's physics (issue 34)."""
    free = copy.deepcopy(model)
    free.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    free.opt.gravity[:] = 0.0
    return _stepped_us(free, states)


def _stepped_us(model: mujoco.MjModel, states: np.ndarray) -> float:
    data = mujoco.MjData(model)
    elapsed = 0.0
    for state in states:
        mujoco.mj_setState(model, data, state, STATE)
        start = time.perf_counter()
        mujoco.mj_step(model, data)
        elapsed += time.perf_counter() - start
    return elapsed / len(states) * 1e6
