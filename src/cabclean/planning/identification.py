"""The start-up poses that identify the tool's load and the sensor's bias (issue 31, item 5).

Before the first approach (``control.identify_payload``) the tool rolls about its own axis at
the start pose, S held where it is, to each of ``ROLLS_DEG`` and rests there; the mean reading
and the world's vertical in F over the end of each rest go to ``control.identification``'s
least squares. Rolling about the tool axis turns gravity within the pad's plane when the axis
is level, which separates mass, centre of mass and all six biases, and keeps the pad's face in
its plane: nothing swings towards the surface. Then the tool rolls back.
"""

from __future__ import annotations

import math

import numpy as np

from cabclean.control.hybrid import MotionTarget
from cabclean.control.identification import PayloadEstimate, fit_payload
from cabclean.planning.free_motion import MINIMUM_JERK_PEAK, minimum_jerk

ROLLS_DEG = (0.0, 90.0, -90.0)  # the poses' roll about the tool axis from the start pose
ROLL_RATE_RAD_S = 1.2  # a roll's peak rate
SETTLE_S = 0.6  # the rest at a pose before its readings count
AVERAGE_S = 0.4  # then the readings averaged


def _roll_z(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class PayloadIdentification:
    """The rolls and rests from the pose S is at, ``t0_s`` on; ``step`` a control step each."""

    def __init__(self, p_0S: np.ndarray, R_0S: np.ndarray, t0_s: float) -> None:
        self.p_0 = p_0S.copy()
        self.R_start_0 = R_0S.copy()
        # Each stage: start time, end time, roll from, roll to, and whether it averages.
        self._stages: list[tuple[float, float, float, float, bool]] = []
        t_s, angle = t0_s, 0.0
        for roll_deg in ROLLS_DEG:
            t_s, angle = self._roll(t_s, angle, math.radians(roll_deg))
            self._stages.append((t_s, t_s + SETTLE_S, angle, angle, False))
            self._stages.append((t_s + SETTLE_S, t_s + SETTLE_S + AVERAGE_S, angle, angle, True))
            t_s += SETTLE_S + AVERAGE_S
        t_s, _ = self._roll(t_s, angle, 0.0)
        self.end_s = t_s
        self._stage = 0
        self._sums = np.zeros(9)  # reading (6) and vertical (3) summed over a stage
        self._count = 0
        self._verticals: list[np.ndarray] = []
        self._readings: list[np.ndarray] = []
        self.done = False
        self.estimate: PayloadEstimate | None = None  # None once done: a pose went unread

    def _roll(self, t_s: float, from_rad: float, to_rad: float) -> tuple[float, float]:
        """A minimum-jerk roll from ``t_s`` at the peak rate: when it ends, and where."""
        move_s = MINIMUM_JERK_PEAK * abs(to_rad - from_rad) / ROLL_RATE_RAD_S
        if move_s > 0:
            self._stages.append((t_s, t_s + move_s, from_rad, to_rad, False))
        return t_s + move_s, to_rad

    def step(self, t_s: float, reading_F: np.ndarray, R_0N: np.ndarray) -> MotionTarget | None:
        """The target of this step, the reading and orientation now taken in; None once done
        (``estimate`` then holds the fit)."""
        while self._stage < len(self._stages) and t_s >= self._stages[self._stage][1]:
            self._close_stage()
        if self._stage == len(self._stages):
            if not self.done:
                self.done = True
                try:
                    self.estimate = fit_payload(
                        np.array(self._verticals).reshape(-1, 3),
                        np.array(self._readings).reshape(-1, 6),
                    )
                except ValueError:  # a pose without a number from the sensor
                    self.estimate = None
            return None
        start_s, end_s, from_rad, to_rad, averages = self._stages[self._stage]
        if averages and math.isfinite(float(reading_F.sum())):
            self._sums += np.concatenate([reading_F, R_0N[2]])
            self._count += 1
        x = (t_s - start_s) / (end_s - start_s)
        s, _, _ = minimum_jerk(x)
        R_0 = self.R_start_0 @ _roll_z(from_rad + s * (to_rad - from_rad))
        zero = np.zeros(3)
        return MotionTarget(self.p_0.copy(), zero, zero, R_0)

    def _close_stage(self) -> None:
        if self._stages[self._stage][4] and self._count > 0:
            mean = self._sums / self._count
            self._readings.append(mean[:6])
            self._verticals.append(mean[6:] / np.linalg.norm(mean[6:]))
        self._sums[:] = 0.0
        self._count = 0
        self._stage += 1
