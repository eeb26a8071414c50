"""Typed, validated trial configuration: YAML in, resolved YAML out.

Every key has a default that runs: ``TrialConfig()`` is the default trial (the built-in UR10e
cleaning a patch of the simulated cab front). Frames and units follow docs/design.md: the world
frame 0 has its origin on the reference plane at rail level under the cab centreline, x into the
cab (away from the robot, the plane normal n), z up; plane coordinates are u = world y (across
the cab) and v = world z (height above the rail).
"""

from __future__ import annotations

import copy
import difflib
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Literal, get_args

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from cabclean.rail import distance_from_rail_m, rail_travel_m

RAIL_TOLERANCE_M = 0.001  # how far robot.base_pos_m may lie off the rail


class ConfigError(ValueError):
    """Invalid configuration; the message is one line that names the key or file at fault."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


PerJoint = float | list[float]  # a value for every joint, or one per joint


def _non_negative(value: PerJoint) -> PerJoint:
    values = value if isinstance(value, list) else [value]
    if any(v < 0 for v in values):
        raise ValueError("must be >= 0 (each joint's)")
    return value


def per_joint(value: PerJoint, n_joints: int, key: str) -> list[float]:
    """``value`` as one float per joint: a scalar for every joint, or a list of ``n_joints``;
    ConfigError naming ``key`` when the list's length is another."""
    if not isinstance(value, list):
        return [float(value)] * n_joints
    if len(value) != n_joints:
        raise ConfigError(f"{key}: {len(value)} values for an arm of {n_joints} joints")
    return [float(v) for v in value]


class RailConfig(_Section):
    """A linear axis under the arm's base; the base's yaw stays ``robot.base_yaw_deg``.

    The base moves on the straight segment from ``start_m`` to ``end_m``, driven by a position
    servo (a PD law on the carriage: stiffness and damping). The defaults suit the built-in
    UR10e (34 kg with its tool) on the default carriage: about 8 Hz, critically damped.
    """

    start_m: tuple[float, float, float] = Field(
        (-0.80, -1.50, 1.02), description="world position of the base at the start of its travel"
    )
    end_m: tuple[float, float, float] = Field(
        (-0.80, 1.50, 1.02), description="world position of the base at the end of its travel"
    )
    max_speed_m_s: float = Field(0.5, gt=0, description="speed bound of the rail's moves")
    max_accel_m_s2: float = Field(0.5, gt=0, description="acceleration bound of the rail's moves")
    carriage_mass_kg: float = Field(15.0, gt=0, description="the carriage (pedestal and plate)")
    servo_stiffness_n_m: float = Field(1.2e5, gt=0, description="position servo: kp")
    servo_damping_ns_m: float = Field(5.0e3, ge=0, description="position servo: kv")

    @model_validator(mode="after")
    def _has_travel(self) -> RailConfig:
        if rail_travel_m(self) < RAIL_TOLERANCE_M:
            raise ValueError("end_m coincides with start_m: the rail has no travel")
        return self


class RobotConfig(_Section):
    """The arm: any MJCF arm, torque controlled through motors on its hinge joints."""

    mjcf: Path | None = Field(None, description="MJCF file of the arm; null = built-in UR10e")
    flange: str = Field("flange", description="site or body of the arm's flange (frame N)")
    base_pos_m: tuple[float, float, float] | Literal["auto"] = Field(
        (-0.80, 0.62, 1.02),
        description="world position of the arm's base (on its pedestal); auto (task.scope: "
        "patch, no rail): the place in the box base_search_min_m to base_search_max_m from which "
        "the arm reaches the patch with the largest joint margins, holding the contact wrench "
        "with half of each torque limit to spare where it can (the run says which)",
    )
    base_search_min_m: tuple[float, float, float] = Field(
        (-1.0, 0.62, 0.2), description="base_pos_m auto: the box's low corner (world)"
    )
    base_search_max_m: tuple[float, float, float] = Field(
        (-0.4, 0.62, 1.1), description="base_pos_m auto: the box's high corner (world)"
    )
    base_search_step_m: float = Field(
        0.1, gt=0, description="base_pos_m auto: the grid's spacing in the box"
    )
    base_yaw_deg: float = Field(
        180.0, description="rotation of the base about world z (UR arms reach along base -x)"
    )
    home_q: list[float] | None = Field(
        None,
        description="first seed of the start-pose search (rad); null = the model's 'home' keyframe",
    )
    max_joint_speed_rad_s: float = Field(3.0, gt=0, description="safety limit on joint speed")
    rail: RailConfig | None = Field(
        None,
        description="a linear axis under the base (null: the base is fixed); with a rail, "
        "base_pos_m is where the base starts and must lie on the rail within 1 mm",
    )

    @model_validator(mode="after")
    def _base_on_rail(self) -> RobotConfig:
        box = zip(self.base_search_min_m, self.base_search_max_m, strict=True)
        if any(low > high for low, high in box):
            raise ValueError("base_search_min_m lies above base_search_max_m on some axis")
        if self.rail is not None and self.base_pos_m == "auto":
            raise ValueError("base_pos_m auto places a fixed base: give the rail's start instead")
        if self.rail is not None and isinstance(self.base_pos_m, tuple):
            off_m = distance_from_rail_m(self.rail, self.base_pos_m)
            if off_m > RAIL_TOLERANCE_M:
                raise ValueError(
                    f"base_pos_m lies {1000 * off_m:.1f} mm off the rail from rail.start_m to "
                    "rail.end_m (at most 1 mm): the base starts on the rail"
                )
        return self


class ToolConfig(_Section):
    """Wrist F/T sensor, shaft and sponge pad (frames N, F, S of the paper's Fig. 3)."""

    sensor_thickness_m: float = Field(0.04, gt=0, description="flange N to sensor frame F")
    sensor_mass_kg: float = Field(0.25, gt=0, description="the sensor's own mass (bias)")
    shaft_length_m: float = Field(0.10, gt=0, description="sensor F to the pad's backing plate")
    tool_mass_kg: float = Field(0.60, gt=0, description="shaft and backing plate beyond sensor")
    pad_width_m: float = Field(0.10, gt=0, le=0.4, description="side of the square pad")
    pad_thickness_m: float = Field(0.03, gt=0, le=0.1, description="unloaded sponge thickness")
    pad_cells: int = Field(5, ge=2, le=12, description="sprung cells per side of the pad")
    pad_stiffness_n_m: float = Field(3000.0, gt=0, description="whole pad, all cells together")
    pad_damping_ns_m: float = Field(20.0, ge=0, description="whole pad, all cells together")
    pad_cell_mass_kg: float = Field(0.01, gt=0, description="mass of one sprung cell")
    pad_friction: float = Field(0.35, ge=0, description="sliding friction of the wet sponge")


