"""The station planner (Sec. 3.2): hand counts on a plane, tangent planes on the cab, coverage."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from cabclean.config import ConfigError, RailConfig, TaskConfig, TrialConfig
from cabclean.planning.job import front_job
from cabclean.planning.stations import (
    RAIL_SETTLE_S,
    WASH_LINE_GUARD_M,
    CoverageCells,
    Patch,
    PatchLimits,
    Rail,
    StationPlan,
    coarse_depth_m,
    coverage_cells,
    plan_from_dict,
    plan_stations,
    plan_to_dict,
    rail_move_s,
    uncovered_strips,
    uncovered_text,
)
from cabclean.prior import FrontPrior, front_prior, vertical_plane
from cabclean.prior_scan import ScanPrior, fit_scan

TASK = TaskConfig()
PAD_M = 0.10
SEAM_M = TASK.overlap * PAD_M  # 0.02 m
CAB = front_prior(TrialConfig())
RAIL = Rail((-0.8, -1.35, 1.02), (-0.8, 1.35, 1.02))
FLAT = dataclasses.replace(CAB, width_m=2.0, plan_radius_m=None, slope_deg=0.0)


def _points_0(patch: Patch) -> np.ndarray:
    """The raster's vertices as world points on the patch's plane."""
    return patch.plane.origin_m + patch.raster.vertices_uv_m @ patch.plane.R_0P[:, :2].T


@pytest.fixture(scope="module")
def flat_plan() -> StationPlan:
    return plan_stations(FLAT, RAIL, TASK, PAD_M)


@pytest.fixture(scope="module")
def cab_plan() -> StationPlan:
    return plan_stations(CAB, RAIL, TASK, PAD_M)


# --- on a plane ----------------------------------------------------------------------------------
def test_patches_on_a_plane_match_the_hand_count(flat_plan: StationPlan) -> None:
    # Target: u in +-(1.0 - 0.05) = 1.90 m wide; v from 0.45 + 0.05 = 0.50 to 2.00 - 0.01 = 1.99,
    # 1.49 m high. n pieces of at most L sharing a seam s = 0.2 x 0.1 = 0.02 m span
    # n L - (n - 1) s, so n = ceil((length - s) / (L - s)):
    # columns ceil((1.90 - 0.02) / (0.60 - 0.02)) = ceil(3.24) = 4,
    # rows    ceil((1.49 - 0.02) / (0.40 - 0.02)) = ceil(3.87) = 4: 16 patches in 4 stations.
    # Each piece: width (1.90 + 3 x 0.02) / 4 = 0.49 m, height (1.49 + 3 x 0.02) / 4 = 0.3875 m.
    assert len(flat_plan.stations) == 4
    assert [len(station.patches) for station in flat_plan.stations] == [4, 4, 4, 4]
    target = flat_plan.target
    assert (target.u_min_m, target.u_max_m) == pytest.approx((-0.95, 0.95))
    assert (target.v_min_m, target.v_max_m) == pytest.approx((0.50, 2.0 - TASK.wash_line_margin_m))
    for patch in flat_plan.patches:
        assert patch.region.u_max_m - patch.region.u_min_m == pytest.approx(0.49)
        assert patch.region.v_max_m - patch.region.v_min_m == pytest.approx(0.3875)


def test_neighbours_overlap_by_at_least_the_seam(flat_plan: StationPlan) -> None:
    areas = {(patch.row, patch.column): patch.area for patch in flat_plan.patches}
    for (row, column), area in areas.items():
        if (row, column + 1) in areas:
            assert area.u_max_m - areas[row, column + 1].u_min_m >= SEAM_M - 1e-12
        if (row + 1, column) in areas:  # row + 1 lies below
            assert areas[row + 1, column].v_max_m - area.v_min_m >= SEAM_M - 1e-12


def test_every_tangent_plane_on_a_plane_is_the_reference_plane(flat_plan: StationPlan) -> None:
    reference = vertical_plane()
    for patch in flat_plan.patches:
        np.testing.assert_allclose(patch.plane.R_0P, reference.R_0P, atol=1e-12)
        centre_u = 0.5 * (patch.area.u_min_m + patch.area.u_max_m)
        centre_v = 0.5 * (patch.area.v_min_m + patch.area.v_max_m)
        np.testing.assert_allclose(patch.plane.origin_m, [0.0, centre_u, centre_v], atol=1e-12)
        assert patch.region.u_min_m == pytest.approx(patch.area.u_min_m - centre_u)
        assert patch.region.v_max_m == pytest.approx(patch.area.v_max_m - centre_v)


def test_a_plane_is_covered_completely(flat_plan: StationPlan) -> None:
    assert flat_plan.covered_fraction == 1.0


def test_smaller_limits_give_more_and_smaller_patches(flat_plan: StationPlan) -> None:
    # columns ceil((1.90 - 0.02) / (0.40 - 0.02)) = ceil(4.95) = 5,
    # rows    ceil((1.49 - 0.02) / (0.30 - 0.02)) = ceil(5.25) = 6.
    smaller = plan_stations(FLAT, RAIL, TASK, PAD_M, PatchLimits(0.4, 0.3))
    assert len(smaller.stations) == 5
    assert {len(station.patches) for station in smaller.stations} == {6}
    assert smaller.covered_fraction == 1.0


# --- on the default cab --------------------------------------------------------------------------
def _closed_form(u_m: float, v_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The default cab's coarse point and normal, world x y z: circle 3.5 m, 12 deg above 1.45 m."""
    radius_m, tan_lean = 3.5, math.tan(math.radians(12.0))
    root = math.sqrt(radius_m**2 - u_m**2)
    lean = v_m > 1.45
    depth_m = radius_m - root + (tan_lean * (v_m - 1.45) if lean else 0.0)
    normal = np.array([1.0, -u_m / root, -tan_lean if lean else 0.0])
    return np.array([depth_m, u_m, v_m]), normal / np.linalg.norm(normal)


