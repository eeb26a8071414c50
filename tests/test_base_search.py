"""``robot.base_pos_m: auto``: the grid of places, the choice among them, and the plan's cell
set up at the place chosen."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cabclean.arm.base_search import base_candidates_m, place_base
from cabclean.arm.placement import PlacementError
from cabclean.cli.common import load_trial_config
from cabclean.config import ConfigError
from cabclean.planning.job import plan_job

ARM7 = Path(__file__).resolve().parents[1] / "configs/arm7_plane.yaml"
GOOD_M = (-1.0, 0.62, 0.80)  # arm7_plane.yaml's own base, from which it cleans the patch
OUT_OF_REACH_M = (-2.5, 0.62, 0.80)  # 2.5 m from the plane: a 1.02 m reach cannot touch it


def test_the_grid_spans_the_box_from_its_low_corner_x_slowest() -> None:
    grid = base_candidates_m(np.array([-1.0, 0.5, 0.2]), np.array([-0.8, 0.5, 0.45]), 0.1)
    expected = [[x, 0.5, z] for x in (-1.0, -0.9, -0.8) for z in (0.2, 0.3, 0.4)]
    np.testing.assert_allclose(grid, expected)


def _auto(low_m: tuple[float, ...], high_m: tuple[float, ...], step_m: float) -> list[str]:
    return [
        "robot.base_pos_m=auto", f"robot.base_search_min_m={list(low_m)}",
        f"robot.base_search_max_m={list(high_m)}", f"robot.base_search_step_m={step_m}",
    ]  # fmt: skip


def test_auto_takes_the_place_that_reaches_the_patch_and_the_cell_is_built_there() -> None:
    step_m = GOOD_M[0] - OUT_OF_REACH_M[0]  # two places: out of reach, then the good one
    config = load_trial_config(ARM7, _auto(OUT_OF_REACH_M, GOOD_M, step_m))
    cell_config, job = plan_job(config)
    np.testing.assert_allclose(cell_config.robot.base_pos_m, GOOD_M)
    assert job.base_placed is not None
    assert "the base at (-1.000, 0.620, 0.800) m, of 1 of 2 places" in job.base_placed


def test_auto_with_no_place_in_reach_names_the_box() -> None:
    config = load_trial_config(ARM7, _auto(OUT_OF_REACH_M, OUT_OF_REACH_M, 0.1))
    with pytest.raises(PlacementError, match=r"robot.base_pos_m: auto: none of the 1 places"):
        place_base(config, plan_job(config.model_copy(
            update={"robot": config.robot.model_copy(update={"base_pos_m": GOOD_M})}
        )).job.patches[0])  # fmt: skip


def test_auto_on_a_rail_is_refused_by_name() -> None:
    with pytest.raises(ConfigError, match="robot: Value error, base_pos_m auto places a fixed"):
        load_trial_config(None, ["robot.base_pos_m=auto", "robot.rail={}"])


def test_a_box_upside_down_is_refused_by_name() -> None:
    with pytest.raises(ConfigError, match="base_search_min_m lies above base_search_max_m"):
        load_trial_config(None, ["robot.base_search_min_m=[0, 0, 2]"])