class RegionConfig(_Section):
    """A rectangle on the reference plane, in plane coordinates (u across, v up)."""

    u_min_m: float = 0.32
    u_max_m: float = 0.92
    v_min_m: float = 0.90
    v_max_m: float = 1.30

    @model_validator(mode="after")
    def _ordered(self) -> RegionConfig:
        if self.u_max_m <= self.u_min_m:
            raise ValueError("u_max_m must be greater than u_min_m")
        if self.v_max_m <= self.v_min_m:
            raise ValueError("v_max_m must be greater than v_min_m")
        return self


class CabFrontConfig(_Section):
    """A parametric cab front at real scale (defaults near a Class 158 cab)."""

    width_m: float = Field(2.70, gt=0, description="cab width")
    height_m: float = Field(3.70, gt=0, description="cab height above the rail")
    bottom_m: float = Field(0.45, ge=0, description="lowest point of the front above the rail")
    plan_radius_m: float = Field(3.5, gt=0, description="curvature in plan (across the width)")
    slope_start_m: float = Field(1.45, description="height where the front starts to lean back")
    slope_deg: float = Field(12.0, ge=0, lt=60, description="lean-back angle above slope_start")
    windscreen_bottom_m: float = Field(1.75, description="height of the windscreen's lower edge")
    windscreen_top_m: float = Field(2.85, description="height of the windscreen's upper edge")
    windscreen_half_width_m: float = Field(1.05, gt=0, description="half width of the windscreen")
    windscreen_recess_m: float = Field(0.012, ge=0, description="depth of the windscreen step")
    headlight_u_m: float = Field(0.85, ge=0, description="headlights at u = +-this")
    headlight_v_m: float = Field(1.02, description="height of the headlight centres")
    headlight_radius_m: float = Field(0.14, gt=0, description="radius of the headlight bulge")
    headlight_bulge_m: float = Field(0.025, ge=0, description="how far a headlight stands out")
    panel_gap_u_m: list[float] = Field(
        [], description="vertical panel gaps, centred at these u (empty: none)"
    )
    panel_gap_v_m: list[float] = Field(
        [], description="horizontal panel gaps, centred at these heights v (empty: none)"
    )
    panel_gap_width_m: float = Field(
        0.008, gt=0, le=0.05,
        description="width of every panel gap; surface.resolution_m must be at most half of it",
    )  # fmt: skip
    panel_gap_depth_m: float = Field(
        0.02, gt=0, le=0.1, description="how far a panel gap's floor lies behind the panels"
    )


class SurfaceConfig(_Section):
    """The true surface (unknown to the controller) and its contact properties."""

    kind: Literal["cab_front", "plane", "cylinder", "wavy", "heightmap", "mesh"] = Field(
        "cab_front", description="the true surface's shape: a kind or a user's file"
    )
    file: Path | None = Field(None, description="depth map (.npy) or mesh (STL/OBJ/PLY)")
    width_m: float = Field(1.6, gt=0, description="extent across (u) of a depth map or patch")
    height_m: float = Field(1.4, gt=0, description="extent up (v) of a depth map or patch")
    center_u_m: float = Field(0.62, description="u of the patch centre (not the cab front)")
    center_v_m: float = Field(1.10, description="v of the patch centre (not the cab front)")
    resolution_m: float = Field(0.01, gt=0, le=0.05, description="heightfield cell size")
    depth_offset_m: float = Field(0.0, ge=0, description="shift of the surface along n")
    cylinder_radius_m: float = Field(1.2, gt=0, description="cylinder: radius (axis vertical)")
    wavy_amplitude_m: float = Field(0.01, ge=0, description="wavy: bump amplitude")
    wavy_wavelength_m: float = Field(0.4, gt=0, description="wavy: bump wavelength")
    step_m: float = Field(0.0, description="fault: the surface steps this much deeper at step_u_m")
    step_u_m: float = Field(0.62, description="fault: where the step is, across u")
    gap_width_m: float = Field(0.0, ge=0, description="fault: width of a gap (0: none)")
    gap_u_m: float = Field(0.6, description="fault: where the gap starts, across u")
    gap_depth_m: float = Field(0.03, ge=0, description="fault: how far the gap drops away")
    wash_line_m: float = Field(2.0, description="height above which the robot must not clean")
    friction: float = Field(0.35, ge=0, description="sliding friction (MuJoCo takes the max)")
    contact_time_constant_s: float = Field(
        0.002, gt=0, description="MuJoCo solref time constant: smaller is stiffer"
    )
    cab_front: CabFrontConfig = CabFrontConfig()


class RecoveryConfig(_Section):
    """What a patch does after a stop it can recover from (``planning.recovery``)."""

    tries: int = Field(
        0, ge=0, le=10,
        description="tries at the place a sweep stopped at (a snag, a force or speed limit, a "
        "lost contact, saturated torques), slower and gentler, the second from the other side, "
        "before that stretch of the pass is skipped and the job goes on; 0: every stop ends "
        "the job",
    )  # fmt: skip
    skip_m: float = Field(
        0.03, gt=0, le=0.5,
        description="the stretch of pass a skip leaves uncleaned past the stopped pad's leading "
        "edge: the pad lands again this far beyond it",
    )  # fmt: skip


