"""Assembly of the cleaning cell with ``mujoco.MjSpec``: arm on a pedestal, tool, surface, soil.

The cell is the world the robot works in. It is built for a job the job planner made from what
the robot knows (``planning.job.plan_job``); its compiled model holds the true surface, and the
controller only ever gets the job's ``PriorKnowledge`` and the ``Robot`` protocol.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np

from cabclean.arm.mjcf import ARM_PREFIX, ArmIndex, load_arm_spec
from cabclean.arm.placement import ReachReport
from cabclean.arm.reach import start_placement
from cabclean.arm.tool import FLANGE_SITE
from cabclean.config import FaultConfig, RegionConfig, TrialConfig, per_joint
from cabclean.control.posture import WalkPosture
from cabclean.control.tool import ToolModel
from cabclean.job import JobPlan
from cabclean.prior import PriorKnowledge, vertical_plane
from cabclean.sim.contact import CellPlanes, add_cell_planes, mixed_pair_parameters, plane_name
from cabclean.sim.ft_sensor import SENSORS
from cabclean.sim.penalty import CellPenalty
from cabclean.sim.rail import RailIndex, add_rail
from cabclean.sim.soil import SoilMap, SoilTexture, add_soil_texture
from cabclean.sim.surfaces import (
    SURFACE_GEOM,
    RegionKeys,
    Surface,
    add_surface,
    build_surface,
    check_region_on_surface,
)
from cabclean.sim.tool import (
    FLANGE_FORCE_SENSOR,
    FLANGE_TORQUE_SENSOR,
    FORCE_SENSOR,
    TOOL_BODY,
    TORQUE_SENSOR,
    PadLayout,
    add_tool,
    cell_name,
    contact_geom_name,
    touch_sensor_name,
)

FRONT_CAMERA = "front"  # looks along the plane normal at the region: before/after images
OVERVIEW_CAMERA = "overview"
CONTACT_SENSOR = "tool_on_surface"  # net contact force of the tool on the surface, world frame
LINK_SENSOR_SUFFIX = "_on_surface"  # after an arm link's body name: its net force on the surface
CONTACT_DATA_FORCE = 1 << int(mujoco.mjtConDataField.mjCONDATA_FORCE)
CONTACT_REDUCE_NETFORCE = 3  # MJCF reduce="netforce"
PEDESTAL_RGBA = (0.3, 0.32, 0.35, 1.0)
SOIL_TEXEL_M = 0.0025  # texture pixel: half a soil cell, so filtering blurs less than a cell
FRICTION_SOLIMP = [0.999, 0.999, 0.001, 0.5, 2.0]  # the joints' friction: nearly hard


@dataclass(frozen=True)
class Cell:
    """The compiled cell and the addresses the trial loop needs."""

    model: mujoco.MjModel
    config: TrialConfig
    surface: Surface
    arm: ArmIndex
    tool: ToolModel
    pad: PadLayout
    force_adr: int  # sensordata addresses of the F/T sensor the robot reads (sensor.kind's:
    torque_adr: int  # at F, or at the flange N)
    touch_adr: np.ndarray  # (cells,) sensordata addresses of the per-cell touch sensors
    touch_site_ids: np.ndarray  # (cells,) sites at the cells' contact spheres
    contact_force_adr: int  # sensordata address of the tool's net contact force (3,)
    link_force_adr: np.ndarray  # (links,) int64 addresses of each link's net force on the
    # surface (3,): every arm body with a colliding geom outside the tool (``add_link_sensors``)
    cell_planes: CellPlanes | None  # the cells' tangent planes (``sim.cell_contact``), if any
    start_q_rad: np.ndarray  # the arm's starting configuration
    soil_texture: SoilTexture
    rail: RailIndex | None  # the base's rail, or None for a fixed base
    job: JobPlan  # the patches in order, each with what its supervisor is told
    walk_posture: WalkPosture | None = None  # a redundant arm's posture target along the
    # first patch's raster (``control.posture_follows_walk``), or None: the start posture
    cell_penalty: CellPenalty | None = None  # the cells' penalty contact (``sim.cell_contact``)

    def place_cell_planes(self, data: mujoco.MjData) -> None:
        """Put the cells' planes under them: before every ``mj_step`` or ``mj_step1`` on
        ``data``, which would otherwise meet them where they were."""
        if self.cell_planes is not None:
            self.cell_planes.place(data)

    def press_cells(self, data: mujoco.MjData) -> None:
        """The cells' penalty forces, if any: after every ``mj_step1``, before ``mj_step2``
        (a whole ``mj_step`` must be split for them)."""
        if self.cell_penalty is not None:
            self.cell_penalty.press(data)

    def sense_cells(self, data: mujoco.MjData) -> None:
        """The touch sensors and the tool's contact sensor of the penalty forces, if any:
        after every ``mj_step2``."""
        if self.cell_penalty is not None:
            self.cell_penalty.sense(data)

    @property
    def compiled_contact(self) -> bool:
        """Whether the cells' contact is one the compiled sweep steps (``sim.fast_sweep``)."""
        return self.cell_planes is not None or self.cell_penalty is not None

    @property
    def prior(self) -> PriorKnowledge:
        """What the first patch's supervisor is told (a single patch's whole prior)."""
        return self.job.patches[0].prior

    @property
    def soil_region(self) -> RegionConfig:
        """Where the soil lies and coverage is judged, on the cab's reference plane."""
        return self.job.target


