"""The free moves' lines: the time-optimal profile within its bounds, the default unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from cabclean.config import TaskConfig
from cabclean.metrics.job import over_estimate_s
from cabclean.planning.free_motion import (
    TURN_LEVER_M,
    MinimumJerkLine,
    TimeOptimalLine,
    free_line,
    free_move_s,
    move_duration_s,
    retract_s,
)

START_0 = np.array([0.9, -0.2, 1.1])
END_0 = np.array([0.7, 0.25, 1.3])
BOUNDS = (0.8, 3.0, 30.0)  # m/s, m/s^2, m/s^3
RUCKIG = TaskConfig(free_motion="ruckig", move_accel_m_s2=3.0, move_jerk_m_s3=30.0)
STEP_S = 1e-4


def sampled(line: TimeOptimalLine) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration every ``STEP_S`` from the line's start to its end."""
    times_s = np.arange(0.0, line.duration_s + STEP_S, STEP_S)
    samples = [line.at(float(t_s))[:3] for t_s in times_s]
    return tuple(np.array([sample[k] for sample in samples]) for k in range(3))  # type: ignore[return-value]


def test_the_time_optimal_line_keeps_within_its_speed_acceleration_and_jerk() -> None:
    line = TimeOptimalLine(START_0, END_0, 0.0, BOUNDS)
    p_0, v_0, a_0 = sampled(line)
    speed, accel, jerk = BOUNDS
    assert np.linalg.norm(v_0, axis=1).max() <= speed * (1 + 1e-9)
    assert np.linalg.norm(a_0, axis=1).max() <= accel * (1 + 1e-9)
    jerk_0 = np.diff(a_0, axis=0) / STEP_S  # the jerk between samples, independent of Ruckig's
    assert np.linalg.norm(jerk_0, axis=1).max() <= jerk * (1 + 1e-6)
    velocity_0 = np.diff(p_0, axis=0) / STEP_S  # and the velocity is the position's rate
    assert np.abs(velocity_0 - 0.5 * (v_0[1:] + v_0[:-1])).max() < 1e-4


def test_the_time_optimal_line_stays_on_the_straight_line() -> None:
    p_0, _, _ = sampled(TimeOptimalLine(START_0, END_0, 0.0, BOUNDS))
    direction = (END_0 - START_0) / np.linalg.norm(END_0 - START_0)
    offsets = (p_0 - START_0) - np.outer((p_0 - START_0) @ direction, direction)
    assert np.linalg.norm(offsets, axis=1).max() < 1e-12


def test_the_time_optimal_line_ends_at_rest_at_its_target() -> None:
    line = TimeOptimalLine(START_0, END_0, 2.0, BOUNDS)
    p, v, a, done = line.at(2.0 + line.duration_s + 1e-6)  # the first step past its end
    assert done and not line.at(2.0 + 0.99 * line.duration_s)[3]
    np.testing.assert_allclose(p, END_0, atol=1e-12)
    assert np.abs(v).max() < 1e-12 and np.abs(a).max() < 1e-12
    p_start, v_start, _, _ = line.at(2.0)
    np.testing.assert_allclose(p_start, START_0, atol=1e-12)
    assert np.abs(v_start).max() < 1e-12


def test_the_time_optimal_line_beats_the_minimum_jerk_line_at_the_same_peak_speed() -> None:
    distance_m = float(np.linalg.norm(END_0 - START_0))
    line = TimeOptimalLine(START_0, END_0, 0.0, BOUNDS)
    assert line.duration_s < 0.85 * move_duration_s(distance_m, BOUNDS[0])
    assert free_move_s(distance_m, RUCKIG) == pytest.approx(line.duration_s, rel=1e-12)


def test_every_length_of_move_plans_at_the_default_bounds() -> None:
    """The default bounds (0.8 m/s, 4 m/s^2, 40 m/s^3) meet where the profile neither cruises
    nor holds its acceleration at a 0.08 m lift-off, Ruckig's edge case when scaled."""
    task = TaskConfig(free_motion="ruckig")
    durations_s = [free_move_s(length_m, task) for length_m in np.linspace(1e-4, 2.0, 2001)]
    assert retract_s(task) == pytest.approx(0.4)  # 0.08 m: 0.1 s of jerk each way, 4 in all
    assert free_move_s(0.08000000000000006, task) == pytest.approx(0.4)  # a lift-off in a run
    assert np.all(np.diff(durations_s) > 0.0)


def test_a_turn_in_place_takes_the_time_of_its_lever_travel() -> None:
    turning = TimeOptimalLine(START_0, START_0, 0.0, BOUNDS, turn_rad=0.8)
    lever_end_0 = START_0 + np.array([0.8 * TURN_LEVER_M, 0.0, 0.0])
    travelling = TimeOptimalLine(START_0, lever_end_0, 0.0, BOUNDS)
    assert turning.duration_s == pytest.approx(travelling.duration_s, rel=1e-12)
    assert turning.fraction(0.5 * turning.duration_s) == pytest.approx(0.5, abs=1e-9)
    assert turning.fraction(turning.duration_s) == 1.0


def test_no_travel_and_no_turn_is_done_at_once() -> None:
    line = TimeOptimalLine(START_0, START_0, 1.0, BOUNDS)
    assert line.duration_s == 0.0 and line.at(1.0)[3]


def test_the_default_free_motion_is_the_minimum_jerk_line() -> None:
    task = TaskConfig()
    line = free_line(START_0, END_0, 0.5, task)
    distance_m = float(np.linalg.norm(END_0 - START_0))
    assert isinstance(line, MinimumJerkLine)
    np.testing.assert_array_equal(np.vstack(line[:2]), np.vstack([START_0, END_0]))
    assert line[2:] == (0.5, move_duration_s(distance_m, 0.8))
    assert retract_s(task) == 0.6
    assert isinstance(free_line(START_0, END_0, 0.5, RUCKIG), TimeOptimalLine)
    assert retract_s(RUCKIG) == pytest.approx(free_move_s(RUCKIG.retract_m, RUCKIG))


def test_each_phase_over_its_estimate_is_measured_less_planned() -> None:
    times = {"sweep_s": 10.0, "turn_s": 3.0, "move_s": 2.0, "total_s": 15.0}
    estimate = {"sweep_s": 9.0, "turn_s": 3.5, "move_s": 2.0, "total_s": 14.5}
    assert over_estimate_s(times, estimate) == {
        "sweep_s": 1.0, "turn_s": -0.5, "move_s": 0.0, "total_s": 0.5
    }  # fmt: skip
    older = {"sweep_s": 12.5, "move_s": 2.0, "total_s": 14.5}  # passes and turns as one
    assert over_estimate_s(times, older) == {"sweep_s": 0.5, "move_s": 0.0, "total_s": 0.5}
    assert over_estimate_s(times, None) is None
