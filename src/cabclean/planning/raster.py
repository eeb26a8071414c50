"""The global plan: a planar boustrophedon on the reference plane from prior knowledge (Sec. 3.2).

Passes run across the region (or up it), spaced by the pad width less the overlap, and keep the
pad inside the region, so the region is covered by construction and the pad's top edge never
rises above the region's top (which lies below the wash line). Every segment is travelled rest
to rest with a smoothstep velocity ramp: the velocity is continuous, the acceleration and jerk
bounded; the corners are exact, so the pad reaches into every corner of the region. A blended
raster (``task.turn_blend``) starts each segment while the one before it still slows, so that
their ramps overlap and the reference is their sum: the corner is rounded inside the polyline's
convex hull (never above the region's top), each turn shorter by its two overlaps, each axis
within its own segment's bounds. The two corners on the region's own corners, the first pass's
end and the last pass's start, stay exact, so the pad still reaches into every corner of the
region; at the inner corners, along the region's sides, the rounded turn leaves a notch as
deep as its cut (up to about 1 cm at a whole blend), which the seam with the next patch
covers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

from cabclean.config import RegionConfig, TaskConfig
from cabclean.jit import MAT, VEC, args, kernel


class RasterSample(NamedTuple):
    uv_m: np.ndarray  # (2,) reference point on the plane
    uv_dot_m_s: np.ndarray  # (2,)
    uv_ddot_m_s2: np.ndarray  # (2,)
    pass_index: int  # the pass this segment belongs to (a step belongs to the pass it ends)
    finished: bool


@kernel(args("float64", "float64", "float64"), inline=True)
def ramp_time_s(speed_m_s: float, max_accel_m_s2: float, max_jerk_m_s3: float) -> float:
    """Duration of a smoothstep ramp from rest to ``speed_m_s`` within the bounds.

    With ``v(t) = V (3x^2 - 2x^3)``, ``x = t / T``: peak acceleration ``1.5 V / T`` and peak
    jerk ``6 V / T^2``.
    """
    return max(1.5 * speed_m_s / max_accel_m_s2, math.sqrt(6.0 * speed_m_s / max_jerk_m_s3))


def segment_speed_m_s(
    length_m: float, speed_m_s: float, max_accel_m_s2: float, max_jerk_m_s3: float
) -> float:
    """The highest speed up to ``speed_m_s`` whose two ramps fit in ``length_m``."""
    if speed_m_s * ramp_time_s(speed_m_s, max_accel_m_s2, max_jerk_m_s3) <= length_m:
        return speed_m_s
    low, high = 0.0, speed_m_s
    for _ in range(60):
        mid = 0.5 * (low + high)
        if mid * ramp_time_s(mid, max_accel_m_s2, max_jerk_m_s3) <= length_m:
            low = mid
        else:
            high = mid
    return low


def pass_levels_m(
    low_m: float, high_m: float, pad_width_m: float, overlap: float, lone_at_high: bool = False
) -> np.ndarray:
    """Centre lines of the passes, from ``high`` down to ``low``, spaced at most w (1 - overlap).

    A region narrower than the pad gets one pass: centred, or with the pad's edge on ``high``
    when ``lone_at_high`` (the top of the region, which the pad must not rise above).
    """
    first, last = high_m - 0.5 * pad_width_m, low_m + 0.5 * pad_width_m
    if first <= last:
        return np.array([first if lone_at_high else 0.5 * (low_m + high_m)])
    spacing_m = pad_width_m * (1.0 - overlap)
    count = math.ceil((first - last) / spacing_m - 1e-9) + 1
    return np.linspace(first, last, count)


@dataclass(frozen=True)
class RasterPlan:
    """A polyline travelled segment by segment, each rest to rest, a segment starting before the
    one before it ends where their ramps are blended (at most two under way at once, to within
    rounding where a step without a cruise is overlapped at both ends)."""

    vertices_uv_m: np.ndarray  # (k, 2)
    segment_pass: np.ndarray  # (k-1,) pass index of each segment
    segment_start_s: np.ndarray  # (k-1,)
    segment_duration_s: np.ndarray  # (k-1,)
    segment_speed_m_s: np.ndarray  # (k-1,)
    segment_ramp_s: np.ndarray  # (k-1,)

    @property
    def duration_s(self) -> float:
        return float(self.segment_start_s[-1] + self.segment_duration_s[-1])

    @property
    def turn_s(self) -> float:
        """The time on the steps between passes: its odd segments, as passes and steps
        alternate (``metrics.job.turning_rows`` counts those nearest the log's reference),
        each until the next starts."""
        until_next_s = self.segment_duration_s - np.append(self._early_s, 0.0)
        return float(until_next_s[1::2].sum())

    @property
    def passes(self) -> int:
        return int(self.segment_pass.max()) + 1

    @property
    def _early_s(self) -> np.ndarray:
        """How long before the one before it ends each segment after the first starts (0: at
        its end, rest to rest)."""
        ends_s = self.segment_start_s[:-1] + self.segment_duration_s[:-1]
        return np.maximum(ends_s - self.segment_start_s[1:], 0.0)

    @property
    def blended(self) -> bool:
        """Whether any segment starts before the one before it ends (``task.turn_blend``)."""
        return bool(np.any(self._early_s > 0.0))

    def path_uv_m(self, points_per_corner: int = 24) -> np.ndarray:
        """The path the reference travels, as a polyline: the vertices, each blended corner
        replaced by ``points_per_corner`` samples of its curve (the planned trajectory the
        projected error is measured against, Sec. 4)."""
        points = [self.vertices_uv_m[:1]]
        for i, early_s in enumerate(self._early_s, start=1):
            if early_s > 0.0:
                start_s = self.segment_start_s[i]
                times_s = np.linspace(start_s, start_s + early_s, points_per_corner)
                points.append(np.array([self.sample(float(t)).uv_m for t in times_s]))
            else:
                points.append(self.vertices_uv_m[i : i + 1])
        points.append(self.vertices_uv_m[-1:])
        return np.vstack(points)

    def sample(self, t_s: float) -> RasterSample:
        """Reference point, velocity and acceleration at ``t_s`` after the sweep's start."""
        if t_s >= self.duration_s:
            end = self.vertices_uv_m[-1]
            zero = np.zeros(2)
            return RasterSample(end.copy(), zero, zero, int(self.segment_pass[-1]), True)
        i, uv_m, uv_dot_m_s, uv_ddot_m_s2 = segment_sample(
            self.vertices_uv_m, self.segment_start_s, self.segment_duration_s,
            self.segment_speed_m_s, self.segment_ramp_s, t_s,
        )  # fmt: skip
        return RasterSample(uv_m, uv_dot_m_s, uv_ddot_m_s2, int(self.segment_pass[i]), False)


@kernel(args(MAT, VEC, VEC, VEC, VEC, "float64"))
def segment_sample(
    vertices_uv_m: np.ndarray, start_s: np.ndarray, duration_s: np.ndarray,
    speed_m_s: np.ndarray, ramp_s: np.ndarray, t_s: float,
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The segment last started at ``t_s`` (before the plan's end), and the reference's point,
    velocity and acceleration: the segment's, plus what the one before it has still to travel
    where their ramps overlap."""
    i = int(np.searchsorted(start_s, max(t_s, 0.0), side="right")) - 1
    start, end = vertices_uv_m[i], vertices_uv_m[i + 1]
    direction = (end - start) / math.hypot(end[0] - start[0], end[1] - start[1])
    s, s_dot, s_ddot = _rest_to_rest(t_s - start_s[i], duration_s[i], speed_m_s[i], ramp_s[i])
    uv_m, uv_dot_m_s, uv_ddot_m_s2 = start + s * direction, s_dot * direction, s_ddot * direction
    if i > 0 and t_s < start_s[i - 1] + duration_s[i - 1]:
        previous = vertices_uv_m[i - 1]
        length_m = math.hypot(start[0] - previous[0], start[1] - previous[1])
        before = (start - previous) / length_m
        s, s_dot, s_ddot = _rest_to_rest(
            t_s - start_s[i - 1], duration_s[i - 1], speed_m_s[i - 1], ramp_s[i - 1]
        )
        uv_m = uv_m - (length_m - s) * before
        uv_dot_m_s = uv_dot_m_s + s_dot * before
        uv_ddot_m_s2 = uv_ddot_m_s2 + s_ddot * before
    return i, uv_m, uv_dot_m_s, uv_ddot_m_s2


@kernel(inline=True)
def _rest_to_rest(
    t_s: float, duration_s: float, speed_m_s: float, ramp_s: float
) -> tuple[float, float, float]:
    """Distance, speed and acceleration along a segment: ramp up, cruise, ramp down."""
    if t_s < ramp_s:
        x = t_s / ramp_s
        return (
            speed_m_s * ramp_s * (x**3 - 0.5 * x**4),
            speed_m_s * (3 * x**2 - 2 * x**3),
            speed_m_s / ramp_s * (6 * x - 6 * x**2),
        )
    ramp_distance_m = 0.5 * speed_m_s * ramp_s
    cruise_s = duration_s - 2 * ramp_s
    if t_s < ramp_s + cruise_s:
        return ramp_distance_m + speed_m_s * (t_s - ramp_s), speed_m_s, 0.0
    x = min((duration_s - t_s) / ramp_s, 1.0)
    total_m = 2 * ramp_distance_m + speed_m_s * cruise_s
    return (
        total_m - speed_m_s * ramp_s * (x**3 - 0.5 * x**4),
        speed_m_s * (3 * x**2 - 2 * x**3),
        -speed_m_s / ramp_s * (6 * x - 6 * x**2),
    )


def plan_raster(
    region: RegionConfig,
    pad_width_m: float,
    overlap: float,
    passes: Literal["horizontal", "vertical"],
    speed_m_s: float,
    max_accel_m_s2: float,
    max_jerk_m_s3: float,
    start_at_high_u: bool = False,
    step_bounds: tuple[float, float] | None = None,
    first_pass_speed_m_s: float | None = None,
    top_lift_m: float = 0.0,
    turn_blend: float = 0.0,
) -> RasterPlan:
    """The boustrophedon over ``region`` for a square pad of side ``pad_width_m``.

    Horizontal passes start at the top (nearest the wash line) and work down, as one washes;
    vertical passes start at the left. ``start_at_high_u`` mirrors the plan across u: the
    first horizontal pass runs towards low u, the first vertical pass is the rightmost.
    ``step_bounds``: the acceleration and jerk bounds of the steps between passes (None: the
    passes' own); ``first_pass_speed_m_s``: the first pass's speed, if lower than the others'.
    ``top_lift_m``: the region's top was raised so much (``planning.stations``' depth
    allowance); horizontal passes stay where the region less it puts them, but for the top one,
    which rises with it. ``turn_blend``: ``timed_raster``'s ``corner_blend`` at every corner
    but the region's own two (the first pass's end, the last pass's start), which stay exact.
    """
    half = 0.5 * pad_width_m
    if passes == "horizontal":
        top_m = region.v_max_m - top_lift_m
        levels = pass_levels_m(region.v_min_m, top_m, pad_width_m, overlap, True)
        levels[0] += top_lift_m
        along = _span(region.u_min_m, region.u_max_m, half)
        vertices = _zigzag(levels, along[::-1] if start_at_high_u else along, horizontal=True)
    else:
        levels = pass_levels_m(region.u_min_m, region.u_max_m, pad_width_m, overlap)
        along = _span(region.v_min_m, region.v_max_m, half, lone_at_high=True)
        vertices = _zigzag(levels if start_at_high_u else levels[::-1], along, horizontal=False)
    speeds_m_s = np.full(max(len(vertices) - 1, 0), speed_m_s)
    if first_pass_speed_m_s is not None and len(speeds_m_s):
        speeds_m_s[0] = min(speed_m_s, first_pass_speed_m_s)
    horizontal = passes == "horizontal"
    corner_blend = np.full(max(len(vertices) - 2, 0), turn_blend)
    corner_blend[:1] = corner_blend[-1:] = 0.0  # the region's own corners stay exact
    return _timed(
        vertices, speeds_m_s, max_accel_m_s2, max_jerk_m_s3, horizontal, step_bounds, corner_blend
    )


def _span(
    low_m: float, high_m: float, half_pad_m: float, lone_at_high: bool = False
) -> tuple[float, float]:
    if high_m - low_m <= 2 * half_pad_m:
        lone = high_m - half_pad_m if lone_at_high else 0.5 * (low_m + high_m)
        return lone, lone
    return low_m + half_pad_m, high_m - half_pad_m


def _zigzag(levels: np.ndarray, along: tuple[float, float], horizontal: bool) -> np.ndarray:
    vertices = []
    for k, level in enumerate(levels):
        ends = along if k % 2 == 0 else along[::-1]
        for a in ends:
            vertices.append((a, level) if horizontal else (level, a))
    unique = [vertices[0]]
    for vertex in vertices[1:]:
        if np.hypot(vertex[0] - unique[-1][0], vertex[1] - unique[-1][1]) > 1e-9:
            unique.append(vertex)
    return np.array(unique, dtype=float)


def _pass_indices(steps_uv_m: np.ndarray, horizontal: bool) -> np.ndarray:
    """Number the passes; a step between passes carries the number of the pass it ends."""
    along_axis = 0 if horizontal else 1
    is_pass = np.abs(steps_uv_m[:, along_axis]) > np.abs(steps_uv_m[:, 1 - along_axis])
    return np.maximum(np.cumsum(is_pass) - 1, 0)


def _timed(
    vertices_uv_m: np.ndarray,
    speeds_m_s: np.ndarray,
    max_accel_m_s2: float,
    max_jerk_m_s3: float,
    horizontal: bool,
    step_bounds: tuple[float, float] | None,
    corner_blend: np.ndarray,
) -> RasterPlan:
    if len(vertices_uv_m) < 2:
        raise ValueError("task.region: the region leaves no path for the pad to travel")
    pass_of_segment = _pass_indices(np.diff(vertices_uv_m, axis=0), horizontal)
    return timed_raster(
        vertices_uv_m, pass_of_segment, speeds_m_s, max_accel_m_s2, max_jerk_m_s3, step_bounds,
        corner_blend,
    )  # fmt: skip


def timed_raster(
    vertices_uv_m: np.ndarray,
    segment_pass: np.ndarray,
    speeds_m_s: np.ndarray,
    max_accel_m_s2: float,
    max_jerk_m_s3: float,
    step_bounds: tuple[float, float] | None = None,
    corner_blend: np.ndarray | None = None,
) -> RasterPlan:
    """The polyline ``vertices_uv_m`` travelled rest to rest segment by segment, each at up to
    its speed of ``speeds_m_s`` within the bounds; ``segment_pass`` numbers their passes. A
    step between passes (a segment of the pass before it) keeps ``step_bounds``' acceleration
    and jerk bounds instead, when given. The segment after each inner vertex k starts
    ``corner_blend[k - 1]`` of the shorter of its and the last one's ramps before the last one
    ends (None, or 0: at its end), so no more than two ramps ever overlap and no two cruises."""
    lengths_m = np.linalg.norm(np.diff(vertices_uv_m, axis=0), axis=1)
    accels = np.full(len(lengths_m), max_accel_m_s2)
    jerks = np.full(len(lengths_m), max_jerk_m_s3)
    if step_bounds is not None:
        steps = np.concatenate([[False], segment_pass[1:] == segment_pass[:-1]])
        accels[steps], jerks[steps] = step_bounds
    bounds = list(zip(accels.tolist(), jerks.tolist(), strict=True))
    speeds = np.array([
        segment_speed_m_s(L, v, a, j)
        for L, v, (a, j) in zip(lengths_m, speeds_m_s.tolist(), bounds, strict=True)
    ])  # fmt: skip
    ramps = np.array([ramp_time_s(v, a, j) for v, (a, j) in zip(speeds, bounds, strict=True)])
    durations = 2 * ramps + (lengths_m - speeds * ramps) / speeds
    shares = np.zeros(len(ramps) - 1) if corner_blend is None else corner_blend
    overlaps_s = shares * np.minimum(ramps[:-1], ramps[1:])
    starts = np.concatenate([[0.0], np.cumsum(durations[:-1] - overlaps_s)])
    return RasterPlan(vertices_uv_m, segment_pass, starts, durations, speeds, ramps)


def plan_for_task(
    task: TaskConfig, pad_width_m: float, start_at_high_u: bool = False, top_row: bool = False,
    single: bool = False, top_lift_m: float = 0.0,
) -> RasterPlan:  # fmt: skip
    """The raster a task configuration asks for (``plan_raster`` with its keys); a ``top_row``
    patch at ``task.top_row_speed_m_s``, its first pass, under no pass felt before, at
    ``task.first_pass_speed_m_s`` (as a ``single`` patch's first pass, and every patch's with
    ``task.first_pass_rows`` all), its steps within ``task.top_row_step_*``; ``top_lift_m``:
    ``plan_raster``'s."""
    step_accel_m_s2, step_jerk_m_s3 = task.step_accel_m_s2, task.step_jerk_m_s3
    if top_row:
        step_accel_m_s2 = task.top_row_step_accel_m_s2 or step_accel_m_s2
        step_jerk_m_s3 = task.top_row_step_jerk_m_s3 or step_jerk_m_s3
    step_bounds = None
    if step_accel_m_s2 is not None or step_jerk_m_s3 is not None:
        step_bounds = (step_accel_m_s2 or task.max_accel_m_s2, step_jerk_m_s3 or task.max_jerk_m_s3)
    speed_m_s = task.speed_m_s
    if top_row and task.top_row_speed_m_s is not None:
        speed_m_s = min(speed_m_s, task.top_row_speed_m_s)
    return plan_raster(
        task.region, pad_width_m, task.overlap, task.passes, speed_m_s,
        task.max_accel_m_s2, task.max_jerk_m_s3, start_at_high_u, step_bounds,
        task.first_pass_speed_m_s if top_row or single or task.first_pass_rows == "all" else None,
        top_lift_m, task.turn_blend,
    )  # fmt: skip
