"""Recovery from a stop (issue 32, ``planning.recovery``): which stops a patch goes on after, a
retry while a place has tries left, then a skip past it, and the raster that goes on; then a
short patch over the fault table's 3 cm gap, where every pass snags, recovered from, and a
stop of the sensor that still ends the job."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.path import Path as Polygon
from test_trial import SMALL_PLANE  # a 0.35 m x 0.18 m patch of a plane: two passes

from cabclean.config import RecoveryConfig, RegionConfig, TaskConfig, load_config
from cabclean.metrics.coverage import CLEAN_BELOW, load_soil, region_cells
from cabclean.planning.raster import plan_raster
from cabclean.planning.recovery import (
    RETRY_SPEED_FACTOR,
    Place,
    RasterPath,
    Stop,
    next_action,
    skipped_stretch_m,
)
from cabclean.report import write_report
from cabclean.run_files import TrialResult
from cabclean.runner import run_trial

PAD_M = 0.1
TWO_TRIES = RecoveryConfig(tries=2, skip_m=0.05)
SNAG = "sideways force (a snag)"


def snag_at(along_m: float, phase: str = "sweep") -> Stop:
    return Stop(SNAG, phase, along_m)


@pytest.mark.parametrize(
    "kind", [SNAG, "force limit", "joint too fast", "contact lost", "torques saturated"]
)
def test_a_stop_in_the_sweep_for_a_limit_the_pad_met_is_retried(kind: str) -> None:
    action = next_action(Stop(kind, "sweep", 0.3), None, TWO_TRIES, PAD_M)
    assert action is not None and action.kind == "retry"


def test_a_stop_of_the_sensor_parted_from_the_torques_goes_on_from_there_spending_no_try() -> None:
    place = Place(0.3, 1, 0.45)
    action = next_action(Stop("force sensor disagrees", "sweep", 0.35), place, TWO_TRIES, PAD_M)
    assert action is not None and action.kind == "re-tare"
    assert action.resume_m == action.slow_until_m == 0.35 and action.back_to_m is None
    assert action.place == place


@pytest.mark.parametrize(
    "kind",
    [
        "sensor gives no fresh reading", "joint at its position limit", "wash line crossed",
        "driver stop: a late cycle", "interrupted", "region left", "no contact on approach",
        "time budget", None,
    ],
)  # fmt: skip
def test_a_stop_of_the_sensor_the_arm_the_rules_or_the_operator_ends_the_job(
    kind: str | None,
) -> None:
    assert next_action(Stop(kind, "sweep", 0.3), None, TWO_TRIES, PAD_M) is None


def test_a_force_in_a_free_move_ends_the_job() -> None:
    assert next_action(Stop("force limit", "move", 0.0), None, TWO_TRIES, PAD_M) is None


def test_with_no_tries_every_stop_ends_the_job() -> None:
    assert next_action(snag_at(0.3), None, RecoveryConfig(), PAD_M) is None


def test_a_retry_lands_half_a_pad_before_the_stop_and_sweeps_slow_to_the_skip_point() -> None:
    action = next_action(snag_at(0.3), None, TWO_TRIES, PAD_M)
    assert action is not None
    assert action.resume_m == pytest.approx(0.25)
    assert action.slow_until_m == pytest.approx(0.3 + PAD_M + 0.05)
    assert action.place == Place(0.3, 1, 0.45)


def test_the_second_try_comes_from_the_other_side_back_to_the_place() -> None:
    action = next_action(snag_at(0.31), Place(0.3, 1, 0.45), TWO_TRIES, PAD_M)
    assert action is not None and action.kind == "other side"
    assert (action.resume_m, action.back_to_m) == pytest.approx((0.45, 0.3))


def test_the_tries_spent_at_one_place_the_pad_skips_past_it() -> None:
    action = next_action(snag_at(0.32), Place(0.3, 2, 0.45), TWO_TRIES, PAD_M)
    assert action is not None and action.kind == "skip"
    assert action.resume_m == pytest.approx(0.3 + PAD_M + 0.05)
    assert skipped_stretch_m(action.place) == pytest.approx((0.3, 0.45))


def test_a_stop_on_the_way_back_from_the_other_side_narrows_the_skipped_stretch() -> None:
    on_the_way_back = Stop(SNAG, "sweep", 0.42, from_far_side=True)
    action = next_action(on_the_way_back, Place(0.3, 2, 0.45), TWO_TRIES, PAD_M)
    assert action is not None and action.kind == "skip" and action.resume_m == pytest.approx(0.45)
    assert skipped_stretch_m(action.place) == pytest.approx((0.3, 0.42))


def test_a_stop_past_the_skip_point_is_a_new_place_with_its_own_tries() -> None:
    action = next_action(snag_at(0.5), Place(0.3, 2, 0.45), TWO_TRIES, PAD_M)
    assert action is not None and action.kind == "retry"
    assert action.place == Place(0.5, 1, 0.65)


def test_a_stop_in_the_approach_is_retried_from_the_raster_start() -> None:
    action = next_action(Stop("joint too fast", "contact", 0.0), None, TWO_TRIES, PAD_M)
    assert action is not None and action.kind == "retry" and action.resume_m == 0.0


TASK = TaskConfig()
RASTER = plan_raster(RegionConfig(u_min_m=0.0, u_max_m=0.5, v_min_m=0.0, v_max_m=0.18), PAD_M,
                     0.2, "horizontal", 0.1, 0.5, 5.0)  # fmt: skip
# Two passes 0.4 m long (pad centres 0.05 to 0.45 m), 0.08 m apart: 0.88 m of path.


def test_the_rest_of_a_raster_starts_where_asked_and_keeps_its_passes() -> None:
    path = RasterPath(RASTER)
    assert path.length_m == pytest.approx(0.88)
    rest = path.rest(0.2, 0.2, TASK)
    assert rest is not None
    np.testing.assert_allclose(rest.vertices_uv_m[0], RASTER.vertices_uv_m[0] + [0.2, 0.0])
    np.testing.assert_allclose(rest.vertices_uv_m[1:], RASTER.vertices_uv_m[1:])
    assert rest.segment_pass.tolist() == RASTER.segment_pass.tolist()


def test_a_retry_raster_runs_at_the_slower_speed_up_to_the_skip_point_then_at_speed() -> None:
    rest = RasterPath(RASTER).rest(0.1, 0.3, TASK)
    assert rest is not None
    np.testing.assert_allclose(rest.vertices_uv_m[1], RASTER.vertices_uv_m[0] + [0.3, 0.0])
    assert rest.segment_speed_m_s[0] == pytest.approx(RETRY_SPEED_FACTOR * TASK.speed_m_s)
    assert rest.segment_speed_m_s[-1] == pytest.approx(TASK.speed_m_s)


def test_a_raster_back_from_the_other_side_runs_the_path_in_reverse_slower() -> None:
    back = RasterPath(RASTER).back(0.45, 0.3, TASK)  # from 0.05 m down the step, back up it
    assert back is not None
    np.testing.assert_allclose(back.vertices_uv_m, [[0.45, 0.08], [0.45, 0.13], [0.35, 0.13]])
    assert back.segment_pass.tolist() == [0, 0]  # a step is the pass it ends (plan_raster)
    assert back.segment_speed_m_s.max() <= RETRY_SPEED_FACTOR * TASK.speed_m_s


def test_nothing_is_left_of_a_raster_skipped_past_its_end() -> None:
    assert RasterPath(RASTER).rest(0.9, 0.9, TASK) is None


def test_the_path_length_of_the_raster_at_a_time_follows_its_reference() -> None:
    path = RasterPath(RASTER)
    assert path.along_m(RASTER.segment_start_s[1]) == pytest.approx(0.4)
    assert path.along_m(RASTER.duration_s) == pytest.approx(0.88)


def test_across_blended_corners_the_path_length_grows_steadily_at_the_references_speed() -> None:
    """Three passes, every inner corner blended but the region's two: the way along the path
    (the last segment's way less what it still has to go, plus the next one's) never falls
    and never leaps, sampled every millisecond, and reaches the vertices' path length."""
    region = RegionConfig(u_min_m=0.0, u_max_m=0.5, v_min_m=0.0, v_max_m=0.26)
    blended = plan_raster(region, PAD_M, 0.2, "horizontal", 0.1, 0.5, 5.0, turn_blend=1.0)
    assert len(blended.vertices_uv_m) == 6 and blended.blended
    path = RasterPath(blended)
    times_s = np.arange(0.0, blended.duration_s, 0.001)
    along_m = np.array([path.along_m(float(t)) for t in times_s])
    steps_m = np.diff(along_m)
    assert steps_m.min() >= -1e-12
    assert steps_m.max() <= 2 * 0.1 * 0.001  # two segments' shares at 0.1 m/s at most
    assert path.along_m(blended.duration_s) == pytest.approx(path.length_m)