class TaskConfig(_Section):
    """What to clean and how hard."""

    scope: Literal["front", "patch"] = Field(
        "front",
        description="front: the whole front below the wash line, station by station on the "
        "rail (prior.*, robot.rail or the default rail); patch: task.region alone, fixed base; "
        "either way the robot is told the surface by prior.* (or task.surface_depth_m)",
    )
    force_n: float = Field(20.0, gt=0, le=200, description="normal contact force set point")
    speed_m_s: float = Field(0.1, gt=0, le=1.0, description="cleaning speed along the passes")
    region: RegionConfig = Field(
        RegionConfig(), description="the patch of task.scope: patch, on the reference plane"
    )
    passes: Literal["horizontal", "vertical"] = "horizontal"
    overlap: float = Field(0.2, ge=0, lt=0.9, description="fraction of pad width shared")
    max_accel_m_s2: float = Field(0.5, gt=0, description="raster acceleration bound")
    max_jerk_m_s3: float = Field(5.0, gt=0, description="raster jerk bound")
    step_accel_m_s2: float | None = Field(
        None, gt=0, description="acceleration bound of the raster's steps between passes; "
        "null: max_accel_m_s2",
    )  # fmt: skip
    step_jerk_m_s3: float | None = Field(
        None, gt=0, description="jerk bound of the raster's steps between passes; null: "
        "max_jerk_m_s3",
    )  # fmt: skip
    top_row_step_accel_m_s2: float | None = Field(
        None, gt=0,
        description="acceleration bound of the steps between passes in the whole front's top "
        "row, where a step down onto the windscreen's lower edge tilts the pad; null: "
        "step_accel_m_s2",
    )  # fmt: skip
    top_row_step_jerk_m_s3: float | None = Field(
        None, gt=0,
        description="jerk bound of the steps between passes in the whole front's top row; "
        "null: step_jerk_m_s3",
    )  # fmt: skip
    turn_blend: float = Field(
        0.0, ge=0, le=1.0,
        description="how much of each corner's ramps overlap: a step between passes starts "
        "while the pass before it slows, and the next pass while the step slows, by this share "
        "of the shorter of the two ramps (0: every segment rest to rest, the corners exact; 1: "
        "the ramps wholly overlapped, the corner rounded and each turn two ramps shorter; each "
        "axis within its own segment's bounds); the region's own corners, the first pass's end "
        "and the last pass's start, stay exact",
    )  # fmt: skip
    edge_speed_m_s: float = Field(
        0.1, gt=0, le=1.0,
        description="speed where a pass nears an edge felt on an earlier pass (edge_lag_s); "
        "at or above speed_m_s the passes never slow",
    )  # fmt: skip
    first_pass_speed_m_s: float | None = Field(
        None, gt=0, le=1.0,
        description="speed of the first pass of a single patch and of each patch in the whole "
        "front's top row, which no pass felt before (edge_speed_m_s slows the others near felt "
        "edges); null: speed_m_s",
    )  # fmt: skip
    first_pass_rows: Literal["top", "all"] = Field(
        "top",
        description="whose first pass runs at first_pass_speed_m_s on the whole front: the top "
        "row's patches', or every row's (a lower row's first pass shares only the seam with the "
        "last pass above, so what lies across the seam, such as a headlight, was felt little)",
    )
    top_row_speed_m_s: float | None = Field(
        None, gt=0, le=1.0,
        description="speed of every pass and step of the whole front's top row, over the "
        "windscreen's edges, where noisy moments (a depot's) hide the felt edges the pace "
        "slows for (edge_lag_s); null: speed_m_s",
    )  # fmt: skip
    edge_lag_s: float = Field(
        0.025, gt=0,
        description="the felt lag that marks an edge: the pad's centre of pressure off its "
        "centre, over the pad's speed",
    )  # fmt: skip
    edge_lag_accel_m_s2: float | None = Field(
        None, gt=0,
        description="the touch map takes the felt lag (edge_lag_s) only where the raster's "
        "reference accelerates by at most this, not in the ramps at a pass's ends and steps, "
        "where the tool's own inertia moves the centre of pressure (1.5 to 2 mm at 0.75 m/s2, "
        "0.015 to 0.02 s at the least speed, edge_speed_m_s): a lower edge_lag_s then marks "
        "no pass's ends; null: everywhere",
    )  # fmt: skip
    gap_feel: bool = Field(
        False,
        description="feel a gap or a drop as the pad reaches it (its leading cells losing their "
        "support move the centre of pressure behind the pad's centre, gap_feel_offset_m), mark "
        "it in the touch map and cross it, and any gap marked there, braked to edge_speed_m_s "
        "within gap_feel_brake_s, the set point eased (gap_feel_force_share) and the pad's tilt "
        "held; false: only edges felt on earlier passes slow a pass",
    )  # fmt: skip
    gap_feel_offset_m: float = Field(
        0.003, gt=0,
        description="how far behind the pad's centre, along its motion, the centre of pressure "
        "marks a support lost ahead (task.gap_feel)",
    )  # fmt: skip
    gap_feel_brake_s: float = Field(
        0.04, gt=0,
        description="a felt gap slows the pass to edge_speed_m_s within this time, past the "
        "raster's acceleration and jerk bounds (task.gap_feel)",
    )  # fmt: skip
    gap_feel_force_share: float = Field(
        0.5, gt=0, le=1.0,
        description="the set point's share while the pad crosses a felt gap, eased to within "
        "gap_feel_brake_s and back over half of force_ramp_s, so that the cells sprung out into "
        "it hang in shallower (task.gap_feel); 1: held",
    )  # fmt: skip
    wash_line_margin_m: float = Field(
        0.01, ge=0,
        description="the plan keeps the pad's upper edge this far below surface.wash_line_m "
        "(the top of task.region, or of the whole front's target area)",
    )  # fmt: skip
    depth_allowance_m: float = Field(
        0.0, ge=0, le=0.1,
        description="the whole front's patches along the target's top and sides: their pads "
        "are planned to reach those edges on a surface this much deeper than the coarse shape "
        "along each patch's normal (pressed deeper on a front leaning back and curving back, a "
        "pad lands lower and further in), the top still under the wash line on the patch's "
        "plane; 0: on the coarse shape",
    )  # fmt: skip
    surface_depth_m: float | None = Field(
        None,
        description="where the robot is told the surface starts along n over task.region "
        "(task.scope: patch); null: the nearest point over it of the coarse shape of prior.*, "
        "never of the true surface.*",
    )
    standoff_m: float = Field(0.05, gt=0, description="approach starts this far off the surface")
    approach_speed_m_s: float = Field(0.04, gt=0, le=0.2, description="approach speed along n")
    approach_facing: Literal["plane", "lean", "normal"] = Field(
        "plane",
        description="the pad's tilt on the approach: facing the patch's plane; or the coarse "
        "shape's normal under the raster's first vertex, so that it lands flat where the shape "
        "curves within the patch: its lean alone (turned about the level tool y) or wholly "
        "(the whole front; a single patch faces its plane)",
    )
    contact_threshold_n: float = Field(2.0, gt=0, description="filtered force that is contact")
    contact_debounce_s: float = Field(0.005, ge=0, description="threshold must hold this long")
    force_ramp_s: float = Field(0.6, gt=0, description="set point ramp after contact")
    adaptive_contact: bool = Field(
        False,
        description="the first contact adapted to the stiffness felt from the touch (Sec. "
        "3.3): the approach slowed and the force ramp lengthened by its ratio to the pad's, the "
        "force and moment loops' gains from half of theirs (less on a stiffer surface) back to "
        "the whole through the ramp and settle; false: as planned",
    )  # fmt: skip
    settle_s: float = Field(0.4, ge=0, description="hold still after the ramp, before sweeping")
    move_speed_m_s: float = Field(
        0.8, gt=0, le=1.0, description="peak speed of the free moves (to a patch, between them)"
    )
    free_motion: Literal["minimum_jerk", "ruckig"] = Field(
        "minimum_jerk",
        description="the free moves' and lift-offs' profile along their lines: minimum_jerk, "
        "at a peak of move_speed_m_s (a lift-off in 0.6 s); ruckig, jerk-limited time-optimal "
        "within move_speed_m_s, move_accel_m_s2 and move_jerk_m_s3",
    )
    rail_overlap: bool = Field(
        False,
        description="the rail's move between stations rides once the park move off the last "
        "patch has reached the transfer depth, the traverse at that depth runs on the moving "
        "base, and the next patch's approach, towards the surface, waits for the rail in "
        "position (false: the park, the rail move, the traverse, one after another)",
    )
    move_accel_m_s2: float = Field(
        4.0, gt=0, le=20.0, description="acceleration bound of the ruckig free moves"
    )
    move_jerk_m_s3: float = Field(
        40.0, gt=0, le=400.0, description="jerk bound of the ruckig free moves"
    )
    retract_m: float = Field(0.08, gt=0, description="lift-off distance along -n")
    patch_max_width_m: float = Field(
        0.6, gt=0,
        description="the whole front's patches: the widest raster region, in its own plane, "
        "the station plan asks of one base position (the fewest columns that fit it)",
    )  # fmt: skip
    patch_max_height_m: float = Field(
        0.4, gt=0,
        description="the whole front's patches: the highest raster region, in its own plane "
        "(the fewest rows that fit it); taller patches mean fewer transitions and free moves",
    )  # fmt: skip
    recovery: RecoveryConfig = Field(
        RecoveryConfig(), description="re-approach or skip after a stop in contact"
    )


