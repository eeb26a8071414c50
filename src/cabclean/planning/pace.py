"""The raster's pace: slowed where the pad nears an edge felt on the passes before (issue 13).

Where the surface turns faster than the moment loops follow, the pad's tilt from it trails the
turn by the loops' lag times the turn's rate, and that rate is the pad's speed times the
surface's turn per metre. At the side edge of the default cab's windscreen recess the tilt
reaches 4.7 deg at 0.2 m/s and 2.9 deg at 0.1 m/s. The pad feels the lag as its centre of
pressure moving off its centre: ``felt_lag_s``, that offset (|M_xy| / F_z about S) over the
pad's speed, is near 0.04 s at that edge at either speed, and at most 0.015 s over the
headlights' bulges and the front's plan curve (the default front at 0.2 m/s). The touch map
keeps the largest lag felt in each cell. In the ramps at a pass's ends and in its steps the
tool's own inertia moves the centre of pressure as well (1.5 to 2 mm at 0.75 m/s^2: 0.015 to
0.02 s at the least speed, as much as a headlight gives at 0.3 m/s); with
``task.edge_lag_accel_m_s2`` lags are taken only where the reference cruises (under 0.006 s
there away from edges, 0.019 to 0.023 s over the headlights), so that a lower
``task.edge_lag_s`` marks the headlights and no pass's ends.

A pass slows to ``task.edge_speed_m_s`` (``EdgeWatch``) where a cell in reach of its pad holds
a felt lag above ``task.edge_lag_s``: across, within a pad width of the pass's line (the pass
above lies ``w (1 - overlap)`` away); along, from half a pad and ``EDGE_MARGIN_M`` behind the
pad's centre to as far ahead as the pad needs to have slowed by then. The raster keeps its
path: only its clock slows (``RasterClock``), the rate ramping within the raster's bounds on
acceleration and jerk. The sweep's time then no longer equals the raster's.

A pass that meets an edge first has nothing to learn from. The station plan therefore starts
each raster at the end of its first pass nearer the cab's centre line (``planning.stations``),
so that a first pass over the recess's side edge climbs out of it (2.9 deg at 0.2 m/s) rather
than drops into it (4.7 deg).
"""

from __future__ import annotations

import math

import numpy as np

from cabclean.config import TaskConfig
from cabclean.jit import MAT, VEC, args, kernel
from cabclean.linalg import dot, mat_vec
from cabclean.planning.raster import RasterSample, ramp_time_s
from cabclean.planning.touch_map import TouchMap, cell_window
from cabclean.prior import ReferencePlane

EDGE_MARGIN_M = 0.01  # a felt edge slows the pad from this far before its leading edge meets it


@kernel(args(VEC, VEC, VEC, "float64", "float64"), inline=True)
def felt_lag_s(
    wrench_S: np.ndarray, v_0: np.ndarray, a_0: np.ndarray, least_speed_m_s: float,
    accel_limit_m_s2: float,
) -> float:  # fmt: skip
    """The centre of pressure's offset from S over the pad's speed ``|v_0|`` (no less than
    ``least_speed_m_s``, so the rests at a pass's ends feel no lag), seconds. With a finite
    ``accel_limit_m_s2`` (``task.edge_lag_accel_m_s2``) only where the reference cruises,
    accelerating by no more (``|a_0|``) at half the least speed or more: 0 elsewhere, where the
    tool's inertia moves the centre of pressure (and still does as a ramp to rest ends)."""
    speed_m_s = math.sqrt(dot(v_0, v_0))
    cruising = dot(a_0, a_0) <= accel_limit_m_s2**2 and speed_m_s >= 0.5 * least_speed_m_s
    if accel_limit_m_s2 < math.inf and not cruising:
        return 0.0
    offset_m = math.sqrt(wrench_S[3] ** 2 + wrench_S[4] ** 2) / wrench_S[2]
    return offset_m / max(speed_m_s, least_speed_m_s)


# The raster clock's state (``RasterClock.state``), which the Python step and the compiled
# sweep (``sim.fast_sweep``) advance alike, through ``advance_clock``: its start, rate (1: the
# plan's speed) and rate's derivative, plan time, what slowing has cost, the last step's time,
# the rate it heads for, and its ramp there, if any: a cubic from RAMP_RATE_0 (changing at
# RAMP_RATE_DOT_0) to RAMP_RATE_1 at rest, from RAMP_T0_S for RAMP_S.
(CLOCK_T0_S, CLOCK_RATE, CLOCK_RATE_DOT, CLOCK_PLAN_T_S, CLOCK_BEHIND_S, CLOCK_LAST_T_S,
 CLOCK_TARGET, CLOCK_RAMPING, RAMP_T0_S, RAMP_S, RAMP_RATE_0, RAMP_RATE_DOT_0,
 RAMP_RATE_1) = range(13)  # fmt: skip