def test_the_default_prior_is_the_default_cab_without_its_details() -> None:
    cab = TrialConfig().surface.cab_front
    assert (CAB.width_m, CAB.bottom_m) == (cab.width_m, cab.bottom_m)
    assert (CAB.plan_radius_m, CAB.slope_start_m, CAB.slope_deg) == (
        cab.plan_radius_m, cab.slope_start_m, cab.slope_deg,
    )  # fmt: skip
    assert CAB.wash_line_m == TrialConfig().surface.wash_line_m


def test_each_plane_is_tangent_to_the_coarse_shape_at_its_centre(cab_plan: StationPlan) -> None:
    for patch in cab_plan.patches:
        centre_u = 0.5 * (patch.area.u_min_m + patch.area.u_max_m)
        centre_v = 0.5 * (patch.area.v_min_m + patch.area.v_max_m)
        point, normal = _closed_form(centre_u, centre_v)
        np.testing.assert_allclose(patch.plane.origin_m, point, atol=1e-12)
        np.testing.assert_allclose(patch.plane.normal, normal, atol=1e-12)
        e_u, e_v = patch.plane.R_0P[:, 0], patch.plane.R_0P[:, 1]
        assert e_u[2] == pytest.approx(0.0, abs=1e-12)  # passes keep their height
        assert e_u[1] > 0.9 and e_v[2] > 0.9
        np.testing.assert_allclose(patch.plane.R_0P.T @ patch.plane.R_0P, np.eye(3), atol=1e-12)
        assert np.linalg.det(patch.plane.R_0P) == pytest.approx(1.0)


def test_the_default_cab_is_covered_within_the_limits(cab_plan: StationPlan) -> None:
    assert cab_plan.covered_fraction == 1.0
    assert cab_plan.covered_area_m2 == pytest.approx(2.60 * 1.49)
    limits = PatchLimits()
    for patch in cab_plan.patches:
        assert patch.region.u_max_m - patch.region.u_min_m <= limits.max_width_m
        assert patch.region.v_max_m - patch.region.v_min_m <= limits.max_height_m


