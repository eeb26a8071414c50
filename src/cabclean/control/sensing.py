"""From the raw F/T reading to the filtered wrench the pad applies at S (Eq. 8-11)."""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from cabclean.control.frames import (
    applied_wrench_from_reading,
    cross,
    gravity_map_F,
    shift_transform,
)
from cabclean.control.identification import PayloadEstimate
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
        from scipy.signal import butter  # here, not above: 0.6 s to import, for a trial alone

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


class FramesAtLoad(NamedTuple):
    """The estimator's fixed maps for one pad load (the sponge's squash moves S and the mass)."""

    force_n: float
    gravity_map_F: np.ndarray  # (6, 3) R_0F[2] -> the tool's weight wrench about F
    shift_SF: np.ndarray  # (6, 6) Eq. 10: a wrench about F to the same wrench about S


class EstimatorState(NamedTuple):
    """The estimator's maps and states at one load, for a compiled step that runs
    ``estimate_wrench`` and ``inertia_removed`` on them (``sim.fast_sweep``): the arrays are the
    estimator's own, which the step advances in place."""

    gravity_map_F: np.ndarray  # (6, 3) of the load (``FramesAtLoad``)
    shift_SF: np.ndarray  # (6, 6)
    filter_step: np.ndarray  # (3, 3) the low-pass's ``step_matrix``
    filter_state: np.ndarray  # (3, 6) its states
    offset_S: np.ndarray  # (6,) the tare's
    mean_S: np.ndarray  # (6,) the running mean a tare takes as zero
    mean_rate: float
    unfiltered_S: np.ndarray  # (6,)
    last_S: np.ndarray  # (6,) the last filtered estimate, which a stale reading holds
    p_N_com: np.ndarray  # (3,) the tool's centre of mass on the flange
    com_velocity_0: np.ndarray  # (3,) its velocity one step before
    force_S: np.ndarray  # (3,) the force for the limits (``contact_force_S``)
    bias_F: np.ndarray  # (6,) the reading's bias, as identified (zero if not)
    mass_kg: float
    dt_s: float


class ContactWrenchEstimator:
    """Filtered wrench applied by the pad on the surface, about S, in tool axes.

    The reading loses the tool's weight (a gravity compensation a real sensor's driver does too),
    changes sign (action on the surface, not on the sensor) and moves from F to S (Eq. 10).
    For the force limits, ``contact_force_S`` also takes out the force that accelerates the
    tool's mass across its axis: the sensor carries the tool, and where the pad is stopped
    short (a snag) the tool's deceleration hides part of the contact force from it.
    """

    def __init__(self, tool: ToolModel, cutoff_hz: float, dt_s: float) -> None:
        self.tool = tool
        self.dt_s = dt_s
        self._cutoff_hz = cutoff_hz
        self._filter = LowPass(cutoff_hz, dt_s, 6)
        self.bias_F = np.zeros(6)  # the reading's bias, taken off it (``identified``)
        self._last = np.zeros(6)
        self.unfiltered_S = np.zeros(6)  # the last estimate before the low-pass, for safety
        self._offset_S = np.zeros(6)
        self._mean_S = np.zeros(6)  # a slow running mean of the estimate, for zeroing
        self._mean_rate = dt_s / TARE_AVERAGE_S
        self._stale_steps = 0
        self._reading_t_s = math.nan  # when the last reading was sampled
        self._frames = self._frames_at(0.0)
        self._p_N_com = tool.p_NF + tool.com_unloaded_F  # the tool's centre of mass, flange
        self._com_velocity_0 = np.full(3, np.nan)  # its velocity one step before (NaN: none)
        self.force_S = np.zeros(3)  # the pad's force on the surface, for the force limits

    def _frames_at(self, force_n: float) -> FramesAtLoad:
        tool = self.tool
        return FramesAtLoad(
            force_n,
            gravity_map_F(tool.mass_kg, tool.com_F(force_n)),
            shift_transform(-tool.p_FS(force_n)),
        )

    def identified(self, found: PayloadEstimate) -> None:
        """Take the tool's mass and centre of mass and the sensor's bias as found at start-up
        (``control.identification``), in place of the tool model's; the low-pass starts afresh
        on the next reading."""
        self.tool = dataclasses.replace(
            self.tool, mass_kg=found.mass_kg, com_unloaded_F=found.com_F
        )
        self.bias_F[:] = found.bias_F
        self._frames = self._frames_at(self._frames.force_n)
        self._p_N_com = self.tool.p_NF + self.tool.com_unloaded_F
        self._filter = LowPass(self._cutoff_hz, self.dt_s, 6)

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
        """How long the sensor has given no finite reading or no new sample (the last
        estimate is held)."""
        return self._stale_steps * self.dt_s

    def contact_force_S(
        self, J_0N: np.ndarray, qdot_rad_s: np.ndarray, R_0N: np.ndarray
    ) -> np.ndarray:
        """The force the pad applies on the surface in the last reading, unfiltered, tool axes.

        Call it once a step, after the estimate: ``unfiltered_S``'s force less the tool's
        inertial force ``m a`` across its axis (``inertia_removed``), ``J_0N`` (6, n) and
        ``qdot_rad_s`` the flange's Jacobian and the joint rates now. While the sensor gives no
        number it holds.
        """
        inertia_removed(
            self.unfiltered_S, J_0N, qdot_rad_s, R_0N, self._p_N_com, self.tool.mass_kg,
            self.dt_s, self._com_velocity_0, self._stale_steps == 0, self.force_S,
        )  # fmt: skip
        return self.force_S

    @property
    def frames(self) -> FramesAtLoad:
        """The maps of the load the last estimate was made at."""
        return self._frames

    def frames_at(self, force_n: float) -> FramesAtLoad:
        """The maps of the load ``force_n``: those held if it is theirs (as an estimate finds
        them, ``__call__``)."""
        return self._frames if force_n == self._frames.force_n else self._frames_at(force_n)

    def loaded(self, frames: FramesAtLoad) -> None:
        """Estimates were made elsewhere (a compiled step), the last at ``frames``' load."""
        self._frames = frames

    def primed_state(self) -> EstimatorState | None:
        """``sweep_state`` once the filter is primed, at any load; else None (a compiled step
        that changes the load takes its maps from ``frames_at``)."""
        return self.sweep_state() if self._filter.primed else None

    def steady_step(self, force_n: float) -> EstimatorState | None:
        """The state the next estimate runs on if it is a steady one at the load ``force_n``
        (the filter primed, the maps of that load kept), else None."""
        if not (self._filter.primed and self._frames.force_n == force_n):
            return None
        return self.sweep_state()

    def sweep_state(self) -> EstimatorState:
        """The state of ``steady_step`` whatever the next estimate, for compiling the kernel
        that runs on it ahead of a run."""
        frames, low_pass = self._frames, self._filter
        return EstimatorState(
            frames.gravity_map_F, frames.shift_SF, low_pass.step_matrix, low_pass.state,
            self._offset_S, self._mean_S, self._mean_rate, self.unfiltered_S, self._last,
            self._p_N_com, self._com_velocity_0, self.force_S, self.bias_F, self.tool.mass_kg,
            self.dt_s,
        )  # fmt: skip

    def steady_steps_taken(self) -> None:
        """Steady estimates were made on ``steady_step``'s arrays, each from a finite reading."""
        self._stale_steps = 0

    def __call__(
        self, reading_F: np.ndarray, R_0N: np.ndarray, force_n: float,
        reading_t_s: float = math.nan,
    ) -> np.ndarray:  # fmt: skip
        """The estimate from ``reading_F``, sampled at ``reading_t_s``: a reading that is not
        a number, or a sample seen before (its time not renewed: a late packet, a stalled
        link, a sensor slower than the control rate), holds the last estimate and counts as
        stale."""
        renewed = reading_t_s != self._reading_t_s  # NaN (not told) is never equal
        self._reading_t_s = reading_t_s
        if not (renewed and math.isfinite(float(reading_F.sum()))):  # NaN or inf spoils a sum
            self._stale_steps += 1
            return self._last
        self._stale_steps = 0
        reading_F = reading_F - self.bias_F
        if force_n != self._frames.force_n:  # the set point ramps; it then holds for long
            self._frames = self._frames_at(force_n)
        frames = self._frames
        vertical_F = R_0N[2]  # the world's z in tool axes
        if not self._filter.primed:
            self._filter.prime(
                _applied_at_S(reading_F, vertical_F, frames.gravity_map_F, frames.shift_SF)
            )
        self._last = estimate_wrench(
            reading_F, vertical_F, frames.gravity_map_F, frames.shift_SF,
            self._filter.step_matrix, self._filter.state, self._offset_S, self._mean_S,
            self._mean_rate, self.unfiltered_S,
        )  # fmt: skip
        return self._last


