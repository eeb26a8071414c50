"""The wrist F/T sensor as its datasheet states it (issue 31): noise, bias, drift, resolution
and rate on the wrench the world gives, per axis ``[Fx, Fy, Fz, Tx, Ty, Tz]``.

The two real kinds (``sensor.kind``), read as their sources state them:

- ``ur_builtin``, a UR10e's own sensor at the flange. UR's e-Series datasheet (as issue 31
  quotes it): force precision +-5.0 N and accuracy +-5.5 N, torque precision +-0.2 N m and
  accuracy +-0.5 N m. The precision is read as a two-sigma band of white noise (2.5 N, 0.1 N m
  standard deviation); what the accuracy adds to it as the bound of a constant bias (0.5 N,
  0.3 N m), drawn once a trial. Sampled at the e-Series controller's 500 Hz. The datasheet
  states no drift and no resolution: none.
- ``external``, an ATI Axia80-M20 between flange and tool. ATI's manual (document
  9610-05-Ethernet Axia): calibration SI-500-20, Fx and Fy +-500 N, Fz +-900 N, torques
  +-20 N m; with the sensor unloaded, jumps over 0.05 % of full scale are abnormal. That
  0.05 % is read as a two-sigma band (0.125 N across, 0.225 N along z, 0.005 N m) and, for
  want of the datasheet's accuracy, as the bias's bound too. Its counts (a million a newton)
  leave no resolution worth modelling, and it streams faster than any control rate here: a
  sample every step. No drift is stated: none.

Any bias the estimator's tare takes away at contact (``ContactWrenchEstimator.tare``); the
noise and a drift after the tare it does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

SENSOR_STREAM = 31  # the sensor's own random stream beside the faults' (``sim.seed``)


@dataclass(frozen=True)
class SensorSpec:
    """A sensor's figures per axis ``[Fx, Fy, Fz, Tx, Ty, Tz]`` in N and N m."""

    noise_std: np.ndarray  # (6,) white noise on each sample
    bias_bound: np.ndarray  # (6,) a constant bias drawn uniformly within +-this
    drift_per_s: np.ndarray  # (6,) a bias growing at this rate from the trial's start
    resolution: np.ndarray  # (6,) the reading's quantum (0: none)
    rate_hz: float  # samples a second, held between (0: one every control step)
    at_flange: bool  # reads at the flange N (the tool's whole weight on it), not at F

    @cached_property
    def ideal(self) -> bool:
        """Whether the sensor reads the world's wrench exactly, every step (asked every
        step: found once)."""
        no_error = not (
            self.noise_std.any() or self.bias_bound.any() or self.drift_per_s.any()
            or self.resolution.any()
        )  # fmt: skip
        return no_error and self.rate_hz == 0.0


def _axes(force: float, torque: float, force_z: float | None = None) -> np.ndarray:
    return np.array([force, force, force if force_z is None else force_z, torque, torque, torque])


_NONE = _axes(0.0, 0.0)
SENSORS = {  # sensor.kind's, from the sources of the module's docstring
    "ideal": SensorSpec(_NONE, _NONE, _NONE, _NONE, rate_hz=0.0, at_flange=False),
    "ur_builtin": SensorSpec(
        noise_std=_axes(2.5, 0.1),
        bias_bound=_axes(0.5, 0.3),
        drift_per_s=_NONE,
        resolution=_NONE,
        rate_hz=500.0,
        at_flange=True,
    ),
    "external": SensorSpec(
        noise_std=_axes(0.125, 0.005, force_z=0.225),
        bias_bound=_axes(0.25, 0.01, force_z=0.45),
        drift_per_s=_NONE,
        resolution=_NONE,
        rate_hz=0.0,
        at_flange=False,
    ),
}


class FtSensor:
    """One trial's sensor of ``spec``: its bias drawn from ``seed``, its noise drawn each
    sample, its last sample held until the next is due."""

    def __init__(self, spec: SensorSpec, seed: int) -> None:
        self.spec = spec
        self._rng = np.random.default_rng([seed, SENSOR_STREAM])
        self.bias = self._rng.uniform(-1.0, 1.0, 6) * spec.bias_bound
        self._sample_index = -1
        self._held = np.zeros(6)
        self._held_t_s = math.nan
        self._quantised = bool(spec.resolution.any())

    def __call__(self, t_s: float, true_F: np.ndarray) -> tuple[np.ndarray, float]:
        """The reading at ``t_s`` of the true wrench ``true_F`` and the time it was sampled
        (an earlier one while the last sample is held)."""
        spec = self.spec
        if spec.rate_hz > 0.0:
            index = math.floor(t_s * spec.rate_hz + 1e-9)
            if index == self._sample_index:
                return self._held, self._held_t_s
            self._sample_index = index
        reading = true_F + self.bias + spec.drift_per_s * t_s
        reading = reading + self._rng.normal(0.0, 1.0, 6) * spec.noise_std
        quantum = spec.resolution
        if self._quantised:
            step = np.where(quantum > 0, quantum, 1.0)
            reading = np.where(quantum > 0, np.round(reading / step) * step, reading)
        self._held, self._held_t_s = reading, t_s
        return reading, t_s