def test_no_raster_brings_the_pads_upper_edge_within_the_margin_of_the_wash_line(
    cab_plan: StationPlan,
) -> None:
    # The pad lies on its patch's plane, its x axis down the plane: its upper edge is half a pad
    # up the plane from the vertex, e_v's world z (the plane's rise) per metre.
    highest_m = 0.0
    for patch in cab_plan.patches:
        rise = patch.plane.R_0P[2, 1]
        top_m = _points_0(patch)[:, 2].max() + 0.5 * PAD_M * rise
        assert top_m <= CAB.wash_line_m - TASK.wash_line_margin_m + 1e-9
        highest_m = max(highest_m, top_m)
    assert highest_m == pytest.approx(CAB.wash_line_m - TASK.wash_line_margin_m, abs=1e-3)


def test_one_station_per_column_in_order_along_the_rail(cab_plan: StationPlan) -> None:
    bases_u = [station.base_m[1] for station in cab_plan.stations]
    assert bases_u == sorted(bases_u)
    for station in cab_plan.stations:
        assert [patch.row for patch in station.patches] == sorted(p.row for p in station.patches)
        for patch in station.patches:
            centre_u = 0.5 * (patch.area.u_min_m + patch.area.u_max_m)
            assert station.base_m[1] == pytest.approx(centre_u)
        np.testing.assert_allclose(station.base_m[[0, 2]], [-0.8, 1.02])
    reversed_rail = dataclasses.replace(RAIL, start_m=RAIL.end_m, end_m=RAIL.start_m)
    backwards = plan_stations(CAB, reversed_rail, TASK, PAD_M)
    assert [s.base_m[1] for s in backwards.stations] == pytest.approx(bases_u[::-1])


def test_every_raster_starts_nearer_the_centre_line_and_runs_outward(
    cab_plan: StationPlan,
) -> None:
    off_centre = 0
    for patch in cab_plan.patches:
        first, second = _points_0(patch)[:2]  # the first pass, world y = the cab's u
        centre_u = 0.5 * (patch.area.u_min_m + patch.area.u_max_m)
        if abs(centre_u) > 1e-6:  # the middle column's either way
            off_centre += 1
            assert abs(first[1]) < abs(second[1])
            assert np.sign(second[1] - first[1]) == np.sign(centre_u)
    assert off_centre == len(cab_plan.patches) - len(cab_plan.patches) // len(cab_plan.stations)


def test_the_job_time_adds_up(cab_plan: StationPlan) -> None:
    times = cab_plan.times
    patches = cab_plan.patches
    swept_s = times.sweep_s + times.turn_s
    assert swept_s == pytest.approx(sum(patch.raster.duration_s for patch in patches))
    steps_s = [patch.raster.segment_duration_s[1::2].sum() for patch in patches]  # odd: steps
    assert times.turn_s == pytest.approx(sum(steps_s))
    assert 0.0 < times.turn_s < times.sweep_s
    # approach 0.4 + 0.2 / 2 + 0.05 / 0.04, debounce 0.005, ramp 0.6, settle 0.4, lift-off 0.6
    assert times.transition_s == pytest.approx(len(patches) * 3.355)
    # 0.516 m between stations: 0.516 / 0.25 + 0.25 / 0.25 = 3.064 s, four moves
    pitch_m = cab_plan.stations[1].base_m[1] - cab_plan.stations[0].base_m[1]
    assert rail_move_s(pitch_m, RAIL) == pytest.approx(pitch_m / 0.25 + 1.0)
    assert times.rail_move_s == pytest.approx(4 * (rail_move_s(pitch_m, RAIL) + RAIL_SETTLE_S))
    assert rail_move_s(0.04, RAIL) == pytest.approx(2 * math.sqrt(0.04 / 0.25))  # a triangle
    faster = plan_stations(CAB, RAIL, TASK.model_copy(update={"speed_m_s": 0.2}), PAD_M)
    assert faster.times.sweep_s < 0.7 * times.sweep_s  # the ramps take their share
    assert times.total_s == pytest.approx(sum(times))


