"""``robot.base_pos_m: auto``: the arm's base placed where it reaches the patch best.

The places tried are a grid over the box ``robot.base_search_min_m`` to ``_max_m`` (a floor
rectangle and a range of pedestal heights), ``robot.base_search_step_m`` apart. From each, the
patch's start pose and raster walk are searched as for a fixed base
(``reach.patch_placement``); a place whose walk fails ``check_placement`` is out. Of the rest,
those whose joint torques hold the contact wrench with ``TORQUE_MARGIN_FRACTION`` of every
limit to spare come first, then the largest least joint margin (beyond pi it counts as pi),
then the largest torque margin, then the order of the grid.

The torques that hold the wrench are the static ones at every sample of the walk
(``arm.holding``).
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

import numpy as np

from cabclean.arm.holding import TORQUE_MARGIN_FRACTION, holding_torque_margin
from cabclean.arm.placement import PlacementError, check_placement, model_joint_name
from cabclean.arm.reach import arm_on_base, contact_wrench, patch_placement
from cabclean.config import TrialConfig
from cabclean.job import PatchJob


class BasePlacement(NamedTuple):
    """The base chosen and what made it so."""

    base_m: np.ndarray  # (3,) world
    margin_rad: float  # the least joint margin to its limits along the raster
    torque_margin: float  # the least (limit - |tau|) / limit holding the contact wrench
    torque_joint: str  # where that is least
    tried: int  # places in the box
    reaching: int  # of them, those that reach the whole raster within the margins

    def sentence(self) -> str:
        x, y, z = self.base_m.tolist()
        return (
            f"robot.base_pos_m: auto: the base at ({x:.3f}, {y:.3f}, {z:.3f}) m, of "
            f"{self.reaching} of {self.tried} places that reach the patch; least joint margin "
            f"{self.margin_rad:.2f} rad, torque margin {100 * self.torque_margin:.0f} % "
            f"({self.torque_joint}) holding the contact wrench"
        )


def base_candidates_m(low_m: np.ndarray, high_m: np.ndarray, step_m: float) -> np.ndarray:
    """The grid over the box from ``low_m`` to ``high_m``, ``step_m`` apart along each axis from
    the low corner, x slowest: (k, 3)."""
    axes = [
        low + step_m * np.arange(math.floor((high - low) / step_m + 1e-9) + 1)
        for low, high in zip(low_m, high_m, strict=True)
    ]
    return np.array(list(itertools.product(*axes)), dtype=float).reshape(-1, 3)


def place_base(config: TrialConfig, patch: PatchJob) -> BasePlacement:
    """The base of ``robot.base_pos_m: auto`` for ``patch`` (the module's docstring);
    PlacementError naming the box when no place reaches the patch."""
    robot = config.robot
    candidates = base_candidates_m(
        np.array(robot.base_search_min_m), np.array(robot.base_search_max_m),
        robot.base_search_step_m,
    )  # fmt: skip
    found: list[tuple[tuple[bool, float, float], BasePlacement]] = []
    for base_m in candidates:
        arm = arm_on_base(config, base_m)
        try:
            placement = patch_placement(arm.model, arm.arm, arm.tool, patch, config)
            check_placement(placement)
        except PlacementError:
            continue
        torque_margin, joint = holding_torque_margin(
            arm.model, arm.arm, placement.reach.q_rad, contact_wrench(config, arm.tool),
            patch.prior.plane,
        )  # fmt: skip
        margin_rad = min(placement.reach.margin_rad, math.pi)
        key = (torque_margin >= TORQUE_MARGIN_FRACTION, margin_rad, torque_margin)
        joint_name = model_joint_name(arm.arm.joint_names[joint])
        found.append((key, BasePlacement(base_m, margin_rad, torque_margin, joint_name, 0, 0)))
    if not found:
        raise PlacementError(
            f"robot.base_pos_m: auto: none of the {len(candidates)} places from "
            f"robot.base_search_min_m {tuple(robot.base_search_min_m)} to _max_m "
            f"{tuple(robot.base_search_max_m)} reaches the patch; widen the box, change "
            "robot.home_q or shrink task.region"
        )
    best = max(found, key=lambda item: item[0])[1]  # the first of equals: the grid's order
    return best._replace(tried=len(candidates), reaching=len(found))