def test_a_skipped_stretch_across_a_turn_is_one_strip_a_pad_wide_per_straight_piece() -> None:
    outlines = RasterPath(RASTER).stretch_outlines_uv_m(0.35, 0.45, 0.05)
    assert len(outlines) == 2
    np.testing.assert_allclose(outlines[0], [[0.4, 0.08], [0.45, 0.08], [0.45, 0.18], [0.4, 0.18]])


GAP = [*SMALL_PLANE, "output.images=false", "surface.gap_width_m=0.03"]  # at u 0.60-0.63 m


@pytest.fixture(scope="module")
def gap_trial(tmp_path_factory: pytest.TempPathFactory) -> TrialResult:
    config = load_config(None, [*GAP, "task.recovery.tries=1"])
    return run_trial(config, tmp_path_factory.mktemp("gap"), progress=False)


def test_a_patch_that_snags_in_a_gap_on_every_pass_completes_with_skips(
    gap_trial: TrialResult,
) -> None:
    assert gap_trial.status == "completed_with_skips", gap_trial.abort_reason
    assert gap_trial.metrics["status"] == "completed_with_skips"
    assert gap_trial.metrics["patches"][0]["status"] == "completed_with_skips"


def test_each_pass_over_the_gap_is_retried_once_then_skipped(gap_trial: TrialResult) -> None:
    events = gap_trial.metrics["recoveries"]["events"]
    assert [event["action"] for event in events] == ["retry", "skip"] * 2
    assert [event["pass"] for event in events] == [0, 0, 1, 1]
    assert {event["cause"] for event in events} == {"sideways force (a snag)"}