def region_keys(config: TrialConfig) -> RegionKeys:
    """What set the area judged: ``task.region`` for a patch; for the whole front, the outline
    the robot was told (``prior.width_m``, ``prior.bottom_m``) or its scan's, below the wash
    line."""
    if config.task.scope == "patch":
        return RegionKeys()
    if config.prior.scan is not None:
        return RegionKeys(
            "prior.scan", "prior.scan", "surface.wash_line_m", "the target area of the scan, "
        )
    what = "the target area of the outline the robot assumes, "
    return RegionKeys("prior.width_m", "prior.bottom_m", "surface.wash_line_m", what)


class _Built(NamedTuple):
    spec: mujoco.MjSpec
    surface: Surface
    job: JobPlan
    pad: PadLayout
    texture: SoilTexture


def build_spec(config: TrialConfig, job: JobPlan, soil_texture: bool = True) -> _Built:
    """The cell ``job`` is done in, as an editable spec (not yet compiled); ``config`` is the one
    the job planner set the cell up with (``planning.job.PlannedJob``).

    Without ``soil_texture`` the surface is plain, so the spec can be written as MJCF (MuJoCo
    cannot save a texture given as a buffer).
    """
    spec = mujoco.MjSpec()
    spec.modelname = "cabclean_cell"
    spec.option.timestep = config.sim.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # Each contact row touches the arm and one sponge cell of the 31 dofs: sparse is ~18 % faster.
    spec.option.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960

    plane = vertical_plane()
    surface = build_surface(config.surface, plane)
    region = job.target
    check_region_on_surface(
        surface, region, config.surface.wash_line_m, config.safety.region_margin_m,
        region_keys(config),
    )  # fmt: skip
    scale = config.faults
    texture = add_soil_texture(spec, surface, SoilMap(region, config.soil), SOIL_TEXEL_M)
    add_surface(
        spec, surface, config.surface.resolution_m, config.surface.friction * scale.friction_scale,
        config.surface.contact_time_constant_s / math.sqrt(scale.stiffness_scale),
        material=texture.material if soil_texture else None,
    )  # fmt: skip
    if not soil_texture:
        spec.delete(spec.material(texture.material))
        spec.delete(spec.texture(texture.texture))

    tool_cfg = config.tool.model_copy(
        update={
            "pad_stiffness_n_m": config.tool.pad_stiffness_n_m * scale.stiffness_scale,
            "pad_friction": config.tool.pad_friction * scale.friction_scale,
        }
    )
    arm_spec, mount = load_arm_spec(config.robot.mjcf, config.robot.flange)
    add_joint_friction(arm_spec, scale, config.sim.timestep_s)
    tangent_planes = config.sim.cell_contact == "tangent_plane"
    pad = add_tool(
        arm_spec, arm_spec.body(mount.body_name), mount.pos, mount.quat, tool_cfg,
        payload_kg=scale.payload_kg, cells_meet_surface=config.sim.cell_contact == "heightfield",
        flange_sensor=SENSORS[config.sensor.kind].at_flange,
    )  # fmt: skip
    spec.attach(arm_spec, prefix=ARM_PREFIX, frame=_base_frame(spec, config))
    if tangent_planes:
        add_cell_planes(spec, cell_contact_geoms(pad), SURFACE_GEOM)
    # The tool touches nothing but the surface and, in its stead, the cells' planes (with the
    # penalty contact the cells touch nothing: their forces are applied, ``sim.penalty``).
    spec.add_sensor(
        name=CONTACT_SENSOR, type=mujoco.mjtSensor.mjSENS_CONTACT,
        objtype=mujoco.mjtObj.mjOBJ_XBODY, objname=ARM_PREFIX + TOOL_BODY,
        intprm=[CONTACT_DATA_FORCE, CONTACT_REDUCE_NETFORCE, 1],
    )  # fmt: skip
    add_link_sensors(spec)
    _add_surroundings(spec, region)
    return _Built(spec, surface, job, pad, texture)


