"""Whether the arm's torques hold the contact wrench: the static torques of a posture in contact.

At rest in contact (Eq. 1 with the joint rates zero) the joints carry gravity, the set point's
push along the plane's normal and the pad's sliding friction across it, along the pass (the
plane's u axis): ``|g + J_S^T (F n)| + mu F |J_S^T e_u|`` per joint, on the arm's own model.
Its margin to each joint's torque limit, ``(limit - |tau|) / limit``, ranks a base's places
(``arm.base_search``) and a patch's start poses (``arm.placement.place_arm``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

from cabclean.arm.mjcf import ArmIndex
from cabclean.prior import ReferencePlane

TORQUE_MARGIN_FRACTION = 0.5  # a posture holds the contact wrench with half of each limit spare


class ContactWrench(NamedTuple):
    """The wrench the pad presses with: the set point at S, its friction along the pass."""

    p_NS_m: np.ndarray  # (3,) S in flange coordinates, where the force acts
    force_n: float  # along the plane's normal, into the surface
    friction_n: float  # the pad's sliding friction, along the plane's u axis


def holding_torque_margin(
    model: mujoco.MjModel,
    index: ArmIndex,
    walk_q_rad: np.ndarray,
    wrench: ContactWrench,
    plane: ReferencePlane,
) -> tuple[float, int]:
    """The least ``(limit - |tau|) / limit`` over the joints and the postures ``walk_q_rad``
    (k, n) of the static torques holding ``wrench`` (the module's docstring), and its joint's
    place in ``index``."""
    data = mujoco.MjData(model)
    site = index.flange_site
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    worst, worst_joint = math.inf, 0
    for q_rad in walk_q_rad:
        data.qpos[index.qpos_adr] = q_rad
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_rne(model, data, 0, data.qfrc_bias)  # at rest: gravity alone
        p_0S = data.site_xpos[site] + data.site_xmat[site].reshape(3, 3) @ wrench.p_NS_m
        mujoco.mj_jac(model, data, jacp, jacr, p_0S, model.site_bodyid[site])
        J_S = jacp[:, index.dof_adr]
        push_nm = data.qfrc_bias[index.dof_adr] + wrench.force_n * (J_S.T @ plane.normal)
        tau_nm = np.abs(push_nm) + wrench.friction_n * np.abs(J_S.T @ plane.R_0P[:, 0])
        margins = (index.torque_limit_nm - tau_nm) / index.torque_limit_nm
        j = int(np.argmin(margins))
        if margins[j] < worst:
            worst, worst_joint = float(margins[j]), j
    return worst, worst_joint