CLOCK_STATE = 13


@kernel(inline=True)
def _ramp_at(clock: np.ndarray, t_s: float) -> tuple[float, float, bool]:
    """The clock's ramp at ``t_s``: the rate, its derivative, and whether the ramp has ended."""
    x = (t_s - clock[RAMP_T0_S]) / clock[RAMP_S]
    if x >= 1.0:
        return clock[RAMP_RATE_1], 0.0, True
    rise = clock[RAMP_RATE_1] - clock[RAMP_RATE_0]
    tangent = clock[RAMP_RATE_DOT_0] * clock[RAMP_S]
    x2 = x * x
    x3 = x2 * x
    rate = clock[RAMP_RATE_0] + rise * (3 * x2 - 2 * x3) + tangent * (x - 2 * x2 + x3)
    rate_dot = rise * (6 * x - 6 * x2) / clock[RAMP_S] + clock[RAMP_RATE_DOT_0] * (
        1 - 4 * x + 3 * x2
    )
    return rate, rate_dot, False


@kernel(inline=True)
def _ramp_peaks(
    duration_s: float, rate_0: float, rate_dot_0: float, rate_1: float
) -> tuple[float, float]:
    """The largest |rate_dot| and |rate_ddot| over a ramp (1/s, 1/s^2)."""
    rise, tangent = rate_1 - rate_0, rate_dot_0 * duration_s
    ddot_0 = (6 * rise - 4 * tangent) / (duration_s * duration_s)  # rate_ddot is linear in x
    ddot_1 = (-6 * rise + 2 * tangent) / (duration_s * duration_s)
    dot_peak = abs(rate_dot_0)  # at x = 0 (at x = 1 it is 0)
    if ddot_0 != ddot_1:
        x = ddot_0 / (ddot_0 - ddot_1)  # where rate_ddot = 0: rate_dot's extreme
        if 0.0 < x < 1.0:
            at_turn = rise * (6 * x - 6 * x * x) / duration_s + rate_dot_0 * (1 - 4 * x + 3 * x * x)
            dot_peak = max(dot_peak, abs(at_turn))
    return dot_peak, max(abs(ddot_0), abs(ddot_1))


@kernel(inline=True)
def _start_ramp(
    clock: np.ndarray, target: float, speed_m_s: float, max_accel_m_s2: float,
    max_jerk_m_s3: float,
) -> None:  # fmt: skip
    """The shortest ramp (in steps of 5 %) from the clock's rate to ``target``, from its last
    step on, whose acceleration and jerk at the plan's speed keep the raster's bounds; none if
    there is nothing to ramp."""
    rate, rate_dot = clock[CLOCK_RATE], clock[CLOCK_RATE_DOT]
    change_m_s = abs(target - rate) * speed_m_s
    duration_s = ramp_time_s(change_m_s, max_accel_m_s2, max_jerk_m_s3)
    if duration_s <= 0.0 and rate_dot == 0.0:
        clock[CLOCK_RAMPING] = 0.0
        return
    duration_s = max(duration_s, 1e-3)
    accel_limit, jerk_limit = max_accel_m_s2 * (1 + 1e-9), max_jerk_m_s3 * (1 + 1e-9)
    while True:
        rate_dot_peak, rate_ddot_peak = _ramp_peaks(duration_s, rate, rate_dot, target)
        if rate_dot_peak * speed_m_s <= accel_limit and rate_ddot_peak * speed_m_s <= jerk_limit:
            break
        duration_s *= 1.05
    _set_ramp(clock, duration_s, target)


@kernel(args(VEC, "float64", "float64"), inline=True)
def _set_ramp(clock: np.ndarray, duration_s: float, target: float) -> None:
    """The clock heads for ``target`` from its last step on, in ``duration_s``."""
    clock[CLOCK_RAMPING] = 1.0
    clock[RAMP_T0_S], clock[RAMP_S] = clock[CLOCK_LAST_T_S], duration_s
    clock[RAMP_RATE_0], clock[RAMP_RATE_DOT_0] = clock[CLOCK_RATE], clock[CLOCK_RATE_DOT]
    clock[RAMP_RATE_1] = target