def test_the_soil_left_soiled_lies_in_the_skipped_stretches(gap_trial: TrialResult) -> None:
    skipped = gap_trial.metrics["skipped"]
    stretch_m = PAD_M + 0.03  # from the stopped pad's centre to the landing pad's (skip_m 3 cm)
    assert skipped["area_m2"] == pytest.approx(2 * stretch_m * PAD_M, rel=1e-3)
    rows, cols = np.nonzero(soil_left(gap_trial))
    soil = load_soil(gap_trial.out_dir / "soil.npz")
    cells_uv_m = np.column_stack([
        soil.u0_m + (cols + 0.5) * soil.cell_m, soil.v0_m + (rows + 0.5) * soil.cell_m
    ])  # fmt: skip
    inside = np.zeros(len(cells_uv_m), dtype=bool)
    for area in skipped["areas"]:
        for outline in area["outlines_uv_m"]:
            inside |= Polygon(outline).contains_points(cells_uv_m, radius=0.01)
    assert len(cells_uv_m) > 0 and inside.all()


def test_the_area_no_pad_reached_bounds_the_soil_left(gap_trial: TrialResult) -> None:
    # The two passes overlap by 2 cm, where each one's neighbour wipes its skipped stretch.
    cell_m = load_soil(gap_trial.out_dir / "soil.npz").cell_m
    left_m2 = np.sum(soil_left(gap_trial)) * cell_m**2
    expected_m2 = gap_trial.metrics["skipped"]["left_m2"]
    assert expected_m2 == pytest.approx(2 * 0.03 * PAD_M, rel=1e-3)
    assert 0.6 * expected_m2 <= left_m2 <= expected_m2 + 1e-9


def test_the_report_lists_each_skipped_stretch_for_a_person_to_finish(
    gap_trial: TrialResult,
) -> None:
    page = write_report(gap_trial.out_dir, gap_trial.metrics).read_text()
    section = page[page.index("For a person to check and finish") :]
    listed = section[: section.index("</table>")]
    assert "2 stretches the pad could not pass" in section
    assert listed.count("the pad snagged") == 2


def soil_left(trial: TrialResult) -> np.ndarray:
    """The soil map's cells over the patch left with half their ink or more."""
    soil = load_soil(trial.out_dir / "soil.npz")
    target = RegionConfig(**trial.metrics["patches"][0]["area"])
    return region_cells(soil, target) & (soil.remaining >= CLEAN_BELOW)


def test_a_stop_of_the_sensor_still_ends_the_job_with_tries_left(tmp_path: Path) -> None:
    sensor_lost = ["faults.dropout_s=0.3", "faults.dropout_mode=nan", "task.recovery.tries=2"]
    config = load_config(None, [*SMALL_PLANE, "output.images=false", *sensor_lost])
    result = run_trial(config, tmp_path, progress=False)
    assert result.status == "aborted"
    assert "no fresh F/T sensor data" in (result.abort_reason or "")
    assert result.metrics["recoveries"]["count"] == 0