def test_with_the_rail_overlapped_the_park_and_traverse_hide_their_time_of_the_rail(
    cab_plan: StationPlan,
) -> None:
    """Each station's rail time loses the park and the traverse that ride with it (part of
    its first patch's free moves, all of them but the approach), never below nothing; the
    free moves keep theirs."""
    overlapped = plan_stations(CAB, RAIL, TASK.model_copy(update={"rail_overlap": True}), PAD_M)
    assert overlapped.times.move_s == pytest.approx(cab_plan.times.move_s)
    for before, after in zip(cab_plan.stations[1:], overlapped.stations[1:], strict=True):
        hidden_s = before.rail_move_s - after.rail_move_s
        assert 0.0 < hidden_s < before.patches[0].move_s
        assert after.rail_move_s >= 0.0
    assert overlapped.stations[0].rail_move_s == 0.0


def test_the_plan_round_trips_through_json(cab_plan: StationPlan) -> None:
    tree = json.loads(json.dumps(plan_to_dict(cab_plan)))
    assert plan_to_dict(plan_from_dict(tree)) == tree


# --- a target area the plan cannot cover ---------------------------------------------------------
@pytest.mark.parametrize(
    ("front", "rail", "key"),
    [
        (CAB, Rail((-0.8, -0.5, 1.02), (-0.8, 1.35, 1.02)), "rail.start_m: the rail spans u"),
        (CAB, Rail((-0.8, -1.35, 1.02), (-0.8, 0.9, 1.02)), "rail.end_m: the rail spans u"),
        (CAB, Rail((-0.8, 0.0, 1.02), (-0.8, 0.0, 2.0)), "rail.end_m: the rail does not run"),
        (dataclasses.replace(CAB, wash_line_m=3.0), RAIL, "surface.wash_line_m: the patch"),
        (dataclasses.replace(CAB, wash_line_m=0.55), RAIL, "surface.wash_line_m: 0.55 m less"),
        (dataclasses.replace(CAB, width_m=0.15), RAIL, "prior.width_m: the outline"),
    ],
)
def test_an_uncoverable_target_names_the_key(front: FrontPrior, rail: Rail, key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        plan_stations(front, rail, TASK, PAD_M)


def test_each_patch_of_the_front_knows_the_coarse_shapes_normal_under_its_first_vertex(
    cab_plan: StationPlan,
) -> None:
    # The normal is perpendicular to the shape's own tangents there (its points 1 mm either
    # side across and up), and the second row's, above the 12 deg lean-back, leans 12 deg.
    job = front_job(cab_plan, CAB, RailConfig())
    for patch in job.patches:
        first_0 = patch.prior.plane.to_world(*patch.raster.vertices_uv_m[0])
        u, v = CAB.plane.to_plane(first_0)[:2]
        normal_0 = patch.prior.start_normal_0
        assert normal_0 is not None
        across = CAB.point(u + 1e-3, v).point_0 - CAB.point(u - 1e-3, v).point_0
        up = CAB.point(u, v + 1e-3).point_0 - CAB.point(u, v - 1e-3).point_0
        assert abs(normal_0 @ across) < 1e-6 * np.linalg.norm(across)
        assert abs(normal_0 @ up) < 1e-6 * np.linalg.norm(up)
        assert np.linalg.norm(normal_0) == pytest.approx(1.0)
        if patch.row == 1:
            assert math.degrees(math.asin(-normal_0[2])) == pytest.approx(CAB.slope_deg, abs=0.5)


# --- a leaning top behind its patch planes (issue 30: a scan's planes stand off its shape) --------
LEAN_DEG = 16.0


def _leaning_plane(clearance_m: float) -> ScanPrior:
    """A front leaning back ``LEAN_DEG`` all the way up, scanned clean every 1 cm, its patch
    planes ``clearance_m`` in front of it (a scan's uncertainty): depth -0.3 m at v = 0.4 m."""
    u, v = np.meshgrid(np.arange(-1.0, 1.0 + 1e-9, 0.01), np.arange(0.4, 2.3 + 1e-9, 0.01))
    depth = -0.3 + (v - 0.4) * math.tan(math.radians(LEAN_DEG))
    points_0 = np.column_stack([depth.ravel(), u.ravel(), v.ravel()])  # world x y z: depth u v
    fit = fit_scan(points_0, vertical_plane())
    return ScanPrior(vertical_plane(), fit, 2.0, 0.05, clearance_m, "leaning plane")


def _top_edges_in_contact_m(plan: StationPlan, depth_m: float) -> list[float]:
    """Height of each top-row pad's upper edge (half a pad up its plane from the top pass)
    pressed ``depth_m`` along the plane's normal: where a plane parallel to the patch planes
    lies, at that depth, the pad touches it."""
    heights = []
    for patch in plan.patches:
        if patch.row == 0:
            u_m, v_m = patch.raster.vertices_uv_m[np.argmax(patch.raster.vertices_uv_m[:, 1])]
            heights.append(float(patch.plane.to_world(u_m, v_m + 0.5 * PAD_M, depth_m)[2]))
    return heights


def test_on_a_leaning_top_behind_its_planes_the_top_rows_pad_reaches_the_target_top() -> None:
    # The shape lies 3 cm behind each patch plane along its normal, which falls sin(16 deg) per
    # metre: on the plane itself the edge would stop 8.3 mm short.
    front = _leaning_plane(0.03)
    plan = plan_stations(front, RAIL, TASK, PAD_M)
    top_m = front.wash_line_m - TASK.wash_line_margin_m
    for height_m in _top_edges_in_contact_m(plan, 0.03):
        assert top_m - 1e-3 <= height_m <= top_m + 1e-9


def test_on_a_leaning_top_behind_its_planes_the_plan_covers_the_whole_target() -> None:
    front = _leaning_plane(0.03)
    plan = plan_stations(front, RAIL, TASK, PAD_M)
    cells = coverage_cells(front, plan.target, plan.patches, PAD_M)
    assert plan.covered_fraction == 1.0
    assert uncovered_strips(cells) == []


def test_however_near_the_surface_lies_the_top_rows_pad_stays_under_the_wash_line() -> None:
    # 5 cm of uncertainty: pressed onto the shape the edge at the target top would stand
    # 0.05 sin(16 deg) = 13.8 mm higher on the plane itself, past the 10 mm margin; the cap
    # keeps it WASH_LINE_GUARD_M under the line there, and the edge in contact under the top.
    front = _leaning_plane(0.05)
    plan = plan_stations(front, RAIL, TASK, PAD_M)
    for height_m in _top_edges_in_contact_m(plan, 0.0):
        assert height_m == pytest.approx(front.wash_line_m - WASH_LINE_GUARD_M, abs=1e-9)
    for height_m in _top_edges_in_contact_m(plan, 0.05):
        assert height_m <= front.wash_line_m - TASK.wash_line_margin_m


# --- where the plan leaves the target uncovered ---------------------------------------------------
def test_an_uncovered_strip_names_the_target_edge_it_lies_along() -> None:
    # A 4 x 6 grid of 5 mm cells whose top row is uncovered in columns 2-4 (a seam's top) and one
    # cell inside: two strips, the larger along the top edge.
    covered = np.ones((4, 6), dtype=bool)
    covered[0, 2:5] = False
    covered[2, 1] = False
    u_m = 0.0025 + 0.005 * np.arange(6)
    v_m = 1.99 - 0.0025 - 0.005 * np.arange(4)
    top, inside = uncovered_strips(CoverageCells(u_m, v_m, covered, 0.005))
    assert top.edges == ("top",) and inside.edges == ()
    assert top.fraction == pytest.approx(3 / 24) and inside.fraction == pytest.approx(1 / 24)
    box = top.box
    assert (box.u_min_m, box.u_max_m, box.v_min_m, box.v_max_m) == pytest.approx(
        (0.010, 0.025, 1.985, 1.990)
    )
    assert "along the top edge, u from 0.010 to 0.025 m, v from 1.985 to 1.990 m" in (
        uncovered_text(top)
    )


# --- a depth allowance: the truth deeper than the coarse shape (task.depth_allowance_m) ----------
ALLOWANCE_M = 0.03


def _allowing(depth_allowance_m: float) -> TaskConfig:
    return TASK.model_copy(update={"depth_allowance_m": depth_allowance_m})


def test_with_a_depth_allowance_the_top_rows_pad_reaches_the_target_top_that_much_deeper() -> None:
    # Planes on the shape (no clearance): without the allowance the edge pressed 3 cm deeper
    # stops 0.03 sin(16 deg) = 8.3 mm short of the top.
    front = _leaning_plane(0.0)
    plan = plan_stations(front, RAIL, _allowing(ALLOWANCE_M), PAD_M)
    top_m = front.wash_line_m - TASK.wash_line_margin_m
    for height_m in _top_edges_in_contact_m(plan, ALLOWANCE_M):
        assert height_m == pytest.approx(top_m, abs=1e-6)


def test_a_depth_allowance_keeps_the_top_rows_pad_on_its_plane_under_the_wash_line() -> None:
    # 5 cm would raise the edge on the shape 13.8 mm above the target's top, past the line.
    front = _leaning_plane(0.0)
    plan = plan_stations(front, RAIL, _allowing(0.05), PAD_M)
    for height_m in _top_edges_in_contact_m(plan, 0.0):
        assert height_m == pytest.approx(front.wash_line_m - WASH_LINE_GUARD_M, abs=1e-9)


def test_with_a_depth_allowance_the_outer_pads_reach_the_target_sides_that_much_deeper() -> None:
    # The cab curves back to its sides: a pad pressed deeper lands further in.
    plan = plan_stations(CAB, RAIL, _allowing(ALLOWANCE_M), PAD_M)
    last = max(patch.column for patch in plan.patches)
    for patch in plan.patches:
        if patch.column not in (0, last):
            continue
        vertices = patch.raster.vertices_uv_m
        outer = vertices[np.argmin(vertices[:, 0])] if patch.column == 0 else vertices.max(0)
        side = -1.0 if patch.column == 0 else 1.0
        edge_uv = outer + np.array([side * 0.5 * PAD_M, 0.0])
        depth_m = coarse_depth_m(CAB, patch.plane, edge_uv) + ALLOWANCE_M
        u_m = CAB.plane.to_plane(patch.plane.to_world(edge_uv[0], edge_uv[1], depth_m))[0]
        target_u_m = plan.target.u_min_m if patch.column == 0 else plan.target.u_max_m
        assert side * (u_m - target_u_m) >= -1e-3  # 8.7 mm short without the allowance


def test_a_depth_allowance_raises_the_top_pass_alone() -> None:
    # The passes below it keep their levels, and with them where they meet the front's features
    # (the windscreen's lower edge). Limits the widened patches fit as well as the others (the
    # default 0.6 m x 0.4 m would take a column and a row more).
    limits = PatchLimits(max_width_m=0.65, max_height_m=0.78)
    plain = plan_stations(CAB, RAIL, TASK, PAD_M, limits)
    allowing = plan_stations(CAB, RAIL, _allowing(ALLOWANCE_M), PAD_M, limits)
    for before, after in zip(plain.patches, allowing.patches, strict=True):
        levels_before = np.unique(before.raster.vertices_uv_m[:, 1])
        levels_after = np.unique(after.raster.vertices_uv_m[:, 1])
        if before.row == 0:
            assert levels_after[-1] > levels_before[-1] + 1e-3
            assert levels_after[:-1] == pytest.approx(levels_before[:-1], abs=1e-9)
        else:
            assert levels_after == pytest.approx(levels_before, abs=1e-12)
