"""The planar boustrophedon of Sec. 3.2 against closed forms on a rectangle.

A square pad of side w, pass spacing at most w (1 - overlap), passes kept inside the region and
every segment travelled rest to rest within the speed, acceleration and jerk bounds.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cabclean.config import RegionConfig, TaskConfig
from cabclean.planning.raster import RasterPlan, plan_for_task, plan_raster

SPEED = 0.1  # m/s
ACCEL = 0.5  # m/s^2
JERK = 5.0  # m/s^3
DT = 1e-3  # s, the control step
PAD = 0.1  # m
DEFAULT = RegionConfig(u_min_m=0.32, u_max_m=0.92, v_min_m=0.90, v_max_m=1.30)


def plan(
    region: RegionConfig = DEFAULT,
    pad_m: float = PAD,
    overlap: float = 0.2,
    passes: str = "horizontal",
    speed: float = SPEED,
) -> RasterPlan:
    return plan_raster(region, pad_m, overlap, passes, speed, ACCEL, JERK)  # type: ignore[arg-type]


def levels(vertices: np.ndarray, axis: int) -> np.ndarray:
    """Distinct pass levels along ``axis`` (1: v for horizontal passes), in path order."""
    seen: list[float] = []
    for value in vertices[:, axis]:
        if all(abs(value - s) > 1e-9 for s in seen):
            seen.append(float(value))
    return np.array(seen)


def sampled(p: RasterPlan, dt: float = DT) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    times = np.arange(0.0, p.duration_s + dt, dt)
    samples = [p.sample(t) for t in times]
    return (
        np.array([s.uv_m for s in samples]),
        np.array([s.uv_dot_m_s for s in samples]),
        np.array([s.uv_ddot_m_s2 for s in samples]),
    )


def ramp_s(speed: float) -> float:
    """Ramp time from the bounds, written out: T = max(1.5 v / a, sqrt(6 v / j))."""
    return max(1.5 * speed / ACCEL, math.sqrt(6.0 * speed / JERK))


# regions in whole millimetres, so the expected pass count is exact with fractions
mm = st.integers
region_mm = st.tuples(mm(-500, 500), mm(101, 1200), mm(-500, 500), mm(101, 900))
pad_mm = mm(40, 100)
overlap_pct = mm(0, 80)


def region_from_mm(r: tuple[int, int, int, int]) -> RegionConfig:
    u0, width, v0, height = r
    return RegionConfig(
        u_min_m=u0 / 1000, u_max_m=(u0 + width) / 1000, v_min_m=v0 / 1000,
        v_max_m=(v0 + height) / 1000,
    )  # fmt: skip


# --- geometry ---------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(region_mm, pad_mm, overlap_pct)
def test_pass_count_is_the_fewest_that_keep_the_spacing_in_bound(
    r: tuple[int, int, int, int], w: int, o: int
) -> None:
    # Passes from v_max - w/2 down to v_min + w/2: n passes spread evenly are (H - w) / (n - 1)
    # apart. The plan must use the smallest n whose spacing is within w (1 - overlap); one pass
    # fewer would leave a wider gap. Exact in fractions of a millimetre.
    span = Fraction(r[3] - w)
    bound = Fraction(w) * (1 - Fraction(o, 100))
    p = plan(region_from_mm(r), w / 1000, o / 100)
    n = p.passes
    assert len(levels(p.vertices_uv_m, 1)) == n
    assert n >= 2 and span / (n - 1) <= bound  # the regions are taller than the pad
    assert n <= 2 or span / (n - 2) > bound


@settings(max_examples=60, deadline=None)
@given(region_mm, pad_mm, overlap_pct)
def test_pass_spacing_never_exceeds_pad_width_less_overlap(
    r: tuple[int, int, int, int], w: int, o: int
) -> None:
    p = plan(region_from_mm(r), w / 1000, o / 100)
    spacing = -np.diff(levels(p.vertices_uv_m, 1))
    assert np.all(spacing > 0)  # top down, as one washes
    assert spacing.max() <= (w / 1000) * (1 - o / 100) + 1e-12


@settings(max_examples=60, deadline=None)
@given(region_mm, pad_mm, overlap_pct)
def test_first_pass_at_top_last_pass_at_bottom_inset_by_half_pad(
    r: tuple[int, int, int, int], w: int, o: int
) -> None:
    region = region_from_mm(r)
    half = 0.5 * w / 1000
    v_levels = levels(plan(region, w / 1000, o / 100).vertices_uv_m, 1)
    assert v_levels[0] == pytest.approx(region.v_max_m - half, abs=1e-12)
    assert v_levels[-1] == pytest.approx(region.v_min_m + half, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(region_mm, pad_mm, overlap_pct)
def test_passes_span_the_width_inset_by_half_pad(
    r: tuple[int, int, int, int], w: int, o: int
) -> None:
    region = region_from_mm(r)
    half = 0.5 * w / 1000
    u = plan(region, w / 1000, o / 100).vertices_uv_m[:, 0]
    assert u.min() == pytest.approx(region.u_min_m + half, abs=1e-12)
    assert u.max() == pytest.approx(region.u_max_m - half, abs=1e-12)
    # every vertex is at one end of a pass: the path reaches both ends on every pass
    at_an_end = np.isclose(u, region.u_min_m + half) | np.isclose(u, region.u_max_m - half)
    assert np.all(at_an_end)


@pytest.mark.parametrize(
    ("region", "overlap", "passes"),
    [
        (DEFAULT, 0.2, "horizontal"),
        (DEFAULT, 0.0, "horizontal"),
        (DEFAULT, 0.2, "vertical"),
        (RegionConfig(u_min_m=0.0, u_max_m=0.437, v_min_m=1.0, v_max_m=1.293), 0.0, "vertical"),
        (RegionConfig(u_min_m=0.0, u_max_m=0.437, v_min_m=1.0, v_max_m=1.293), 0.1, "horizontal"),
    ],
)
def test_pad_swept_along_path_covers_whole_region(
    region: RegionConfig, overlap: float, passes: str
) -> None:
    """Every 1 mm cell of the region lies within w/2 of the path in both u and v."""
    vertices = plan(region, PAD, overlap, passes).vertices_uv_m
    starts, ends = vertices[:-1], vertices[1:]
    assert np.all(np.isclose(starts, ends).any(axis=1))  # axis-aligned segments only
    low, high = np.minimum(starts, ends), np.maximum(starts, ends)
    nu = round((region.u_max_m - region.u_min_m) / 1e-3) + 1
    nv = round((region.v_max_m - region.v_min_m) / 1e-3) + 1
    u, v = np.meshgrid(
        np.linspace(region.u_min_m, region.u_max_m, nu),
        np.linspace(region.v_min_m, region.v_max_m, nv),
    )
    cells = np.column_stack([u.ravel(), v.ravel()])
    distance = np.full(len(cells), np.inf)
    for lo, hi in zip(low, high, strict=True):
        outside = np.maximum(np.maximum(lo - cells, cells - hi), 0.0)  # (cells, 2)
        distance = np.minimum(distance, outside.max(axis=1))  # Chebyshev to the segment
    assert distance.max() <= 0.5 * PAD + 1e-9


# --- timing -----------------------------------------------------------------------------------

KINEMATIC_CASES = [
    pytest.param((DEFAULT, 0.2, SPEED), id="default"),
    pytest.param((DEFAULT, 0.85, 0.2), id="short-steps-never-cruise"),
]


@pytest.fixture(scope="module", params=KINEMATIC_CASES)
def samples(request: pytest.FixtureRequest) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    region, overlap, speed = request.param
    return (speed, *sampled(plan(region, PAD, overlap, speed=speed)))


def test_sampled_speed_never_exceeds_the_set_speed(samples) -> None:
    speed, _, uv_dot, _ = samples
    assert np.linalg.norm(uv_dot, axis=1).max() <= speed * (1 + 1e-12)


def test_sampled_acceleration_within_bound(samples) -> None:
    _, _, _, uv_ddot = samples
    assert np.linalg.norm(uv_ddot, axis=1).max() <= ACCEL * (1 + 1e-9)


def test_sampled_jerk_within_bound(samples) -> None:
    _, _, _, uv_ddot = samples
    jerk = np.linalg.norm(np.diff(uv_ddot, axis=0), axis=1) / DT
    assert jerk.max() <= JERK * (1 + 1e-6)


def test_sampled_velocity_has_no_steps(samples) -> None:
    _, _, uv_dot, _ = samples
    step = np.linalg.norm(np.diff(uv_dot, axis=0), axis=1)
    assert step.max() <= ACCEL * DT * (1 + 1e-6)


def test_sampled_velocity_and_acceleration_are_derivatives_of_position(samples) -> None:
    _, uv, uv_dot, uv_ddot = samples
    mean_velocity = 0.5 * (uv_dot[1:] + uv_dot[:-1])
    mean_accel = 0.5 * (uv_ddot[1:] + uv_ddot[:-1])
    np.testing.assert_allclose(np.diff(uv, axis=0) / DT, mean_velocity, atol=1e-6)
    # the trapezoid rule errs by up to (jerk jump) dt / 8 where a ramp starts or ends
    np.testing.assert_allclose(np.diff(uv_dot, axis=0) / DT, mean_accel, atol=JERK * DT / 4)


def test_sampled_path_starts_and_ends_at_rest_on_the_end_vertices() -> None:
    p = plan()
    first, last = p.sample(0.0), p.sample(p.duration_s)
    np.testing.assert_allclose(first.uv_m, p.vertices_uv_m[0], atol=1e-12)
    np.testing.assert_allclose(last.uv_m, p.vertices_uv_m[-1], atol=1e-12)
    assert np.linalg.norm(first.uv_dot_m_s) == 0.0 and np.linalg.norm(last.uv_dot_m_s) == 0.0
    assert last.finished and not p.sample(0.999 * p.duration_s).finished


def test_sampled_path_reaches_every_vertex_at_rest() -> None:
    p = plan()
    for start_s, vertex in zip(p.segment_start_s, p.vertices_uv_m[:-1], strict=True):
        sample = p.sample(float(start_s))
        np.testing.assert_allclose(sample.uv_m, vertex, atol=1e-9)
        np.testing.assert_allclose(sample.uv_dot_m_s, 0.0, atol=1e-9)


@pytest.mark.parametrize(
    ("region", "overlap"),
    [
        (DEFAULT, 0.2),
        (RegionConfig(u_min_m=-0.2, u_max_m=0.6, v_min_m=0.5, v_max_m=1.4), 0.3),
        (RegionConfig(u_min_m=0.0, u_max_m=0.3, v_min_m=1.0, v_max_m=1.2), 0.0),
    ],
)
def test_duration_is_sum_of_cruising_segment_times(region: RegionConfig, overlap: float) -> None:
    """Each segment of length L takes L / v + T_ramp when it is long enough to cruise."""
    width = region.u_max_m - region.u_min_m - PAD
    height = region.v_max_m - region.v_min_m - PAD
    count = math.ceil(height / (PAD * (1 - overlap)) - 1e-9) + 1
    lengths = [width] * count + [height / (count - 1)] * (count - 1)
    assert min(lengths) >= SPEED * ramp_s(SPEED)  # every segment cruises
    expected = sum(length / SPEED + ramp_s(SPEED) for length in lengths)
    assert plan(region, PAD, overlap).duration_s == pytest.approx(expected, rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(region_mm, pad_mm, overlap_pct)
def test_vertical_passes_mirror_horizontal_ones(
    r: tuple[int, int, int, int], w: int, o: int
) -> None:
    region = region_from_mm(r)
    mirrored = RegionConfig(
        u_min_m=region.v_min_m, u_max_m=region.v_max_m, v_min_m=region.u_min_m,
        v_max_m=region.u_max_m,
    )  # fmt: skip
    vertical = plan(region, w / 1000, o / 100, "vertical")
    horizontal = plan(mirrored, w / 1000, o / 100, "horizontal")
    as_set = {tuple(np.round(x, 9)) for x in vertical.vertices_uv_m[:, ::-1]}
    assert as_set == {tuple(np.round(x, 9)) for x in horizontal.vertices_uv_m}
    assert vertical.duration_s == pytest.approx(horizontal.duration_s, rel=1e-12)
    assert vertical.passes == horizontal.passes
    # vertical passes start at the left
    assert vertical.vertices_uv_m[0, 0] == pytest.approx(region.u_min_m + 0.5 * w / 1000)


@pytest.mark.parametrize("passes", ["horizontal", "vertical"])
def test_starting_at_high_u_mirrors_the_path_across_the_regions_middle(passes: str) -> None:
    ordinary = plan(passes=passes)
    mirrored = plan_raster(DEFAULT, PAD, 0.2, passes, SPEED, ACCEL, JERK, start_at_high_u=True)  # type: ignore[arg-type]
    middle_u = 0.5 * (DEFAULT.u_min_m + DEFAULT.u_max_m)
    expected = ordinary.vertices_uv_m * [-1.0, 1.0] + [2 * middle_u, 0.0]
    np.testing.assert_allclose(mirrored.vertices_uv_m, expected, atol=1e-12)
    assert mirrored.duration_s == pytest.approx(ordinary.duration_s, rel=1e-12)
    np.testing.assert_array_equal(mirrored.segment_pass, ordinary.segment_pass)


@pytest.mark.parametrize("passes", ["horizontal", "vertical"])
def test_region_narrower_than_pad_gives_single_centred_column(passes: str) -> None:
    region = RegionConfig(u_min_m=0.40, u_max_m=0.47, v_min_m=0.9, v_max_m=1.3)
    vertices = plan(region, PAD, 0.2, passes).vertices_uv_m
    np.testing.assert_allclose(vertices[:, 0], 0.435, atol=1e-12)
    assert vertices[:, 1].max() == pytest.approx(region.v_max_m - 0.5 * PAD, abs=1e-12)
    assert vertices[:, 1].min() == pytest.approx(region.v_min_m + 0.5 * PAD, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(region_mm, pad_mm, overlap_pct, st.sampled_from(["horizontal", "vertical"]))
def test_pad_never_rises_above_region_top(
    r: tuple[int, int, int, int], w: int, o: int, passes: str
) -> None:
    region = region_from_mm(r)
    p = plan(region, w / 1000, o / 100, passes)
    top_m = region.v_max_m - 0.5 * w / 1000
    assert p.vertices_uv_m[:, 1].max() <= top_m + 1e-12
    times = np.linspace(0.0, p.duration_s, 400)
    assert max(p.sample(t).uv_m[1] for t in times) <= top_m + 1e-12


@pytest.mark.parametrize("passes", ["horizontal", "vertical"])
def test_pad_never_rises_above_top_of_region_lower_than_pad(passes: str) -> None:
    region = RegionConfig(u_min_m=0.3, u_max_m=0.9, v_min_m=1.24, v_max_m=1.30)
    p = plan(region, PAD, 0.2, passes)
    assert p.vertices_uv_m[:, 1].max() <= region.v_max_m - 0.5 * PAD + 1e-12


def test_steps_keep_their_own_bounds_and_the_passes_theirs() -> None:
    """``step_bounds`` (here 4x the passes' acceleration and jerk) times the steps between
    passes alone: the passes keep their durations and bounds, the steps get shorter within
    theirs."""
    step_accel, step_jerk = 4 * ACCEL, 4 * JERK
    base = plan(speed=0.2)
    quick = plan_raster(DEFAULT, PAD, 0.2, "horizontal", 0.2, ACCEL, JERK, False,
                        (step_accel, step_jerk))  # fmt: skip
    np.testing.assert_array_equal(quick.vertices_uv_m, base.vertices_uv_m)
    np.testing.assert_array_equal(quick.segment_duration_s[::2], base.segment_duration_s[::2])
    assert np.all(quick.segment_duration_s[1::2] < 0.75 * base.segment_duration_s[1::2])
    times_s = np.arange(0.0, quick.duration_s + DT, DT)
    segment = np.searchsorted(quick.segment_start_s, times_s, side="right") - 1
    _, _, uv_ddot = sampled(quick)
    accel = np.linalg.norm(uv_ddot, axis=1)
    jerk = np.linalg.norm(np.diff(uv_ddot, axis=0), axis=1) / DT
    on_pass = segment % 2 == 0
    assert accel[on_pass].max() <= ACCEL * (1 + 1e-9)
    assert 1.5 * ACCEL < accel[~on_pass].max() <= step_accel * (1 + 1e-9)
    assert jerk.max() <= step_jerk * (1 + 1e-6)


def test_a_slower_first_pass_slows_that_pass_alone() -> None:
    base = plan(speed=0.3)
    slow = plan_raster(DEFAULT, PAD, 0.2, "horizontal", 0.3, ACCEL, JERK, first_pass_speed_m_s=0.1)
    assert slow.segment_speed_m_s[0] == 0.1 and base.segment_speed_m_s[0] == 0.3
    np.testing.assert_array_equal(slow.segment_duration_s[1:], base.segment_duration_s[1:])
    pass_m = float(np.linalg.norm(np.diff(base.vertices_uv_m[:2], axis=0)))
    assert slow.segment_duration_s[0] == pytest.approx(pass_m / 0.1 + ramp_s(0.1))


def _top_row_task() -> TaskConfig:
    return TaskConfig(
        region=DEFAULT, speed_m_s=0.1, max_accel_m_s2=ACCEL, max_jerk_m_s3=JERK,
        top_row_speed_m_s=0.05,
    )  # fmt: skip


def test_a_top_row_patch_runs_its_passes_and_steps_at_the_top_row_speed() -> None:
    top = plan_for_task(_top_row_task(), PAD, top_row=True)
    passes, steps = top.segment_speed_m_s[::2], top.segment_speed_m_s[1::2]
    np.testing.assert_array_equal(passes, 0.05)
    assert np.all(steps <= 0.05)
    pass_m = float(np.linalg.norm(np.diff(top.vertices_uv_m[:2], axis=0)))
    assert top.segment_duration_s[0] == pytest.approx(pass_m / 0.05 + ramp_s(0.05))


def test_the_top_row_speed_leaves_the_other_rows_as_planned() -> None:
    other = plan_for_task(_top_row_task(), PAD, top_row=False)
    base = plan_for_task(_top_row_task().model_copy(update={"top_row_speed_m_s": None}), PAD)
    np.testing.assert_array_equal(other.segment_duration_s, base.segment_duration_s)
    np.testing.assert_array_equal(other.segment_speed_m_s, base.segment_speed_m_s)
    assert base.segment_speed_m_s[0] == 0.1


def test_a_top_row_patch_steps_within_the_top_row_step_bounds_and_the_others_within_theirs() -> (
    None
):
    task = TaskConfig(
        region=DEFAULT, speed_m_s=0.2, max_accel_m_s2=ACCEL, max_jerk_m_s3=JERK,
        step_accel_m_s2=4 * ACCEL, step_jerk_m_s3=4 * JERK, top_row_step_accel_m_s2=ACCEL / 2,
        top_row_step_jerk_m_s3=JERK / 2,
    )  # fmt: skip
    top, other = plan_for_task(task, PAD, top_row=True), plan_for_task(task, PAD)
    np.testing.assert_array_equal(top.segment_duration_s[::2], other.segment_duration_s[::2])
    for p, accel_bound, jerk_bound in ((top, ACCEL / 2, JERK / 2), (other, 4 * ACCEL, 4 * JERK)):
        times_s = np.arange(0.0, p.duration_s + DT, DT)
        on_step = (np.searchsorted(p.segment_start_s, times_s, side="right") - 1) % 2 == 1
        _, _, uv_ddot = sampled(p)
        accel = np.linalg.norm(uv_ddot, axis=1)
        jerk = np.linalg.norm(np.diff(uv_ddot, axis=0), axis=1) / DT
        assert 0.6 * accel_bound < accel[on_step].max() <= accel_bound * (1 + 1e-9)
        assert jerk[on_step[1:] & on_step[:-1]].max() <= jerk_bound * (1 + 1e-6)


def test_a_single_patch_runs_its_first_pass_alone_at_the_first_pass_speed() -> None:
    task = TaskConfig(
        region=DEFAULT, speed_m_s=0.3, max_accel_m_s2=ACCEL, max_jerk_m_s3=JERK,
        first_pass_speed_m_s=0.05,
    )  # fmt: skip
    single = plan_for_task(task, PAD, single=True)
    below_the_top_row = plan_for_task(task, PAD)
    assert single.segment_speed_m_s[0] == 0.05 and below_the_top_row.segment_speed_m_s[0] == 0.3
    np.testing.assert_array_equal(
        single.segment_speed_m_s[1:], below_the_top_row.segment_speed_m_s[1:]
    )


def test_with_every_rows_first_pass_slowed_a_lower_rows_runs_at_the_first_pass_speed() -> None:
    task = TaskConfig(
        region=DEFAULT, speed_m_s=0.3, max_accel_m_s2=ACCEL, max_jerk_m_s3=JERK,
        first_pass_speed_m_s=0.05, first_pass_rows="all",
    )  # fmt: skip
    below_the_top_row = plan_for_task(task, PAD)
    top_row_only = plan_for_task(task.model_copy(update={"first_pass_rows": "top"}), PAD)
    assert below_the_top_row.segment_speed_m_s[0] == 0.05
    assert top_row_only.segment_speed_m_s[0] == 0.3
    np.testing.assert_array_equal(
        below_the_top_row.segment_speed_m_s[1:], top_row_only.segment_speed_m_s[1:]
    )


# --- blended corners (task.turn_blend) --------------------------------------------------------


def raster_blended(blend: float, speed: float = 0.2) -> RasterPlan:
    return plan_raster(DEFAULT, PAD, 0.2, "horizontal", speed, ACCEL, JERK, turn_blend=blend)


def test_a_blended_raster_is_shorter_by_its_overlapped_ramps() -> None:
    """Each inner corner overlaps ``blend`` of the shorter of its two ramps, T = max(1.5 v / a,
    sqrt(6 v / j)) from each segment's own speed; the region's two corners (the first pass's
    end, the last pass's start) none."""
    exact = raster_blended(0.0)
    ramps = np.array([ramp_s(v) for v in exact.segment_speed_m_s])
    overlaps_s = 0.7 * np.minimum(ramps[:-1], ramps[1:])
    expected_s = exact.duration_s - overlaps_s[1:-1].sum()
    assert raster_blended(0.7).duration_s == pytest.approx(expected_s, abs=1e-12)


def test_a_raster_is_blended_only_where_its_segments_overlap() -> None:
    assert raster_blended(0.5).blended and not raster_blended(0.0).blended
    assert len(raster_blended(0.0).path_uv_m()) == len(raster_blended(0.0).vertices_uv_m)


def test_the_region_corners_stay_exact_and_reached_at_rest() -> None:
    p = raster_blended(1.0)
    for corner in (1, len(p.vertices_uv_m) - 2):
        sample = p.sample(float(p.segment_start_s[corner]))
        np.testing.assert_allclose(sample.uv_m, p.vertices_uv_m[corner], atol=1e-12)
        np.testing.assert_allclose(sample.uv_dot_m_s, 0.0, atol=1e-12)


def test_a_blended_segment_starts_where_the_last_has_its_last_ramp_share_to_go() -> None:
    """When the second pass starts, the step before it is ``V T (x^3 - x^4 / 2)`` short of its
    corner, x the overlapped share of its ramp: the distance a smoothstep ramp of T covers in
    its first x T, run backwards."""
    p = raster_blended(1.0)
    step_speed, step_ramp = p.segment_speed_m_s[1], p.segment_ramp_s[1]
    x = min(p.segment_ramp_s[1], p.segment_ramp_s[2]) / step_ramp
    to_go_m = step_speed * step_ramp * (x**3 - 0.5 * x**4)
    corner, direction = p.vertices_uv_m[2], np.sign(np.diff(p.vertices_uv_m[1:3, 1]))
    sample = p.sample(float(p.segment_start_s[2]))
    np.testing.assert_allclose(sample.uv_m, corner - [0.0, to_go_m * direction[0]], atol=1e-12)


@pytest.mark.parametrize("blend", [0.5, 1.0])
def test_blended_velocity_and_acceleration_are_derivatives_of_position(blend: float) -> None:
    uv, uv_dot, uv_ddot = sampled(raster_blended(blend))
    np.testing.assert_allclose(
        np.diff(uv, axis=0) / DT, 0.5 * (uv_dot[1:] + uv_dot[:-1]), atol=1e-6
    )
    np.testing.assert_allclose(
        np.diff(uv_dot, axis=0) / DT, 0.5 * (uv_ddot[1:] + uv_ddot[:-1]), atol=JERK * DT / 4
    )


def test_a_blended_corner_keeps_each_axis_within_its_segments_bounds() -> None:
    """Passes run along u and steps along v, so at a rounded corner each axis is one
    segment's alone: speed, acceleration and jerk within the bounds axis by axis."""
    _, uv_dot, uv_ddot = sampled(raster_blended(1.0))
    assert np.abs(uv_dot).max() <= 0.2 * (1 + 1e-12)
    assert np.abs(uv_ddot).max() <= ACCEL * (1 + 1e-9)
    assert (np.abs(np.diff(uv_ddot, axis=0)) / DT).max() <= JERK * (1 + 1e-6)


def test_a_blended_path_stays_within_the_exact_paths_box_so_under_the_regions_top() -> None:
    exact = raster_blended(0.0)
    uv, _, _ = sampled(raster_blended(1.0))
    low, high = exact.vertices_uv_m.min(axis=0), exact.vertices_uv_m.max(axis=0)
    assert np.all(uv >= low - 1e-12) and np.all(uv <= high + 1e-12)
    assert uv[:, 1].max() <= DEFAULT.v_max_m - 0.5 * PAD + 1e-12


def test_a_blended_rasters_turn_time_runs_from_each_steps_start_to_the_next_pass_start() -> None:
    """A turn's overlap at its start is the pass's; at its end, the turn's: each step is
    shorter by the overlap where the next pass starts (the last step, into the last pass at
    the region's corner, by none)."""
    p, exact = raster_blended(1.0), raster_blended(0.0)
    ramps = exact.segment_ramp_s
    last_corner = len(exact.vertices_uv_m) - 2
    next_overlaps_s = [
        min(ramps[i], ramps[i + 1]) for i in range(1, len(ramps), 2) if i + 1 < last_corner
    ]
    assert len(next_overlaps_s) >= 2
    assert p.turn_s == pytest.approx(exact.turn_s - sum(next_overlaps_s), abs=1e-12)


def test_the_task_key_turn_blend_reaches_the_patch_raster() -> None:
    task = TaskConfig(
        region=DEFAULT, speed_m_s=0.2, max_accel_m_s2=ACCEL, max_jerk_m_s3=JERK, turn_blend=0.5
    )  # fmt: skip
    assert plan_for_task(task, PAD).duration_s == pytest.approx(raster_blended(0.5).duration_s)


def test_with_no_blend_the_segments_start_where_the_last_ends_to_the_last_bit() -> None:
    """The default (``turn_blend`` 0) is rest to rest exactly: each start is the last start
    plus the last duration, as the plan timed it before blending existed, and the turns are
    the steps' durations summed."""
    p = raster_blended(0.0)
    np.testing.assert_array_equal(
        p.segment_start_s[1:], p.segment_start_s[:-1] + p.segment_duration_s[:-1]
    )
    assert p.turn_s == float(p.segment_duration_s[1::2].sum())