class PriorConfig(_Section):
    """What the robot is told of the cab front (Sec. 3.2), kept apart from ``surface``.

    The cab's outline on the reference plane (centred on u = 0, from its bottom edge up) and a
    coarse shape: a plan circle across u and a lean-back above a height, with no headlights or
    windscreen step. The defaults are the default cab's coarse numbers; the true surface may
    differ. The wash line stays ``surface.wash_line_m``: a rule of the depot, told to the robot
    as it is, so one key holds it. The station plan reads the outline and the coarse shape;
    the single-patch trial keeps its ``task.region`` and expects the surface at the coarse
    shape's nearest point over it (unless ``task.surface_depth_m`` says where). A flat plate is
    ``plan_radius_m: null, slope_deg: 0``. ``touch_map`` is what the robot learned by touch on
    an earlier run (issue 15), for either scope.
    """

    width_m: float = Field(2.70, gt=0, description="width of the cab's outline, centred on u = 0")
    bottom_m: float = Field(0.45, ge=0, description="height of the front's bottom edge")
    plan_radius_m: float | None = Field(
        3.5, gt=0, description="radius of the coarse plan circle about u = 0; null: flat across"
    )
    slope_start_m: float = Field(1.45, description="height where the coarse front leans back")
    slope_deg: float = Field(12.0, ge=0, lt=60, description="coarse lean-back above slope_start_m")
    edge_margin_m: float = Field(
        0.05, ge=0, description="the target area keeps this far inside the sides and bottom edge"
    )
    panel_gap_u_m: list[float] = Field(
        [],
        description="vertical panel gaps the robot is told of (from a scan or a drawing), at "
        "these u: a pass slows to task.edge_speed_m_s across them from its first pass",
    )
    panel_gap_v_m: list[float] = Field(
        [], description="horizontal panel gaps the robot is told of, at these heights v"
    )
    panel_gap_width_m: float = Field(
        0.01, gt=0, le=0.05,
        description="width of the panel gaps the robot is told of: a strip the pad bridges and "
        "cannot clean, excluded from the target (coverage is judged on the rest)",
    )  # fmt: skip
    touch_map: Path | None = Field(
        None,
        description="an earlier run's touch map (touch_map.npz; on the command line the run "
        "folder holding it will do): its learned normals are fed forward to the moment loops; "
        "null: none",
    )
    plan_from_touch_map: bool = Field(
        False,
        description="plan the whole front (stations, patch planes, approach and transfer "
        "depths) on touch_map's felt surface where it was felt and on the told shape elsewhere, "
        "the outline the told one's; false: the map feeds its normals forward alone",
    )
    scan: Path | None = Field(
        None,
        description="a scan of the front: a point cloud (.npy of shape (N, 3), .xyz or .txt "
        "text, .ply) or a mesh (.stl, .obj, .ply), in metres in the world frame (or "
        "scan_pose's); the whole front is planned from its fitted shape and outline instead of "
        "width_m, bottom_m, plan_radius_m and slope_*; null: none",
    )
    scan_pose: tuple[float, float, float, float, float, float] | None = Field(
        None,
        description="the scan's frame in the world: [x, y, z] m, [roll, pitch, yaw] deg "
        "(extrinsic x-y-z); null: the scan is in world coordinates",
    )
    scan_gaps: bool = Field(
        False,
        description="find the panel gaps in prior.scan (lines of returns deep behind their "
        "neighbours, cabclean.scan_gaps) and treat them as prior.panel_gap_u_m and _v_m "
        "are (the gaps told there are kept too), every strip prior.panel_gap_width_m plus "
        "5 mm either side wide: where a gap found may lie",
    )
    scan_uncertainty_m: float | None = Field(
        None, ge=0,
        description="how far the true surface may lie in front of the scan's fitted shape: "
        "the patch planes, the approach and the transfer keep this much more clearance; null: "
        "from the scan's scatter (the 99th percentile of its points in front of the fitted "
        "shape, or the most one 2.5 cm cell's mean is, if more)",
    )  # fmt: skip

    @model_validator(mode="after")
    def _radius_spans_the_width(self) -> PriorConfig:
        if self.plan_radius_m is not None and self.plan_radius_m <= 0.5 * self.width_m:
            raise ValueError("plan_radius_m must exceed half of width_m")
        return self


