"""The cleaning tool built onto the arm's flange: F/T sensor, shaft and a sponge of sprung cells.

Frames of the paper's Fig. 3: the tool body starts at the sensor frame F (site ``ft``); the pad's
cells hang below the backing plate on spring-damper slide joints along the tool axis z, so the
sponge is a few kN/m soft although MuJoCo's contacts are stiff (docs/design.md, physics notes).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from cabclean.arm.tool import FLANGE_SITE
from cabclean.config import FaultConfig, ToolConfig
from cabclean.control.identification import PayloadEstimate
from cabclean.sim.surfaces import CONTACT_SOLIMP

PAD_CELL_PREFIX = "pad_cell"  # the name of each of the pad's sprung cells, and its geoms'

SENSOR_SITE = "ft"  # frame F
FORCE_SENSOR = "ft_force"
TORQUE_SENSOR = "ft_torque"
FLANGE_FORCE_SENSOR = "flange_force"  # a sensor at the flange N (a UR's built-in)
FLANGE_TORQUE_SENSOR = "flange_torque"
TOOL_BODY = "tool"
COLLIDES_WITH_SURFACE = {"contype": 2, "conaffinity": 1}  # the surface is contype 1, conaffinity 2
VISUAL_ONLY = {"contype": 0, "conaffinity": 0}
SPONGE_RGBA = (0.95, 0.8, 0.25, 1.0)
STEEL_RGBA = (0.55, 0.57, 0.6, 1.0)


@dataclass(frozen=True)
class PadLayout:
    """Where the cells sit on the pad face (tool x, y) and how big each is."""

    centres_xy_m: np.ndarray  # (cells, 2)
    cell_side_m: float
    contact_radius_m: float

    @classmethod
    def from_config(cls, tool: ToolConfig) -> PadLayout:
        n = tool.pad_cells
        side = tool.pad_width_m / n
        offsets = (np.arange(n) - (n - 1) / 2) * side
        xs, ys = np.meshgrid(offsets, offsets, indexing="ij")
        centres = np.column_stack([xs.ravel(), ys.ravel()])
        return cls(centres, side, min(0.4 * side, 0.45 * tool.pad_thickness_m))


def cell_name(index: int) -> str:
    return f"{PAD_CELL_PREFIX}{index}"


def contact_geom_name(index: int) -> str:
    return f"{cell_name(index)}_contact"


def touch_sensor_name(index: int) -> str:
    return f"pad_touch{index}"


def add_tool(
    spec: mujoco.MjSpec,
    flange_body: mujoco.MjsBody,
    flange_pos: np.ndarray,
    flange_quat: np.ndarray,
    tool: ToolConfig,
    payload_kg: float = 0.0,
    cells_meet_surface: bool = True,
    flange_sensor: bool = False,
) -> PadLayout:
    """Mount sensor, shaft and sponge on the flange; add the F/T and per-cell touch sensors.

    ``payload_kg`` is an unmodelled mass on the tool (a fault): the controller's tool model does
    not know it. Without ``cells_meet_surface`` the cells' spheres collide with nothing by
    their collision bits, and meet the surface only through the pairs ``sim.contact`` adds.
    ``flange_sensor`` adds a force and torque sensor at the flange too, which read what the
    arm's last link carries: the housing, the tool and the contact.
    """
    housing = flange_body.add_body(name="ft_housing", pos=flange_pos, quat=flange_quat)
    housing.add_site(name=FLANGE_SITE, size=[0.008, 0, 0])
    housing.add_geom(
        name="ft_housing_geom", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.045, 0.5 * tool.sensor_thickness_m, 0], pos=[0, 0, 0.5 * tool.sensor_thickness_m],
        mass=tool.sensor_mass_kg, rgba=STEEL_RGBA, group=1, **VISUAL_ONLY,
    )  # fmt: skip

    body = housing.add_body(name=TOOL_BODY, pos=[0, 0, tool.sensor_thickness_m])
    body.add_site(name=SENSOR_SITE, size=[0.01, 0, 0])
    shaft_half_m = 0.5 * tool.shaft_length_m
    plate_half_m = 0.5 * tool.pad_width_m
    body.add_geom(
        name="tool_shaft", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.02, shaft_half_m, 0],
        pos=[0, 0, shaft_half_m], mass=tool.tool_mass_kg, rgba=STEEL_RGBA, group=1,
        **COLLIDES_WITH_SURFACE,
    )  # fmt: skip
    body.add_geom(
        name="tool_plate", type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[plate_half_m, plate_half_m, 0.004], pos=[0, 0, tool.shaft_length_m - 0.004],
        mass=0.0, rgba=STEEL_RGBA, group=1, **VISUAL_ONLY,
    )  # fmt: skip
    if payload_kg > 0:
        body.add_geom(
            name="payload", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.02, 0.02],
            pos=[0.03, 0.0, shaft_half_m], mass=payload_kg, rgba=(0.8, 0.1, 0.1, 1), group=1,
            **VISUAL_ONLY,
        )  # fmt: skip

    layout = PadLayout.from_config(tool)
    cells = len(layout.centres_xy_m)
    cell_stiffness = tool.pad_stiffness_n_m / cells
    cell_damping = tool.pad_damping_ns_m / cells
    radius = layout.contact_radius_m
    sphere_bits = COLLIDES_WITH_SURFACE if cells_meet_surface else VISUAL_ONLY
    half_side = 0.5 * layout.cell_side_m
    for index, (x, y) in enumerate(layout.centres_xy_m):
        cell = body.add_body(name=cell_name(index), pos=[x, y, tool.shaft_length_m])
        joint = cell.add_joint(
            name=f"{cell_name(index)}_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1],
            range=[-0.8 * tool.pad_thickness_m, 0.2 * tool.pad_thickness_m],
        )  # fmt: skip
        joint.stiffness[0] = cell_stiffness
        joint.damping[0] = cell_damping
        cell.add_geom(
            name=contact_geom_name(index), type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[radius, 0, 0], pos=[0, 0, tool.pad_thickness_m - radius],
            mass=0.0, friction=[tool.pad_friction, 0.005, 0.0001], solimp=CONTACT_SOLIMP,
            rgba=SPONGE_RGBA, group=3, **sphere_bits,
        )  # fmt: skip
        cell.add_geom(
            name=f"{cell_name(index)}_visual", type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.95 * half_side, 0.95 * half_side, 0.5 * tool.pad_thickness_m],
            pos=[0, 0, 0.5 * tool.pad_thickness_m], mass=tool.pad_cell_mass_kg, rgba=SPONGE_RGBA,
            group=2,
            **VISUAL_ONLY,
        )  # fmt: skip
        cell.add_site(
            name=f"{cell_name(index)}_touch", type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[half_side, half_side, radius * 1.5], pos=[0, 0, tool.pad_thickness_m - radius],
        )  # fmt: skip
        spec.add_sensor(
            name=touch_sensor_name(index), type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{cell_name(index)}_touch",
        )  # fmt: skip
    spec.add_sensor(
        name=FORCE_SENSOR,
        type=mujoco.mjtSensor.mjSENS_FORCE,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname=SENSOR_SITE,
    )
    spec.add_sensor(
        name=TORQUE_SENSOR,
        type=mujoco.mjtSensor.mjSENS_TORQUE,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname=SENSOR_SITE,
    )
    if flange_sensor:
        for name, kind in (
            (FLANGE_FORCE_SENSOR, mujoco.mjtSensor.mjSENS_FORCE),
            (FLANGE_TORQUE_SENSOR, mujoco.mjtSensor.mjSENS_TORQUE),
        ):
            spec.add_sensor(
                name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=FLANGE_SITE
            )
    return layout


def carried_load(
    model: mujoco.MjModel, data: mujoco.MjData, prefix: str
) -> tuple[float, np.ndarray]:
    """What the world's F/T sensor carries: the mass of the tool body and all it holds (the
    sponge's cells, a payload) and its centre of mass in F (the tool body's frame), at the
    state ``data`` holds (positions propagated); ``prefix``: the arm's in the cell."""
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, prefix + TOOL_BODY)
    R_0F = data.xmat[body].reshape(3, 3)
    com_F = R_0F.T @ (data.subtree_com[body] - data.xpos[body])
    return float(model.body_subtreemass[body]), com_F


def identification_metrics(
    found: PayloadEstimate | None, true_mass_kg: float, true_com_F: np.ndarray,
    faults: FaultConfig,
) -> dict[str, Any]:  # fmt: skip
    """``metrics.json``'s ``identification``: what the start-up poses found against the truth
    (``carried_load``; the bias is ``faults.force_bias_n`` along z, its drift left out)."""
    true_bias_F = np.array([0.0, 0.0, faults.force_bias_n, 0.0, 0.0, 0.0])
    truth = {
        "true_mass_kg": round(true_mass_kg, 5),
        "true_com_F_m": np.round(true_com_F, 5).tolist(),
        "true_bias_F": true_bias_F.tolist(),
    }
    if found is None:
        return {"found": False, **truth}
    return {
        **found.metrics(),
        "mass_error_kg": round(found.mass_kg - true_mass_kg, 5),
        "com_error_m": round(float(np.linalg.norm(found.com_F - true_com_F)), 5),
        "bias_error_n": round(float(np.linalg.norm(found.bias_F[:3] - true_bias_F[:3])), 4),
        "bias_error_nm": round(float(np.linalg.norm(found.bias_F[3:])), 5),
        **truth,
    }
