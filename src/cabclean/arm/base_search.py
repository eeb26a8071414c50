"""``robot.base_pos_m: auto``: the arm's base placed where it reaches the patch best.

The places tried are a grid over the box ``robot.base_search_min_m`` to ``_max_m`` (a floor
rectangle and a range of pedestal heights), ``robot.base_search_step_m`` apart. From each, the
patch's start pose and raster walk are searched as for a fixed base
(``reach.patch_placement``); a place whose walk fails ``check_placement`` is out. Of the rest,
those whose joint torques hold the contact wrench with ``TORQUE_MARGIN_FRACTION`` of every
limit to spare come first, then the largest least joint margin (beyond pi it counts as pi),
then the largest torque margin, then the order of the grid.

The torques that hold the wrench are the static ones (Eq. 1 at rest): gravity, the set point's
push along the plane's normal and the pad's sliding friction across it, at every sample of the
walk, ``g + J_S^T (F n) + mu F |J_S^T e_u|`` in magnitude, on the arm's own model.
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

import mujoco
import numpy as np

from cabclean.arm.mjcf import ArmIndex
from cabclean.arm.placement import Placement, PlacementError, check_placement, model_joint_name
from cabclean.arm.reach import arm_on_base, patch_placement
from cabclean.config import TrialConfig
from cabclean.job import PatchJob
from cabclean.prior import ReferencePlane

TORQUE_MARGIN_FRACTION = 0.5  # a place holds the contact wrench with half of each limit spare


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
    robot, force_n = config.robot, config.task.force_n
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
            arm.model, arm.arm, placement, arm.tool.p_NS(force_n), force_n,
            config.tool.pad_friction * force_n, patch.prior.plane,
        )  # fmt: skip
        margin_rad = min(placement.reach.margin_rad, math.pi)
        key = (torque_margin >= TORQUE_MARGIN_FRACTION, margin_rad, torque_margin)
        found.append((key, BasePlacement(base_m, margin_rad, torque_margin, joint, 0, 0)))
    if not found:
        raise PlacementError(
            f"robot.base_pos_m: auto: none of the {len(candidates)} places from "
            f"robot.base_search_min_m {tuple(robot.base_search_min_m)} to _max_m "
            f"{tuple(robot.base_search_max_m)} reaches the patch; widen the box, change "
            "robot.home_q or shrink task.region"
        )
    best = max(found, key=lambda item: item[0])[1]  # the first of equals: the grid's order
    return best._replace(tried=len(candidates), reaching=len(found))


def holding_torque_margin(
    model: mujoco.MjModel,
    index: ArmIndex,
    placement: Placement,
    p_NS_m: np.ndarray,
    force_n: float,
    friction_n: float,
    plane: ReferencePlane,
) -> tuple[float, str]:
    """The least ``(limit - |tau|) / limit`` over the joints and the walk's samples of the
    static torques holding the contact wrench (the module's docstring), and its joint."""
    data = mujoco.MjData(model)
    site = index.flange_site
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    worst, worst_joint = math.inf, 0
    for q_rad in placement.reach.q_rad:
        data.qpos[index.qpos_adr] = q_rad
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_rne(model, data, 0, data.qfrc_bias)  # at rest: gravity alone
        p_0S = data.site_xpos[site] + data.site_xmat[site].reshape(3, 3) @ p_NS_m
        mujoco.mj_jac(model, data, jacp, jacr, p_0S, model.site_bodyid[site])
        J_S = jacp[:, index.dof_adr]
        push_nm = data.qfrc_bias[index.dof_adr] + force_n * (J_S.T @ plane.normal)
        tau_nm = np.abs(push_nm) + friction_n * np.abs(J_S.T @ plane.R_0P[:, 0])
        margins = (index.torque_limit_nm - tau_nm) / index.torque_limit_nm
        j = int(np.argmin(margins))
        if margins[j] < worst:
            worst, worst_joint = float(margins[j]), j
    return worst, model_joint_name(index.joint_names[worst_joint])