def add_link_sensors(spec: mujoco.MjSpec) -> list[str]:
    """A contact sensor of the net force on the surface (world frame) of each arm body with a
    colliding geom but the tool's (the F/T housing's and the links'): ground truth for a link
    on the vehicle, which the tool's own sensor (``CONTACT_SENSOR``) cannot see. Their names."""
    tool = spec.body(ARM_PREFIX + TOOL_BODY)
    tool_bodies = {tool.name} | {body.name for body in tool.find_all(mujoco.mjtObj.mjOBJ_BODY)}
    names = []
    for body in spec.bodies:
        if not body.name.startswith(ARM_PREFIX) or body.name in tool_bodies:
            continue
        if not any(geom.contype or geom.conaffinity for geom in body.geoms):
            continue
        names.append(body.name + LINK_SENSOR_SUFFIX)
        spec.add_sensor(
            name=names[-1], type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_BODY, objname=body.name,
            reftype=mujoco.mjtObj.mjOBJ_GEOM, refname=SURFACE_GEOM,
            intprm=[CONTACT_DATA_FORCE, CONTACT_REDUCE_NETFORCE, 1],
        )  # fmt: skip
    return names


def add_joint_friction(arm_spec: mujoco.MjSpec, faults: FaultConfig, timestep_s: float) -> None:
    """The joints' friction of ``faults`` on the arm's driven hinges, in the order of their
    motors (``ArmIndex``'s): Coulomb friction as MuJoCo's ``frictionloss``, a constraint that
    also holds a joint at rest up to that torque (stiction), and viscous friction added to
    the model's own ``damping``.

    MuJoCo's friction constraint is soft: below some joint speed its torque grows with the
    speed, and a joint held under it creeps. Its time constant at the least stable one (two
    ``timestep_s``) and its impedance near 1 (``FRICTION_SOLIMP``) make that speed small (the
    built-in UR10e's wrist at 5 N m: the full torque from 0.1 rad/s, 0.04 mrad of creep in
    0.5 s at 80 % of it; the other joints from 0.01 rad/s).
    """
    joints = [
        arm_spec.joint(actuator.target)
        for actuator in arm_spec.actuators
        if actuator.trntype == mujoco.mjtTrn.mjTRN_JOINT
        and arm_spec.joint(actuator.target).type == mujoco.mjtJoint.mjJNT_HINGE
    ]
    n = len(joints)
    coulomb_nm = per_joint(faults.joint_friction_nm, n, "faults.joint_friction_nm")
    viscous_nm_s = per_joint(faults.joint_viscous_nm_s, n, "faults.joint_viscous_nm_s")
    for joint, coulomb, viscous in zip(joints, coulomb_nm, viscous_nm_s, strict=True):
        if coulomb > 0:
            joint.frictionloss = joint.frictionloss + coulomb
            joint.solref_friction = [2.0 * timestep_s, 1.0]
            joint.solimp_friction = FRICTION_SOLIMP
        if viscous > 0:
            joint.damping[0] = joint.damping[0] + viscous