class ControlConfig(_Section):
    """Gains of the PID loops of Fig. 2 (accelerations per unit error) and the control rate."""

    rate_hz: float = Field(
        1000.0, gt=0, le=1000,
        description="control rate; the physics keeps sim.timestep_s and holds the torque "
        "between control steps (a UR e-Series arm: 500)",
    )  # fmt: skip
    position_kp: float = Field(1600.0, ge=0, description="1/s^2, tool x, y")
    position_kd: float = Field(80.0, ge=0, description="1/s")
    position_ki: float = Field(4000.0, ge=0, description="1/s^3")
    orientation_kp: float = Field(900.0, ge=0, description="1/s^2, rotation about tool z")
    orientation_kd: float = Field(60.0, ge=0, description="1/s")
    force_kp: float = Field(0.3, ge=0, description="m/s^2 per N, tool z")
    force_ki: float = Field(3.0, ge=0, description="m/s^3 per N")
    force_kd: float = Field(40.0, ge=0, description="1/s, damping of tool-z velocity")
    moment_kp: float = Field(350.0, ge=0, description="rad/s^2 per N m, moments about x, y")
    moment_ki: float = Field(1500.0, ge=0, description="rad/s^3 per N m")
    moment_kd: float = Field(25.0, ge=0, description="1/s, damping of tilt rate")
    learned_normal_kp: float = Field(
        1800.0, ge=0,
        description="1/s^2, turns the tool axis towards a touch map's learned normal "
        "(prior.touch_map) beside the moment loop",
    )  # fmt: skip
    learned_normal_lead_s: float = Field(
        0.03, ge=0, le=0.5,
        description="the learned normal is read this far ahead of the raster's reference "
        "(the moment loop's lag)",
    )  # fmt: skip
    learned_normal_trust_deg: float = Field(
        5.0, gt=0, le=30,
        description="a learned normal this far off the tool axis is not trusted (its "
        "feed-forward fades linearly to zero from the axis)",
    )  # fmt: skip
    position_integral_limit_m_s2: float = Field(10.0, ge=0, description="anti-windup clamp")
    force_integral_limit_m_s2: float = Field(1.0, ge=0, description="anti-windup clamp")
    moment_integral_limit_rad_s2: float = Field(20.0, ge=0, description="anti-windup clamp")
    posture_kp: float = Field(25.0, ge=0, description="1/s^2, null-space posture")
    posture_kd: float = Field(10.0, ge=0, description="1/s")
    posture_follows_walk: bool = Field(
        False,
        description="an arm with more than six joints (task.scope: patch): the null-space "
        "posture target is the start-pose search's IK walk's configuration at S's place on "
        "the raster, the self-motion whose joint margins the placement check verified; "
        "false: the start posture, held",
    )
    singular_damping: float = Field(1e-4, gt=0, description="damped inverse near singularity")
    filter_cutoff_hz: float = Field(40.0, gt=0, le=400, description="F/T low-pass cutoff")
    identify_payload: bool = Field(
        False,
        description="before the first approach, estimate the tool's mass, centre of mass and "
        "the F/T sensor's bias from a few static poses (least squares) and use them in the "
        "wrench estimate",
    )
    friction_comp_nm: PerJoint = Field(
        0.0,
        description="joint friction feed-forward: Coulomb torque, tanh-smoothed in the "
        "reference's joint rates (a scalar, or one per joint); 0: none",
    )
    friction_viscous_comp_nm_s: PerJoint = Field(
        0.0,
        description="joint friction feed-forward: viscous torque per rad/s (a scalar, or one "
        "per joint); 0: none",
    )
    friction_force_axis: Literal["none", "ramp", "loop"] = Field(
        "none",
        description="the force axis's (tool z) rate in the friction feed-forward: none; ramp: "
        "the rate the set point squashes the pad (its change over tool.pad_stiffness_n_m), so "
        "that the joints do not stick while the force ramps; loop: that and the rate the force "
        "loop asks for, its proportional drive over its damping (force_kp x error / force_kd)",
    )
    disturbance_observer_hz: float = Field(
        0.0, ge=0, le=200,
        description="bandwidth of a momentum observer of the joint torques the model lacks "
        "(friction), less the sensed contact's, fed back; 0: none",
    )  # fmt: skip
    disturbance_observer_delay_s: float = Field(
        0.0, ge=0, le=0.01,
        description="the actuation delay the observer assumes: the torque that moved the arm "
        "over the last step is the one sent this long before it (RTDE's latency)",
    )  # fmt: skip
    torque_priority: bool = Field(
        False,
        description="when the torques would pass a joint's limit, give up the null-space "
        "posture first, then the motion along the surface (scaled down, the raster slowed to "
        "half its pace while it lasts), never the normal force and the pad's tilt; false: "
        "each joint's torque clipped on its own",
    )

    _friction_comp_non_negative = field_validator("friction_comp_nm", "friction_viscous_comp_nm_s")(
        _non_negative
    )


