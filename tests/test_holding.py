"""The static torques that hold the contact wrench (``arm.holding``), and the start pose they rank.

The torques are checked against an independent account: the derivative of the arm's potential
energy and the virtual work of the push, both by finite differences of the forward kinematics
(no Jacobian, no inverse dynamics).
"""

from __future__ import annotations

import mujoco
import numpy as np

from cabclean.arm.holding import ContactWrench, holding_torque_margin
from cabclean.arm.placement import IKResult, Placement, ReachReport, _best
from cabclean.arm.reach import arm_on_base, home_q
from cabclean.config import load_config
from cabclean.prior import vertical_plane

GRAVITY_M_S2 = 9.81
STEP_RAD = 1e-6


def _potential_j_and_point_m(arm, q_rad: np.ndarray, p_NS_m: np.ndarray):
    data = mujoco.MjData(arm.model)
    data.qpos[arm.arm.qpos_adr] = q_rad
    mujoco.mj_kinematics(arm.model, data)
    site = arm.arm.flange_site
    height_m = data.xipos[:, 2]  # every body's centre of mass
    potential_j = float(np.sum(arm.model.body_mass * GRAVITY_M_S2 * height_m))
    point_m = data.site_xpos[site] + data.site_xmat[site].reshape(3, 3) @ p_NS_m
    return potential_j, point_m


def test_the_holding_torques_are_the_potentials_slope_plus_the_pushs_virtual_work() -> None:
    config = load_config(None, [])
    arm = arm_on_base(config, np.array([-0.8, 0.0, 1.0]))
    q_rad = home_q(arm.model, arm.arm, config) + np.array([0.1, -0.2, 0.3, -0.1, 0.2, 0.4])
    plane = vertical_plane()
    wrench = ContactWrench(np.array([0.0, 0.0, 0.25]), 20.0, 0.0)
    expected_nm = np.zeros(q_rad.size)
    for j in range(q_rad.size):
        dq = np.zeros(q_rad.size)
        dq[j] = STEP_RAD
        v_hi, p_hi = _potential_j_and_point_m(arm, q_rad + dq, wrench.p_NS_m)
        v_lo, p_lo = _potential_j_and_point_m(arm, q_rad - dq, wrench.p_NS_m)
        gravity_nm = (v_hi - v_lo) / (2 * STEP_RAD)
        push_nm = wrench.force_n * plane.normal @ (p_hi - p_lo) / (2 * STEP_RAD)
        expected_nm[j] = gravity_nm + push_nm
    limits_nm = arm.arm.torque_limit_nm
    expected_margin = np.min((limits_nm - np.abs(expected_nm)) / limits_nm)
    margin, joint = holding_torque_margin(arm.model, arm.arm, q_rad[None, :], wrench, plane)
    assert abs(margin - expected_margin) < 1e-6
    assert joint == int(np.argmin((limits_nm - np.abs(expected_nm)) / limits_nm))


def _walk(margin_rad: float, q_rad: np.ndarray) -> Placement:
    start = IKResult(q_rad, 0.0, 0.0, True, 0.1)
    reach = ReachReport(
        joint_names=("a", "b"), uvd_m=np.zeros((1, 3)), q_rad=q_rad[None, :],
        min_margin_rad=np.array([margin_rad, 3.0]), min_margin_uvd_m=np.zeros((2, 3)),
        min_manipulability=0.1, failure=None,
    )  # fmt: skip
    return Placement(start, reach, 2)


def test_a_start_pose_that_holds_the_wrench_beats_a_wider_margin_that_does_not() -> None:
    wide, holding = _walk(1.5, np.array([0.0, 0.0])), _walk(0.5, np.array([1.0, 1.0]))
    home_rad = np.zeros(2)
    assert _best([wide, holding], home_rad) is wide  # not asked: the margin decides
    assert _best([wide, holding], home_rad, [False, True]) is holding
    assert _best([wide, holding], home_rad, [False, False]) is wide  # none holds: as before