def cell_contact_geoms(pad: PadLayout) -> list[str]:
    """The names of the cells' contact spheres in the cell's model."""
    return [ARM_PREFIX + contact_geom_name(i) for i in range(len(pad.centres_xy_m))]


def _base_frame(spec: mujoco.MjSpec, config: TrialConfig) -> mujoco.MjsFrame:
    """The frame the arm's base attaches to, on its pedestal: fixed, or on the rail's carriage.

    Either way the frame is at ``robot.base_pos_m`` in the initial configuration, turned by
    ``robot.base_yaw_deg`` about world z.
    """
    base = np.array(config.robot.base_pos_m)
    yaw = math.radians(config.robot.base_yaw_deg)
    quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    if config.robot.rail is None:
        _add_pedestal(spec.worldbody, base, base[2])
        return spec.worldbody.add_frame(pos=base.tolist(), quat=quat)
    carriage = add_rail(spec, config.robot.rail, base)
    _add_pedestal(carriage, np.zeros(3), base[2])
    return carriage.add_frame(quat=quat)


def _add_pedestal(body: mujoco.MjsBody, top_m: np.ndarray, height_m: float) -> None:
    """A visual column of ``height_m`` under the point ``top_m`` of ``body``'s frame."""
    if height_m > 0.05:
        body.add_geom(
            name="pedestal", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.12, 0.12, 0.5 * height_m],
            pos=[top_m[0], top_m[1], top_m[2] - 0.5 * height_m], rgba=PEDESTAL_RGBA, group=1,
            contype=0, conaffinity=0,
        )  # fmt: skip


def _add_surroundings(spec: mujoco.MjSpec, region: RegionConfig) -> None:
    """Rail-level floor, lights and cameras on ``region`` (none of them collide)."""
    world = spec.worldbody
    visual = {"contype": 0, "conaffinity": 0}
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.05], pos=[-1.0, 0.6, 0.0],
        rgba=(0.25, 0.25, 0.27, 1.0), group=1, **visual,
    )  # fmt: skip
    # Dim enough that the light paint does not saturate the front camera: the ink test reads
    # colours, and a clipped image would make half-cleaned cells look clean.
    spec.visual.headlight.diffuse = [0.25, 0.25, 0.25]
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    world.add_light(pos=[-2.0, 0.6, 3.0], dir=[0.6, 0.0, -0.8], diffuse=[0.3, 0.3, 0.3])
    world.add_light(pos=[-2.5, 0.0, 1.5], dir=[1.0, 0.0, 0.0], diffuse=[0.25, 0.25, 0.25])
    plane = vertical_plane()
    u_c = 0.5 * (region.u_min_m + region.u_max_m)
    v_c = 0.5 * (region.v_min_m + region.v_max_m)
    e_u, e_v, _ = plane.R_0P.T
    eye = plane.to_world(u_c, v_c, -1.5)
    camera = world.add_camera(name=FRONT_CAMERA, pos=eye.tolist())
    camera.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    camera.alt.xyaxes = np.concatenate([-e_u, e_v]).tolist()
    camera.proj = mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC
    camera.fovy = 1.25 * max(region.v_max_m - region.v_min_m, 0.75 * (region.u_max_m - u_c) * 2)
    overview = world.add_camera(name=OVERVIEW_CAMERA, pos=(eye + 1.2 * e_u + 0.5 * e_v).tolist())
    overview.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    look = plane.to_world(u_c, v_c, 0.0) - (eye + 1.2 * e_u + 0.5 * e_v)
    right = np.cross(look, e_v)
    up = np.cross(right, look)
    overview.alt.xyaxes = np.concatenate([right / np.linalg.norm(right), up / np.linalg.norm(up)])
    overview.fovy = 50.0