class SafetyConfig(_Section):
    """The supervisor's limits; crossing one ends the trial with a retract and a reason."""

    force_limit_factor: float = Field(1.5, gt=1, description="abort above this x set point")
    sideways_limit_factor: float = Field(
        0.85, gt=0, description="abort when the tangential force passes this x set point (a snag)"
    )
    sensor_stale_s: float = Field(
        0.1,
        gt=0,
        description="abort when the F/T sensor gives no number, or no new sample, for this long",
    )
    contact_loss_s: float = Field(1.0, gt=0, description="longest search for a lost contact")
    contact_lost_n: float = Field(1.0, gt=0, description="below this filtered force: no contact")
    force_disagreement_factor: float | None = Field(
        None,
        gt=0,
        description="a second estimate of the normal force, from the joint torques (a momentum "
        "observer of Eq. 1 through the Jacobian, control.torque_force): when it and the F/T "
        "sensor's, their difference low-passed, part by more than this x set point from their "
        "difference as the sweep's contact settled, the sweep stops, a recoverable stop whose "
        "re-approach zeroes the sensor in free air (a drifting sensor); null: no check",
    )
    region_margin_m: float = Field(0.03, ge=0, description="tolerated excursion from region")
    torque_limit_fraction: float = Field(1.0, gt=0, le=1, description="of actuator range")
    max_duration_s: float = Field(
        300.0, gt=0, description="sim-time budget of each patch (its move, transitions, sweep)"
    )
    link_clearance_m: float | None = Field(
        None,
        ge=0,
        description="warn of a station and row where an arm link comes within this of the "
        "prior's shape along the planned postures: `cabclean plan` always (3 cm when null), "
        "`cabclean run` of the whole front only when set (the walk takes a minute or more); "
        "when set, the whole front is also planned patch by patch on IK branches that keep "
        "this clearance, with joint-space reconfiguration moves between them (`arm.branches`)",
    )


class SensorConfig(_Section):
    """The wrist F/T sensor the simulated cell reads (issue 31): its datasheet's noise, bias,
    drift, resolution and rate (``sim.ft_sensor``)."""

    kind: Literal["ideal", "ur_builtin", "external"] = Field(
        "ideal",
        description="ideal: exact, every step; ur_builtin: a UR10e's own sensor, read at the "
        "flange; external: a 6-axis sensor of the ATI Axia80 class between flange and tool",
    )


class FaultConfig(_Section):
    """Faults injected by the simulator (issue 7); all off by default."""

    force_noise_std_n: float = Field(
        0.0, ge=0, description="F/T force noise (each axis), added to the sensor's own"
    )
    force_bias_n: float = Field(0.0, description="F/T bias along z, added to the sensor's own")
    force_drift_n_per_s: float = Field(
        0.0, description="F/T drift along z, added to the sensor's own"
    )
    dropout_s: float = Field(0.0, ge=0, description="sensor dropout window length")
    dropout_at_s: float = Field(0.5, ge=0, description="dropout start, s after sweep start")
    dropout_mode: Literal["hold", "nan", "stall"] = Field(
        "hold",
        description="hold: the sensor repeats its last value; nan: it gives no number; stall: "
        "the robot's link stops (no new state, the last torque held)",
    )
    delay_s: float = Field(0.0, ge=0, le=0.004, description="sensing and actuation delay")
    delay_jitter_s: float = Field(
        0.0, ge=0, le=0.004,
        description="standard deviation of each way's delay from cycle to cycle (in physics "
        "steps, the nearest)",
    )  # fmt: skip
    late_packet_rate: float = Field(
        0.0, ge=0, le=0.5,
        description="chance a cycle's state packet comes late: the controller runs on the "
        "last one",
    )  # fmt: skip
    missed_cycle_rate: float = Field(
        0.0,
        ge=0,
        le=0.5,
        description="chance a cycle's torque command is lost: the arm holds the last one",
    )
    joint_friction_nm: PerJoint = Field(
        0.0,
        description="Coulomb friction and stiction of the arm's joints (MuJoCo frictionloss; a "
        "scalar, or one per joint)",
    )
    joint_viscous_nm_s: PerJoint = Field(
        0.0,
        description="viscous friction of the arm's joints per rad/s, beyond the model's own "
        "damping (a scalar, or one per joint)",
    )

    _joint_friction_non_negative = field_validator("joint_friction_nm", "joint_viscous_nm_s")(
        _non_negative
    )
    stiffness_scale: float = Field(1.0, ge=0.2, le=5.0, description="surface and pad stiffness")
    friction_scale: float = Field(1.0, gt=0, le=5.0)
    payload_kg: float = Field(
        0.0, ge=0, le=5.0,
        description="unmodelled mass on the tool: in the world alone, not in the controller's "
        "model (sim.controller_model: own) nor its tool's",
    )  # fmt: skip
    model_error: float = Field(
        0.0, ge=0, le=0.5,
        description="fractional error of the controller's model (sim.controller_model: own): "
        "each body's mass, centre of mass coordinates and inertia, the tool's among them, "
        "off by +- this fraction (0.05: 5 %)",
    )  # fmt: skip
    model_error_seed: int = Field(0, ge=0, description="seed of model_error's signs")


