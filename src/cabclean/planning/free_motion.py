"""Free motion of S off the surface: straight lines from rest to rest (issue 33).

Free moves (to a patch's approach start), a transfer's moves between stations and the lift-off
retracts run on straight lines of S, the orientation turning about one fixed axis in step with
the travel. ``task.free_motion`` chooses each line's profile along it:

- ``minimum_jerk``: the minimum-jerk polynomial at a peak speed of ``task.move_speed_m_s``
  (1.875 times the mean speed), at least ``MIN_MOVE_S`` long; a retract always takes
  ``RETRACT_DURATION_S``.
- ``ruckig``: the jerk-limited time-optimal profile (Ruckig, a third-order online trajectory
  generator) from rest to rest within ``task.move_speed_m_s``, ``task.move_accel_m_s2`` and
  ``task.move_jerk_m_s3``. A turn of the tool counts as the travel of a point
  ``TURN_LEVER_M`` from S, so neither the travel nor the turn exceeds the bounds.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from cabclean.config import TaskConfig

MIN_MOVE_S = 0.5  # the shortest minimum-jerk free move
MINIMUM_JERK_PEAK = 1.875  # peak over mean speed of a minimum-jerk line
RETRACT_DURATION_S = 0.6  # a minimum-jerk lift-off's duration
BOUNDARY_SHRINK = 1e-6  # a profile on a boundary of Ruckig's shapes is planned this much slower
TURN_LEVER_M = 0.25  # a time-optimal line's turn moves a point this far from S as fast as S


def smoothstep(x: float) -> float:
    """The 0 -> 1 smoothstep ``3 x^2 - 2 x^3`` at phase ``x`` (held at its ends): a ramp whose
    rate starts and ends at zero."""
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


def minimum_jerk(x: float) -> tuple[float, float, float]:
    """Position, rate and acceleration of the 0 -> 1 minimum-jerk profile at phase ``x``."""
    x = min(max(x, 0.0), 1.0)
    return (
        10 * x**3 - 15 * x**4 + 6 * x**5,
        30 * x**2 - 60 * x**3 + 30 * x**4,
        60 * x - 180 * x**2 + 120 * x**3,
    )


def move_duration_s(distance_m: float, move_speed_m_s: float) -> float:
    """Duration of a free minimum-jerk move whose peak speed is ``move_speed_m_s``."""
    return max(MINIMUM_JERK_PEAK * distance_m / move_speed_m_s, MIN_MOVE_S)


class MinimumJerkLine(NamedTuple):
    """A straight minimum-jerk move of S from ``start`` to ``end`` beginning at ``t0_s``."""

    start_0: np.ndarray
    end_0: np.ndarray
    t0_s: float
    duration_s: float

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        x = (t_s - self.t0_s) / self.duration_s
        s, s_dot, s_ddot = minimum_jerk(x)
        delta = self.end_0 - self.start_0
        return (
            self.start_0 + s * delta,
            s_dot / self.duration_s * delta,
            s_ddot / self.duration_s**2 * delta,
            x >= 1.0,
        )

    def fraction(self, t_s: float) -> float:
        """The share of the line travelled at ``t_s``, 0 to 1."""
        s, _, _ = minimum_jerk((t_s - self.t0_s) / self.duration_s)
        return s


class TimeOptimalLine:
    """A straight move of S from ``start_0`` to ``end_0`` beginning at ``t0_s``, from rest to
    rest in the least time within bounds on its speed, acceleration and jerk (Ruckig).

    The profile is planned once, over ``L``, the longer of the travel and ``turn_rad`` x
    ``TURN_LEVER_M``; the share of the line travelled is its position over ``L``.
    """

    def __init__(
        self, start_0: np.ndarray, end_0: np.ndarray, t0_s: float, bounds: tuple[float, ...],
        turn_rad: float = 0.0,
    ) -> None:  # fmt: skip
        """``bounds``: speed (m/s), acceleration (m/s^2) and jerk (m/s^3) of the travel."""
        self.start_0, self.end_0, self.t0_s = start_0.copy(), end_0.copy(), t0_s
        self.delta_0 = self.end_0 - self.start_0
        self.length_m = max(float(np.linalg.norm(self.delta_0)), abs(turn_rad) * TURN_LEVER_M)
        self.profile = travel_profile(self.length_m, bounds)
        self.duration_s = 0.0 if self.profile is None else float(self.profile.duration)

    def share(self, t_s: float) -> tuple[float, float, float]:
        """The share travelled at ``t_s``, its rate and its acceleration."""
        if self.profile is None or t_s - self.t0_s >= self.duration_s:
            return 1.0, 0.0, 0.0
        s_m, s_dot_m_s, s_ddot_m_s2 = self.profile.at_time(max(t_s - self.t0_s, 0.0))
        return s_m[0] / self.length_m, s_dot_m_s[0] / self.length_m, s_ddot_m_s2[0] / self.length_m

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        s, s_dot, s_ddot = self.share(t_s)
        done = t_s - self.t0_s >= self.duration_s
        return self.start_0 + s * self.delta_0, s_dot * self.delta_0, s_ddot * self.delta_0, done

    def fraction(self, t_s: float) -> float:
        """The share of the line travelled at ``t_s``, 0 to 1."""
        return self.share(t_s)[0]


def travel_profile(length_m: float, bounds: tuple[float, ...]) -> Trajectory | None:
    """Ruckig's time-optimal profile of a travel of ``length_m`` within ``bounds`` (speed,
    acceleration, jerk), from rest to rest; None for none.

    Ruckig 0.19 fails on the boundaries between its profile shapes (a 0.08 m lift-off at
    0.8 m/s, 4 m/s^2 and 40 m/s^3 reaches its top speed exactly as its acceleration peaks):
    there the bounds are taken ``BOUNDARY_SHRINK`` lower, which is off the boundary.
    """
    if length_m <= 0.0:
        return None
    try:
        return _ruckig_travel(length_m, bounds)
    except RuckigError:
        return _ruckig_travel(length_m, tuple(bound * (1.0 - BOUNDARY_SHRINK) for bound in bounds))


def _ruckig_travel(length_m: float, bounds: tuple[float, ...]) -> Trajectory:
    speed_m_s, accel_m_s2, jerk_m_s3 = bounds
    given = InputParameter(1)
    given.current_position, given.target_position = [0.0], [length_m]
    given.current_velocity = given.current_acceleration = [0.0]
    given.target_velocity = given.target_acceleration = [0.0]
    given.max_velocity, given.max_acceleration = [speed_m_s], [accel_m_s2]
    given.max_jerk = [jerk_m_s3]
    profile = Trajectory(1)
    result = Ruckig(1).calculate(given, profile)
    if result not in (Result.Working, Result.Finished):
        raise RuckigError(f"no time-optimal line over {length_m} m within {bounds}: {result}")
    return profile


FreeLine = MinimumJerkLine | TimeOptimalLine


def move_bounds(task: TaskConfig) -> tuple[float, float, float]:
    """The time-optimal lines' bounds: speed, acceleration and jerk of S."""
    return task.move_speed_m_s, task.move_accel_m_s2, task.move_jerk_m_s3