def build_cell(
    config: TrialConfig, job: JobPlan, first_patch: int = 0,
    branch_q_rad: np.ndarray | None = None,
) -> Cell:  # fmt: skip
    """Compile the cell of ``build_spec`` and put the arm in its starting configuration, facing
    patch ``first_patch``, the first (``arm.reach.start_placement`` on the world's copy of the
    arm); another: a station's first, run apart with the base at that station, on the IK branch
    of ``branch_q_rad`` (the job's start) if given."""
    spec, surface, job, pad, texture = build_spec(config, job)
    model = spec.compile()
    arm = ArmIndex.from_model(model, ARM_PREFIX + FLANGE_SITE)
    at_flange = SENSORS[config.sensor.kind].at_flange
    tool = ToolModel.from_config(config.tool, sensor_at_flange=at_flange)
    sensor = {
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SENSOR, i): model.sensor_adr[i]
        for i in range(model.nsensor)
    }
    cells = range(len(pad.centres_xy_m))
    touch_adr = np.array([sensor[ARM_PREFIX + touch_sensor_name(i)] for i in cells])
    link_adr = np.array(
        [adr for name, adr in sensor.items()
         if name.startswith(ARM_PREFIX) and name.endswith(LINK_SENSOR_SUFFIX)], dtype=np.int64,
    )  # fmt: skip
    touch_sites = np.array(
        [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{ARM_PREFIX}{cell_name(i)}_touch")
            for i in cells
        ]
    )
    start_q, walk = job.start_q_rad, None
    if start_q is None or first_patch > 0:
        patch = job.patches[first_patch]
        placement = start_placement(model, arm, tool, patch, config, branch_q_rad)
        start_q = placement.start.q_rad
        if config.control.posture_follows_walk and len(arm.qpos_adr) > 6:
            walk = walk_posture(placement.reach, patch.prior.nearest_depth_m)
    has_planes = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, plane_name(0)) >= 0
    planes = CellPlanes(model, cell_contact_geoms(pad), SURFACE_GEOM) if has_planes else None
    force, torque = (
        (FLANGE_FORCE_SENSOR, FLANGE_TORQUE_SENSOR) if at_flange
        else (FORCE_SENSOR, TORQUE_SENSOR)
    )  # fmt: skip
    penalty = None
    if config.sim.cell_contact == "penalty":
        spheres = cell_contact_geoms(pad)
        mixed = mixed_pair_parameters(spec.geom(spheres[0]), spec.geom(SURFACE_GEOM))
        penalty = CellPenalty(
            model, spheres, SURFACE_GEOM, mixed.friction[0], config.sim, touch_adr,
            int(sensor[CONTACT_SENSOR]),
        )  # fmt: skip
    return Cell(
        model, config, surface, arm, tool, pad, int(sensor[ARM_PREFIX + force]),
        int(sensor[ARM_PREFIX + torque]), touch_adr, touch_sites,
        int(sensor[CONTACT_SENSOR]), link_adr, planes, start_q, texture,
        RailIndex.from_model(model), job, walk, penalty,
    )  # fmt: skip


def walk_posture(reach: ReachReport, contact_depth_m: float) -> WalkPosture:
    """The posture target along ``reach``'s walk: its samples at ``contact_depth_m``, where
    the pad meets the surface the prior expects."""
    at_contact = np.abs(reach.uvd_m[:, 2] - contact_depth_m) < 1e-9
    return WalkPosture(reach.uvd_m[at_contact, :2], reach.q_rad[at_contact])


def write_scene_xml(config: TrialConfig, job: JobPlan, path: Path) -> Path:
    """Write the assembled cell of ``build_spec`` as MJCF, to open in MuJoCo's own viewer."""
    spec = build_spec(config, job, soil_texture=False).spec
    spec.compile()
    Path(path).write_text(spec.to_xml())
    return Path(path)