class SimConfig(_Section):
    timestep_s: float = Field(0.001, gt=0, le=0.005, description="physics and control step")
    seed: int = Field(0, ge=0, description="seed of every random draw of the trial")
    log_every: int = Field(1, ge=1, description="log one step in this many")
    cell_contact: Literal["tangent_plane", "heightfield", "penalty"] = Field(
        "tangent_plane",
        description="each pad cell meets the heightfield's plane at its nearest point (one "
        "contact), or the heightfield's prisms themselves (MuJoCo's, several contacts), or "
        "that plane as an explicit spring-damper with regularised Coulomb friction, no MuJoCo "
        "contact (sim/penalty.py, the sim.penalty_* keys)",
    )
    penalty_stiffness_n_m: float = Field(
        1615.0, gt=0, le=20000.0,
        description="sim.cell_contact: penalty, a cell's contact stiffness (the reference's "
        "cell at rest sinks 0.495 mm under its 0.80 N of 20 N); stable while sqrt(k / 0.01 kg) "
        "sim.timestep_s stays well below 2",
    )  # fmt: skip
    penalty_damping_ns_m: float = Field(
        4.0, ge=0, le=20.0,
        description="sim.cell_contact: penalty, a cell's contact damping (damping ratio 0.48 "
        "on a 0.01 kg cell); keep it times sim.timestep_s / 0.01 kg below 1",
    )  # fmt: skip
    penalty_slip_speed_m_s: float = Field(
        0.04, gt=0, le=0.1,
        description="sim.cell_contact: penalty, v_s of the friction mu F_n |v| / (|v| + v_s): "
        "0.04 gives what MuJoCo's soft friction gives the reference at 0.05-0.3 m/s (0.20-0.32 "
        "F_n of its 0.35); a small v_s, Coulomb's friction smoothed near rest (no stick)",
    )  # fmt: skip
    controller_model: Literal["world", "own"] = Field(
        "world",
        description="where the controller's dynamics (Eq. 1) come from: the world's own state "
        "(the ideal cell, perfect model knowledge) or its own copy of the arm and rigid tool, "
        "driven by the measured joint state as on a real arm (arm.model); faults.model_error "
        "or faults.payload_kg above 0 take own",
    )
    compiled_sweep: bool = Field(
        True,
        description="run the steady sweep's control steps in one compiled kernel, and the "
        "free moves', approaches', contacts' and lift-offs' in another (the same figures; with "
        "sim.cell_contact: tangent_plane or penalty); false: every step in Python, the "
        "reference",
    )
    station_processes: int | Literal["auto"] = Field(
        1,
        description="a whole-front job's stations: 1, in turn in this process, the rail moving "
        "between them (the reference); N > 1, each apart from its own start pose at its place "
        "on the rail, N processes at once (at most one a station; or the Dask cluster of "
        "cabclean run --scheduler), their logs, soil and touch maps merged in plan order (a "
        "station no longer feels the edges the ones before it felt); auto: one process a core",
    )

    @field_validator("station_processes")
    @classmethod
    def _at_least_one(cls, value: int | str) -> int | str:
        if isinstance(value, int) and value < 1:
            raise ValueError("must be >= 1 (or auto)")
        return value


class SoilConfig(_Section):
    """Ink or soil on the target region, removed by Preston's law above an adhesion pressure."""

    cell_m: float = Field(0.005, gt=0, le=0.05, description="soil grid cell size")
    pressure_threshold_pa: float = Field(
        1000.0, ge=0, description="adhesion: pressure the soil resists without coming off"
    )
    removal_per_pa_m: float = Field(
        0.5, gt=0,
        description="fraction of the layer removed per Pa above the threshold per m slid",
    )  # fmt: skip


class ScanConfig(_Section):
    """``cabclean scan``: a depot's depth camera or LiDAR scanning the true surface (issue 30).

    The scan is the merged cloud a depot's software leaves: one return per ``resolution_m``
    cell of the surface, from the standpoint that sees it most squarely, in world metres.
    """

    standpoints_m: list[tuple[float, float, float]] = Field(
        [(-2.2, -1.0, 1.8), (-2.2, 0.0, 1.8), (-2.2, 1.0, 1.8)],
        min_length=1,
        description="world positions of the sensor, in front of the surface (world x < 0)",
    )
    resolution_m: float = Field(
        0.01, gt=0, le=0.05, description="spacing of the returns on the surface (u and v)"
    )
    noise_m: float = Field(0.003, ge=0, le=0.05, description="range noise along each ray (std)")
    hole_fraction: float = Field(
        0.15, ge=0, lt=1,
        description="share of the surface with no return: dropouts in patches, more where the "
        "surface faces away from every standpoint",
    )  # fmt: skip
    registration_error_m: float = Field(
        0.005, ge=0, le=0.1, description="the whole scan is shifted this far, in a random direction"
    )
    registration_error_deg: float = Field(
        0.2, ge=0, le=5, description="and turned this much about its centroid, on a random axis"
    )
    seed: int = Field(0, ge=0, description="seed of the scan's noise, holes and misregistration")


class OutputConfig(_Section):
    report: bool = Field(True, description="write report.html and its plots")
    images: bool = Field(True, description="render before/after images (image coverage)")
    video: bool = Field(False, description="write trial.mp4 at a reduced frame rate")
    video_fps: int = Field(10, ge=1, le=60)


class TrialConfig(_Section):
    """One cleaning trial, fully specified."""

    robot: RobotConfig = RobotConfig()
    tool: ToolConfig = ToolConfig()
    surface: SurfaceConfig = SurfaceConfig()
    task: TaskConfig = TaskConfig()
    prior: PriorConfig = PriorConfig()
    control: ControlConfig = ControlConfig()
    safety: SafetyConfig = SafetyConfig()
    sensor: SensorConfig = SensorConfig()
    faults: FaultConfig = FaultConfig()
    soil: SoilConfig = SoilConfig()
    sim: SimConfig = SimConfig()
    scan: ScanConfig = ScanConfig()
    output: OutputConfig = OutputConfig()

    @model_validator(mode="after")
    def _control_on_physics_steps(self) -> TrialConfig:
        per_control = 1.0 / (self.control.rate_hz * self.sim.timestep_s)
        if per_control < 1.0 - 1e-9 or abs(per_control - round(per_control)) > 1e-6:
            raise ValueError(
                f"control.rate_hz: {self.control.rate_hz} Hz is not a whole fraction of the "
                f"physics rate 1 / sim.timestep_s = {1.0 / self.sim.timestep_s:g} Hz"
            )
        return self

    @model_validator(mode="after")
    def _walk_of_a_patch(self) -> TrialConfig:
        if self.control.posture_follows_walk and self.task.scope != "patch":
            raise ValueError(
                "control.posture_follows_walk: the walk is a single patch's (task.scope: patch)"
            )
        return self

    @model_validator(mode="after")
    def _region_below_wash_line(self) -> TrialConfig:
        top_m = self.surface.wash_line_m - self.task.wash_line_margin_m
        if self.task.scope == "patch" and self.task.region.v_max_m > top_m + 1e-9:
            raise ValueError(
                f"task.region.v_max_m: {self.task.region.v_max_m} m lies above "
                f"surface.wash_line_m less task.wash_line_margin_m ({top_m:.3f} m): the pad's "
                "upper edge would reach it"
            )
        return self

    @model_validator(mode="after")
    def _patches_hold_the_pad(self) -> TrialConfig:
        for key in ("patch_max_width_m", "patch_max_height_m"):
            if getattr(self.task, key) < self.tool.pad_width_m:
                raise ValueError(
                    f"task.{key}: {getattr(self.task, key)} m is less than the pad "
                    f"(tool.pad_width_m = {self.tool.pad_width_m} m)"
                )
        return self