@kernel(args(VEC, "float64", "float64", "float64", "float64", "float64"))
def advance_clock(
    clock: np.ndarray, t_s: float, target_rate: float, speed_m_s: float,
    max_accel_m_s2: float, max_jerk_m_s3: float,
) -> float:  # fmt: skip
    """``RasterClock.advance`` on its ``state``, in place: the plan time at ``t_s``."""
    if target_rate != clock[CLOCK_TARGET]:
        clock[CLOCK_TARGET] = target_rate
        _start_ramp(clock, target_rate, speed_m_s, max_accel_m_s2, max_jerk_m_s3)
    dt_s = t_s - clock[CLOCK_LAST_T_S]
    clock[CLOCK_LAST_T_S] = t_s
    rate_before = clock[CLOCK_RATE]
    if clock[CLOCK_RAMPING] > 0.0:
        clock[CLOCK_RATE], clock[CLOCK_RATE_DOT], ended = _ramp_at(clock, t_s)
        if ended:
            clock[CLOCK_RAMPING] = 0.0
    if clock[CLOCK_RATE] == 1.0 and clock[CLOCK_RAMPING] == 0.0:
        clock[CLOCK_PLAN_T_S] = t_s - clock[CLOCK_T0_S] - clock[CLOCK_BEHIND_S]
    else:
        clock[CLOCK_PLAN_T_S] += 0.5 * (rate_before + clock[CLOCK_RATE]) * dt_s
        clock[CLOCK_BEHIND_S] = t_s - clock[CLOCK_T0_S] - clock[CLOCK_PLAN_T_S]
    return clock[CLOCK_PLAN_T_S]


@kernel(args(VEC, VEC, VEC), inline=True)
def paced_rates(uv_dot_m_s: np.ndarray, uv_ddot_m_s2: np.ndarray, clock: np.ndarray) -> None:
    """The plan's sample's rates (``uv_dot_m_s``, ``uv_ddot_m_s2``, in place) in the sweep's
    time, the clock's rate and its change applied."""
    rate, rate_dot = clock[CLOCK_RATE], clock[CLOCK_RATE_DOT]
    for k in range(uv_dot_m_s.size):
        uv_ddot_m_s2[k] = uv_ddot_m_s2[k] * (rate * rate) + uv_dot_m_s[k] * rate_dot
        uv_dot_m_s[k] = uv_dot_m_s[k] * rate


class RasterClock:
    """The raster's own time, running at ``rate`` (1: the plan's speed) of the sweep's.

    While nothing has slowed it, it is the sweep's time since ``t0_s`` exactly.
    """

    def __init__(self, t0_s: float, task: TaskConfig) -> None:
        self.task = task
        self.state = np.zeros(CLOCK_STATE)  # ``CLOCK_T0_S`` ...
        self.state[CLOCK_T0_S] = self.state[CLOCK_LAST_T_S] = t0_s
        self.state[CLOCK_RATE] = self.state[CLOCK_TARGET] = 1.0

    @property
    def rate(self) -> float:
        return float(self.state[CLOCK_RATE])

    @property
    def rate_dot(self) -> float:
        """The rate's change, 1/s."""
        return float(self.state[CLOCK_RATE_DOT])

    @property
    def plan_t_s(self) -> float:
        return float(self.state[CLOCK_PLAN_T_S])

    @property
    def bounds(self) -> tuple[float, float, float]:
        """What its ramps keep to: the plan's speed (m/s), the raster's acceleration (m/s^2)
        and jerk (m/s^3) bounds."""
        task = self.task
        return task.speed_m_s, task.max_accel_m_s2, task.max_jerk_m_s3

    def advance(self, t_s: float, target_rate: float) -> float:
        """The plan time at ``t_s``, the rate ramping towards ``target_rate`` within the
        raster's acceleration and jerk bounds (at the plan's speed)."""
        return advance_clock(self.state, t_s, target_rate, *self.bounds)

    def brake(self, target_rate: float, duration_s: float) -> None:
        """Head for ``target_rate`` from the last ``advance`` on, in ``duration_s`` whatever the
        raster's bounds (a gap felt ahead, ``planning.gap_feel``)."""
        self.state[CLOCK_TARGET] = target_rate
        _set_ramp(self.state, duration_s, target_rate)

    def paced(self, sample: RasterSample) -> RasterSample:
        """The plan's sample at the clock's plan time, its rates in the sweep's time."""
        if self.rate == 1.0 and self.rate_dot == 0.0:
            return sample  # the plan's own timing
        uv_dot_m_s, uv_ddot_m_s2 = sample.uv_dot_m_s.copy(), sample.uv_ddot_m_s2.copy()
        paced_rates(uv_dot_m_s, uv_ddot_m_s2, self.state)
        return sample._replace(uv_dot_m_s=uv_dot_m_s, uv_ddot_m_s2=uv_ddot_m_s2)


