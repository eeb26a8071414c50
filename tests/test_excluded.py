"""Panel gaps the robot was told of, excluded from the target: their area and the coverage judged
on the cleanable rest (issue 30, item 4)."""

from __future__ import annotations

import numpy as np
import pytest

from cabclean.config import RegionConfig, load_config
from cabclean.log import TrialLog
from cabclean.metrics.coverage import SoilRecord, covered_fraction, widest_gap_m
from cabclean.metrics.excluded import ExcludedStrips, excluded_strips, strips_area_m2
from cabclean.metrics.job import job_block
from cabclean.metrics.score import soil_blocks
from cabclean.planning.job import plan_job
from cabclean.report.plots import draw_excluded, new_figure
from cabclean.stack import log_meta

REGION = RegionConfig(u_min_m=0.2, u_max_m=1.0, v_min_m=0.6, v_max_m=1.6)
CELL_M = 0.005
WIDTH_M = 0.008


def soil_left_in(strips: ExcludedStrips, region: RegionConfig = REGION) -> SoilRecord:
    """A soil map of ``region`` cleaned everywhere but in ``strips``, where the ink stays."""
    rows = round((region.v_max_m - region.v_min_m) / CELL_M)
    cols = round((region.u_max_m - region.u_min_m) / CELL_M)
    u_m = region.u_min_m + (np.arange(cols) + 0.5) * CELL_M
    v_m = region.v_min_m + (np.arange(rows) + 0.5) * CELL_M
    remaining = strips.contains(u_m[None, :], v_m[:, None]).astype(float)
    return SoilRecord(
        remaining, np.ones_like(remaining), remaining < 0.5, CELL_M, region.u_min_m,
        region.v_min_m,
    )  # fmt: skip


def meta_of(strips: ExcludedStrips) -> dict[str, object]:
    return {
        "region": REGION.model_dump(),
        "excluded": {
            "panel_gap_u_m": list(strips.u_m), "panel_gap_v_m": list(strips.v_m),
            "panel_gap_width_m": strips.width_m,
        },
    }  # fmt: skip


def test_a_vertical_gap_across_the_target_excludes_its_width_times_the_targets_height() -> None:
    strips = ExcludedStrips(u_m=(0.6,), width_m=WIDTH_M)
    assert strips_area_m2(strips, REGION) == pytest.approx(WIDTH_M * 1.0, rel=1e-12)


def test_a_gap_past_the_targets_edge_counts_only_within_it() -> None:
    """A gap centred on the target's side counts half its width; one beyond it, nothing."""
    on_edge = ExcludedStrips(u_m=(1.0,), width_m=WIDTH_M)
    beyond = ExcludedStrips(v_m=(1.7,), width_m=WIDTH_M)
    assert strips_area_m2(on_edge, REGION) == pytest.approx(0.5 * WIDTH_M * 1.0, rel=1e-12)
    assert strips_area_m2(beyond, REGION) == 0.0


def test_crossing_and_overlapping_gaps_are_counted_once_as_a_fine_grid_counts_them() -> None:
    """Two vertical gaps, two overlapping horizontal ones: the closed form against 1 mm cells."""
    strips = ExcludedStrips(u_m=(0.4, 0.8), v_m=(1.0, 1.004), width_m=WIDTH_M)
    step_m = 0.0001
    u_m = np.arange(REGION.u_min_m + 0.5 * step_m, REGION.u_max_m, step_m)
    v_m = np.arange(REGION.v_min_m + 0.5 * step_m, REGION.v_max_m, step_m)
    counted_m2 = strips.contains(u_m[None, :], v_m[:, None]).sum() * step_m**2
    assert strips_area_m2(strips, REGION) == pytest.approx(counted_m2, rel=1e-3)


def test_coverage_is_judged_on_the_cleanable_cells() -> None:
    """The ink left in the gaps fails the whole target, and not its cleanable part."""
    strips = ExcludedStrips(u_m=(0.6,), v_m=(1.2,), width_m=WIDTH_M)
    soil = soil_left_in(strips)
    assert covered_fraction(soil, REGION) < 0.99
    assert covered_fraction(soil, REGION, strips) == 1.0
    assert widest_gap_m(soil, REGION) == 2 * CELL_M  # two columns' centres within 4 mm of 0.6
    assert widest_gap_m(soil, REGION, strips) == 0.0


def test_the_coverage_block_reports_the_excluded_area_beside_the_covered_fraction() -> None:
    strips = ExcludedStrips(u_m=(0.6,), width_m=WIDTH_M)
    log = TrialLog({"phase": np.zeros(1)}, meta_of(strips))
    coverage, cleanliness, _ = soil_blocks(log, soil_left_in(strips))
    assert coverage["excluded_m2"] == pytest.approx(WIDTH_M * 1.0, rel=1e-12)
    assert coverage["covered_fraction"] == 1.0 and cleanliness["removed_fraction"] == 1.0


def test_a_log_without_excluded_features_reports_no_excluded_area() -> None:
    log = TrialLog({"phase": np.zeros(1)}, {"region": REGION.model_dump()})
    coverage, _, _ = soil_blocks(log, soil_left_in(ExcludedStrips()))
    assert "excluded_m2" not in coverage and coverage["covered_fraction"] == 1.0


def test_the_area_cleaned_is_the_covered_share_of_the_cleanable_area() -> None:
    strips = ExcludedStrips(u_m=(0.6,), width_m=WIDTH_M)
    columns = {"phase": np.zeros(4), "t_s": np.arange(4.0), "pz_m": np.ones(4)}
    log = TrialLog(columns, meta_of(strips))
    assert job_block(log, [], 1.0)["cleaned_area_m2"] == pytest.approx(0.8 - WIDTH_M, rel=1e-12)


def test_the_told_gaps_are_the_logs_excluded_strips() -> None:
    told = [
        "task.scope=patch", "prior.panel_gap_u_m=[0.6]", "prior.panel_gap_v_m=[1.5]",
        "prior.panel_gap_width_m=0.008",
    ]  # fmt: skip
    config = load_config(None, told)
    meta = log_meta(config, plan_job(config).job, ())
    assert excluded_strips(meta) == ExcludedStrips((0.6,), (1.5,), 0.008)
    default = load_config(None, ["task.scope=patch"])
    assert "excluded" not in log_meta(default, plan_job(default).job, ())


def test_the_report_hatches_each_excluded_strip_with_the_area_in_its_legend() -> None:
    strips = ExcludedStrips(u_m=(0.4, 0.8), v_m=(1.2,), width_m=WIDTH_M)
    axes = new_figure(4.0, 3.0).subplots()
    draw_excluded(axes, meta_of(strips))
    hatched = [patch for patch in axes.patches if patch.get_hatch()]
    labels = [patch.get_label() for patch in hatched if not patch.get_label().startswith("_")]
    assert len(hatched) == 3
    assert labels == [f"excluded, {strips_area_m2(strips, REGION):.4f} m²"]