def _set_path(tree: dict[str, Any], dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    node = tree
    for key in keys[:-1]:
        child = node.setdefault(key, {})
        if not isinstance(child, dict):
            raise ConfigError(f"--set {dotted}: '{key}' is not a section")
        node = child
    node[keys[-1]] = value


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``key.path=value``; the value is read as YAML (numbers, lists, null)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--set '{text}': expected key.path=value")
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as exc:
        raise ConfigError(
            f"--set {key}: value is not valid YAML ({exc.__class__.__name__})"
        ) from exc
    return key.strip(), value


def _describe(error: ValidationError) -> str:
    first = error.errors()[0]
    where = ".".join(str(part) for part in first["loc"]) or "config"
    message = first["msg"]
    if first["type"] == "extra_forbidden":
        message = "unknown key" + did_you_mean(where)
    return f"{where}: {message}"


def config_keys() -> list[str]:
    """Every key of a trial configuration, dotted, its sections included (``task``,
    ``task.force_n``, ``robot.rail.start_m``)."""
    return _keys(TrialConfig, "")


def _keys(section: type[BaseModel], prefix: str) -> list[str]:
    keys = []
    for name, field in section.model_fields.items():
        keys.append(prefix + name)
        inner = _section_type(field.annotation)
        if inner is not None:
            keys += _keys(inner, f"{prefix}{name}.")
    return keys


def did_you_mean(name: str, known: Iterable[str] | None = None) -> str:
    """``"; did you mean task.force_n?"``: the ``known`` name (default: the configuration's
    keys) nearest a mistyped one, or nothing when none is near."""
    near = difflib.get_close_matches(name, list(config_keys() if known is None else known), n=1)
    return f"; did you mean {near[0]}?" if near else ""


def config_changes(config: TrialConfig, keep: Iterable[str] = ()) -> dict[str, Any]:
    """The keys of ``config`` whose values differ from the defaults, as a tree a YAML file
    can hold to give ``config`` back, and the dotted keys ``keep`` whatever their values."""
    tree = config.model_dump(mode="json")
    changes = _changes(tree, TrialConfig().model_dump(mode="json"))
    for key in keep:
        node: Any = tree
        for part in key.split("."):
            node = node[part]
        _set_path(changes, key, node)
    return changes


def _changes(tree: dict[str, Any], base: dict[str, Any]) -> dict[str, Any]:
    changes = {}
    for key, value in tree.items():
        other = base.get(key)
        if isinstance(value, dict) and isinstance(other, dict):
            if inner := _changes(value, other):
                changes[key] = inner
        elif value != other:
            changes[key] = value
    return changes


def config_from_dict(tree: dict[str, Any], overrides: list[str] | None = None) -> TrialConfig:
    """Validate a configuration tree with ``--set`` overrides applied on top."""
    tree = copy.deepcopy(tree)
    for text in overrides or []:
        _set_path(tree, *parse_override(text))
    try:
        return TrialConfig.model_validate(tree)
    except ValidationError as exc:
        raise ConfigError(_describe(exc)) from exc


def load_config(path: Path | None = None, overrides: list[str] | None = None) -> TrialConfig:
    """Read a YAML file (or the defaults when ``path`` is None) and apply the overrides."""
    tree: dict[str, Any] = {}
    if path is not None:
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise ConfigError(f"{path}: cannot read ({exc.strerror})") from exc
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{path}: not a text file") from exc
        try:
            loaded = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            line = f" at line {mark.line + 1}" if mark is not None else ""
            raise ConfigError(f"{path}: malformed YAML{line}") from exc
        if loaded is None:
            loaded = {}
        if not isinstance(loaded, dict):
            raise ConfigError(f"{path}: the top level must be a mapping of sections")
        tree = loaded
    return config_from_dict(tree, overrides)


def dump_config(config: TrialConfig) -> str:
    """The resolved configuration as YAML, every key present."""
    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)


_REFERENCE_HEADER = """\
# Configuration keys

Every key, its default and its meaning (from `cabclean.config`; SI units).
Paths in a YAML file are relative to that file; `robot.mjcf: builtin:arm7` names a model shipped \
with cabclean.
Override any key on the command line with `--set key.path=value` (the value is read as YAML).

`surface.*` is the true surface, which the robot is never told. What it is told comes from \
`prior.*` (the cab's outline and coarse shape: a plan circle and a lean-back; \
`prior.plan_radius_m: null` and `prior.slope_deg: 0` make it a flat plate), in every scope and \
for every kind of surface (a depth map or mesh included), or for a patch from \
`task.surface_depth_m` when given. A run prints what the robot assumes in one line \
(`the robot assumes ...`) and records it in `metrics.json` as `prior.assumed`.

| key | default | meaning |
|---|---|---|
"""


def _section_type(annotation: Any) -> type[BaseModel] | None:
    """The section a field holds: a section, or an optional one (``Section | None``)."""
    for candidate in (annotation, *get_args(annotation)):
        if isinstance(candidate, type) and issubclass(candidate, BaseModel):
            return candidate
    return None


def _reference_rows(section: type[BaseModel], prefix: str) -> list[str]:
    """One row per key; an optional section gets its own row, then its keys' defaults."""
    rows = []
    for name, field in section.model_fields.items():
        key = f"{prefix}{name}"
        inner = _section_type(field.annotation)
        if inner is None or field.default is None:
            rows.append(f"| `{key}` | `{field.default}` | {field.description or ''} |")
        if inner is not None:
            rows += _reference_rows(inner, f"{key}.")
    return rows


def configuration_reference() -> str:
    """``docs/configuration.md``: every key with its default and meaning, as Markdown."""
    return _REFERENCE_HEADER + "\n".join(_reference_rows(TrialConfig, "")) + "\n"