@kernel(args(VEC, VEC, MAT, MAT, MAT, MAT, VEC, VEC, "float64", VEC))
def estimate_wrench(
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


@kernel(args(VEC, MAT, VEC, MAT, VEC, "float64", "float64", VEC, "boolean", VEC))
def inertia_removed(
    unfiltered_S: np.ndarray, J_0N: np.ndarray, qdot_rad_s: np.ndarray, R_0N: np.ndarray,
    p_N_com: np.ndarray, mass_kg: float, dt_s: float, com_velocity_0: np.ndarray, fresh: bool,
    force_S: np.ndarray,
) -> None:  # fmt: skip
    """``force_S`` (in place): the force of ``unfiltered_S`` less ``m a`` across the tool axis
    (tool x and y), ``a`` the change of the tool's centre of mass's velocity (at ``p_N_com`` on
    the flange) over the last step; ``com_velocity_0`` (the one before, NaN if none) becomes
    the one now. Not ``fresh`` (no number from the sensor): ``force_S`` holds.

    The reading a step gives is the sensor's at the end of the step before, and the joint
    rates now are those that step's acceleration reached: the two belong together. The sensor
    holds the tool, so what it feels is the contact force plus ``m a``. The sponge's cells
    slide along z only: across the tool axis the tool moves as one body, and on a snag the
    whole of ``m a`` is hidden from the sensor (on the 3 cm gap, 6.5 N of the 18.6 N rise).
    Along z the cells' springs stand between the plate and the surface, and the plate's
    acceleration is not the contact's: that component is left as read.
    """
    w_0 = mat_vec(J_0N[3:], qdot_rad_s)
    velocity_0 = mat_vec(J_0N[:3], qdot_rad_s) + cross(w_0, mat_vec(R_0N, p_N_com))
    known = not math.isnan(com_velocity_0[0])
    if fresh:
        force_S[:] = unfiltered_S[:3]
        if known:
            accel_S = mat_vec(R_0N.T, (velocity_0 - com_velocity_0) / dt_s)
            force_S[0] -= mass_kg * accel_S[0]
            force_S[1] -= mass_kg * accel_S[1]
    com_velocity_0[:] = velocity_0