def free_line(
    start_0: np.ndarray, end_0: np.ndarray, t0_s: float, task: TaskConfig, turn_rad: float = 0.0
) -> FreeLine:
    """A free move's line of ``task.free_motion``'s profile; ``turn_rad``: the tool's turn
    along it."""
    if task.free_motion == "ruckig":
        return TimeOptimalLine(start_0, end_0, t0_s, move_bounds(task), turn_rad)
    duration_s = move_duration_s(float(np.linalg.norm(end_0 - start_0)), task.move_speed_m_s)
    return MinimumJerkLine(start_0.copy(), end_0, t0_s, duration_s)


def retract_line(start_0: np.ndarray, end_0: np.ndarray, t0_s: float, task: TaskConfig) -> FreeLine:
    """A lift-off's line of ``task.free_motion``'s profile (no turn)."""
    if task.free_motion == "ruckig":
        return TimeOptimalLine(start_0, end_0, t0_s, move_bounds(task))
    return MinimumJerkLine(start_0, end_0, t0_s, RETRACT_DURATION_S)


def free_move_s(distance_m: float, task: TaskConfig) -> float:
    """The duration of a free move over ``distance_m`` with no turn, as planned."""
    if task.free_motion == "ruckig":
        profile = travel_profile(distance_m, move_bounds(task))
        return 0.0 if profile is None else float(profile.duration)
    return move_duration_s(distance_m, task.move_speed_m_s)


def retract_s(task: TaskConfig) -> float:
    """The duration of a lift-off over ``task.retract_m``."""
    return free_move_s(task.retract_m, task) if task.free_motion == "ruckig" else RETRACT_DURATION_S


def rotation_angle_rad(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """The angle of the turn from ``R_a`` to ``R_b`` about one fixed axis."""
    cosine = 0.5 * (float(np.trace(R_b @ R_a.T)) - 1.0)
    return math.acos(min(max(cosine, -1.0), 1.0))