class EdgeWatch:
    """Whether a patch's pad nears a cell of the touch map where an edge was felt."""

    def __init__(
        self, touch_map: TouchMap, plane: ReferencePlane, task: TaskConfig, pad_width_m: float
    ) -> None:
        """``plane``: the patch's, which its raster lies on."""
        self.touch_map = touch_map
        self.plane = plane
        self.slow_rate = min(task.edge_speed_m_s / task.speed_m_s, 1.0)
        self.lag_limit_s = task.edge_lag_s
        self.behind_m = 0.5 * pad_width_m + EDGE_MARGIN_M
        change_m_s = task.speed_m_s * (1.0 - self.slow_rate)
        braking_s = ramp_time_s(change_m_s, task.max_accel_m_s2, task.max_jerk_m_s3)
        braking_m = braking_s * 0.5 * task.speed_m_s * (1.0 + self.slow_rate)
        self.ahead_m = self.behind_m + braking_m
        self.across_m = pad_width_m
        self.own_pass_s = (self.behind_m + self.ahead_m) / task.edge_speed_m_s

    @property
    def active(self) -> bool:
        """Whether it can slow a pass at all (the edge speed is below the cleaning speed)."""
        return self.slow_rate < 1.0

    def rate(self, sample: RasterSample, current_rate: float, t_s: float) -> float:
        """The raster's rate to head for at ``t_s``: slow near an edge felt before, else 1;
        where the reference rests (a pass's end) the current one. What the pass itself felt
        (cells seen within ``own_pass_s``, the time the box takes to pass at the edge speed)
        is behind it and left out."""
        if not self.active:
            return 1.0
        touch = self.touch_map
        near = edge_near(
            touch.lag_s, touch.last_seen_s, touch.u0_m, touch.v0_m, touch.cell_m,
            touch.plane.origin_m, touch.plane.R_0P, self.plane.origin_m, self.plane.R_0P,
            sample.uv_m, sample.uv_dot_m_s, self.behind_m, self.ahead_m, self.across_m,
            self.lag_limit_s, t_s - self.own_pass_s,
        )  # fmt: skip
        if near < 0:
            return current_rate
        return self.slow_rate if near else 1.0


@kernel(
    args(
        MAT, MAT, "float64", "float64", "float64", VEC, MAT, VEC, MAT, VEC, VEC, "float64",
        "float64", "float64", "float64", "float64",
    )
)  # fmt: skip
def edge_near(
    lag_s: np.ndarray, last_seen_s: np.ndarray, u0_m: float, v0_m: float, cell_m: float,
    map_origin_0: np.ndarray, R_0M: np.ndarray, plane_origin_0: np.ndarray, R_0P: np.ndarray,
    uv_m: np.ndarray, uv_dot_m_s: np.ndarray, behind_m: float, ahead_m: float,
    across_m: float, lag_limit_s: float, seen_before_s: float,
) -> int:  # fmt: skip
    """1 if a map cell above ``lag_limit_s``, last seen before ``seen_before_s``, lies in the
    box around the reference (on the map's plane): from ``behind_m`` behind to ``ahead_m``
    ahead along its motion, ``across_m`` to either side; 0 if none; -1 if the reference rests
    (no way ahead)."""
    e_uv = R_0P[:, :2]
    e_map = R_0M[:, :2]
    along = mat_vec(e_map.T, mat_vec(e_uv, uv_dot_m_s))
    length = math.hypot(along[0], along[1])
    if length < 1e-6:
        return -1
    du, dv = along[0] / length, along[1] / length
    centre = mat_vec(e_map.T, plane_origin_0 + mat_vec(e_uv, uv_m) - map_origin_0)
    reach_m = max(behind_m, ahead_m) + across_m
    rows, cols = lag_s.shape
    row_0, row_1, col_0, col_1 = cell_window(centre, reach_m, u0_m, v0_m, cell_m, rows, cols)
    for row in range(row_0, row_1):
        dy = v0_m + (row + 0.5) * cell_m - centre[1]
        for col in range(col_0, col_1):
            if lag_s[row, col] <= lag_limit_s or last_seen_s[row, col] >= seen_before_s:
                continue
            dx = u0_m + (col + 0.5) * cell_m - centre[0]
            ahead = dx * du + dy * dv
            aside = abs(dy * du - dx * dv)
            if -behind_m <= ahead <= ahead_m and aside <= across_m:
                return 1
    return 0
