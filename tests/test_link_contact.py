"""The arm's links on the vehicle: the log's ``true_link_force_n`` against MuJoCo's contacts.

The tool's own contact sensor (``true_f*``) counts the tool alone; a link pressing on the cab
must show in a column of its own. The check moves the true surface through the arm's upper
arm in its start pose and sums MuJoCo's contacts between the surface and every arm geom
outside the tool, on its own.
"""

from __future__ import annotations

import mujoco
import numpy as np

from cabclean.arm.mjcf import ARM_PREFIX
from cabclean.config import load_config
from cabclean.planning.job import plan_job
from cabclean.sim.contact import links_force_n
from cabclean.sim.scene import SURFACE_GEOM, build_cell
from cabclean.sim.tool import TOOL_BODY

PATCH = ["task.scope=patch"]
OVERLAP_M = 0.02  # how far the surface is moved into the elbow's cylinder


def _in_tool(model: mujoco.MjModel) -> np.ndarray:
    """(ngeom,) the geoms of the tool's subtree."""
    tool = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, ARM_PREFIX + TOOL_BODY)
    in_tool = np.zeros(model.nbody, dtype=bool)
    for body in range(model.nbody):  # parents come before children
        in_tool[body] = body == tool or (body > 0 and in_tool[model.body_parentid[body]])
    return in_tool[model.geom_bodyid]


def _link_contacts_force(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Sum of the forces the arm's geoms outside the tool exert on the surface, world frame."""
    surface = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, SURFACE_GEOM)
    arm_body = np.array(
        [
            (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "").startswith(ARM_PREFIX)
            for b in range(model.nbody)
        ]
    )
    link = arm_body[model.geom_bodyid] & ~_in_tool(model)
    total, wrench = np.zeros(3), np.zeros(6)
    for i in range(data.ncon):
        g1, g2 = data.contact.geom1[i], data.contact.geom2[i]
        if not ((g1 == surface and link[g2]) or (g2 == surface and link[g1])):
            continue
        mujoco.mj_contactForce(model, data, i, wrench)
        on_geom2 = data.contact.frame[i].reshape(3, 3).T @ wrench[:3]
        total += on_geom2 if g2 == surface else -on_geom2
    return total


def test_link_force_is_the_sum_of_the_links_contacts_on_the_surface() -> None:
    config = load_config(None, PATCH)
    cell = build_cell(*plan_job(config))
    model = cell.model
    data = mujoco.MjData(model)
    data.qpos[cell.arm.qpos_adr] = cell.start_q_rad
    mujoco.mj_kinematics(model, data)
    elbow = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, ARM_PREFIX + "upper_arm_elbow_col")
    x, y, z = data.geom_xpos[elbow]
    radius_m = model.geom_size[elbow, 0]
    depth_m = float(cell.surface.depth(np.array(y), np.array(z)))  # the plane x = 0: u y, v z
    surface = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, SURFACE_GEOM)
    model.geom_pos[surface, 0] -= depth_m - (x + radius_m - OVERLAP_M)
    cell.place_cell_planes(data)
    mujoco.mj_forward(model, data)
    expected = _link_contacts_force(model, data)
    assert np.linalg.norm(expected) > 1.0  # the elbow presses on the surface
    logged = links_force_n(data.sensordata, cell.link_force_adr)
    assert abs(logged - np.linalg.norm(expected)) < 1e-9 * max(1.0, logged)


def test_link_force_is_zero_in_the_start_pose_off_the_surface() -> None:
    config = load_config(None, PATCH)
    cell = build_cell(*plan_job(config))
    data = mujoco.MjData(cell.model)
    data.qpos[cell.arm.qpos_adr] = cell.start_q_rad
    cell.place_cell_planes(data)
    mujoco.mj_forward(cell.model, data)
    assert len(cell.link_force_adr) == 7  # the UR10e's base, shoulder, three links, two wrists
    assert links_force_n(data.sensordata, cell.link_force_adr) == 0.0
