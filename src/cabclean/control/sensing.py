"""From the raw F/T reading to the filtered wrench the pad applies at S (Eq. 8-11)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.signal import butter

from cabclean.control.frames import applied_wrench_from_reading, gravity_map_F, shift_transform
from cabclean.control.tool import ToolModel
from cabclean.jit import MAT, VEC, args, kernel
from cabclean.linalg import mat_mat, mat_vec

TARE_AVERAGE_S = 0.1  # zeroing takes the estimate's running mean over about this long


class LowPass:
    """Second-order Butterworth low-pass on a vector signal, one sample per call.

    Transposed direct form II, its two states and the input stacked so that one step is one
    (3, 3) by (3, size) product: ``[y; s1'; s2'] = step @ [x; s1; s2]``.
    """

    def __init__(self, cutoff_hz: float, dt_s: float, size: int) -> None:
        (b0, b1, b2), (_, a1, a2) = butter(2, cutoff_hz, fs=1.0 / dt_s)
        self._b1_a1, self._b2_a2 = float(b1 - a1), float(b2 - a2)
        self.step_matrix = np.array(
            [[b0, 1.0, 0.0], [b1 - a1 * b0, -a1, 1.0], [b2 - a2 * b0, -a2, 0.0]]
        )  # y = b0 x + s1;  s1' = b1 x - a1 y + s2;  s2' = b2 x - a2 y
        self.state = np.zeros((3, size))  # [x; s1; s2]
        self._primed = False

    @property
    def primed(self) -> bool:
        """Whether the filter has had its first sample (and starts from rest on it)."""
        return self._primed

    def prime(self, x: np.ndarray) -> None:
        """Start at rest on the sample ``x``: no step from zero."""
        stack = self.state
        stack[2] = self._b2_a2 * x
        stack[1] = self._b1_a1 * x + stack[2]
        self._primed = True

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if not self._primed:
            self.prime(x)
        return _filter_step(self.step_matrix, self.state, x)


@kernel(args(MAT, MAT, VEC), inline=True)
def _filter_step(step: np.ndarray, stack: np.ndarray, x: np.ndarray) -> np.ndarray:
    """One sample through the filter: ``[y; s1'; s2'] = step @ [x; s1; s2]``, states in place."""
    stack[0] = x
    out = mat_mat(step, stack)
    stack[1:] = out[1:]
    return out[0]


class _FramesAtLoad(NamedTuple):
    """The estimator's fixed maps for one pad load (the sponge's squash moves S and the mass)."""

    force_n: float
    gravity_map_F: np.ndarray  # (6, 3) R_0F[2] -> the tool's weight wrench about F
    shift_SF: np.ndarray  # (6, 6) Eq. 10: a wrench about F to the same wrench about S


class ContactWrenchEstimator:
    """Filtered wrench applied by the pad on the surface, about S, in tool axes.

    The reading loses the tool's weight (a gravity compensation a real sensor's driver does too),
    changes sign (action on the surface, not on the sensor) and moves from F to S (Eq. 10).
    """

    def __init__(self, tool: ToolModel, cutoff_hz: float, dt_s: float) -> None:
        self.tool = tool
        self.dt_s = dt_s
        self._filter = LowPass(cutoff_hz, dt_s, 6)
        self._last = np.zeros(6)
        self.unfiltered_S = np.zeros(6)  # the last estimate before the low-pass, for safety
        self._offset_S = np.zeros(6)
        self._mean_S = np.zeros(6)  # a slow running mean of the estimate, for zeroing
        self._mean_rate = dt_s / TARE_AVERAGE_S
        self._stale_steps = 0
        self._frames = self._frames_at(0.0)

    def _frames_at(self, force_n: float) -> _FramesAtLoad:
        tool = self.tool
        return _FramesAtLoad(
            force_n,
            gravity_map_F(tool.mass_kg, tool.com_F(force_n)),
            shift_transform(-tool.p_FS(force_n)),
        )

    def tare(self) -> None:
        """Take the present estimate (its running mean) as zero, as a real F/T sensor is zeroed.

        Done with the tool at rest facing the surface, it removes the sensor's bias and the
        static load of anything the tool model lacks (a payload) in that orientation.
        """
        self._offset_S = self._offset_S + self._mean_S
        self._last = self._last - self._mean_S
        self._mean_S = np.zeros(6)

    @property
    def stale_s(self) -> float:
        """How long the sensor has given no finite reading (the last estimate is held)."""
        return self._stale_steps * self.dt_s

    def __call__(self, reading_F: np.ndarray, R_0N: np.ndarray, force_n: float) -> np.ndarray:
        if not math.isfinite(float(reading_F.sum())):  # a NaN or inf anywhere spoils the sum
            self._stale_steps += 1
            return self._last
        self._stale_steps = 0
        if force_n != self._frames.force_n:  # the set point ramps; it then holds for long
            self._frames = self._frames_at(force_n)
        frames = self._frames
        vertical_F = R_0N[2]  # the world's z in tool axes
        if not self._filter.primed:
            self._filter.prime(
                _applied_at_S(reading_F, vertical_F, frames.gravity_map_F, frames.shift_SF)
            )
        self._last = _estimate(
            reading_F, vertical_F, frames.gravity_map_F, frames.shift_SF,
            self._filter.step_matrix, self._filter.state, self._offset_S, self._mean_S,
            self._mean_rate, self.unfiltered_S,
        )  # fmt: skip
        return self._last


@kernel(args(VEC, VEC, MAT, MAT, MAT, MAT, VEC, VEC, "float64", VEC), inline=True)
def _estimate(
    reading_F: np.ndarray, vertical_F: np.ndarray, gravity_map_F: np.ndarray,
    shift_SF: np.ndarray, filter_step: np.ndarray, filter_stack: np.ndarray,
    offset_S: np.ndarray, mean_S: np.ndarray, mean_rate: float, unfiltered_S: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """One estimate (Eq. 8-11): the filtered wrench about S less the tare ``offset_S``;
    ``unfiltered_S`` gets it before the filter, and ``mean_S`` (the running mean that a tare
    takes as zero) moves towards it, both in place, as the filter's state does."""
    applied_S = _applied_at_S(reading_F, vertical_F, gravity_map_F, shift_SF)
    unfiltered_S[:] = applied_S - offset_S
    filtered_S = _filter_step(filter_step, filter_stack, applied_S) - offset_S
    mean_S += mean_rate * (filtered_S - mean_S)
    return filtered_S


@kernel(args(VEC, VEC, MAT, MAT), inline=True)
def _applied_at_S(
    reading_F: np.ndarray, vertical_F: np.ndarray, gravity_map_F: np.ndarray,
    shift_SF: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """The wrench the tool applies on the surface, about S (Eq. 10), from the reading in F and
    the tool's weight there (``gravity_map_F`` of the world's vertical in F)."""
    return mat_vec(
        shift_SF, applied_wrench_from_reading(reading_F, mat_vec(gravity_map_F, vertical_F))
    )
